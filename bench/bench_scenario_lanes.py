"""The exact robust cost with the scenarios side by side (one lane per (candidate, scenario),
HelicopterProblem since issue 26) against the same kernel run scenario by scenario (one
population_costs call per scenario, as before), in one process, on 1 and 2 numba threads: a
population of 30 jittered presets, the worst case over each profile's four scenarios.

Each figure is the median of ``--pairs`` back-to-back pairs (this machine's cores change speed
from one second to the next, bench_threads.py), with the costs checked equal bit for bit.

    .venv/bin/python bench/bench_scenario_lanes.py [--pairs 7] [--population 30]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numba
import numpy as np

from heli_core import kernel as K
from heli_core.decision import get_preset
from heli_core.options import options_for_profile, profile_scenarios
from heli_core.problem import HelicopterProblem

CASES = {"paper": "helitune_de", "rig": "rig_mpso"}


def seconds(run) -> float:
    start = time.perf_counter()
    run()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=7)
    parser.add_argument("--population", type=int, default=30)
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f}; population {args.population}, worst case over four scenarios")
    for profile, preset in CASES.items():
        problem = HelicopterProblem(options=options_for_profile(profile), robust=True, robust_aggregate="worst",
                                    robust_scenarios=profile_scenarios(profile))
        x = get_preset(preset)
        X = np.clip(x * np.random.default_rng(0).lognormal(0.0, 0.1, (args.population, x.size)), 0.0, 500.0)

        def one_by_one() -> np.ndarray:
            threads = numba.get_num_threads()
            costs = [K.population_costs(X, p.plant, p.eta, p.opt, p.dist_start, p.dist_mag, threads)
                     for p in problem._packed]
            return np.max(costs, axis=0)

        assert np.array_equal(one_by_one(), problem(X))
        times: dict[tuple[str, int], list[float]] = {}
        for _ in range(args.pairs):
            for threads in (1, 2):
                numba.set_num_threads(threads)
                times.setdefault(("one by one", threads), []).append(seconds(one_by_one))
                times.setdefault(("side by side", threads), []).append(seconds(lambda: problem(X)))
        median = {key: statistics.median(v) for key, v in times.items()}
        for threads in (1, 2):
            a, b = median[("one by one", threads)], median[("side by side", threads)]
            print(f"{profile:5s} {threads} thread(s): scenario by scenario {a:.3f} s, side by side {b:.3f} s "
                  f"({a / b:.2f}x)")
        for way in ("one by one", "side by side"):
            print(f"{profile:5s} {way}: 2 threads {median[(way, 1)] / median[(way, 2)]:.2f}x one thread")


if __name__ == "__main__":
    main()

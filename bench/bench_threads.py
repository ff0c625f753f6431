"""A population on 2 numba threads against 1 (issue 23 item 6: >= 1.6x for a population of 30).

This machine's cores change speed from one second to the next (the same single-threaded kernel
run measures 7.5 ms and 13 ms of CPU time minutes apart), so a best-of on one thread count and
then on the other compares two machines. Here each pair runs the two back to back, alternating
which goes first, and the figure is the median of the pairs' ratios (with the 10th and 90th
percentile), per profile and population size, jittered presets (some candidates diverge early,
as in a search).

    .venv/bin/python bench/bench_threads.py [--pairs 15] [--sizes 16 30 60] [--study CAMPAIGN_JSON]

With --study, also the batch a campaign's worker evaluates (its config.problem(): for the
paper-size rig study four scenarios and the step check, so the blocks are whole scenarios),
a population of the campaign's size.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numba
import numpy as np

from heli_core import kernel as K
from heli_core.campaign import CampaignConfig
from heli_core.campaign.estimate import probe_candidates
from heli_core.decision import get_preset
from heli_core.options import options_for_profile
from heli_core.simulate import pack

CASES = {"paper": "helitune_de", "rig": "rig_mpso"}


def timed(threads: int, run) -> float:
    numba.set_num_threads(threads)
    start = time.perf_counter()
    run(threads)
    return time.perf_counter() - start


def paired_ratios(run, pairs: int) -> list[float]:
    """one-thread time / two-thread time, per back-to-back pair."""
    ratios = []
    for i in range(pairs):
        if i % 2:
            two, one = timed(2, run), timed(1, run)
        else:
            one, two = timed(1, run), timed(2, run)
        ratios.append(one / two)
    return ratios


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=15)
    parser.add_argument("--sizes", type=int, nargs="+", default=[16, 30, 60])
    parser.add_argument("--study", help="a campaign.json: also time its own cost's batch")
    args = parser.parse_args()
    if numba.config.NUMBA_NUM_THREADS < 2:
        raise SystemExit("numba sees one core: nothing to compare")
    print(f"load average {os.getloadavg()[0]:.1f}, {len(os.sched_getaffinity(0))} cores", flush=True)
    rng = np.random.default_rng(0)
    for profile, preset in CASES.items():
        p = pack("nominal", options_for_profile(profile))
        kargs = (p.plant, p.eta, p.opt, p.dist_start, p.dist_mag)
        x = get_preset(preset)
        for size in args.sizes:
            X = np.clip(x * rng.lognormal(0.0, 0.3, (size, x.size)), 0.0, 500.0)

            def run(threads: int, X: np.ndarray = X) -> np.ndarray:
                return K.population_costs(X, *kargs, threads)

            run(2)
            ratios = sorted(paired_ratios(run, args.pairs))
            tenth, ninetieth = ratios[len(ratios) // 10], ratios[(9 * len(ratios)) // 10]
            print(f"{profile:5s} population of {size:3d}: 2 threads vs 1, median {statistics.median(ratios):.2f}x "
                  f"(p10 {tenth:.2f}, p90 {ninetieth:.2f}, {args.pairs} pairs)", flush=True)
    if args.study:
        config = CampaignConfig.from_dict(json.loads(open(args.study).read()))
        problem = config.problem()
        X = probe_candidates(config, config.population, seed=1)
        problem(X[:1])
        ratios = sorted(paired_ratios(lambda threads: problem(X), args.pairs))
        tenth, ninetieth = ratios[len(ratios) // 10], ratios[(9 * len(ratios)) // 10]
        print(f"{args.study}'s cost, population of {config.population}: 2 threads vs 1, median "
              f"{statistics.median(ratios):.2f}x (p10 {tenth:.2f}, p90 {ninetieth:.2f}, {args.pairs} pairs)", flush=True)
    print(f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()

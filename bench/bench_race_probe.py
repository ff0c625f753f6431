"""The campaign estimate's racing probe (heli_core.campaign.estimate._race_factor) at several spreads
of its candidates, on one thread: the raced batch's wall time and simulated seconds over the exact
batch's, the share of candidates that diverge, and the probe's figure as the estimate uses it. Real
runs' savings on the same cost are bench/bench_racing.py's (docs/BENCHMARKS.md, "Exact racing").

    .venv/bin/python bench/bench_race_probe.py [--profile rig] [--repeats 3]

Prints figures; it is not a test.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numba  # noqa: E402
import numpy as np  # noqa: E402

from heli_core.campaign import CampaignConfig  # noqa: E402
from heli_core.campaign.estimate import (RACE_PROBE_QUANTILE, RACE_PROBE_SPREAD, _race_factor,  # noqa: E402
                                         probe_candidates)
from heli_core.cost import CostSpec  # noqa: E402
from heli_core.options import options_for_profile  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="rig")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    numba.set_num_threads(1)
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    cost = CostSpec(robust=True, robust_aggregate="worst", effort_weight=0.01, step_check=True, step_tolerance=0.001)
    config = CampaignConfig(profile=args.profile, cost=cost, options=options_for_profile(args.profile).to_dict(),
                            algorithms=("pso",))
    problem = config.problem()
    problem(probe_candidates(config, 2))  # load the kernels
    print(f"{args.profile}, worst case + 0.01 IACS/T + step check, population {config.population}, thresholds at "
          f"the {RACE_PROBE_QUANTILE:.0%} quantile of the candidates' own exact costs, one thread")
    print("| spread | diverged | simulated, raced / exact | wall, raced / exact |")
    print("|---:|---:|---:|---:|")
    for spread in (0.02, 0.05, 0.1, 0.2, 0.3):
        sims, walls, diverged = [], [], []
        for repeat in range(args.repeats):
            X = probe_candidates(config, config.population, seed=1 + repeat, spread=spread)
            s0, t0 = problem.simulated_seconds, time.perf_counter()
            costs = problem(X)
            exact_wall, exact_sim = time.perf_counter() - t0, problem.simulated_seconds - s0
            thresholds = np.full(len(X), np.quantile(costs, RACE_PROBE_QUANTILE))
            s0, t0 = problem.simulated_seconds, time.perf_counter()
            problem.race(X, thresholds)
            walls.append((time.perf_counter() - t0) / exact_wall)
            sims.append((problem.simulated_seconds - s0) / exact_sim)
            diverged.append(float(np.mean(costs >= 100.0)))
        mark = " (the probe's)" if spread == RACE_PROBE_SPREAD else ""
        print(f"| {spread:.2f}{mark} | {np.mean(diverged):.0%} | {np.median(sims):.2f} | {np.median(walls):.2f} |")
    print(f"the probe as the estimate runs it (2 s): race factor {_race_factor(problem, config, 2.0):.2f}")
    print(f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()

"""Exact racing, the protocol only (issue 26, item 1): HelicopterProblem.race against the exact
cost, in one process, on the rig's worst-case cost (RMSE + 0.01 IACS / T over its four
scenarios), with and without the step check.

No optimizer passes thresholds yet, so the thresholds here are a quantile q of the population's
own exact costs: q = 0.1 means 10 % of the candidates beat their threshold (about what a PSO
particle beating its personal best late in a run does; issue 26 measured 13 %). Prints, per q,
the wall time of the exact cost, of the raced one, their ratio and how many candidates raced.

    .venv/bin/python bench/bench_racing.py [--population 30] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_kernel import best_of  # noqa: E402
from heli_core.decision import get_preset  # noqa: E402
from heli_core.options import options_for_profile, profile_scenarios  # noqa: E402
from heli_core.problem import HelicopterProblem  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--population", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    x = get_preset("rig_mpso")
    X = np.clip(x * np.random.default_rng(0).lognormal(0.0, 0.3, (args.population, x.size)), 0.0, 500.0)
    print(f"load average {os.getloadavg()[0]:.1f}; population {args.population}, rig_mpso jittered x lognormal(0, 0.3)")
    for step_check in (False, True):
        problem = HelicopterProblem(options=options_for_profile("rig"), robust=True, robust_aggregate="worst",
                                    effort_weight=0.01, step_check=step_check,
                                    step_tolerance=1e-3 if step_check else None,
                                    robust_scenarios=profile_scenarios("rig"))
        exact = problem(X)
        t_exact = best_of(lambda: problem(X), args.repeats)
        for q in (0.1, 0.3, 0.5):
            thresholds = np.full(len(X), np.quantile(exact, q))
            costs, raced = problem.race(X, thresholds)
            assert np.array_equal(costs < thresholds, exact < thresholds)
            t_race = best_of(lambda: problem.race(X, thresholds), args.repeats)
            print(f"step check {'on ' if step_check else 'off'} q = {q:.1f}: exact {t_exact:.3f} s, raced "
                  f"{t_race:.3f} s, {t_exact / t_race:.2f}x ({raced.sum()} of {len(X)} raced)", flush=True)


if __name__ == "__main__":
    main()

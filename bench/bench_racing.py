"""Exact racing (issue 26): each race-safe algorithm run twice in one process on the same seed,
without racing and with it, on the rig's worst-case cost (RMSE + 0.01 IACS / T over its four
scenarios), without and with the step check (tolerance 1e-3). Prints per run the simulated
candidate-seconds (HelicopterProblem.simulated_seconds: every sample of every simulation, the
half-step ones included), the wall time, their ratios, the share of evaluations that raced, and
whether the two runs agree bit for bit (best cost and parameters after every iteration, the
result, the Generator's state); then the totals over the algorithms.

    .venv/bin/python bench/bench_racing.py [--iterations 100] [--population 30] [--threads 1]
        [--algorithms pso,de] [--no-step-check]

One numba thread by default: a campaign runs one worker per core, each on one thread.
"""

from __future__ import annotations

import argparse
import os
import time

import numba
import numpy as np

from heli_core.optimize import SOLVERS, create_solver
from heli_core.options import options_for_profile, profile_scenarios
from heli_core.problem import HelicopterProblem

RACE_SAFE = [name for name, cls in SOLVERS.items() if cls.race_safe]


def rig_problem(step_check: bool) -> HelicopterProblem:
    return HelicopterProblem(options=options_for_profile("rig"), robust=True, robust_aggregate="worst",
                             effort_weight=0.01, step_check=step_check, step_tolerance=1e-3 if step_check else None,
                             robust_scenarios=profile_scenarios("rig"))


def run(algorithm: str, step_check: bool, racing: bool, iterations: int, population: int, seed: int) -> dict:
    problem = rig_problem(step_check)
    solver = create_solver(algorithm, problem, problem.bounds_for(algorithm), seed=seed, popsize=population,
                           maxiter=iterations, racing=racing)
    started = time.perf_counter()
    trace = [(r.best_cost, r.best_x.tobytes()) for r in solver]
    wall = time.perf_counter() - started
    result = solver.result()
    return {"trace": trace, "result": (result.fun, result.x.tobytes()), "rng": solver.rng.bit_generator.state,
            "wall": wall, "simulated": problem.simulated_seconds, "nfev": solver.nfev, "nraced": solver.nraced,
            "best": result.fun}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=100)
    parser.add_argument("--population", type=int, default=30)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--algorithms", default=",".join(RACE_SAFE))
    parser.add_argument("--no-step-check", action="store_true", help="only the cost without the step check")
    args = parser.parse_args()
    numba.set_num_threads(args.threads)
    algorithms = [a for a in args.algorithms.split(",") if a]
    print(f"load average {os.getloadavg()[0]:.1f}; {numba.get_num_threads()} numba thread(s); population "
          f"{args.population}, {args.iterations} iterations, seed {args.seed}; rig, worst of "
          f"{list(profile_scenarios('rig'))}, RMSE + 0.01 IACS/T", flush=True)
    run(algorithms[0], True, True, 1, 4, 0)  # load the kernels outside the timing
    for step_check in ((False,) if args.no_step_check else (False, True)):
        label = "with the step check" if step_check else "without the step check"
        totals = {"exact_sim": 0.0, "raced_sim": 0.0, "exact_wall": 0.0, "raced_wall": 0.0}
        for algorithm in algorithms:
            exact = run(algorithm, step_check, False, args.iterations, args.population, args.seed)
            raced = run(algorithm, step_check, True, args.iterations, args.population, args.seed)
            same = (exact["trace"] == raced["trace"] and exact["result"] == raced["result"]
                    and exact["rng"] == raced["rng"])
            totals["exact_sim"] += exact["simulated"]
            totals["raced_sim"] += raced["simulated"]
            totals["exact_wall"] += exact["wall"]
            totals["raced_wall"] += raced["wall"]
            print(f"{label:24s} {algorithm:5s} simulated {exact['simulated'] / 3600:6.1f} h -> "
                  f"{raced['simulated'] / 3600:6.1f} h ({exact['simulated'] / raced['simulated']:.2f}x), wall "
                  f"{exact['wall']:6.1f} s -> {raced['wall']:6.1f} s ({exact['wall'] / raced['wall']:.2f}x), raced "
                  f"{raced['nraced']}/{raced['nfev']} ({raced['nraced'] / raced['nfev']:.0%}), best "
                  f"{raced['best']:.4f}, identical {'yes' if same else 'NO'}", flush=True)
            if not same:
                raise SystemExit(f"{algorithm}: the raced run differs from the exact one")
        print(f"{label:24s} all   simulated {totals['exact_sim'] / totals['raced_sim']:.2f}x fewer seconds, wall "
              f"{totals['exact_wall'] / totals['raced_wall']:.2f}x", flush=True)


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()

"""Wall time of one MPSO run at the paper's size (population 30, 500 iterations) on all cores.

Runs a slice of the run (`--iterations`, default 50) in this process, with numba's batch
evaluation spread over every core, and extrapolates to 500 iterations (a slice, because a
full run takes minutes here: say so when quoting the figure). The objective's cost per
iteration changes along a run (early random particles often diverge and stop early; later
ones run the full 20 s), so the slice is taken from the start of a run and its per-iteration
time is printed beside the extrapolation. Also prints the optimizer's own work per iteration
as a fraction of the objective's, with bench/bench_optimizer_overhead.py's measurement.

    .venv/bin/python bench/bench_mpso_run.py [--iterations 50] [--population 30] [--seed 0] [--profile rig]

`--profile rig` runs the rig profile (controller sampled at 1 kHz, plant RK4); `--iterations 500`
runs the whole run (no extrapolation). Targets for one 30 x 500 run: <= 30 s on the paper
profile, <= 60 s on the rig profile (issue 12). Prints figures; it is not a test.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_optimizer_overhead import optimizer_seconds_per_iteration  # noqa: E402
from heli_core.task_pools import available_cores, cap_numba_threads  # noqa: E402
from heli_core.optimize import create_solver  # noqa: E402
from heli_core.options import PROFILES, options_for_profile  # noqa: E402
from heli_core.problem import HelicopterProblem  # noqa: E402

TARGET_SECONDS = {"paper": 30.0, "rig": 60.0}
PAPER_ITERATIONS = 500


class TimedProblem:
    """The helicopter objective, timing its own calls and counting simulations."""

    def __init__(self, problem: HelicopterProblem) -> None:
        self.problem, self.seconds, self.rows = problem, 0.0, 0

    def __call__(self, X: np.ndarray) -> np.ndarray:
        started = time.perf_counter()
        out = self.problem(X)
        self.seconds += time.perf_counter() - started
        self.rows += len(X)
        return out


def one_core_simulation_seconds(problem: HelicopterProblem, x: np.ndarray, repeats: int = 5) -> float:
    """Best of `repeats` one-candidate evaluations on one core, in this thread's CPU seconds
    (with one numba thread the batch runs in the calling thread): what a quiet core takes, the
    baseline a run on a busy machine is read against."""
    cap_numba_threads(1)
    best = math.inf
    for _ in range(repeats):
        t0 = time.thread_time()
        problem(x[None, :])
        best = min(best, time.thread_time() - t0)
    cap_numba_threads(available_cores())
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=50)
    parser.add_argument("--population", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--profile", choices=sorted(PROFILES), default="paper")
    args = parser.parse_args()
    if not 1 <= args.iterations <= PAPER_ITERATIONS:
        parser.error(f"--iterations: must be between 1 and {PAPER_ITERATIONS}, got {args.iterations}")
    target = TARGET_SECONDS[args.profile]

    cores = available_cores()
    cap_numba_threads(cores)
    problem = HelicopterProblem(options=options_for_profile(args.profile))
    bounds = problem.bounds_for("mpso")
    problem(bounds.mean(axis=1)[None, :])  # compile / load the kernels outside the timing
    baseline_x = bounds.mean(axis=1)
    baseline_before = one_core_simulation_seconds(problem, baseline_x)
    timed = TimedProblem(problem)
    solver = create_solver("mpso", timed, bounds, seed=args.seed, popsize=args.population, maxiter=PAPER_ITERATIONS)
    started = time.perf_counter()
    per_iteration = []
    for _ in range(args.iterations):
        t0 = time.perf_counter()
        report = next(solver)
        per_iteration.append(time.perf_counter() - t0)
    wall = time.perf_counter() - started
    seconds_per_iteration = wall / args.iterations
    estimate = seconds_per_iteration * PAPER_ITERATIONS
    baseline = min(baseline_before, one_core_simulation_seconds(problem, baseline_x))
    own = optimizer_seconds_per_iteration("mpso", args.population, PAPER_ITERATIONS, bounds.shape[0], repeats=2)
    objective_per_iteration = timed.seconds / args.iterations

    print(f"MPSO, profile {args.profile}, population {args.population}, {cores} cores for numba; measured the first "
          f"{args.iterations} of {PAPER_ITERATIONS} iterations; load average {os.getloadavg()[0]:.1f}")
    print(f"  wall {wall:.1f} s: {seconds_per_iteration * 1e3:.0f} ms per iteration "
          f"(first 10: {np.mean(per_iteration[:10]) * 1e3:.0f} ms, last 10: {np.mean(per_iteration[-10:]) * 1e3:.0f} ms), "
          f"{timed.rows} simulations, {timed.seconds / timed.rows * 1e3:.1f} ms of wall time each with {cores} cores in parallel")
    print(f"  best RMSE after {args.iterations} iterations: {report.best_cost:.4f}")
    quiet = timed.rows * baseline / cores * PAPER_ITERATIONS / args.iterations
    print(f"  baseline in this run: one simulation of the bounds' midpoint on one core, best of 5 before and after, CPU time: "
          f"{baseline * 1e3:.2f} ms; the run's {timed.seconds / timed.rows * cores * 1e3:.1f} core-ms per simulation "
          f"are {timed.seconds / timed.rows * cores / baseline:.2f}x that; at the baseline's speed on {cores} cores "
          f"the 500 iterations would take {quiet:.0f} s")
    how = "measured" if args.iterations == PAPER_ITERATIONS else "extrapolated"
    print(f"  {how} 500-iteration run: {estimate:.0f} s (target {target:.0f} s: "
          f"{'met' if estimate <= target else 'NOT met'})")
    print(f"  optimizer's own work per iteration: {own * 1e6:.0f} us = {own / objective_per_iteration:.3%} of the "
          f"objective's {objective_per_iteration * 1e3:.0f} ms (bench/bench_optimizer_overhead.py's measurement)")


if __name__ == "__main__":
    main()

"""The full campaign (8 algorithms x 25 runs x 500 iterations x population 30), extrapolated
from a measured slice, on local worker processes and on a Dask LocalCluster of the same size.

The slice: every algorithm, `--runs` runs (default 2) of `--iterations` iterations (default
10) at population 30, run with heli_core.campaign.run_campaign (the real path: tasks, events,
run files) after a warm-up that loads the numba kernels in every worker, alternating the two
paths slice by slice so that both see the same load from the machine's other users. Throughput =
iterations of population 30 per second of wall time; the full campaign's estimate is
8 x 25 x 500 iterations at that throughput. The cluster path's cost is the ratio of the two
throughputs (the deploy issue wants it within 10 %). "Workers busy" is the time the tasks ran,
summed, over workers x wall time: what the executor itself loses to dispatch, events and
idle tails; the throughputs also move with the machine's other load.

    .venv/bin/python bench/bench_campaign.py [--workers 2] [--runs 2] [--iterations 10] [--profile rig]
    .venv/bin/python bench/bench_campaign.py --profile rig --dask-scaling   # 1 vs 2 Dask workers

`--dask-scaling` measures instead how the throughput scales on a Dask LocalCluster: the same
slice on a cluster of one worker process and on one of `--workers`, each worker with one numba
thread (one core each), each cluster started fresh for its slice and warmed up, alternating
(target: >= 1.8x with 2 workers, issue 12).

The per-iteration cost grows along a run (early random particles often diverge and end their
simulation early), so a slice from the start of the runs underestimates: the estimate is a
lower bound. Prints figures; it is not a test.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_mpso_run import one_core_simulation_seconds  # noqa: E402

from heli_core.campaign import CampaignConfig, run_campaign  # noqa: E402
from heli_core.task_pools import DaskTaskPool, TaskPool, LocalTaskPool  # noqa: E402

FULL = {"algorithms": 8, "runs": 25, "iterations": 500}
TARGET_OVERHEAD = 0.10
TARGET_SCALING = 1.8  # 2 Dask workers over 1


def dask_slice(workers: int, config: CampaignConfig, folder: Path) -> tuple[float, float]:
    """timed_slice on a fresh LocalCluster of `workers` processes x 1 thread, warmed up first."""
    import distributed

    # one numba thread per worker (NUMBA_NUM_THREADS caps heli_core's core share): a lone worker
    # would otherwise evaluate on every core and there would be nothing to scale. The cluster's
    # `env` alone is not enough: a spawned worker first re-imports this script (multiprocessing's
    # spawn runs the main module's imports), which imports numba before the nanny applies `env`,
    # so the variable must already be in the environment the worker is spawned with.
    with one_numba_thread_in_spawned_workers(), \
            distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                     dashboard_address=None, env={"NUMBA_NUM_THREADS": "1"}) as cluster, \
            distributed.Client(cluster, set_as_default=False) as client, DaskTaskPool(client) as executor:
        threads = set(client.run(_numba_threads).values())
        if threads != {1}:
            raise SystemExit(f"Dask workers have {threads} numba threads, not 1: the scaling would not be one core each")
        warm_up(executor, folder / "warm")
        return timed_slice(executor, config, folder / "slice")


@contextlib.contextmanager
def one_numba_thread_in_spawned_workers():
    """NUMBA_NUM_THREADS=1 in this process's environment while the cluster spawns its workers
    (this process's numba, already imported, keeps its threads)."""
    before = os.environ.get("NUMBA_NUM_THREADS")
    os.environ["NUMBA_NUM_THREADS"] = "1"
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("NUMBA_NUM_THREADS", None)
        else:
            os.environ["NUMBA_NUM_THREADS"] = before


def _numba_threads() -> int:
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)


def dask_scaling(args: argparse.Namespace, config: CampaignConfig, iterations: int, total: int) -> None:
    sizes = (1, args.workers)
    walls: dict[int, list[float]] = {n: [] for n in sizes}
    busy: dict[int, float] = {n: 0.0 for n in sizes}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for n in sizes:
                wall, task_seconds = dask_slice(n, config, Path(tmp) / f"{n}-{r}")
                walls[n].append(wall)
                busy[n] += task_seconds
    rates = {n: iterations * len(w) / sum(w) for n, w in walls.items()}
    for n in sizes:
        print(f"Dask LocalCluster, {n} worker(s) x 1 thread: {rates[n]:.2f} iterations/s "
              f"(slices {', '.join(f'{x:.1f}' for x in walls[n])} s); workers busy "
              f"{busy[n] / (n * sum(walls[n])):.1%} of the wall time; full campaign >= {total / rates[n] / 3600:.1f} h")
    ratio = rates[args.workers] / rates[1]
    print(f"{args.workers} workers / 1 worker: {ratio:.2f}x (target >= {TARGET_SCALING}x: "
          f"{'met' if ratio >= TARGET_SCALING else 'NOT met'}); load average {os.getloadavg()[0]:.1f}")


def warm_up(executor: TaskPool, folder: Path) -> None:
    """Load the numba kernels in every worker: a one-iteration campaign of every algorithm."""
    warm = CampaignConfig(runs=1, iterations=1, population=8, seed=99, options={"t_final": 0.5})
    outcome = run_campaign(warm, folder, executor, log=lambda line: None)
    if outcome.failed:
        raise SystemExit(f"warm-up runs failed: {outcome.failed}")


def timed_slice(executor: TaskPool, config: CampaignConfig, folder: Path) -> tuple[float, float]:
    """(wall seconds of the slice, seconds the tasks spent running, summed over the runs);
    the slice's simulations (nfev, summed) go to SIMULATIONS."""
    started = time.perf_counter()
    outcome = run_campaign(config, folder, executor, log=lambda line: None, checkpoint_seconds=1e9)
    if outcome.failed:
        raise SystemExit(f"runs failed: {outcome.failed}")
    wall = time.perf_counter() - started
    runs = [json.loads(p.read_text()) for p in folder.glob("runs/*.json")]
    SIMULATIONS.append(sum(r["nfev"] for r in runs))
    return wall, sum(r["task_seconds"] for r in runs)


SIMULATIONS: list[int] = []


def quiet_machine_estimate(config: CampaignConfig, iterations: int, total: int, workers: int) -> None:
    """The full campaign at the speed of a one-core simulation measured now (the load's share out)."""
    problem = config.problem()
    baseline = one_core_simulation_seconds(problem, problem.bounds_for("mpso").mean(axis=1))
    per_iteration = sum(SIMULATIONS) / (iterations * len(SIMULATIONS))
    hours = total * per_iteration * baseline / workers / 3600
    print(f"baseline in this run: one simulation on one core {baseline * 1e3:.2f} ms of CPU; the slices ran "
          f"{per_iteration:.1f} simulations per iteration; at the baseline's speed on {workers} cores the full "
          f"campaign takes {hours:.1f} h (target <= 3 h on the rig profile)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--runs", type=int, default=2)
    parser.add_argument("--iterations", type=int, default=10)
    parser.add_argument("--population", type=int, default=30)
    parser.add_argument("--rounds", type=int, default=2, help="slices per path, alternating local and Dask")
    parser.add_argument("--skip-dask", action="store_true")
    parser.add_argument("--profile", default="paper", help="model profile of the campaign (paper, rig)")
    parser.add_argument("--dask-scaling", action="store_true", help="1 vs --workers Dask workers instead")
    args = parser.parse_args()

    config = CampaignConfig(runs=args.runs, iterations=args.iterations, population=args.population,
                            profile=args.profile)
    iterations = len(config.planned()) * args.iterations
    total = FULL["algorithms"] * FULL["runs"] * FULL["iterations"]
    print(f"slice: {len(config.algorithms)} algorithms x {args.runs} runs x {args.iterations} iterations x "
          f"population {args.population} = {iterations} iterations, {args.workers} workers, "
          f"{args.rounds} rounds per path (alternating), profile {args.profile}; load average {os.getloadavg()[0]:.1f}")
    if args.dask_scaling:
        dask_scaling(args, config, iterations, total)
        return
    with contextlib.ExitStack() as stack, tempfile.TemporaryDirectory() as tmp:
        paths: dict[str, TaskPool] = {"local processes": stack.enter_context(LocalTaskPool(args.workers))}
        if not args.skip_dask:
            import distributed

            cluster = stack.enter_context(distributed.LocalCluster(
                n_workers=args.workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address=None))
            client = stack.enter_context(distributed.Client(cluster, set_as_default=False))
            paths[f"Dask LocalCluster ({args.workers} x 1 thread)"] = stack.enter_context(DaskTaskPool(client))
        for k, ex in enumerate(paths.values()):
            warm_up(ex, Path(tmp) / f"warm{k}")
        walls: dict[str, list[float]] = {name: [] for name in paths}
        busy: dict[str, list[float]] = {name: [] for name in paths}
        for r in range(args.rounds):
            for k, (name, ex) in enumerate(paths.items()):
                wall, task_seconds = timed_slice(ex, config, Path(tmp) / f"slice{k}-{r}")
                walls[name].append(wall)
                busy[name].append(task_seconds)
        rates = {}
        for name, w in walls.items():
            rates[name] = iterations * len(w) / sum(w)
            print(f"{name}: {rates[name]:.2f} iterations/s (slices {', '.join(f'{x:.1f}' for x in w)} s); "
                  f"workers busy {sum(busy[name]) / (args.workers * sum(w)):.1%} of the wall time; "
                  f"full campaign (8 x 25 x 500) >= {total / rates[name] / 3600:.1f} h")
        quiet_machine_estimate(config, iterations, total, args.workers)
        if len(rates) == 2:
            local, dask = rates.values()
            extra = local / dask - 1
            print(f"cluster path costs {extra:+.1%} wall time vs local processes (target <= {TARGET_OVERHEAD:.0%}: "
                  f"{'met' if extra <= TARGET_OVERHEAD else 'NOT met'})")


if __name__ == "__main__":
    main()

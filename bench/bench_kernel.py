"""Speed of the simulation kernel (issue: heli_core kernel).

Prints, in one process so the ratios compare like with like:
  - one 20 s nominal simulation at the documented step (cost-only and recorded paths), one core;
  - the solve_ivp reference on the same closed loop, and the kernel's speed-up over it;
  - a population of 30 on one core and on all cores, and the throughput ratio;
  - the rig profile's sampled loop (controller at 1 kHz, zero-order hold, plant RK4) against
    the continuous loop at dt = 1 ms, the same parameters, alternated in the same process.

With `--against REV` (a git revision, e.g. dce2d0f, the kernel before issue 12) it also compiles
that revision's heli_core/kernel.py (uncached, in a temporary folder) and times it against the
current kernel, the same parameters and packed arrays, alternated: the speed-up as a ratio
measured in one process, and whether the costs are bit-for-bit the same.

Targets (issue 12): continuous <= 10 ms per 20 s simulation (2 ms stays open), rig profile
<= 3 ms, both on one core.

Run: .venv/bin/python bench/bench_kernel.py [--repeats N] [--against REV]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from heli_core.decision import get_preset
from heli_core.options import ModelOptions, options_for_profile
from heli_core.reference import reference_simulate
from heli_core.simulate import batch_cost, cost, pack, simulate

# A smooth parameter set (small input scalings): the one tests/core compares with solve_ivp.
SMOOTH = np.array([1.642, 7.054, 3.43, 38.892, 13.51, 72.149, 52.535, 31.024, 48.584, 88.949,
                   93.404, 35.78, 57.153, 32.187, 59.43, 33.791, 39.162, 89.027, 22.716, 6.232,
                   0.84, 8.326, 7.871, 2.394, 8.765])


def best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--against", metavar="REV", help="also time the kernel of this git revision")
    args = parser.parse_args()
    options = ModelOptions()
    cores = numba.config.NUMBA_NUM_THREADS
    print(f"documented step: {options.integrator}, dt = {options.dt * 1e3:g} ms, T = {options.t_final:g} s "
          f"({options.n_steps} steps); cores: {cores}; load average {os.getloadavg()[0]:.1f}")

    x_de = get_preset("helitune_de")
    packed = pack("nominal", options)
    cost(x_de, options=options)  # compile / load the cache
    simulate(x_de, options=options)
    numba.set_num_threads(1)
    t_cost = best_of(lambda: batch_cost(x_de[None], packed=packed), args.repeats)
    t_sim = best_of(lambda: simulate(x_de, options=options), max(3, args.repeats // 4))
    print(f"one simulation, cost only, one core:      {t_cost * 1e3:8.2f} ms  (target <= 2 ms)")
    print(f"one simulation, recorded (all signals):   {t_sim * 1e3:8.2f} ms")

    t_kernel_smooth = best_of(lambda: cost(SMOOTH, options=options), args.repeats)
    t0 = time.perf_counter()
    reference_simulate(SMOOTH, options=options, rtol=1e-9, atol=1e-9)
    t_ref = time.perf_counter() - t0
    print(f"smooth set: kernel {t_kernel_smooth * 1e3:.2f} ms, solve_ivp reference {t_ref:.2f} s, "
          f"speed-up {t_ref / t_kernel_smooth:,.0f}x  (target >= 100x)")

    rng = np.random.default_rng(0)
    population = np.clip(np.vstack([x_de + rng.normal(0, 1, (29, 25)), x_de]), 0, 200)
    batch_cost(population, packed=packed)
    numba.set_num_threads(1)
    t_one = best_of(lambda: batch_cost(population, packed=packed), 3)
    numba.set_num_threads(cores)
    t_all = best_of(lambda: batch_cost(population, packed=packed), 3)
    print(f"population of 30: one core {t_one * 1e3:.1f} ms ({30 / t_one:.0f} sims/s), "
          f"{cores} cores {t_all * 1e3:.1f} ms ({30 / t_all:.0f} sims/s), "
          f"ratio {t_one / t_all:.2f}x  (target >= 1.8x on 2 cores)")
    print(f"per step: {t_cost / options.n_steps * 1e9:.0f} ns "
          f"({t_cost / options.n_steps / 4 * 1e9:.0f} ns per right-hand side, RK4)")

    numba.set_num_threads(1)
    sampled_loop_figures(x_de, args.repeats)
    if args.against:
        against_revision(args.against, x_de, args.repeats)


def kernel_source_of(revision: str) -> str:
    """heli_core/kernel.py of a git revision, numba's cache off."""
    repo = Path(__file__).resolve().parents[1]
    return subprocess.run(["git", "-C", str(repo), "show", f"{revision}:heli_core/kernel.py"], check=True,
                          capture_output=True, text=True).stdout.replace("cache=True", "cache=False")


def load_kernel_of(revision: str):
    """heli_core/kernel.py of a git revision as a module of its own, numba's cache off."""
    return module_from_source(kernel_source_of(revision), Path(tempfile.mkdtemp()) / f"kernel_{revision}.py")


def module_from_source(source: str, path: Path):
    """`source` written to `path` and imported as a module named after it."""
    path.write_text(source)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module
    spec.loader.exec_module(module)
    return module


def against_revision(revision: str, x: np.ndarray, repeats: int) -> None:
    """The current kernel against `revision`'s: paper and rig profiles, alternated, one core."""
    from heli_core import kernel as current

    old = load_kernel_of(revision)
    print(f"compiling the kernel of {revision} (uncached) ...", flush=True)
    for profile in ("paper", "rig"):
        p = pack("nominal", options_for_profile(profile))
        args = (x, p.plant, p.eta, p.opt, p.dist_start, p.dist_mag)
        costs = {"old": old.closed_loop_cost(*args), "new": current.closed_loop_cost(*args)}
        walls, cpus = alternate({"old": lambda: old.closed_loop_cost(*args),
                                 "new": lambda: current.closed_loop_cost(*args)}, repeats)
        same = "bit-for-bit the same cost" if costs["old"] == costs["new"] else \
            f"costs differ by {costs['new'] - costs['old']:.3e}"
        print(f"{profile:6s} profile: {revision} {walls['old'] * 1e3:7.2f} ms, now {walls['new'] * 1e3:7.2f} ms per 20 s "
              f"simulation, one core: {walls['old'] / walls['new']:.2f}x faster (CPU: {cpus['old'] * 1e3:.2f} ms, "
              f"{cpus['new'] * 1e3:.2f} ms, {cpus['old'] / cpus['new']:.2f}x); {same}")
    print(f"load average {os.getloadavg()[0]:.1f}")


def alternate(runs: dict, repeats: int) -> tuple[dict[str, float], dict[str, float]]:
    """Best wall and best CPU time (this thread's: what a busy machine's time-slicing does not
    inflate) of each run, the runs alternated `repeats` times after one warm-up call each."""
    for fn in runs.values():
        fn()
    walls = {name: np.inf for name in runs}
    cpus = {name: np.inf for name in runs}
    for _ in range(repeats):
        for name, fn in runs.items():
            c0, t0 = time.thread_time(), time.perf_counter()
            fn()
            walls[name] = min(walls[name], time.perf_counter() - t0)
            cpus[name] = min(cpus[name], time.thread_time() - c0)
    return walls, cpus


def sampled_loop_figures(x: np.ndarray, repeats: int) -> None:
    """The sampled loop vs the continuous one: the same parameters, alternated (noise hits both)."""
    variants = {"continuous, RK4 dt = 1 ms": ModelOptions(),
                "sampled 1 kHz, paper model": ModelOptions(controller_rate_hz=1000.0),
                "rig profile (1 kHz, limits, physical gravity)": options_for_profile("rig")}
    from heli_core import kernel

    runs = {}
    for name, o in variants.items():
        p = pack("nominal", o)
        runs[name] = (lambda p=p: kernel.closed_loop_cost(x, p.plant, p.eta, p.opt, p.dist_start, p.dist_mag))
    walls, cpus = alternate(runs, repeats)
    base = walls["continuous, RK4 dt = 1 ms"]
    for name in runs:
        print(f"{name:48s} {walls[name] * 1e3:7.2f} ms per 20 s simulation, one core "
              f"({cpus[name] * 1e3:.2f} ms of this thread's CPU), {base / walls[name]:.2f}x the continuous loop")
    print(f"targets: continuous <= 10 ms, rig profile <= 3 ms; load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()

"""Compile every simulation kernel once, at setup, into numba's on-disk cache.

    python -m heli_core.warmup          # what `make setup` and the Docker build run

The service, the CLI and the campaign reach the kernels only through heli_core.simulate's
public functions (simulate, cost, batch_cost), so the warm-up calls exactly those, for each
case of CASES (a controller and the model options that pick a kernel path), on a run a few
steps long: whatever numba entry points those calls reach are compiled and cached (cache=True
in heli_core/kernel/), and every later process (a worker, a Dask worker, the next CLI call) loads them
from the cache instead of compiling. A kernel reached by a new option needs one more case here.

On a cold cache most of the time is numba compiling two independent trees: the scalar loop
(simulate, cost) and the population's lanes. With ``processes=2`` (the command's default on a
machine with two cores or more) a second process compiles the scalar tree while this one
compiles the lanes; then this one runs every case, which loads both from the cache and compiles
nothing (population_costs, the batch, spreads both over Python threads: it is not compiled). Measured in docs/BENCHMARKS.md, issue 23.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .task_pools import available_cores
from .kernel.population import MIN_BLOCK_ROWS
from .options import ModelOptions
from .pid import PID_PRESET
from .simulate import PID_PRESET_NAME, batch_cost, cost, simulate

SHORT_RUN = {"t_final": 0.1, "dt": 0.01}  # 10 steps: the types are what compile, not the length
FUZZY_PRESET = "helitune_de"


@dataclass(frozen=True)
class WarmupCase:
    """One controller with the model options that select its kernel path."""

    controller: str
    options: dict[str, Any] = field(default_factory=dict)

    def model_options(self) -> ModelOptions:
        return ModelOptions.from_dict({**self.options, **SHORT_RUN})


# every (controller, options) pair whose calls may reach a different compiled kernel
CASES: tuple[WarmupCase, ...] = (
    WarmupCase("fuzzy"),
    WarmupCase("pid"),
)


def _controller(case: WarmupCase) -> tuple[str, np.ndarray]:
    """The preset name and parameter vector a case runs."""
    from .decision import get_preset

    if case.controller == "pid":
        return PID_PRESET_NAME, PID_PRESET
    return FUZZY_PRESET, get_preset(FUZZY_PRESET)


def run_scalar_part(case: WarmupCase) -> None:
    """The scalar tree: the recorded runs (full and strided) and the cost."""
    options = case.model_options()
    preset, x = _controller(case)
    simulate(preset, options=options, controller=case.controller)
    simulate(preset, options=options, controller=case.controller, max_points=3)
    cost(x, options=options, controller=case.controller)


def run_case(case: WarmupCase) -> None:
    """Call every public simulation path once: recorded (full and strided), cost, batch."""
    run_scalar_part(case)
    x = _controller(case)[1]
    # a population big enough for the lanes (a smaller one goes row by row and would not reach them)
    batch_cost(np.stack([x] * MIN_BLOCK_ROWS), options=case.model_options(), controller=case.controller)


def run_lanes_part() -> None:
    """The population's lanes: fuzzy_costs_lanes (the exact batch of one scenario) and
    fuzzy_costs_scenarios as population_costs_scenarios calls it (the robust cost and racing), so
    that no worker compiles either at its first job."""
    from .decision import get_preset
    from .kernel.population import fuzzy_costs_lanes, fuzzy_costs_scenarios
    from .simulate import pack

    packed = pack("nominal", ModelOptions.from_dict(SHORT_RUN))
    x = get_preset(FUZZY_PRESET)
    X = np.stack([x, x])
    fuzzy_costs_lanes(X, packed.plant, packed.eta, packed.opt, packed.dist_start, packed.dist_mag)
    plants = np.ascontiguousarray(packed.plant.reshape(1, -1))
    dists = np.ascontiguousarray(np.concatenate((packed.dist_start, packed.dist_mag)).reshape(1, -1))
    lift = np.vstack([np.zeros(2), np.full(2, np.inf), np.zeros(2)])
    fuzzy_costs_scenarios(X, plants, packed.eta, packed.opt, dists, np.full(2, np.inf), False,
                          np.full((2, 1), np.nan), lift)


def kernel_dispatchers() -> dict[str, Any]:
    """numba dispatchers of the loaded heli_core modules, by qualified name."""
    from numba.core.dispatcher import Dispatcher

    found = {}
    for name, module in list(sys.modules.items()):
        if name.startswith("heli_core") and module is not None:
            for attr, value in vars(module).items():
                if isinstance(value, Dispatcher) and value.py_func.__module__ == name:
                    found[f"{name}.{attr}"] = value
    return found


@dataclass
class WarmupReport:
    compiled: list[str]  # entry points that missed the cache and were compiled now
    loaded: list[str]  # entry points loaded from the cache
    seconds: float
    cache_dirs: list[str]

    def summary(self) -> str:
        where = ", ".join(self.cache_dirs) or "nowhere"
        if self.compiled:
            return (f"warm-up: compiled {len(self.compiled)} kernel entry points in {self.seconds:.1f} s "
                    f"(cached in {where}); {len(self.loaded)} were already cached")
        if self.loaded:
            return f"warm-up: {len(self.loaded)} kernel entry points loaded from the cache in {where} in {self.seconds:.1f} s"
        return f"warm-up: every kernel entry point was already in memory ({self.seconds:.2f} s)"


def _stats() -> dict[str, tuple[int, int]]:
    """(cache misses, cache hits) so far in this process, per entry point."""
    return {name: (sum(d.stats.cache_misses.values()), sum(d.stats.cache_hits.values()))
            for name, d in kernel_dispatchers().items()}


def _changes(before: dict[str, tuple[int, int]]) -> tuple[list[str], list[str], set[str]]:
    """Entry points compiled and loaded since ``before``, and their cache folders."""
    compiled, loaded, dirs = [], [], set()
    dispatchers = kernel_dispatchers()
    for name, (misses, hits) in sorted(_stats().items()):
        old_misses, old_hits = before.get(name, (0, 0))
        if misses > old_misses:
            compiled.append(name)
        elif hits > old_hits:
            loaded.append(name)
        else:
            continue
        dirs.add(dispatchers[name].stats.cache_path)
    return compiled, loaded, dirs


def _start_scalar_helper(cases: tuple[WarmupCase, ...]) -> subprocess.Popen:
    """A process that compiles the scalar tree of ``cases`` into the same cache."""
    from . import kernel  # noqa: F401  (its stale-cache check runs here, before the helper starts)

    names = ",".join(case.controller for case in cases)
    return subprocess.Popen([sys.executable, "-m", "heli_core.warmup", "--scalar-part", names],
                            stdout=subprocess.PIPE, text=True)


def warm_up(cases: tuple[WarmupCase, ...] = CASES, processes: int = 1) -> WarmupReport:
    """Run every case; report which entry points compiled and which came from the cache.

    ``processes=2``: a helper process compiles the scalar tree meanwhile (see the module's text);
    what it compiled counts as compiled here."""
    before = _stats()
    start = time.perf_counter()
    helper_compiled: list[str] = []
    if processes > 1:
        helper = _start_scalar_helper(cases)
        try:
            run_lanes_part()
        finally:
            out, _ = helper.communicate()
        if helper.returncode != 0:
            raise RuntimeError(f"the warm-up's scalar helper process exited with code {helper.returncode}")
        helper_compiled = json.loads(out.splitlines()[-1])["compiled"]
    for case in cases:
        run_case(case)
    seconds = time.perf_counter() - start
    compiled, loaded, dirs = _changes(before)
    compiled = sorted(set(compiled) | set(helper_compiled))
    loaded = [name for name in loaded if name not in compiled]
    return WarmupReport(compiled, loaded, seconds, sorted(dirs))


def _scalar_part(controllers: str) -> None:
    """The helper's work: the scalar tree of each named case; prints what it compiled (JSON)."""
    before = _stats()
    for case in CASES:
        if case.controller in controllers.split(","):
            run_scalar_part(case)
    print(json.dumps({"compiled": _changes(before)[0]}), flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m heli_core.warmup", description=__doc__.splitlines()[0])
    parser.add_argument("--processes", type=int, default=None,
                        help="compile in this many processes (1 or 2; default: 2 where there are 2 cores)")
    parser.add_argument("--scalar-part", default=None, help=argparse.SUPPRESS)  # the helper's own call
    args = parser.parse_args(argv)
    if args.scalar_part is not None:
        _scalar_part(args.scalar_part)
        return 0
    processes = args.processes if args.processes is not None else min(2, available_cores())
    if processes not in (1, 2):
        parser.error(f"--processes must be 1 or 2, got {processes}")
    print(warm_up(processes=processes).summary(), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

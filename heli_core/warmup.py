"""Compile every simulation kernel once, at setup, into numba's on-disk cache.

    python -m heli_core.warmup          # what `make setup` and the Docker build run

The service, the CLI and the campaign reach the kernels only through heli_core.simulate's
public functions (simulate, cost, batch_cost), so the warm-up calls exactly those, for each
case of CASES (a controller and the model options that pick a kernel path), on a run a few
steps long: whatever numba entry points those calls reach are compiled and cached (cache=True
in heli_core/kernel/), and every later process (a worker, a Dask worker, the next CLI call) loads them
from the cache instead of compiling. A kernel reached by a new option needs one more case here.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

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


def run_case(case: WarmupCase) -> None:
    """Call every public simulation path once: recorded (full and strided), cost, batch."""
    from .decision import get_preset

    options = case.model_options()
    preset, x = ((PID_PRESET_NAME, PID_PRESET) if case.controller == "pid"
                 else (FUZZY_PRESET, get_preset(FUZZY_PRESET)))
    simulate(preset, options=options, controller=case.controller)
    simulate(preset, options=options, controller=case.controller, max_points=3)
    cost(x, options=options, controller=case.controller)
    batch_cost(np.stack([x, x]), options=options, controller=case.controller)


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


def warm_up(cases: tuple[WarmupCase, ...] = CASES) -> WarmupReport:
    """Run every case; report which entry points compiled and which came from the cache."""
    before = _stats()
    start = time.perf_counter()
    for case in cases:
        run_case(case)
    seconds = time.perf_counter() - start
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
    return WarmupReport(compiled, loaded, seconds, sorted(dirs))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m heli_core.warmup", description=__doc__.splitlines()[0])
    parser.parse_args(argv)
    print(warm_up().summary(), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

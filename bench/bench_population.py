"""Speed of a population's costs (issue 12's per-simulation targets), one process, one core.

Prints, per 20 s simulation on one core (thread CPU time, best of N, population of 30 copies of a
preset so that every lane runs the whole 20 s; then a jittered population of 30 where some leave
early), for the paper profile (continuous RK4, dt = 1 ms, `helitune_de`) and the rig profile
(1 kHz sampled, plant RK4, `rig_mpso`):

- the kernel of a git revision (default 515c663: libm's functions, one candidate at a time),
  compiled uncached in this process: the baseline;
- today's scalar kernel one row at a time (kernel.closed_loop_cost_batch);
- today's population kernel (kernel.population_costs, lanes), and its ratio to the
  baseline;
- the population kernel on 2 threads against 1 (population of 30);
- whether the population kernel's costs are bit-for-bit the scalar kernel's (a mixed population).

Targets: continuous <= 10 ms, rig <= 3 ms per simulation on one core; 2 threads >= 1.8x.

    .venv/bin/python bench/bench_population.py [--repeats N] [--against REV]

Compiles the baseline revision's kernel uncached (about a minute). Prints figures; not a test.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_kernel import best_of, load_kernel_of  # noqa: E402
from bench_kernel_variants import cpu_best  # noqa: E402
from heli_core import kernel as K  # noqa: E402
from heli_core.decision import PRESETS, get_preset  # noqa: E402
from heli_core.options import options_for_profile  # noqa: E402
from heli_core.simulate import pack  # noqa: E402

CASES = {"paper": "helitune_de", "rig_v1": "rig_v1_mpso", "rig": "rig_mpso"}  # rig (v2): the baseline lacks its sensing and lag
SIZE = 30


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--against", default="515c663", metavar="REV", help="baseline kernel's git revision")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f}; compiling the kernel of {args.against} (uncached) ...", flush=True)
    old = load_kernel_of(args.against)
    rng = np.random.default_rng(0)
    for profile, preset in CASES.items():
        p = pack("nominal", options_for_profile(profile))
        kargs = (p.plant, p.eta, p.opt, p.dist_start, p.dist_mag)
        x = get_preset(preset)
        populations = {"copies": np.vstack([x] * SIZE),
                       "jittered": np.clip(x * rng.lognormal(0.0, 0.3, (SIZE, x.size)), 0.0, 500.0)}
        for kind, X in populations.items():
            numba.set_num_threads(1)
            runs = {"baseline": lambda: old.closed_loop_cost_batch(X, *kargs),
                    "scalar": lambda: K.closed_loop_cost_batch(X, *kargs),
                    "population": lambda: K.population_costs(X, *kargs, 1)}
            for fn in runs.values():
                fn()
            ms = {name: cpu_best(fn, args.repeats) / SIZE * 1e3 for name, fn in runs.items()}
            diverged = int((runs["scalar"]() >= K.DIVERGED_COST).sum())
            print(f"{profile:5s} {preset} x {SIZE} {kind} ({diverged} diverge), one core, ms per simulation: "
                  f"{args.against} {ms['baseline']:.2f}; scalar now {ms['scalar']:.2f}; "
                  f"population {ms['population']:.2f} ({ms['baseline'] / ms['population']:.2f}x the baseline)",
                  flush=True)
        X = populations["jittered"]
        K.population_costs(X, *kargs, 2)
        numba.set_num_threads(1)
        one = best_of(lambda: K.population_costs(X, *kargs, 1), args.repeats)
        numba.set_num_threads(2)
        two = best_of(lambda: K.population_costs(X, *kargs, 2), args.repeats)
        presets = np.vstack([get_preset(name) for name in PRESETS])
        mixed = np.clip(np.vstack([presets, presets[0] + rng.normal(0, 2, (24, presets.shape[1]))]), 0, 1000)
        same = np.array_equal(K.population_costs(mixed, *kargs, 2), K.closed_loop_cost_batch(mixed, *kargs))
        moved = np.abs(K.closed_loop_cost_batch(mixed, *kargs) - old.closed_loop_cost_batch(mixed, *kargs))
        print(f"{profile:5s} population of {SIZE} on 2 threads vs 1 (wall): {one / two:.2f}x; mixed population of "
              f"{len(mixed)}: population kernel {'bit-for-bit' if same else 'DIFFERS from'} the scalar kernel; "
              f"against {args.against}'s costs: {int((moved > 1e-9).sum())} of {len(mixed)} moved by more than 1e-9",
              flush=True)
    print(f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()

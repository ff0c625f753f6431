"""A population stepped lane by lane (bench/kernel_lanes_prototype.py) against the scalar batch.

Issue 12's per-simulation targets (continuous <= 10 ms, rig profile <= 3 ms, one core) are
out of reach of the scalar kernel (bench_kernel_variants.py). This measures the way the
variants point to, on one core, thread CPU time, in one process:

- 32 copies of one preset (no candidate diverges, every lane runs the whole 20 s): ms per
  simulation of the scalar batch (closed_loop_cost_batch), of the lane prototype with libm's
  exp, and of the lane prototype with the polynomial exp;
- a mixed population (every preset and 20 jittered candidates, some diverging): whether the
  libm lanes give bit-for-bit the scalar costs, and how far the polynomial lanes' costs move
  (a change of one ulp in exp, amplified by the closed loop).

    .venv/bin/python bench/bench_kernel_lanes.py

Compiles the prototype twice, uncached (about a minute). Prints figures; it is not a test.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import numba
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

from bench_kernel import module_from_source  # noqa: E402
from bench_kernel_variants import cpu_best  # noqa: E402
from heli_core import kernel as K  # noqa: E402
from heli_core.decision import PRESETS, get_preset  # noqa: E402
from heli_core.options import options_for_profile  # noqa: E402
from heli_core.simulate import pack  # noqa: E402

CASES = {"paper": "helitune_de", "rig": "rig_mpso"}


def load_prototype(lane_exp: str, folder: Path):
    source = (HERE / "kernel_lanes_prototype.py").read_text()
    source = source.replace('LANE_EXP = "polynomial"', f'LANE_EXP = "{lane_exp}"')
    return module_from_source(source, folder / f"kernel_lanes_{lane_exp}.py")


def main() -> None:
    numba.set_num_threads(1)
    print(f"one core, thread CPU time; load average {os.getloadavg()[0]:.1f}")
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        lanes = {name: load_prototype(name, Path(tmp)) for name in ("libm", "polynomial")}
        for profile, preset in CASES.items():
            p = pack("nominal", options_for_profile(profile))
            args = (p.plant, p.eta, p.opt, p.dist_start, p.dist_mag)
            same = np.vstack([get_preset(preset)] * 32)
            runs = {"scalar batch": lambda: K.closed_loop_cost_batch(same, *args)}
            runs.update({f"lanes, {name} exp": (lambda m=m: m.costs_lanes(same, *args)) for name, m in lanes.items()})
            for fn in runs.values():
                fn()
            times = {name: cpu_best(fn, 3) / 32 for name, fn in runs.items()}
            base = times["scalar batch"]
            print(f"{profile:5s} ({preset}, 32 copies): " + "; ".join(
                f"{name} {t * 1e3:.2f} ms per simulation ({base / t:.2f}x)" for name, t in times.items()), flush=True)

            presets = np.vstack([get_preset(name) for name in PRESETS])
            mixed = np.clip(np.vstack([presets, presets[0] + rng.normal(0, 2, (20, presets.shape[1]))]), 0, 1000)
            scalar = K.closed_loop_cost_batch(mixed, *args)
            libm = lanes["libm"].costs_lanes(mixed, *args)
            poly = lanes["polynomial"].costs_lanes(mixed, *args)
            moved = np.abs(poly - scalar) / np.abs(scalar)
            print(f"{profile:5s} mixed population of {len(mixed)} ({int((scalar >= K.DIVERGED_COST).sum())} diverge): "
                  f"libm lanes {'bit-for-bit the scalar costs' if np.array_equal(libm, scalar) else 'DIFFER from the scalar costs'}; "
                  f"polynomial lanes move the costs by up to {moved.max():.1e} (relative; median {np.median(moved):.1e}, "
                  f"{int((moved > 1e-9).sum())} of {len(mixed)} beyond 1e-9)", flush=True)
    print(f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()

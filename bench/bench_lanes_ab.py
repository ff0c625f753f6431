"""The population kernel's lanes of a git revision against today's, interleaved in one process.

This machine's speed drifts by up to 2x between minutes, so two kernels timed one after the other
compare two machines. Here the revision's whole heli_core is unpacked as a package of its own
(``hc_base``, its numba cache in a temporary folder), and each repetition times both kernels back to
back: one block of 30 candidates (a lone job on one thread) and two blocks of 15 one after the other
(the same work in the two blocks two threads get). Prints the medians and the ratios today / base,
and checks that both give the same costs bit for bit.

    .venv/bin/python bench/bench_lanes_ab.py [--against 39b9038] [--repeats 6]

Compiles the revision's lanes (about a minute, the first time in a folder). Prints figures; not a test.
"""

from __future__ import annotations

import argparse
import importlib
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SIZE = 30


def unpack_base(revision: str, into: Path) -> None:
    """``revision``'s heli_core as the package ``hc_base`` under ``into`` (its imports are relative)."""
    archive = subprocess.run(["git", "-C", str(REPO), "archive", revision, "heli_core"], check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    (into / "heli_core").rename(into / "hc_base")


def median_ms(values: list[float]) -> float:
    return 1e3 * statistics.median(values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", default="39b9038", help="the revision to compare with (default: before "
                                                             "the lane loops put the lanes innermost)")
    parser.add_argument("--repeats", type=int, default=6)
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="lanes-ab-"))
    unpack_base(args.against, folder)
    os.environ.setdefault("NUMBA_CACHE_DIR", str(folder / "numba-cache"))  # before numba loads
    sys.path.insert(0, str(folder))
    from heli_core.decision import get_preset
    from heli_core.kernel.population import fuzzy_costs_lanes as today
    from heli_core.options import options_for_profile
    from heli_core.simulate import pack

    base = importlib.import_module("hc_base.kernel.population").fuzzy_costs_lanes
    print(f"load average {os.getloadavg()[0]:.1f}; compiling {args.against}'s lanes and today's ...", flush=True)
    kernels = {args.against: base, "today": today}
    for profile, preset in (("paper", "helitune_de"), ("rig", "rig_mpso")):
        packed = pack("nominal", options_for_profile(profile))
        kargs = (packed.plant, packed.eta, packed.opt, packed.dist_start, packed.dist_mag)
        X = np.vstack([get_preset(preset)] * SIZE)
        same = np.array_equal(base(X, *kargs), today(X, *kargs))
        times: dict[tuple[str, str], list[float]] = {(name, shape): [] for name in kernels
                                                     for shape in ("one block", "two blocks")}
        for _ in range(args.repeats):
            for name, kernel in kernels.items():
                start = time.perf_counter()
                kernel(X, *kargs)
                times[(name, "one block")].append(time.perf_counter() - start)
                start = time.perf_counter()
                kernel(X[:SIZE // 2], *kargs)
                kernel(X[SIZE // 2:], *kargs)
                times[(name, "two blocks")].append(time.perf_counter() - start)
        for shape in ("one block", "two blocks"):
            old, new = median_ms(times[(args.against, shape)]), median_ms(times[("today", shape)])
            print(f"{profile:5s} {shape} ({'30' if shape == 'one block' else '15 + 15'} candidates, one thread): "
                  f"{args.against} {old:.1f} ms, today {new:.1f} ms ({new / SIZE:.2f} ms per simulation), "
                  f"today / {args.against} {new / old:.2f}", flush=True)
        two, one = median_ms(times[("today", "two blocks")]), median_ms(times[("today", "one block")])
        print(f"{profile:5s} today: two blocks of 15 / one block of 30 = {two / one:.2f} (so at most "
              f"{2 * one / two:.2f}x on 2 threads at 30); costs bit for bit {'equal' if same else 'DIFFERENT'}",
              flush=True)
    print(f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()

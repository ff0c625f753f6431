"""The one-time compile (issue 23: target <= 60 s on 2 quiet cores): `python -m heli_core.warmup`
on a cold cache, in a new process with a fresh NUMBA_CACHE_DIR, and where its time goes.

Prints, with the machine's load average:
  - the cold warm-up's wall time (best and median of --repeats runs), what `make setup` waits for,
    and the same with --processes 1 (the scalar and lane trees one after the other), alternating;
  - the warm start: the same command once the cache is filled (the baseline every later process
    pays), in the same run;
  - per compiled function, numba's own compile events (numba.core.event "numba:compile"): the time
    spent in that function's compile less its nested compiles, largest first, so the entry point
    that dominates is named.

  - with --against REV, the same cold warm-up of that revision's heli_core (git archive into a
    temporary folder, run from there), alternating with today's: the ratio of the two medians.

Run: .venv/bin/python bench/bench_warmup.py [--repeats 3] [--top 15] [--against 34b67eb]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

PROFILE = r"""
import json, time
from numba.core import event
records = []

class Listener(event.Listener):
    def on_start(self, ev):
        records.append(("start", time.perf_counter(), str(ev.data.get("dispatcher").py_func.__qualname__),
                        ev.data.get("dispatcher").py_func.__module__))
    def on_end(self, ev):
        records.append(("end", time.perf_counter(), str(ev.data.get("dispatcher").py_func.__qualname__),
                        ev.data.get("dispatcher").py_func.__module__))

with event.install_listener("numba:compile", Listener()):
    from heli_core.warmup import warm_up
    start = time.perf_counter()
    report = warm_up()
    wall = time.perf_counter() - start
# exclusive time per function: its compile's span less the spans of the compiles nested in it
stack, own = [], {}
for kind, t, name, module in records:
    key = f"{module}.{name}"
    if kind == "start":
        stack.append([key, t, 0.0])
    else:
        k, t0, nested = stack.pop()
        span = t - t0
        own[k] = own.get(k, 0.0) + span - nested
        if stack:
            stack[-1][2] += span
print(json.dumps({"wall": wall, "compiled": len(report.compiled), "own": own}))
"""


def load() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def cold_run(script: list[str], root: Path = REPO) -> tuple[float, str]:
    """The script in a new process on a fresh numba cache, heli_core imported from ``root``."""
    with tempfile.TemporaryDirectory(prefix="warmup-bench-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(root))
        start = time.perf_counter()
        done = subprocess.run([sys.executable, *script], cwd=root, env=env, capture_output=True, text=True,
                              check=True)
        return time.perf_counter() - start, done.stdout


def revision_tree(revision: str, into: Path) -> Path:
    """heli_core of a git revision, unpacked under ``into``."""
    archive = subprocess.run(["git", "-C", str(REPO), "archive", revision, "heli_core"], check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--top", type=int, default=15)
    parser.add_argument("--against", help="a git revision to time the same way (e.g. 34b67eb, before issue 23)")
    args = parser.parse_args()
    print(f"load before: {load()}  (cores: {os.cpu_count()})")
    walls, serial, theirs = [], [], []
    with tempfile.TemporaryDirectory(prefix="warmup-rev-") as tmp:
        old = revision_tree(args.against, Path(tmp)) if args.against else None
        for i in range(args.repeats):
            wall, out = cold_run(["-m", "heli_core.warmup"])
            walls.append(wall)
            print(f"cold warm-up {i + 1}: {wall:.1f} s  [{out.strip().splitlines()[-1]}]  load {load()}")
            wall, out = cold_run(["-m", "heli_core.warmup", "--processes", "1"])
            serial.append(wall)
            print(f"  the same in one process: {wall:.1f} s  load {load()}")
            if old is not None:
                wall, out = cold_run(["-m", "heli_core.warmup"], old)
                theirs.append(wall)
                print(f"  {args.against}: {wall:.1f} s  [{out.strip().splitlines()[-1]}]  load {load()}")
    print(f"one process / two (medians): {statistics.median(serial):.1f} s / {statistics.median(walls):.1f} s = "
          f"{statistics.median(serial) / statistics.median(walls):.2f}x")
    if theirs:
        print(f"median {args.against} / median today: {statistics.median(theirs):.1f} s / "
              f"{statistics.median(walls):.1f} s = {statistics.median(theirs) / statistics.median(walls):.2f}x")
    with tempfile.TemporaryDirectory(prefix="warmup-bench-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        subprocess.run([sys.executable, "-m", "heli_core.warmup"], cwd=REPO, env=env, check=True, capture_output=True)
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "heli_core.warmup"], cwd=REPO, env=env, check=True, capture_output=True)
        warm = time.perf_counter() - start
    print(f"cold warm-up: best {min(walls):.1f} s, median {statistics.median(walls):.1f} s (target <= 60 s); "
          f"warm start of the same command {warm:.1f} s; ratio cold/warm {min(walls) / warm:.0f}x")
    wall, out = cold_run(["-c", PROFILE])
    profile = json.loads(out.splitlines()[-1])
    own = sorted(profile["own"].items(), key=lambda kv: -kv[1])
    total = sum(v for _, v in own)
    print(f"compile events (profiled run, {profile['wall']:.1f} s of warm_up, {profile['compiled']} entry points; "
          f"{len(own)} functions compiled, {total:.1f} s in numba's compiles):")
    for name, seconds in own[:args.top]:
        print(f"  {seconds:7.1f} s  {100 * seconds / total:5.1f} %  {name}")
    print(f"load after: {load()}")


if __name__ == "__main__":
    main()

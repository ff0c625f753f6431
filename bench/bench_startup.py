"""Start-up after `make setup` (issue 12): a new user's first command, each in a new process.

Prints, with the machine's load average, best and median of N runs each:
  - the baseline: `python -c pass` (the interpreter alone) and `helitune --help` (every import
    the command line needs, nothing simulated), in the same run;
  - `helitune simulate --preset helitune_de --scenario nominal` (the kernels from numba's disk
    cache): wall and CPU seconds, target <= 3 s wall;
  - `helitune serve` until `GET /api/health` answers 200 (target <= 5 s), and until every
    worker says it is ready (kernels loaded in each).
A run that printed the compile notice ("compiling the simulation kernel") is flagged: the cache
was cold, so the figure is not a warm start.

Run: .venv/bin/python bench/bench_startup.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import resource
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

BIN = Path(sys.executable).parent
HELITUNE = str(BIN / "helitune")
NOTICE = "compiling the simulation kernel"


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def run_command(argv: list[str]) -> tuple[float, float, bool]:
    """(wall s, CPU s of the child, whether it compiled) of one command."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, NOTICE in done.stdout + done.stderr


def serve_once(folder: Path) -> tuple[float, float, bool]:
    """(s to /api/health answering, s to every worker ready, whether it compiled)."""
    port = free_port()
    env = os.environ | {"HELITUNE_PORT": str(port), "HELITUNE_DATABASE": str(folder / f"db-{port}.sqlite3"),
                        "HELITUNE_VISER_PORT": str(free_port()), "HELITUNE_LOG_LEVEL": "warning"}
    log = open(folder / f"serve-{port}.log", "w+")
    t0 = time.perf_counter()
    process = subprocess.Popen([HELITUNE, "serve"], env=env, stdout=log, stderr=subprocess.STDOUT)
    health = ready = None
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=5) as client:
            while ready is None and time.perf_counter() - t0 < 300:
                try:
                    response = client.get("/api/health")
                except httpx.HTTPError:
                    time.sleep(0.02)
                    continue
                if response.status_code == 200:
                    health = health or time.perf_counter() - t0
                    workers = response.json()["workers"]
                    if workers and all(w["ready"] for w in workers):
                        ready = time.perf_counter() - t0
                time.sleep(0.02)
    finally:
        process.terminate()
        process.wait(60)
        log.seek(0)
        compiled = NOTICE in log.read()
        log.close()
    if health is None or ready is None:
        raise RuntimeError("helitune serve did not answer /api/health with every worker ready within 300 s")
    return health, ready, compiled


def summary(label: str, values: list[float], target: str = "") -> None:
    print(f"{label:52s} best {min(values):6.2f} s, median {statistics.median(values):6.2f} s  {target}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"load average at the start {os.getloadavg()[0]:.1f}; {args.repeats} runs each, alternated")
    rows: dict[str, list[float]] = {k: [] for k in ("python", "help", "simulate", "simulate_cpu", "health", "ready")}
    compiled = False
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeats):
            rows["python"].append(run_command([sys.executable, "-c", "pass"])[0])
            rows["help"].append(run_command([HELITUNE, "--help"])[0])
            wall, cpu, notice = run_command([HELITUNE, "simulate", "--preset", "helitune_de", "--scenario", "nominal"])
            rows["simulate"].append(wall)
            rows["simulate_cpu"].append(cpu)
            health, ready, notice_serve = serve_once(Path(tmp))
            rows["health"].append(health)
            rows["ready"].append(ready)
            compiled = compiled or notice or notice_serve
    summary("python -c pass (baseline)", rows["python"])
    summary("helitune --help (the imports)", rows["help"])
    summary("helitune simulate --preset helitune_de, wall", rows["simulate"], "(target <= 3 s)")
    summary("helitune simulate, CPU", rows["simulate_cpu"])
    print(f"{'simulate / --help':52s} {statistics.median(rows['simulate']) / statistics.median(rows['help']):.2f}x "
          f"(median over median: what the simulation adds to the imports)")
    summary("helitune serve -> /api/health 200", rows["health"], "(target <= 5 s)")
    summary("helitune serve -> every worker ready", rows["ready"])
    print(f"load average at the end {os.getloadavg()[0]:.1f}"
          + ("; a run printed the compile notice: the cache was cold" if compiled else "; no run compiled"))


if __name__ == "__main__":
    main()

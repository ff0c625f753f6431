"""Service speed through a real server (`helitune serve` in a subprocess, 2 worker processes).

1. POST /api/simulate, 20 s nominal scenario, default model options, 1000 points: latency
   (request sent to last byte received) while the workers are idle. Target: median <= 50 ms.
2. Websocket delivery: for every iteration of a job, the time from the worker finishing it
   (the item's `t`) to the client receiving it. Target: median <= 100 ms.
3. POST /api/simulate again while both workers run jobs (30 particles, 20 s runs), then idle
   again (the machine's load drifts). Target: busy median <= 2x the idle median (both idle runs).

    .venv/bin/python bench/bench_service.py [--requests 60] [--iterations 300]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
from websockets.sync.client import connect

SIMULATE = {"preset": "paper_mpso", "scenario": "nominal", "points": 1000}
SHORT = {"t_final": 2.0, "dt": 0.002}


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def start_service(folder: Path) -> tuple[subprocess.Popen, str]:
    port = free_port()
    env = os.environ | {"HELITUNE_PORT": str(port), "HELITUNE_DATABASE": str(folder / "bench.sqlite3"),
                        "HELITUNE_WORKERS": "2", "HELITUNE_VIEWER_ENABLED": "false",
                        "HELITUNE_LOG_LEVEL": "warning"}
    process = subprocess.Popen([sys.executable, "-c", "from backend.cli import main; main()", "serve"], env=env,
                               stdout=open(folder / "serve.log", "wb"), stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        try:
            workers = httpx.get(base + "/api/health", timeout=2).json()["workers"]
            if len(workers) == 2 and all(w["ready"] for w in workers):
                return process, base
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    process.kill()
    raise SystemExit("the service did not start; see " + str(folder / "serve.log"))


def simulate_latencies(client: httpx.Client, n: int, body: dict | None = None) -> tuple[list[float], list[float]]:
    """Round trips, and the server's own time simulating and serializing (server-timing)."""
    body = body or SIMULATE
    for _ in range(3):  # warm the connection
        client.post("/api/simulate", json=body).raise_for_status()
    out, server = [], []
    for _ in range(n):
        start = time.perf_counter()
        response = client.post("/api/simulate", json=body)
        response.read()
        out.append(time.perf_counter() - start)
        response.raise_for_status()
        server.append(float(response.headers["server-timing"].split("dur=")[1]) / 1000)
    body = response.json()
    assert len(body["time"]) == 1000 and body["t_end"] == 20.0
    return out, server


def delivery_latencies(client: httpx.Client, base: str, iterations: int) -> list[float]:
    job = client.post("/api/jobs", json={"algorithm": "pso", "iterations": iterations, "population": 10,
                                         "seed": 1, "options": SHORT}).json()
    latencies = []
    with connect(base.replace("http", "ws") + f"/ws/jobs/{job['id']}", max_size=2**24) as ws:
        first = json.loads(ws.recv(timeout=60))
        assert first["type"] == "history"
        while True:
            message = json.loads(ws.recv(timeout=60))
            received = time.time()
            if message["type"] == "final":
                break
            latencies.append(received - message["item"]["t"])
    assert len(first["items"]) + len(latencies) == iterations
    return latencies


def summary(values: list[float]) -> str:
    ms = sorted(v * 1000 for v in values)
    return (f"median {statistics.median(ms):.1f} ms, p90 {ms[int(0.9 * (len(ms) - 1))]:.1f} ms, "
            f"max {ms[-1]:.1f} ms (n={len(ms)})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=60)
    parser.add_argument("--iterations", type=int, default=300)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        process, base = start_service(Path(tmp))
        try:
            with httpx.Client(base_url=base, timeout=60) as client:
                idle, idle_server = simulate_latencies(client, args.requests)
                print(f"simulate, idle workers:  {summary(idle)}; in the server {summary(idle_server)}", flush=True)
                delivery = delivery_latencies(client, base, args.iterations)
                print(f"iteration -> websocket:  {summary(delivery)}", flush=True)
                jobs = [client.post("/api/jobs", json={"algorithm": "pso", "iterations": 2000, "population": 30,
                                                       "seed": s, "options": {"t_final": 20.0}}).json()
                        for s in (1, 2)]
                deadline = time.monotonic() + 60
                while any(client.get(f"/api/jobs/{j['id']}").json()["status"] != "running" for j in jobs):
                    assert time.monotonic() < deadline, "the load jobs did not start"
                    time.sleep(0.1)
                busy, busy_server = simulate_latencies(client, args.requests)
                running = [client.get(f"/api/jobs/{j['id']}").json() for j in jobs]
                assert all(j["status"] == "running" for j in running), "a load job ended during the measurement"
                print(f"simulate, both workers busy: {summary(busy)}; in the server {summary(busy_server)}"
                      f" (load jobs at iteration {[j['iteration'] for j in running]})", flush=True)
                for j in jobs:
                    client.delete(f"/api/jobs/{j['id']}")
                for j in jobs:
                    while client.get(f"/api/jobs/{j['id']}").json()["status"] == "running":
                        time.sleep(0.1)
                again, again_server = simulate_latencies(client, args.requests)  # idle again: load drifts
                print(f"simulate, idle again:    {summary(again)}; in the server {summary(again_server)}", flush=True)
                busy_median, idle_median = statistics.median(busy), statistics.median(idle + again)
                print(f"busy / idle medians: {busy_median * 1e3:.1f} / {idle_median * 1e3:.1f} ms = "
                      f"{busy_median / idle_median:.2f}x", flush=True)
                print(f"load average: {os.getloadavg()[0]:.1f}")
        finally:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(30)
            except subprocess.TimeoutExpired:
                process.kill()


if __name__ == "__main__":
    main()

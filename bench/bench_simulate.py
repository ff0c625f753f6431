"""Tune's single simulation (issue 23 item 5): POST /api/simulate, 1000 points, through a real server.

Targets on a quiet machine: `rig_mpso` on the rig profile <= 25 ms median, `paper_mpso` on the
paper profile <= 35 ms median (request sent to last byte received). Prints, per case:

  - the round trip's median and p90, and the server's own time (server-timing: simulate + serialize);
  - in this process, with no server: heli_core.simulate.simulate (the recorded kernel), the
    downsample and to_dict, and the cost-only kernel (closed_loop_cost) for the same parameters;
  - whether the recorded run's RMSE is bit-for-bit the population kernel's cost for the same
    parameters (what the optimizer's best is: the number Tune shows must be that number).

    .venv/bin/python bench/bench_simulate.py [--requests 60]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_service import simulate_latencies, start_service, summary  # noqa: E402
from heli_core.decision import get_preset  # noqa: E402
from heli_core.options import options_for_profile  # noqa: E402
from heli_core.simulate import batch_cost, cost, simulate  # noqa: E402

CASES = (("rig_mpso", "rig", 25.0), ("rig_v1_mpso", "rig_v1", 25.0), ("paper_mpso", "paper", 35.0))


def in_process(preset: str, profile: str, repeats: int) -> dict[str, float]:
    """Median ms of each part of the route, without the server."""
    options = options_for_profile(profile)
    x = get_preset(preset)
    simulate(preset, options=options, max_points=1000)
    parts: dict[str, list[float]] = {"simulate": [], "downsample + to_dict": [], "cost only": []}
    for _ in range(repeats):
        start = time.perf_counter()
        result = simulate(preset, options=options, max_points=1000)
        parts["simulate"].append(time.perf_counter() - start)
        start = time.perf_counter()
        result.downsample(1000).to_dict()
        parts["downsample + to_dict"].append(time.perf_counter() - start)
        start = time.perf_counter()
        cost(x, options=options)
        parts["cost only"].append(time.perf_counter() - start)
    same = result.rmse == float(batch_cost(np.stack([x, x]), options=options)[0])
    return {**{k: 1e3 * statistics.median(v) for k, v in parts.items()}, "same cost as the population": same}


def load() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=60)
    args = parser.parse_args()
    print(f"load average before: {load()}", flush=True)
    for preset, profile, _ in CASES:
        parts = in_process(preset, profile, 20)
        print(f"{preset} on {profile}, in process: " + ", ".join(
            f"{k} {v:.1f} ms" if isinstance(v, float) else f"{k}: {v}" for k, v in parts.items()), flush=True)
    # a client's simulate rate limit (20/s, burst 40) would answer 429 between back-to-back requests
    os.environ["HELITUNE_CLIENT_SIMULATE_RATE"] = "1000"
    with tempfile.TemporaryDirectory(prefix="helitune-bench-") as tmp:
        process, base = start_service(Path(tmp))
        try:
            with httpx.Client(base_url=base, timeout=30) as client:
                for preset, profile, target in CASES:
                    body = {"preset": preset, "profile": profile, "scenario": "nominal", "points": 1000}
                    trips, server = simulate_latencies(client, args.requests, body)
                    median = 1e3 * statistics.median(trips)
                    print(f"{preset} on {profile}: round trip {summary(trips)}; in the server {summary(server)}; "
                          f"target <= {target:.0f} ms: {'met' if median <= target else 'NOT met'}", flush=True)
        finally:
            process.terminate()
            process.wait(timeout=30)
    print(f"load average after: {load()}")


if __name__ == "__main__":
    main()

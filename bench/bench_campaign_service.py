"""A campaign through the service against the same campaign through `helitune campaign`.

Both on 2 local worker processes, the same configuration and seeds (so the same work): the
CLI in a subprocess (`helitune campaign --workers 2`), the service as `helitune serve` in a
subprocess (POST /api/campaigns, then polled to the end). Printed: each wall time, their ratio
(the service's cost of running runs as jobs: SQLite, events, one job created when another ends),
and the service's estimate (POST /api/campaign-estimate, measured before starting) over the
measured wall time. Run alternately `--repeats` times, so both paths see the machine's other load.

    .venv/bin/python bench/bench_campaign_service.py [--runs 3] [--iterations 40] [--population 10]

Prints figures; it is not a test.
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

import httpx

sys.path.insert(0, str(Path(__file__).parent))
from bench_service import start_service  # noqa: E402  (2 workers, a fresh database)

from heli_core.campaign import CampaignConfig  # noqa: E402
from heli_core.campaign.service_support import cli_arguments  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def cli_seconds(body: dict, out: Path) -> float:
    config = CampaignConfig(**body | {"algorithms": tuple(body["algorithms"])})
    command = [sys.executable, "-c", "from backend.cli import main; main()", "campaign", *cli_arguments(config),
               "--workers", "2", "--out", str(out)]
    started = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, cwd=REPO, timeout=3600)
    return time.perf_counter() - started  # includes the report (its simulations) and the worker start


def service_seconds(base: str, body: dict) -> tuple[float, float]:
    """(wall time from POST to the campaign's end, the estimate asked for just before)."""
    estimate = httpx.post(base + "/api/campaign-estimate", json=body, timeout=60).json()["seconds"]
    started = time.perf_counter()
    campaign = httpx.post(base + "/api/campaigns", json=body, timeout=60).json()
    while httpx.get(f"{base}/api/campaigns/{campaign['id']}", timeout=60).json()["status"] == "running":
        time.sleep(0.05)
    httpx.get(f"{base}/api/campaigns/{campaign['id']}/report", timeout=600)  # the report, as the CLI writes one
    return time.perf_counter() - started, estimate


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--iterations", type=int, default=40)
    parser.add_argument("--population", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--worker-nice", type=int, default=10,
                        help="HELITUNE_WORKER_NICE of the service's workers (the CLI's run at 0)")
    args = parser.parse_args()
    os.environ["HELITUNE_WORKER_NICE"] = str(args.worker_nice)  # start_service passes the environment on
    body = {"algorithms": ["pso", "de"], "runs": args.runs, "iterations": args.iterations,
            "population": args.population, "seed": 1, "options": {"t_final": 5.0}}
    with tempfile.TemporaryDirectory(prefix="bench-campaign-service-") as tmp:
        folder = Path(tmp)
        process, base = start_service(folder)
        cli, service, estimates = [], [], []
        try:
            for k in range(args.repeats):
                cli.append(cli_seconds(body, folder / f"cli-{k}"))
                seconds, estimate = service_seconds(base, body | {"seed": 1})
                service.append(seconds)
                estimates.append(estimate)
        finally:
            process.terminate()
            process.wait(60)
    load = os.getloadavg()
    figures = {
        "campaign": body, "worker_nice": args.worker_nice, "cli_seconds": cli, "service_seconds": service, "estimate_seconds": estimates,
        "service_over_cli": [s / c for s, c in zip(service, cli)],
        "estimate_over_service": [e / s for e, s in zip(estimates, service)],
        "median_service_over_cli": statistics.median(s / c for s, c in zip(service, cli)),
        "load_average_1_5_15": load,
    }
    print(json.dumps(figures, indent=1))


if __name__ == "__main__":
    main()

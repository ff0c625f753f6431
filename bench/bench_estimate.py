"""How good is the campaign's time estimate? Estimate a campaign (heli_core.campaign.estimate:
a timed probe of its cost), run it right after on local worker processes (warmed up first,
as a real campaign's workers load the kernels once), and print actual / estimated wall time.
Rounds alternate so both see the machine's other load. Also prints the estimate of the
paper-size campaign (8 x 25 x 500 x 30) for docs/BENCHMARKS.md.

    .venv/bin/python bench/bench_estimate.py [--algorithms mpso,pso] [--runs 2] [--iterations 10]
        [--population 30] [--workers 2] [--rounds 2] [--probe-seconds 2] [--profile rig]

Prints figures; it is not a test.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from heli_core.campaign import CampaignConfig, run_campaign  # noqa: E402
from heli_core.campaign.estimate import estimate_campaign, format_duration  # noqa: E402
from heli_core.task_pools import LocalTaskPool  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algorithms", default="mpso,pso")
    parser.add_argument("--runs", type=int, default=2)
    parser.add_argument("--iterations", type=int, default=10)
    parser.add_argument("--population", type=int, default=30)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--probe-seconds", type=float, default=2.0)
    parser.add_argument("--profile", default="paper", help="model profile of every campaign (paper, rig)")
    args = parser.parse_args()
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    ratios = []
    with LocalTaskPool(args.workers) as executor, tempfile.TemporaryDirectory() as tmp:
        warm = CampaignConfig(runs=1, iterations=1, population=8, seed=99, algorithms=args.algorithms,
                              profile=args.profile, options={"t_final": 0.5})
        run_campaign(warm, Path(tmp) / "warm", executor, log=lambda line: None)
        for r in range(args.rounds):
            config = CampaignConfig(runs=args.runs, iterations=args.iterations, population=args.population,
                                    algorithms=args.algorithms, seed=r, profile=args.profile)
            estimate = estimate_campaign(config, workers=args.workers, probe_seconds=args.probe_seconds)
            started = time.perf_counter()
            outcome = run_campaign(config, Path(tmp) / f"round{r}", executor, log=lambda line: None,
                                   checkpoint_seconds=1e9)
            wall = time.perf_counter() - started
            if outcome.failed:
                raise SystemExit(f"runs failed: {outcome.failed}")
            ratios.append(wall / estimate.seconds)
            print(f"round {r}: estimated {estimate.seconds:.1f} s ({estimate.evaluations} simulations at "
                  f"{1e3 * estimate.seconds_per_evaluation:.1f} ms, probe {estimate.probe_seconds:.1f} s), "
                  f"actual {wall:.1f} s: actual / estimate = {wall / estimate.seconds:.2f}")
    print(f"actual / estimate over {len(ratios)} rounds: {min(ratios):.2f} .. {max(ratios):.2f}")
    paper = estimate_campaign(CampaignConfig(profile=args.profile), workers=args.workers, probe_seconds=args.probe_seconds)
    print(f"paper-size campaign (8 x 25 x 500 x 30, profile {args.profile}) on {args.workers} workers: "
          f"{format_duration(paper.seconds)} "
          f"({paper.seconds_per_evaluation * 1e3:.1f} ms per simulation)")
    print(f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()

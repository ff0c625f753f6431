"""How long a campaign will take, from throughput measured on this machine just now.

A stand-in the service calls until the CLI's own estimate (issue 14, items 3-6) lands; it is
one function, ``estimate_campaign``, so the service can be pointed at that one instead.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .config import CampaignConfig

MEASURE_SECONDS = 0.5  # keep evaluating sample populations until this much time is measured


def evaluations(config: CampaignConfig) -> int:
    """Candidate evaluations of the whole campaign: runs x algorithms x iterations x population."""
    return config.runs * len(config.algorithms) * config.iterations * config.population


def measure_seconds_per_evaluation(config: CampaignConfig, budget: float = MEASURE_SECONDS) -> float:
    """Seconds one candidate of this campaign's objective takes on one core: random populations
    drawn within the first algorithm's bounds (like a first iteration), evaluated for about
    `budget` s with numba on one thread (a worker's share when every core runs a worker)."""
    import numba

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return _measure(config, budget)
    finally:
        numba.set_num_threads(threads)


def _measure(config: CampaignConfig, budget: float) -> float:
    problem = config.problem()
    bounds = np.asarray(problem.bounds_for(config.algorithms[0]), dtype=float)
    rng = np.random.default_rng(0)
    problem(rng.uniform(bounds[:, 0], bounds[:, 1], (1, bounds.shape[0])))  # load the kernels first
    done, started = 0, time.perf_counter()
    while done == 0 or time.perf_counter() - started < budget:
        problem(rng.uniform(bounds[:, 0], bounds[:, 1], (config.population, bounds.shape[0])))
        done += config.population
    return (time.perf_counter() - started) / done


def estimate_campaign(config: CampaignConfig, parallel: int, budget: float = MEASURE_SECONDS) -> dict[str, Any]:
    """{"evaluations", "seconds_per_evaluation", "parallel", "seconds"}: the campaign's wall time
    with `parallel` runs at once, from a measurement of this objective on this machine."""
    per = measure_seconds_per_evaluation(config, budget)
    total = evaluations(config)
    return {"evaluations": total, "seconds_per_evaluation": per, "parallel": parallel,
            "seconds": total * per / max(1, parallel)}


__all__ = ["evaluations", "measure_seconds_per_evaluation", "estimate_campaign"]

"""How long a campaign will take, from throughput measured on this machine just now.

A stand-in the service calls until the CLI's own estimate (issue 14, items 3-6) lands; it is
one function, ``estimate_campaign``, so the service can be pointed at that one instead.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..decision import PRESETS
from ..options import ModelOptions
from .config import CampaignConfig

MEASURE_SECONDS = 0.5  # keep evaluating sample candidates until this much time is measured
MEASURE_STEPS = 20_000  # a longer simulation is timed over its first MEASURE_STEPS plant steps, then scaled
BATCH = 4  # candidates per timed call (one thread: the batch size does not change the time per candidate)


def evaluations(config: CampaignConfig) -> int:
    """Candidate evaluations of the whole campaign: runs x algorithms x iterations x population."""
    return config.runs * len(config.algorithms) * config.iterations * config.population


def measure_seconds_per_evaluation(config: CampaignConfig, budget: float = MEASURE_SECONDS) -> float:
    """Seconds one candidate of this campaign's objective takes on one core, evaluated for about
    `budget` s with numba on one thread (a worker's share when every core runs a worker).

    The candidates are a stable preset of the campaign's profile, each parameter scaled by a
    random factor in [0.9, 1.1]: they fly to t_final, as the candidates of a converging run do.
    Random candidates from the whole box (a first iteration) diverge and stop early, and timed
    that way a campaign measured 5-6 times longer than estimated (docs/BENCHMARKS.md)."""
    import numba

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return _measure(config, budget)
    finally:
        numba.set_num_threads(threads)


def stable_preset(profile: str) -> np.ndarray:
    """A preset made for `profile` (else the paper model's own optimum, helitune_de)."""
    name = next((n for n, p in PRESETS.items() if p.get("profile") == profile), "helitune_de")
    return np.asarray(PRESETS[name]["vector"], dtype=float)


def plant_steps(options: ModelOptions) -> int:
    """Plant integration steps of one simulation (a sampled controller's substeps count)."""
    return options.n_steps * (options.plant_substeps if options.sampled else 1)


def _measure(config: CampaignConfig, budget: float) -> float:
    """Simulations longer than MEASURE_STEPS are timed shortened (t_final cut) and scaled by the
    steps, so a request with 2 million steps per simulation still answers in about `budget` s."""
    options = config.model_options
    steps = plant_steps(options)
    scale = max(1.0, steps / MEASURE_STEPS)
    problem = config.problem(t_final=options.t_final / scale) if scale > 1 else config.problem()
    if scale > 1:
        scale = steps / plant_steps(problem.options)
    centre = stable_preset(config.profile)
    rng = np.random.default_rng(0)
    problem(centre[None, :])  # load the kernels first
    done, started = 0, time.perf_counter()
    while done == 0 or time.perf_counter() - started < budget:
        problem(centre * rng.uniform(0.9, 1.1, (BATCH, centre.size)))
        done += BATCH
    return scale * (time.perf_counter() - started) / done


def estimate_campaign(config: CampaignConfig, parallel: int, budget: float = MEASURE_SECONDS) -> dict[str, Any]:
    """{"evaluations", "seconds_per_evaluation", "parallel", "seconds"}: the campaign's wall time
    with `parallel` runs at once, from a measurement of this objective on this machine."""
    per = measure_seconds_per_evaluation(config, budget)
    total = evaluations(config)
    return {"evaluations": total, "seconds_per_evaluation": per, "parallel": parallel,
            "seconds": total * per / max(1, parallel)}


__all__ = ["evaluations", "measure_seconds_per_evaluation", "estimate_campaign"]

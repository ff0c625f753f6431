"""The grid search that picked the PID baseline's pole frequencies (pid.DEFAULT_POLES, pid.RIG_POLES).

Above heli_core.simulate (it runs batches of closed loops), while heli_core.pid, which simulate
imports for the gains and presets, stays below it.
"""

from __future__ import annotations

import numpy as np

from .pid import POLE_GRID, pid_gains_by_pole_placement
from .simulate import batch_cost


def tune_pole_frequencies(grid: dict[str, tuple[float, ...]] = POLE_GRID, options=None,
                          scenario: str = "nominal", problem=None) -> tuple[dict[str, float], float]:
    """Grid search of (omega_roll, omega_yaw, omega_pitch) minimising the RMSE of the PID loop
    (or ``problem``'s cost: a HelicopterProblem with controller="pid", e.g. a campaign's cost).

    Returns the best omegas and their cost. The whole grid runs as one parallel batch.
    """
    combos = [(a, b, c) for a in grid["roll"] for b in grid["yaw"] for c in grid["pitch"]]
    gains = np.array([pid_gains_by_pole_placement(*combo) for combo in combos])
    if problem is not None:
        costs = problem(gains)
    else:
        costs = batch_cost(gains, scenario=scenario, options=options, controller="pid")
    best = int(np.argmin(costs))
    return dict(zip(("roll", "yaw", "pitch"), combos[best])), float(costs[best])

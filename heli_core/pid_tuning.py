"""The grid search that picked the PID baseline's pole frequencies (pid.DEFAULT_POLES, pid.RIG_POLES,
pid.RIG_V1_POLES).

Above heli_core.simulate (it runs batches of closed loops), while heli_core.pid, which simulate
imports for the gains and presets, stays below it.
"""

from __future__ import annotations

import numpy as np

from .options import options_for_profile, profile_scenarios
from .pid import POLE_GRID, pid_gains_by_pole_placement
from .problem import HelicopterProblem
from .simulate import batch_cost

RIG_EFFORT_WEIGHT = 0.01  # the rig campaigns' effort weight (docs/RESULTS.md, Part 2)
RIG_STEP_TOLERANCE = 1e-3  # rig v2: a cost that moves more than this under a finer plant step costs 1 more


def rig_pid_problem(profile: str = "rig") -> HelicopterProblem:
    """The cost the rig v2 PID (pid.RIG_POLES) was tuned on: the worst over the profile's scenarios
    of RMSE + 0.01 IACS / T, the worse of the plant step and half of it, + 1 beyond 1e-3."""
    return HelicopterProblem(options=options_for_profile(profile), controller="pid", robust=True,
                             robust_aggregate="worst", effort_weight=RIG_EFFORT_WEIGHT, step_check=True,
                             step_tolerance=RIG_STEP_TOLERANCE, robust_scenarios=profile_scenarios(profile))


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

"""What a scenario drives the loop with: the references (eq. 20) and the step disturbances."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .layouts import OPT_DIST_ANGLE, OPT_REF_AMP_ROLL, OPT_REF_AMP_YAW, OPT_REF_RATE, OPT_REF_SHIFT


@njit(cache=True, error_model="numpy", inline="always")
def reference(t: float, opt: np.ndarray) -> tuple[float, float, float, float]:
    """Eq. 20 and its derivative at t: roll reference and rate, yaw reference and rate [rad, rad/s]."""
    rate = opt[OPT_REF_RATE]
    s_ref = 1.0 / (1.0 + math.exp(-rate * (t + opt[OPT_REF_SHIFT])))
    ds_ref = rate * s_ref * (1.0 - s_ref)
    return (opt[OPT_REF_AMP_ROLL] * s_ref, opt[OPT_REF_AMP_ROLL] * ds_ref,
            opt[OPT_REF_AMP_YAW] * s_ref, opt[OPT_REF_AMP_YAW] * ds_ref)


@njit(cache=True, error_model="numpy", inline="always")
def step_disturbances(t: float, dist_start: np.ndarray, dist_mag: np.ndarray) -> tuple[float, float, float]:
    """The scenario's step disturbances (roll, pitch, yaw) acting at time t, whichever channel."""
    return (dist_mag[0] if t >= dist_start[0] else 0.0, dist_mag[1] if t >= dist_start[1] else 0.0,
            dist_mag[2] if t >= dist_start[2] else 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def disturbance_torques(t: float, opt: np.ndarray, dist_start: np.ndarray, dist_mag: np.ndarray) -> tuple[float, float, float]:
    """[N m] the step disturbances acting as torques at time t (none on the angle channel)."""
    if opt[OPT_DIST_ANGLE] > 0.5:
        return 0.0, 0.0, 0.0
    return step_disturbances(t, dist_start, dist_mag)

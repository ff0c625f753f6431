"""The PID baseline's law, one axis: u = -(k_p e + k_i int e dt + k_d de/dt), through the same
decoupling as the fuzzy controllers (the gains: heli_core.pid, pole placement)."""

from __future__ import annotations

import numpy as np
from numba import njit

from .layouts import OPT_PITCH_LIMIT, OPT_ROLL_HIGH, OPT_ROLL_LIMIT_ON, OPT_ROLL_LOW, Y_CTRL, Y_EPS, Y_THETA


@njit(cache=True, error_model="numpy", inline="always")
def pid_output(kp: float, ki: float, kd: float, e: float, integral: float, de: float) -> float:
    """The axis's command from its error, the error's integral (a state) and its rate."""
    return -(kp * e + ki * integral + kd * de)


@njit(cache=True, error_model="numpy", inline="always")
def pid_hold_saturated(y: np.ndarray, dy: np.ndarray, opt: np.ndarray, e_eps: float, e_psi: float,
                       e_theta: float, rotors_saturated: bool) -> None:
    """Conditional integration (pid_anti_windup): an axis's integral holds (its rate 0) while the
    axis is saturated and its error has the integral's sign (integrating would grow it further).
    Saturated: a rotor clipped (every axis acts through the two rotors), or the axis's angle on
    its stop (roll at the roll limit when it is on, pitch at +-pitch_limit); yaw has no stop."""
    roll_stop = opt[OPT_ROLL_LIMIT_ON] > 0.5 and (y[Y_EPS] >= opt[OPT_ROLL_HIGH] or y[Y_EPS] <= opt[OPT_ROLL_LOW])
    pitch_stop = abs(y[Y_THETA]) >= opt[OPT_PITCH_LIMIT]
    if (rotors_saturated or roll_stop) and e_eps * y[Y_CTRL] > 0.0:
        dy[Y_CTRL] = 0.0
    if rotors_saturated and e_psi * y[Y_CTRL + 1] > 0.0:
        dy[Y_CTRL + 1] = 0.0
    if (rotors_saturated or pitch_stop) and e_theta * y[Y_CTRL + 2] > 0.0:
        dy[Y_CTRL + 2] = 0.0

"""The PID baseline's law, one axis: u = -(k_p e + k_i int e dt + k_d de/dt), through the same
decoupling as the fuzzy controllers (the gains: heli_core.pid, pole placement)."""

from __future__ import annotations

from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def pid_output(kp: float, ki: float, kd: float, e: float, integral: float, de: float) -> float:
    """The axis's command from its error, the error's integral (a state) and its rate."""
    return -(kp * e + ki * integral + kd * de)

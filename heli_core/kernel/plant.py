"""The plant (eq. 1): angular accelerations, the limited integrators (pitch and roll stops),
and the plant's own RK4 step that the sampled loop runs between samples."""

from __future__ import annotations


import numpy as np
from numba import njit

from .layouts import (
    OPT_LAG_FULL, OPT_LAG_HALF,
    OPT_PITCH_LIMIT, OPT_ROLL_HIGH, OPT_ROLL_LIMIT_ON, OPT_ROLL_LOW, Y_DEPS, Y_DPSI, Y_DTHETA, Y_EPS,
    Y_PSI, Y_THETA,
)
from .mathfn import cos_call, cos_poly, sin_cos, sin_cos_call
from .scenario import disturbance_torques


@njit(cache=True, error_model="numpy", inline="always")
def plant_accelerations(eps: float, theta: float, u1: float, u2: float, plant: np.ndarray,
                        torque_roll: float, torque_pitch: float, torque_yaw: float) -> tuple[float, float, float]:
    """Eq. 1: angular accelerations [rad/s^2] from the angles [rad], u1 = F_f + F_b and
    u2 = F_f - F_b [N], and external torques [N m]."""
    sin_theta, cos_theta = sin_cos_call(theta)
    return _accelerations(cos_call(eps), sin_theta, cos_theta, u1, u2, plant, torque_roll, torque_pitch, torque_yaw)


@njit(cache=True, error_model="numpy", inline="always")
def _accelerations(cos_eps: float, sin_theta: float, cos_theta: float, u1: float, u2: float, plant: np.ndarray,
                   torque_roll: float, torque_pitch: float, torque_yaw: float) -> tuple[float, float, float]:
    """Eq. 1 from cos(eps), sin(theta), cos(theta) (plant_accelerations, accelerations_inline)."""
    dd_eps = (plant[0] * cos_eps + plant[1] * cos_theta * u1 + torque_roll) / plant[3]
    dd_theta = (plant[2] * u2 + torque_pitch) / plant[4]
    dd_psi = (plant[1] * cos_eps * sin_theta * u1 + torque_yaw) / plant[5]
    return dd_eps, dd_theta, dd_psi


@njit(cache=True, error_model="numpy", inline="always")
def apply_limits(y: np.ndarray, opt: np.ndarray) -> None:
    """Limited integrators: clamp the angle and zero the outward rate (pitch; roll if on)."""
    lim = opt[OPT_PITCH_LIMIT]
    if y[Y_THETA] > lim:
        y[Y_THETA] = lim
        if y[Y_DTHETA] > 0.0:
            y[Y_DTHETA] = 0.0
    elif y[Y_THETA] < -lim:
        y[Y_THETA] = -lim
        if y[Y_DTHETA] < 0.0:
            y[Y_DTHETA] = 0.0
    if opt[OPT_ROLL_LIMIT_ON] > 0.5:
        if y[Y_EPS] > opt[OPT_ROLL_HIGH]:
            y[Y_EPS] = opt[OPT_ROLL_HIGH]
            if y[Y_DEPS] > 0.0:
                y[Y_DEPS] = 0.0
        elif y[Y_EPS] < opt[OPT_ROLL_LOW]:
            y[Y_EPS] = opt[OPT_ROLL_LOW]
            if y[Y_DEPS] < 0.0:
                y[Y_DEPS] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def plant_rk4_step(y: np.ndarray, t: float, h: float, u1: float, u2: float, plant: np.ndarray,
                    opt: np.ndarray, dist_start: np.ndarray, dist_mag: np.ndarray) -> None:
    """One classical RK4 step of eq. 1 alone, inputs u1, u2 [N] held (the sampled loop's plant
    between samples). The disturbance torques are those at the step's midpoint, constant over
    the step, so a step that starts on a step boundary (the scenarios' steps start on sample
    instants) is exact."""
    tr, tp, ty = disturbance_torques(t + 0.5 * h, opt, dist_start, dist_mag)
    (y[Y_EPS], y[Y_DEPS], y[Y_THETA], y[Y_DTHETA], y[Y_PSI], y[Y_DPSI]) = plant_rk4_call(
        y[Y_EPS], y[Y_DEPS], y[Y_THETA], y[Y_DTHETA], y[Y_PSI], y[Y_DPSI], h, u1, u2, plant, tr, tp, ty)


@njit(cache=True, error_model="numpy")
def plant_rk4_call(e0: float, de0: float, th0: float, dth0: float, p0: float, dp0: float, h: float, u1: float,
                    u2: float, plant: np.ndarray, tr: float, tp: float,
                    ty: float) -> tuple[float, float, float, float, float, float]:
    """plant_rk4 as a function call, for the scalar loop (see exp_call)."""
    return plant_rk4(e0, de0, th0, dth0, p0, dp0, h, u1, u2, plant, tr, tp, ty)


@njit(cache=True, error_model="numpy", inline="always")
def plant_rk4(e0: float, de0: float, th0: float, dth0: float, p0: float, dp0: float, h: float, u1: float,
               u2: float, plant: np.ndarray, tr: float, tp: float, ty: float) -> tuple[float, float, float, float, float, float]:
    """The RK4 step of plant_rk4_step on scalars (the plant's six states stay in registers),
    for the scalar loop and, lane by lane, the population's (_plant_rk4_lanes)."""
    return _rk4_inputs(e0, de0, th0, dth0, p0, dp0, h, u1, u2, u1, u2, u1, u2, plant, tr, tp, ty)


@njit(cache=True, error_model="numpy", inline="always")
def _rk4_inputs(e0: float, de0: float, th0: float, dth0: float, p0: float, dp0: float, h: float, u1a: float,
                u2a: float, u1b: float, u2b: float, u1c: float, u2c: float, plant: np.ndarray, tr: float, tp: float,
                ty: float) -> tuple[float, float, float, float, float, float]:
    """Classical RK4 of eq. 1 over h with the inputs at the step's start (a), middle (b) and end (c)."""
    hh = 0.5 * h
    a1e, a1t, a1p = accelerations_inline(e0, th0, u1a, u2a, plant, tr, tp, ty)
    e2, th2, de2, dth2, dp2 = e0 + hh * de0, th0 + hh * dth0, de0 + hh * a1e, dth0 + hh * a1t, dp0 + hh * a1p
    a2e, a2t, a2p = accelerations_inline(e2, th2, u1b, u2b, plant, tr, tp, ty)
    e3, th3, de3, dth3, dp3 = e0 + hh * de2, th0 + hh * dth2, de0 + hh * a2e, dth0 + hh * a2t, dp0 + hh * a2p
    a3e, a3t, a3p = accelerations_inline(e3, th3, u1b, u2b, plant, tr, tp, ty)
    e4, th4, de4, dth4, dp4 = e0 + h * de3, th0 + h * dth3, de0 + h * a3e, dth0 + h * a3t, dp0 + h * a3p
    a4e, a4t, a4p = accelerations_inline(e4, th4, u1c, u2c, plant, tr, tp, ty)
    w = h / 6.0
    return (e0 + w * (de0 + 2.0 * de2 + 2.0 * de3 + de4), de0 + w * (a1e + 2.0 * a2e + 2.0 * a3e + a4e),
            th0 + w * (dth0 + 2.0 * dth2 + 2.0 * dth3 + dth4), dth0 + w * (a1t + 2.0 * a2t + 2.0 * a3t + a4t),
            p0 + w * (dp0 + 2.0 * dp2 + 2.0 * dp3 + dp4), dp0 + w * (a1p + 2.0 * a2p + 2.0 * a3p + a4p))


@njit(cache=True, error_model="numpy", inline="always")
def plant_rk4_lagged(e0: float, de0: float, th0: float, dth0: float, p0: float, dp0: float, h: float,
                     f_front: float, f_back: float, c_front: float, c_back: float, lag_half: float, lag_full: float,
                     plant: np.ndarray, tr: float, tp: float,
                     ty: float) -> tuple[float, float, float, float, float, float, float, float]:
    """plant_rk4 with the rotors' forces lagging their commands c (motor_time_constant tau): over
    the step F(s) = c + (F0 - c) exp(-s / tau) exactly, so the RK4 stages take the inputs at s = 0,
    h / 2, h (lag_half, lag_full = exp(-h / 2 tau), exp(-h / tau)). Returns the plant's six states
    and the two forces at the step's end."""
    hf_front = c_front + (f_front - c_front) * lag_half
    hf_back = c_back + (f_back - c_back) * lag_half
    ef_front = c_front + (f_front - c_front) * lag_full
    ef_back = c_back + (f_back - c_back) * lag_full
    e, de, th, dth, p, dp = _rk4_inputs(e0, de0, th0, dth0, p0, dp0, h, f_front + f_back, f_front - f_back,
                                        hf_front + hf_back, hf_front - hf_back, ef_front + ef_back,
                                        ef_front - ef_back, plant, tr, tp, ty)
    return e, de, th, dth, p, dp, ef_front, ef_back


@njit(cache=True, error_model="numpy")
def plant_rk4_lagged_step(y: np.ndarray, forces: np.ndarray, t: float, h: float, c_front: float, c_back: float,
                          plant: np.ndarray, opt: np.ndarray, dist_start: np.ndarray, dist_mag: np.ndarray) -> None:
    """plant_rk4_step with the motor lag: y's plant states and ``forces`` (the rotors' lagged
    forces) one step on, toward the commands c_front, c_back."""
    tr, tp, ty = disturbance_torques(t + 0.5 * h, opt, dist_start, dist_mag)
    (y[Y_EPS], y[Y_DEPS], y[Y_THETA], y[Y_DTHETA], y[Y_PSI], y[Y_DPSI], forces[0], forces[1]) = plant_rk4_lagged(
        y[Y_EPS], y[Y_DEPS], y[Y_THETA], y[Y_DTHETA], y[Y_PSI], y[Y_DPSI], h, forces[0], forces[1], c_front, c_back,
        opt[OPT_LAG_HALF], opt[OPT_LAG_FULL], plant, tr, tp, ty)


@njit(cache=True, error_model="numpy", inline="always")
def accelerations_inline(eps: float, theta: float, u1: float, u2: float, plant: np.ndarray, torque_roll: float,
                          torque_pitch: float, torque_yaw: float) -> tuple[float, float, float]:
    """plant_accelerations with the functions inlined (the same arithmetic): for the plant RK4,
    which each loop holds once, unlike the right-hand side the continuous loop inlines four times."""
    sin_theta, cos_theta = sin_cos(theta)
    return _accelerations(cos_poly(eps), sin_theta, cos_theta, u1, u2, plant, torque_roll, torque_pitch, torque_yaw)


@njit(cache=True, error_model="numpy", inline="always")
def rotor_thrust(demand: float, f_min: float, f_max: float) -> float:
    """One rotor's applied thrust [N]: its demand clipped to [f_min, f_max] (rotor_limits on)."""
    return min(max(demand, f_min), f_max)


@njit(cache=True, error_model="numpy", inline="always")
def commanded_forces(u1: float, u2: float, f_min: float, f_max: float,
                     collective_first: bool) -> tuple[float, float]:
    """The (F_f, F_b) [N] commanded of demanded u1, u2 with rotor_limits on (eqs. 6-7 inverted:
    F_f, F_b = (u1 +- u2) / 2). Per rotor: each force clipped to [f_min, f_max]. Collective first:
    u1 clamped to [2 f_min, 2 f_max], then u2 to the range that keeps both forces within their
    limits (it holds 0, so it is never empty), so F_f + F_b keeps u1's sign; the forces are then
    clipped once more against rounding. A command that differs from its demand is a saturation
    (the PID's conditional integration asks this, not what the propeller makes of it)."""
    if collective_first:
        u1c = min(max(u1, 2.0 * f_min), 2.0 * f_max)
        low = max(2.0 * f_min - u1c, u1c - 2.0 * f_max)
        high = min(2.0 * f_max - u1c, u1c - 2.0 * f_min)
        u2c = min(max(u2, low), high)
        return rotor_thrust(0.5 * (u1c + u2c), f_min, f_max), rotor_thrust(0.5 * (u1c - u2c), f_min, f_max)
    return rotor_thrust(0.5 * (u1 + u2), f_min, f_max), rotor_thrust(0.5 * (u1 - u2), f_min, f_max)


@njit(cache=True, error_model="numpy", inline="always")
def propeller_forces(f_front: float, f_back: float, reverse: float, gain_front: float,
                     gain_back: float) -> tuple[float, float]:
    """What the propellers give for commanded forces: a reversed rotor ``reverse`` times its
    command, and each its gain times that (1: the linear model; x * 1.0 is x, so with reverse and
    gains 1 the command itself, bit for bit). The exported controller's plant (export.lockstep)
    calls this too."""
    f_front = f_front if f_front >= 0.0 else reverse * f_front
    f_back = f_back if f_back >= 0.0 else reverse * f_back
    return gain_front * f_front, gain_back * f_back


@njit(cache=True, error_model="numpy", inline="always")
def rotor_forces(u1: float, u2: float, f_min: float, f_max: float, collective_first: bool,
                 reverse: float, gain_front: float, gain_back: float) -> tuple[float, float]:
    """The applied (F_f, F_b) [N] of demanded u1, u2 with rotor_limits on: the commanded forces
    (commanded_forces) as the propellers give them (propeller_forces)."""
    f_front, f_back = commanded_forces(u1, u2, f_min, f_max, collective_first)
    return propeller_forces(f_front, f_back, reverse, gain_front, gain_back)

"""The exported controller in plain Python: the kernel's sampled controller (heli_core.kernel.loop,
run_closed_loop with a sampled controller) one sample at a time, for a rig driven from Python.

It is a port, not a call into the kernel: no numba, no compile, only ``math.sqrt`` and the
kernel's own arithmetic-only exp, cos and atan2 (heli_core.kernel.mathfn) written out again, in
the same operation order, so its outputs equal the kernel's bit for bit. The lockstep tests
(tests/export) run it, and the exported C, against the kernel for every published preset in every
scenario of its profile.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

from .config import ControllerConfig

from ..kernel.decoupling import COS_FLOOR
from ..kernel.fuzzy import FIRING_CUTOFF, INPUT_CLAMP
from ..kernel.layouts import C_CDE, C_CE, C_GAMMA_EP, C_GAMMA_T, C_P12, C_P22, N_RULES
from ..kernel.mathfn import (  # the kernel's own coefficients: the port copies the arithmetic, not the numbers
    _AT, _ATAN_3HALF_HI, _ATAN_3HALF_LO, _ATAN_HALF_HI, _ATAN_HALF_LO, _ATAN_ONE_HI, _ATAN_ONE_LO, _C1, _C2, _C3,
    _C4, _C5, _C6, _INV_LN2, _INV_PIO2, _LN2_HI, _LN2_LO, _PIO2_1, _PIO2_2, _PIO2_3, _PIO2_HI, _PIO2_LO, _ROUND,
    _S1, _S2, _S3, _S4, _S5, _S6, EXP_MAX, EXP_MIN,
)


def exp_poly(x: float) -> float:
    """kernel.mathfn.exp_poly."""
    x = EXP_MIN if x < EXP_MIN else x
    x = EXP_MAX if x > EXP_MAX else x
    if x != x:
        return x
    k = (x * _INV_LN2 + _ROUND) - _ROUND
    r = (x - k * _LN2_HI) - k * _LN2_LO
    p = 1.0 / 6227020800.0
    for c in (1.0 / 479001600.0, 1.0 / 39916800.0, 1.0 / 3628800.0, 1.0 / 362880.0, 1.0 / 40320.0,
              1.0 / 5040.0, 1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0):
        p = p * r + c
    scale = struct.unpack("<d", struct.pack("<q", (int(k) + 1023) << 52))[0]
    return p * scale


def cos_poly(x: float) -> float:
    """kernel.mathfn.cos_poly (sin_cos's cosine)."""
    k = (x * _INV_PIO2 + _ROUND) - _ROUND
    k = 0.0 if abs(k) > 2.0 ** 50 else k
    r = ((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3
    z = r * r
    v = z * r
    sr = _S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))
    s = r + v * (_S1 + z * sr)
    cr = z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    c = w + (((1.0 - w) - hz) + z * cr)
    quadrant = int(k) & 3 if k == k else 0
    cos_x = s if quadrant in (1, 3) else c
    return -cos_x if quadrant in (1, 2) else cos_x


def atan2_right(y: float, x: float) -> float:
    """kernel.mathfn.atan2_right: atan2(y, x) for x >= 0."""
    if y != 0.0:
        a = abs(y) / x if x != 0.0 else (math.inf if y == y else y)  # numpy's error model: no exception
    else:
        a = 0.0
    if a >= 2.4375:
        num, den, hi, lo = -1.0, a, _PIO2_HI, _PIO2_LO
    elif a >= 1.1875:
        num, den, hi, lo = a - 1.5, 1.0 + 1.5 * a, _ATAN_3HALF_HI, _ATAN_3HALF_LO
    elif a >= 0.6875:
        num, den, hi, lo = a - 1.0, 1.0 + a, _ATAN_ONE_HI, _ATAN_ONE_LO
    elif a >= 0.4375:
        num, den, hi, lo = a - 0.5, 1.0 + 0.5 * a, _ATAN_HALF_HI, _ATAN_HALF_LO
    else:
        num, den, hi, lo = a, 1.0, 0.0, 0.0
    t = num / den
    z = t * t
    w = z * z
    s1 = z * (_AT[0] + w * (_AT[2] + w * (_AT[4] + w * (_AT[6] + w * (_AT[8] + w * _AT[10])))))
    s2 = w * (_AT[1] + w * (_AT[3] + w * (_AT[5] + w * (_AT[7] + w * _AT[9]))))
    angle = hi - ((t * (s1 + s2) - lo) - t)
    angle = angle if y != 0.0 else 0.0
    return math.copysign(angle, y)


@dataclass
class Outputs:
    """One sample's commands [N] (and [V]) and what they were made from."""

    v1: float = 0.0
    v2: float = 0.0
    u1: float = 0.0  # F_f + F_b demanded [N]
    u2: float = 0.0  # F_f - F_b demanded [N]
    theta_d: float = 0.0  # the pitch reference (eq. 9) [rad]
    e_eps: float = 0.0  # the errors the controller saw, on its readings [rad]
    e_theta: float = 0.0
    e_psi: float = 0.0
    f_front_demand: float = 0.0
    f_back_demand: float = 0.0
    f_front: float = 0.0  # the commanded forces after the allocation and the limits [N]
    f_back: float = 0.0
    volts_front: float = 0.0  # those forces as motor voltages, F / K_f [V]
    volts_back: float = 0.0
    saturated: bool = False  # a commanded force differs from its demand


@dataclass
class ControllerState:
    """What the controller carries from one sample to the next (the C struct's fields)."""

    weights: list[float] = field(default_factory=lambda: [0.0] * (3 * N_RULES))  # W_eps, W_psi, W_theta
    integrals: list[float] = field(default_factory=lambda: [0.0] * 3)  # PID: I_eps, I_psi, I_theta
    pitch_filter: float = 0.0  # the state z of theta_d's filtered derivative
    rate_filters: list[float] = field(default_factory=lambda: [0.0] * 3)  # rate_estimate's states
    k: int = 0  # samples taken


class SampledController:
    """``reset()``, then ``step(...)`` once per sample period (config.sample_time), from rest.

    ``step`` takes the encoder counts (config.encoders) or the angles [rad] and the rates [rad/s]
    (ignored when config.rate_filtered), and the references (eq. 20: roll and its rate, yaw and
    its rate), and returns the commands to hold until the next sample.
    """

    def __init__(self, config: ControllerConfig) -> None:
        self.config = config
        self.state = ControllerState()

    def reset(self) -> None:
        self.state = ControllerState()

    @property
    def weights(self) -> list[float]:
        return list(self.state.weights)

    @property
    def integrals(self) -> list[float]:
        return list(self.state.integrals)

    def _fuzzy_axis(self, e: float, de: float, k: float, eta: float, gamma_off: int, w_off: int,
                    s_pd: tuple[float, float], rates: list[float]) -> float:
        """kernel.fuzzy.fuzzy_axis: the output (eq. 15) and the weights' rates (eq. 16) into ``rates``."""
        cfg = self.config
        coef = cfg.coef
        x1, x2 = (k * e, k * de) if cfg.k_role == 0 else (e, de)
        x1 = min(max(x1, -INPUT_CLAMP), INPUT_CLAMP)
        x2 = min(max(x2, -INPUT_CLAMP), INPUT_CLAMP)
        phi = [0.0] * N_RULES
        zmax = -math.inf
        for i in range(N_RULES):
            c = coef[C_CE + i]
            d = coef[C_CDE + i]
            z = x1 * c + x2 * d - 0.5 * (c * c + d * d)
            phi[i] = z
            if z > zmax:
                zmax = z
        total = 0.0
        for i in range(N_RULES):
            gap = phi[i] - zmax
            p = exp_poly(gap) if gap > FIRING_CUTOFF else 0.0
            phi[i] = p
            total += p
        inv = 1.0 / total
        for i in range(N_RULES):
            phi[i] *= inv
        p12, p22 = s_pd
        s = p12 * e + p22 * de
        w = self.state.weights
        out = 0.0
        for i in range(N_RULES):
            out += phi[i] * w[w_off + i]
            rates[w_off + i] = -coef[gamma_off + i] * phi[i] * eta * s
        if cfg.adaptation_leakage > 0.0:
            for i in range(N_RULES):
                rates[w_off + i] -= cfg.adaptation_leakage * w[w_off + i]
        if cfg.k_role == 1:
            out *= k
        elif cfg.k_role == 2:
            out -= k * s
        return out

    def step(self, angles: tuple[float, float, float] | None = None, rates: tuple[float, float, float] | None = None,
             references: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
             counts: tuple[int, int, int] | None = None) -> Outputs:
        cfg = self.config
        st = self.state
        dt = cfg.sample_time
        if cfg.encoders:
            if counts is None:
                raise ValueError("counts: this controller reads encoder counts (sensing = encoders)")
            eps, theta, psi = (float(counts[0]) * cfg.count_angle[0], float(counts[1]) * cfg.count_angle[1],
                               float(counts[2]) * cfg.count_angle[2])
        else:
            if angles is None:
                raise ValueError("angles: this controller reads angles [rad] (sensing = exact)")
            eps, theta, psi = (float(a) for a in angles)
        if cfg.rate_filtered:
            w = cfg.rate_filter_bandwidth
            deps = w * (eps - st.rate_filters[0])
            dtheta = w * (theta - st.rate_filters[1])
            dpsi = w * (psi - st.rate_filters[2])
        else:
            if rates is None:
                raise ValueError("rates: this controller reads the rates [rad/s] (rate_estimate = exact)")
            deps, dtheta, dpsi = (float(r) for r in rates)
        r_eps, dr_eps, r_psi, dr_psi = (float(r) for r in references)
        e_eps = eps - r_eps
        de_eps = deps - dr_eps
        e_psi = psi - r_psi
        de_psi = dpsi - dr_psi
        coef = cfg.coef
        fuzzy = cfg.controller == "fuzzy"
        weight_rates = [0.0] * (3 * N_RULES)
        integral_rates = [0.0, 0.0, 0.0]
        if fuzzy:
            pd = (coef[C_P12], coef[C_P22])
            v1 = self._fuzzy_axis(e_eps, de_eps, coef[0], cfg.eta[0], C_GAMMA_EP, 0, pd, weight_rates)
            v2 = self._fuzzy_axis(e_psi, de_psi, coef[1], cfg.eta[1], C_GAMMA_EP, N_RULES, pd, weight_rates)
        else:
            on_measurement = cfg.pid_derivative_on_measurement == 1
            v1 = -(coef[0] * e_eps + coef[1] * st.integrals[0] + coef[2] * (deps if on_measurement else de_eps))
            v2 = -(coef[3] * e_psi + coef[4] * st.integrals[1] + coef[5] * (dpsi if on_measurement else de_psi))
            integral_rates[0] = e_eps
            integral_rates[1] = e_psi
        cos_eps = cos_poly(eps)
        cos_eps = COS_FLOOR if COS_FLOOR > cos_eps else cos_eps  # max(cos, COS_FLOOR) as numba's max
        sgn = 1.0 if v1 >= 0.0 else -1.0
        theta_d = atan2_right(sgn * v2, cos_eps * abs(v1))
        limit = cfg.pitch_limit
        theta_d = limit if theta_d > limit else (-limit if theta_d < -limit else theta_d)
        dtheta_d = cfg.pitch_filter_bandwidth * (theta_d - st.pitch_filter) if cfg.pitch_rate_filtered else 0.0
        e_theta = theta - theta_d
        de_theta = dtheta - dtheta_d
        if fuzzy:
            u2 = self._fuzzy_axis(e_theta, de_theta, coef[2], cfg.eta[2], C_GAMMA_T, 2 * N_RULES,
                                  (coef[C_P12], coef[C_P22]), weight_rates)
        else:
            u2 = -(coef[6] * e_theta + coef[7] * st.integrals[2]
                   + coef[8] * (dtheta if cfg.pid_derivative_on_measurement == 1 else de_theta))
            integral_rates[2] = e_theta
        q = v2 / cos_eps
        u1 = sgn * math.sqrt(v1 * v1 + q * q)
        f_front_demand = 0.5 * (u1 + u2)
        f_back_demand = 0.5 * (u1 - u2)
        if cfg.rotor_limits_on:
            f_min, f_max = cfg.thrust_min, cfg.thrust_max
            if cfg.collective_first:
                u1c = min(max(u1, 2.0 * f_min), 2.0 * f_max)
                low = max(2.0 * f_min - u1c, u1c - 2.0 * f_max)
                high = min(2.0 * f_max - u1c, u1c - 2.0 * f_min)
                u2c = min(max(u2, low), high)
                f_front = min(max(0.5 * (u1c + u2c), f_min), f_max)
                f_back = min(max(0.5 * (u1c - u2c), f_min), f_max)
            else:
                f_front = min(max(0.5 * (u1 + u2), f_min), f_max)
                f_back = min(max(0.5 * (u1 - u2), f_min), f_max)
        else:
            f_front, f_back = f_front_demand, f_back_demand
        saturated = f_front != f_front_demand or f_back != f_back_demand
        if not fuzzy and cfg.pid_anti_windup == 1:  # kernel.pid.pid_hold_saturated, on the readings
            roll_stop = cfg.roll_limit_on == 1 and (eps >= cfg.roll_high or eps <= cfg.roll_low)
            pitch_stop = abs(theta) >= cfg.pitch_limit
            if (saturated or roll_stop) and e_eps * st.integrals[0] > 0.0:
                integral_rates[0] = 0.0
            if saturated and e_psi * st.integrals[1] > 0.0:
                integral_rates[1] = 0.0
            if (saturated or pitch_stop) and e_theta * st.integrals[2] > 0.0:
                integral_rates[2] = 0.0
        out = Outputs(v1=v1, v2=v2, u1=u1, u2=u2, theta_d=theta_d, e_eps=e_eps, e_theta=e_theta, e_psi=e_psi,
                      f_front_demand=f_front_demand, f_back_demand=f_back_demand, f_front=f_front, f_back=f_back,
                      volts_front=f_front / cfg.force_per_volt, volts_back=f_back / cfg.force_per_volt,
                      saturated=saturated)
        # the controller's states, one forward-Euler step of the sample period (the kernel's order)
        st.pitch_filter += dt * dtheta_d
        if fuzzy:
            for j in range(3 * N_RULES):
                st.weights[j] += dt * weight_rates[j]
        else:
            for j in range(3):
                st.integrals[j] += dt * integral_rates[j]
        if cfg.rate_filtered:
            w = cfg.rate_filter_bandwidth
            st.rate_filters[0] += dt * (w * (eps - st.rate_filters[0]))
            st.rate_filters[1] += dt * (w * (theta - st.rate_filters[1]))
            st.rate_filters[2] += dt * (w * (psi - st.rate_filters[2]))
        st.k += 1
        return out

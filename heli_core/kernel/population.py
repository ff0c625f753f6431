"""The population, lane by lane: closed_loop_cost of many candidates stepped together."""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

import numpy as np
from numba import njit

from .layouts import (
    C_CDE, C_CE, C_GAMMA_EP, C_GAMMA_T, C_P12, C_P22, COEF_FUZZY_SIZE, N_RULES, N_STATE_FUZZY,
    OPT_ALLOCATION, OPT_CONTROLLER, OPT_DIST_ANGLE, OPT_ENCODERS, OPT_NOISE, OPT_NOISE_SEED, OPT_Q_EPS, OPT_Q_PSI, OPT_Q_THETA,
    OPT_LAG_FULL, OPT_LAG_HALF, OPT_MOTOR_LAG, OPT_RATE_BW, OPT_RATE_FILTERED, OPT_DIVERGENCE_ANGLE, OPT_DT, OPT_EFFORT_WEIGHT, OPT_F_MAX,
    OPT_F_MIN, OPT_FILTER_BW, OPT_GAIN_BACK, OPT_GAIN_FRONT, OPT_K_ROLE, OPT_LEAKAGE, OPT_LYAP_Q, OPT_N_STEPS, OPT_PITCH_LIMIT,
    OPT_PITCH_RATE_FILTERED, OPT_RK4, OPT_ROLL_HIGH, OPT_ROLL_LIMIT_ON, OPT_ROLL_LOW,
    OPT_REVERSE_FACTOR, OPT_ROTOR_LIMITS_ON, OPT_SAMPLED, OPT_SUBSTEPS, Y_CTRL, Y_DEPS, Y_DPSI, Y_DTHETA, Y_EPS, Y_FILTER,
    Y_PSI, Y_THETA,
)
from .views import borrowed
from .mathfn import cos_poly, exp_poly
from .decoupling import floored_cos, pitch_reference_inline, thrust_sign, total_thrust
from .fuzzy import FIRING_CUTOFF, INPUT_CLAMP, pack_fuzzy_coef
from .plant import accelerations_inline, plant_rk4, plant_rk4_lagged, rotor_forces
from .scenario import disturbance_torques, reference, step_disturbances
from .loop import DIVERGED_COST, WEIGHT_LIMIT, closed_loop_cost, noise_sample, quantized, reads_measured


# --- the population, lane by lane ----------------------------------------------------------
# Why: one candidate's closed loop is a chain of dependent scalar operations, and timing variants
# showed nothing left to take out of it (docs/BENCHMARKS.md). A population has no such chain
# across candidates: here every quantity is a row of an array with one lane per candidate, every
# loop runs over the lanes, and LLVM vectorizes those loops (the functions above are arithmetic
# only, so they vectorize too). The operations and their order are those of run_closed_loop,
# lane by lane, so a candidate's cost is bit-for-bit the one closed_loop_cost gives
# (tests/core/test_kernel_population.py). A candidate that diverges leaves the lanes at once (its
# column swapped with the last live one), as the scalar loop stops. Covers the fuzzy controller
# with the continuous RK4 loop or the sampled loop; the PID and the explicit-Euler loop go
# through the scalar kernel, row by row.

RACE_EVERY = 50  # samples between two checks of the racing bound (fuzzy_costs_lanes_raced)
RACE_MIN_LANE_ROWS = 4  # a raced batch of at least this many rows runs as one block of lanes
MAX_LANES = 64  # candidates stepped together by one thread; a larger population is split
MIN_BLOCK_ROWS = 12  # fewer candidates per thread than this go one at a time: a block is padded to
# 16 lanes, and 16 lanes cost what about 8 single simulations cost (docs/BENCHMARKS.md)
LANE_MULTIPLE = 16  # lanes are padded to a multiple of this: LLVM's vector loop body takes whole
# multiples of its width times its interleave and leaves the rest to a scalar remainder, which
# with these functions is about three times slower per lane (measured: 30 lanes 3.22 ms on the
# rig, 32 lanes 3.01 ms, before padding; our reading: 16 of the 30 ran vectorized)

# rows of the per-lane signal array
(L_E_EPS, L_E_THETA, L_E_PSI, L_V1, L_V2, L_U2, L_U1A, L_U2A, L_X1, L_X2, L_S, L_COS, L_SGN, L_EPSM,
 L_DE_EPS, L_DE_PSI, L_DE_THETA) = range(17)
N_LSIG = 17
W_PHI = 0  # rows of fuzzy_costs_lanes's work array: the rules' strengths, their max and sum, the cost's sums
W_SUMS = W_PHI + N_RULES + 2
N_WORK = W_SUMS + 2
FINITE_MAX = 1.7976931348623157e308


@njit(cache=True, error_model="numpy", inline="always")
def _axis_lanes(n: int, coef: np.ndarray, sig: np.ndarray, gamma_off: int, w_off: int, y: np.ndarray,
                dy: np.ndarray, phi: np.ndarray, k_role: int, eta: float, out_row: int, k_row: int,
                leakage: float) -> None:
    """fuzzy_axis and fuzzy_firing for every lane: inputs sig[L_X1], sig[L_X2] (scaled
    and clamped), s = p12 e + p22 de in sig[L_S]; output into sig[out_row], weight rates into dy.
    phi holds the N_RULES strengths, then their max and their sum, a row each. A loop over the
    lanes per rule and stage: LLVM vectorizes these (a single loop over the lanes with the rules
    inside it does not vectorize, and is twice as slow)."""
    x1 = sig[L_X1]
    x2 = sig[L_X2]
    zmax = phi[N_RULES]
    total = phi[N_RULES + 1]
    for j in range(n):
        zmax[j] = -np.inf
        total[j] = 0.0
    for i in range(N_RULES):
        c = coef[C_CE + i]
        d = coef[C_CDE + i]
        p = phi[i]
        for j in range(n):
            z = x1[j] * c[j] + x2[j] * d[j] - 0.5 * (c[j] * c[j] + d[j] * d[j])
            p[j] = z
            zmax[j] = z if z > zmax[j] else zmax[j]
    for i in range(N_RULES):
        p = phi[i]
        for j in range(n):
            gap = p[j] - zmax[j]
            fires = gap > FIRING_CUTOFF
            e = exp_poly(gap if fires else FIRING_CUTOFF)
            e = e if fires else 0.0
            p[j] = e
            total[j] += e
    out = sig[out_row]
    s = sig[L_S]
    for j in range(n):
        out[j] = 0.0
        total[j] = 1.0 / total[j]
    for i in range(N_RULES):
        p = phi[i]
        w = y[w_off + i]
        dw = dy[w_off + i]
        g = coef[gamma_off + i]
        for j in range(n):
            ph = p[j] * total[j]
            out[j] += ph * w[j]
            dw[j] = -g[j] * ph * eta * s[j]
    if leakage > 0.0:  # fuzzy_axis's sigma-modification, rule by rule
        for i in range(N_RULES):
            w = y[w_off + i]
            dw = dy[w_off + i]
            for j in range(n):
                dw[j] -= leakage * w[j]
    kk = coef[k_row]
    if k_role == 1:
        for j in range(n):
            out[j] *= kk[j]
    elif k_role == 2:
        for j in range(n):
            out[j] -= kk[j] * s[j]


@njit(cache=True, error_model="numpy", inline="always")
def _inputs_lanes(n: int, e: np.ndarray, de: np.ndarray, k: np.ndarray, p12: np.ndarray, p22: np.ndarray,
                  k_role: int, x1: np.ndarray, x2: np.ndarray, s: np.ndarray) -> None:
    """One axis's fuzzy inputs (scaled by K for k_role 0, clamped as fuzzy_firing clamps) and
    its s = p12 e + p22 de, lane by lane."""
    for j in range(n):
        if k_role == 0:
            xa = k[j] * e[j]
            xb = k[j] * de[j]
        else:
            xa = e[j]
            xb = de[j]
        x1[j] = min(max(xa, -INPUT_CLAMP), INPUT_CLAMP)
        x2[j] = min(max(xb, -INPUT_CLAMP), INPUT_CLAMP)
        s[j] = p12[j] * e[j] + p22[j] * de[j]


@njit(cache=True, error_model="numpy")
def _rhs_lanes(n: int, t: float, y: np.ndarray, coef: np.ndarray, plant: np.ndarray, eta: np.ndarray,
               opt: np.ndarray, dist_start: np.ndarray, dist_mag: np.ndarray, dy: np.ndarray, sig: np.ndarray,
               phi: np.ndarray) -> None:
    """closed_loop_rhs (fuzzy) for every lane: dy, and the signals the cost needs in sig."""
    r_eps, dr_eps, r_psi, dr_psi = reference(t, opt)
    d_roll, d_pitch, d_yaw = step_disturbances(t, dist_start, dist_mag)
    on_angles = opt[OPT_DIST_ANGLE] > 0.5
    a_roll, a_pitch, a_yaw = d_roll, d_pitch, d_yaw
    if on_angles:
        d_roll = 0.0
        d_pitch = 0.0
        d_yaw = 0.0
    k_role = int(opt[OPT_K_ROLE])
    eps, deps, theta, dtheta, psi, dpsi = y[Y_EPS], y[Y_DEPS], y[Y_THETA], y[Y_DTHETA], y[Y_PSI], y[Y_DPSI]
    e_eps, de_eps, e_psi, de_psi = sig[L_E_EPS], sig[L_DE_EPS], sig[L_E_PSI], sig[L_DE_PSI]
    eps_m = sig[L_EPSM]
    x1, x2, s = sig[L_X1], sig[L_X2], sig[L_S]
    k_eps, k_psi, k_theta, p12, p22 = coef[0], coef[1], coef[2], coef[C_P12], coef[C_P22]
    for j in range(n):
        em = eps[j] + a_roll if on_angles else eps[j]
        pm = psi[j] + a_yaw if on_angles else psi[j]
        e_eps[j] = em - r_eps
        de_eps[j] = deps[j] - dr_eps
        e_psi[j] = pm - r_psi
        de_psi[j] = dpsi[j] - dr_psi
        eps_m[j] = em
    _inputs_lanes(n, e_eps, de_eps, k_eps, p12, p22, k_role, x1, x2, s)
    _axis_lanes(n, coef, sig, C_GAMMA_EP, Y_CTRL, y, dy, phi, k_role, eta[0], L_V1, 0, opt[OPT_LEAKAGE])
    _inputs_lanes(n, e_psi, de_psi, k_psi, p12, p22, k_role, x1, x2, s)
    _axis_lanes(n, coef, sig, C_GAMMA_EP, Y_CTRL + N_RULES, y, dy, phi, k_role, eta[1], L_V2, 1, opt[OPT_LEAKAGE])
    # pitch reference, eq. 9
    v1, v2 = sig[L_V1], sig[L_V2]
    lim = opt[OPT_PITCH_LIMIT]
    filtered = opt[OPT_PITCH_RATE_FILTERED] > 0.5
    bw = opt[OPT_FILTER_BW]
    e_theta, de_theta, cos_l, sgn_l = sig[L_E_THETA], sig[L_DE_THETA], sig[L_COS], sig[L_SGN]
    z_filter, dz_filter = y[Y_FILTER], dy[Y_FILTER]
    for j in range(n):
        cos_eps = floored_cos(cos_poly(eps_m[j]))
        sgn = thrust_sign(v1[j])
        theta_d = pitch_reference_inline(v1[j], v2[j], cos_eps, sgn, lim)
        dtheta_d = bw * (theta_d - z_filter[j]) if filtered else 0.0
        dz_filter[j] = dtheta_d
        thm = theta[j] + a_pitch if on_angles else theta[j]
        e_theta[j] = thm - theta_d
        de_theta[j] = dtheta[j] - dtheta_d
        cos_l[j] = cos_eps
        sgn_l[j] = sgn
    _inputs_lanes(n, e_theta, de_theta, k_theta, p12, p22, k_role, x1, x2, s)
    _axis_lanes(n, coef, sig, C_GAMMA_T, Y_CTRL + 2 * N_RULES, y, dy, phi, k_role, eta[2], L_U2, 2, opt[OPT_LEAKAGE])
    # corrected eq. 6-7 and the rotors
    u2l, u1a, u2a = sig[L_U2], sig[L_U1A], sig[L_U2A]
    clip = opt[OPT_ROTOR_LIMITS_ON] > 0.5
    f_min = opt[OPT_F_MIN]
    f_max = opt[OPT_F_MAX]
    collective_first = opt[OPT_ALLOCATION] > 0.5
    reverse = opt[OPT_REVERSE_FACTOR]
    gain_front, gain_back = opt[OPT_GAIN_FRONT], opt[OPT_GAIN_BACK]
    for j in range(n):
        u1 = total_thrust(v1[j], v2[j], cos_l[j], sgn_l[j])
        u2 = u2l[j]
        if clip:
            f_front, f_back = rotor_forces(u1, u2, f_min, f_max, collective_first, reverse, gain_front, gain_back)
            u1a[j] = f_front + f_back
            u2a[j] = f_front - f_back
        else:
            u1a[j] = u1
            u2a[j] = u2
    if opt[OPT_SAMPLED] < 0.5:
        dd_e, dd_t, dd_p = dy[Y_DEPS], dy[Y_DTHETA], dy[Y_DPSI]
        d_e, d_t, d_p = dy[Y_EPS], dy[Y_THETA], dy[Y_PSI]
        _accelerations_lanes(n, eps, theta, u1a, u2a, plant, d_roll, d_pitch, d_yaw, dd_e, dd_t, dd_p)
        for j in range(n):
            d_e[j] = deps[j]
            d_t[j] = dtheta[j]
            d_p[j] = dpsi[j]


@njit(cache=True, error_model="numpy", inline="always")
def _accelerations_lanes(n: int, eps: np.ndarray, theta: np.ndarray, u1: np.ndarray, u2: np.ndarray,
                         plant: np.ndarray, torque_roll: float, torque_pitch: float, torque_yaw: float,
                         dd_eps: np.ndarray, dd_theta: np.ndarray, dd_psi: np.ndarray) -> None:
    """plant_accelerations (eq. 1) for every lane."""
    for j in range(n):
        dd_eps[j], dd_theta[j], dd_psi[j] = accelerations_inline(eps[j], theta[j], u1[j], u2[j], plant,
                                                                  torque_roll, torque_pitch, torque_yaw)


@njit(cache=True, error_model="numpy", inline="always")
def _plant_rk4_lanes(n: int, y: np.ndarray, t: float, h: float, u1: np.ndarray, u2: np.ndarray,
                     plant: np.ndarray, opt: np.ndarray, dist_start: np.ndarray, dist_mag: np.ndarray) -> None:
    """plant_rk4_step for every lane: one loop over the lanes, plant_rk4 inside it."""
    torque_roll, torque_pitch, torque_yaw = disturbance_torques(t + 0.5 * h, opt, dist_start, dist_mag)
    eps, deps, theta, dtheta, psi, dpsi = y[Y_EPS], y[Y_DEPS], y[Y_THETA], y[Y_DTHETA], y[Y_PSI], y[Y_DPSI]
    for j in range(n):
        eps[j], deps[j], theta[j], dtheta[j], psi[j], dpsi[j] = plant_rk4(
            eps[j], deps[j], theta[j], dtheta[j], psi[j], dpsi[j], h, u1[j], u2[j], plant,
            torque_roll, torque_pitch, torque_yaw)


@njit(cache=True, error_model="numpy", inline="always")
def _plant_rk4_lagged_lanes(n: int, y: np.ndarray, forces: np.ndarray, t: float, h: float, u1: np.ndarray,
                            u2: np.ndarray, plant: np.ndarray, opt: np.ndarray, dist_start: np.ndarray,
                            dist_mag: np.ndarray) -> None:
    """plant_rk4_lagged_step for every lane: the commands are the applied u1, u2's forces."""
    torque_roll, torque_pitch, torque_yaw = disturbance_torques(t + 0.5 * h, opt, dist_start, dist_mag)
    eps, deps, theta, dtheta, psi, dpsi = y[Y_EPS], y[Y_DEPS], y[Y_THETA], y[Y_DTHETA], y[Y_PSI], y[Y_DPSI]
    f_front, f_back = forces[0], forces[1]
    lag_half, lag_full = opt[OPT_LAG_HALF], opt[OPT_LAG_FULL]
    for j in range(n):
        c_front = 0.5 * (u1[j] + u2[j])
        c_back = 0.5 * (u1[j] - u2[j])
        (eps[j], deps[j], theta[j], dtheta[j], psi[j], dpsi[j], f_front[j], f_back[j]) = plant_rk4_lagged(
            eps[j], deps[j], theta[j], dtheta[j], psi[j], dpsi[j], h, f_front[j], f_back[j], c_front, c_back,
            lag_half, lag_full, plant, torque_roll, torque_pitch, torque_yaw)


@njit(cache=True, error_model="numpy", inline="always")
def _limits_lanes(n: int, y: np.ndarray, opt: np.ndarray) -> None:
    """apply_limits for every lane, as selects."""
    lim = opt[OPT_PITCH_LIMIT]
    theta, dtheta = y[Y_THETA], y[Y_DTHETA]
    for j in range(n):
        theta[j], dtheta[j] = _limited(theta[j], dtheta[j], -lim, lim)
    if opt[OPT_ROLL_LIMIT_ON] > 0.5:
        bottom = opt[OPT_ROLL_LOW]
        top = opt[OPT_ROLL_HIGH]
        eps, deps = y[Y_EPS], y[Y_DEPS]
        for j in range(n):
            eps[j], deps[j] = _limited(eps[j], deps[j], bottom, top)


@njit(cache=True, error_model="numpy", inline="always")
def _limited(angle: float, rate: float, bottom: float, top: float) -> tuple[float, float]:
    """apply_limits's limited integrator on one angle and its rate, branch-free: the angle
    clamped to [bottom, top] (top first, as there), the outward rate zeroed."""
    high = angle > top
    low = (angle < bottom) & (not high)
    return (top if high else (bottom if low else angle),
            0.0 if (high & (rate > 0.0)) | (low & (rate < 0.0)) else rate)


@njit(cache=True, error_model="numpy", inline="always")
def _any_diverged(n: int, y: np.ndarray, limit: float, bad: np.ndarray) -> bool:
    """_diverged of every lane into bad (the same test, written so that it vectorizes:
    not (|v| <= bound) is true for NaN too); whether any lane diverged."""
    count = 0
    for j in range(n):
        b = (not (abs(y[Y_EPS, j]) <= limit)) | (not (abs(y[Y_PSI, j]) <= limit))
        for r in range(Y_CTRL):
            b |= not (abs(y[r, j]) <= FINITE_MAX)
        for r in range(Y_CTRL, N_STATE_FUZZY):
            b |= not (abs(y[r, j]) <= WEIGHT_LIMIT)
        bad[j] = b
        count += b
    return count > 0


@njit(cache=True, error_model="numpy", inline="always")
def _swap_columns(a: np.ndarray, i: int, j: int) -> None:
    for r in range(a.shape[0]):
        tmp = a[r, i]
        a[r, i] = a[r, j]
        a[r, j] = tmp


@njit(cache=True, error_model="numpy", nogil=True)
def fuzzy_costs_lanes(X: np.ndarray, plant: np.ndarray, eta: np.ndarray, opt: np.ndarray,
                      dist_start: np.ndarray, dist_mag: np.ndarray) -> np.ndarray:
    """closed_loop_cost of every row of X (25-parameter fuzzy vectors; continuous RK4 or
    sampled loop), all rows stepped together on this thread.

    The lanes are padded to a multiple of LANE_MULTIPLE with copies of the first row, and the
    loops run over the live lanes rounded up to that multiple: padding and diverged lanes (swapped
    behind the live ones) are computed along and never read."""
    out, _ = fuzzy_costs_lanes_raced(X, plant, eta, opt, dist_start, dist_mag, np.full(X.shape[0], np.inf))
    return out


@njit(cache=True, error_model="numpy", nogil=True)
def fuzzy_costs_lanes_raced(X: np.ndarray, plant: np.ndarray, eta: np.ndarray, opt: np.ndarray,
                            dist_start: np.ndarray, dist_mag: np.ndarray,
                            thresholds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """fuzzy_costs_lanes with a threshold per row (exact racing, issue 26): every RACE_EVERY
    samples a lane whose lower bound of the final cost, sqrt(sum of squares so far / samples) +
    lambda IACS so far / T, is above its row's threshold leaves the lanes, as a diverged one does.
    Returns (costs, raced): a raced row's cost is that bound (below its exact cost, above its
    threshold); every other row's is bit for bit closed_loop_cost's. An infinite threshold never
    races."""
    rows = X.shape[0]
    lanes = _padded(rows)
    q = opt[OPT_LYAP_Q]
    coef = np.empty((COEF_FUZZY_SIZE, lanes))
    for j in range(lanes):
        c = pack_fuzzy_coef(X[j if j < rows else 0], q)
        for r in range(COEF_FUZZY_SIZE):
            coef[r, j] = c[r]
    state = np.zeros((6, N_STATE_FUZZY, lanes))  # y, k1..k4, ytmp
    signals = np.zeros((2, N_LSIG, lanes))  # sig, scratch
    work = np.zeros((N_WORK, lanes))  # phi (with its max and sum), sums
    bad = np.zeros(lanes, dtype=np.bool_)
    row = np.arange(lanes)  # row of X in each lane (padding lanes: rows >= X.shape[0])
    out = np.empty(lanes)
    rates = np.zeros((3, lanes))  # the rate filters' states (rate_estimate), from rest
    forces = np.zeros((2, lanes))  # the rotors' lagged forces (motor_time_constant), from rest
    limits = np.full(lanes, np.inf)  # by lane's row: padding rows never race
    limits[:rows] = thresholds
    raced = np.zeros(lanes, dtype=np.bool_)
    _lanes_loop(rows, coef, plant, eta, opt, dist_start, dist_mag, state, signals, work, bad, row, out, rates,
                forces, limits, raced)
    return out[:rows].copy(), raced[:rows].copy()


@njit(cache=True, error_model="numpy")
def _lanes_loop(rows: int, coef: np.ndarray, plant: np.ndarray, eta: np.ndarray, opt: np.ndarray,
                dist_start: np.ndarray, dist_mag: np.ndarray, state: np.ndarray, signals: np.ndarray,
                work: np.ndarray, bad: np.ndarray, row: np.ndarray, out: np.ndarray, rates: np.ndarray,
                forces: np.ndarray, limits: np.ndarray, raced: np.ndarray) -> None:
    """fuzzy_costs_lanes's loop, on borrowed views of the arrays it allocated (see borrowed:
    here the dozens of row views a step takes would each cost an atomic reference count)."""
    coef, plant, eta, opt = borrowed(coef), borrowed(plant), borrowed(eta), borrowed(opt)
    dist_start, dist_mag, state, signals = borrowed(dist_start), borrowed(dist_mag), borrowed(state), borrowed(signals)
    work, bad, row, out, rates = borrowed(work), borrowed(bad), borrowed(row), borrowed(out), borrowed(rates)
    forces, limits, raced = borrowed(forces), borrowed(limits), borrowed(raced)
    y, k1, k2, k3, k4, ytmp = state[0], state[1], state[2], state[3], state[4], state[5]
    sig, scratch_sig = signals[0], signals[1]
    phi = work[W_PHI:W_SUMS]
    sums = work[W_SUMS:W_SUMS + 2]  # sum of squared errors, IACS
    dt = opt[OPT_DT]
    n_steps = int(opt[OPT_N_STEPS])
    sampled = opt[OPT_SAMPLED] > 0.5
    substeps = max(1, int(opt[OPT_SUBSTEPS]))
    limit = opt[OPT_DIVERGENCE_ANGLE]
    t_final = n_steps * dt
    weight = opt[OPT_EFFORT_WEIGHT]
    n = rows  # live lanes: 0..n-1
    sensing = sampled and reads_measured(opt)
    lagged = sampled and opt[OPT_MOTOR_LAG] > 0.5
    racing = False
    for j in range(rows):
        racing = racing or limits[j] < np.inf
    for k in range(n_steps + 1):
        width = _padded(n)  # lanes computed: the live ones and up to LANE_MULTIPLE - 1 more
        t = k * dt
        sum_sq, iacs = sums[0], sums[1]
        e_eps, e_theta, e_psi = sig[L_E_EPS], sig[L_E_THETA], sig[L_E_PSI]
        if sensing:  # the controller reads the measured state (ytmp: unused by the sampled loop)
            _measure_lanes(width, y, ytmp, rates, opt, k)
            _rhs_lanes(width, t, ytmp, coef, plant, eta, opt, dist_start, dist_mag, k1, sig, phi)
            for j in range(width):  # the cost's errors on the true angles (loop.true_errors)
                e_eps[j] = e_eps[j] - (ytmp[Y_EPS, j] - y[Y_EPS, j])
                e_theta[j] = e_theta[j] - (ytmp[Y_THETA, j] - y[Y_THETA, j])
                e_psi[j] = e_psi[j] - (ytmp[Y_PSI, j] - y[Y_PSI, j])
        else:
            _rhs_lanes(width, t, y, coef, plant, eta, opt, dist_start, dist_mag, k1, sig, phi)
        for j in range(width):
            sum_sq[j] += e_eps[j] ** 2 + e_theta[j] ** 2 + e_psi[j] ** 2
        if k == n_steps:
            break
        v1, v2, u2 = sig[L_V1], sig[L_V2], sig[L_U2]
        for j in range(width):
            iacs[j] += (abs(v1[j]) + abs(v2[j]) + abs(u2[j])) * dt
        if sampled:
            h = dt / substeps
            for m in range(substeps):
                if lagged:
                    _plant_rk4_lagged_lanes(width, y, forces, t + m * h, h, sig[L_U1A], sig[L_U2A], plant, opt,
                                            dist_start, dist_mag)
                else:
                    _plant_rk4_lanes(width, y, t + m * h, h, sig[L_U1A], sig[L_U2A], plant, opt, dist_start,
                                     dist_mag)
                _limits_lanes(width, y, opt)
            for r in range(Y_FILTER, N_STATE_FUZZY):  # lanes innermost: contiguous, vectorized
                for j in range(width):
                    y[r, j] += dt * k1[r, j]
            if sensing:  # loop.update_rate_filters, lane by lane
                w = opt[OPT_RATE_BW]
                for a_row, f in ((Y_EPS, 0), (Y_THETA, 1), (Y_PSI, 2)):
                    for j in range(width):
                        rates[f, j] += dt * (w * (ytmp[a_row, j] - rates[f, j]))
        else:
            h = 0.5 * dt
            _stage(width, ytmp, y, h, k1)
            _rhs_lanes(width, t + h, ytmp, coef, plant, eta, opt, dist_start, dist_mag, k2, scratch_sig, phi)
            _stage(width, ytmp, y, h, k2)
            _rhs_lanes(width, t + h, ytmp, coef, plant, eta, opt, dist_start, dist_mag, k3, scratch_sig, phi)
            _stage(width, ytmp, y, dt, k3)
            _rhs_lanes(width, t + dt, ytmp, coef, plant, eta, opt, dist_start, dist_mag, k4, scratch_sig, phi)
            for r in range(N_STATE_FUZZY):  # lanes innermost: contiguous, vectorized
                for j in range(width):
                    y[r, j] += dt / 6.0 * (k1[r, j] + 2.0 * k2[r, j] + 2.0 * k3[r, j] + k4[r, j])
            _limits_lanes(width, y, opt)
        if _any_diverged(n, y, limit, bad):
            j = 0
            while j < n:
                if bad[j]:
                    t_end = (k + 1) * dt
                    cost = DIVERGED_COST * (2.0 - t_end / t_final)
                    out[row[j]] = cost + weight * sums[1, j] / t_final if weight > 0.0 else cost
                    n -= 1
                    if j != n:
                        _drop_lane(j, n, y, coef, sums, rates, forces, row)
                        bad[j] = bad[n]
                    continue
                j += 1
            if n == 0:
                break
        if racing and (k + 1) % RACE_EVERY == 0:
            j = 0
            while j < n:
                bound = math.sqrt(sums[0, j] / (n_steps + 1))
                if weight > 0.0:
                    bound += weight * sums[1, j] / t_final
                if bound > limits[row[j]]:  # lost: its final cost is at least the bound
                    out[row[j]] = bound
                    raced[row[j]] = True
                    n -= 1
                    if j != n:
                        _drop_lane(j, n, y, coef, sums, rates, forces, row)
                    continue
                j += 1
            if n == 0:
                break
    for j in range(n):
        rmse = math.sqrt(sums[0, j] / (n_steps + 1))
        out[row[j]] = rmse + weight * sums[1, j] / t_final if weight > 0.0 else rmse


@njit(cache=True, error_model="numpy", inline="always")
def _drop_lane(j: int, last: int, y: np.ndarray, coef: np.ndarray, sums: np.ndarray, rates: np.ndarray,
               forces: np.ndarray, row: np.ndarray) -> None:
    """Lane j leaves: the last live lane takes its place (its states, coefficients, sums, row)."""
    _swap_columns(y, j, last)
    _swap_columns(coef, j, last)
    _swap_columns(sums, j, last)
    _swap_columns(rates, j, last)
    _swap_columns(forces, j, last)
    moved = row[j]
    row[j] = row[last]
    row[last] = moved


@njit(cache=True, error_model="numpy", inline="always")
def _measure_lanes(n: int, y: np.ndarray, ym: np.ndarray, rates: np.ndarray, opt: np.ndarray, k: int) -> None:
    """loop.measure for every lane at sample k: ym = y with the angles as loop.read_angles reads
    them (the same noise on every lane, then the encoder's counts) and the rates filtered
    derivatives of the measured angles."""
    for r in range(N_STATE_FUZZY):
        for j in range(n):
            ym[r, j] = y[r, j]
    sigma = opt[OPT_NOISE]
    if sigma > 0.0:
        for axis, a_row in ((0, Y_EPS), (1, Y_THETA), (2, Y_PSI)):
            offset = sigma * noise_sample(opt[OPT_NOISE_SEED], k, axis)
            for j in range(n):
                ym[a_row, j] = y[a_row, j] + offset
    if opt[OPT_ENCODERS] > 0.5:
        for a_row, q in ((Y_EPS, opt[OPT_Q_EPS]), (Y_THETA, opt[OPT_Q_THETA]), (Y_PSI, opt[OPT_Q_PSI])):
            for j in range(n):
                ym[a_row, j] = quantized(ym[a_row, j], q)
    if opt[OPT_RATE_FILTERED] > 0.5:
        w = opt[OPT_RATE_BW]
        for a_row, r_row, f in ((Y_EPS, Y_DEPS, 0), (Y_THETA, Y_DTHETA, 1), (Y_PSI, Y_DPSI, 2)):
            for j in range(n):
                ym[r_row, j] = w * (ym[a_row, j] - rates[f, j])


@njit(cache=True, error_model="numpy", inline="always")
def _padded(n: int) -> int:
    """n rounded up to a multiple of LANE_MULTIPLE."""
    return (n + LANE_MULTIPLE - 1) // LANE_MULTIPLE * LANE_MULTIPLE


@njit(cache=True, error_model="numpy", inline="always")
def _stage(n: int, ytmp: np.ndarray, y: np.ndarray, h: float, k: np.ndarray) -> None:
    """An RK4 stage's state, y + h k, for every lane."""
    for r in range(N_STATE_FUZZY):  # lanes innermost: contiguous, vectorized
        for j in range(n):
            ytmp[r, j] = y[r, j] + h * k[r, j]


def lanes_apply(opt: np.ndarray, rows: int = MIN_BLOCK_ROWS) -> bool:
    """Whether population_costs steps a population of ``rows`` lane by lane for these options."""
    return bool(opt[OPT_CONTROLLER] < 0.5 and (opt[OPT_SAMPLED] > 0.5 or opt[OPT_RK4] > 0.5)
                and rows >= MIN_BLOCK_ROWS)


def population_costs(X: np.ndarray, plant: np.ndarray, eta: np.ndarray, opt: np.ndarray,
                     dist_start: np.ndarray, dist_mag: np.ndarray, threads: int) -> np.ndarray:
    """closed_loop_cost of every row of X (population_costs_raced with no thresholds)."""
    return population_costs_raced(X, plant, eta, opt, dist_start, dist_mag, threads, None)[0]


def population_costs_raced(X: np.ndarray, plant: np.ndarray, eta: np.ndarray, opt: np.ndarray,
                           dist_start: np.ndarray, dist_mag: np.ndarray, threads: int,
                           thresholds: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(costs, raced): closed_loop_cost of every row of X, bit-for-bit, spread over ``threads`` threads (the
    caller passes numba.get_num_threads()): the fuzzy controller's continuous RK4 and sampled
    loops in blocks of lanes (one block per thread, MIN_BLOCK_ROWS to MAX_LANES candidates a
    block), anything else, and a population too small for a block, row by row.

    Python threads, not a numba parfor: fuzzy_costs_lanes and closed_loop_cost release the GIL
    (nogil), so the blocks run side by side all the same, and the warm-up has no parallel
    function to compile (a parfor here cost 13 s of the one-time compile, and it needed both the
    scalar and the lane trees compiled first, so it could not be compiled beside them).

    ``thresholds`` (n,) or None: a block of lanes may stop a row once its cost is known to exceed
    its threshold (fuzzy_costs_lanes_raced); that row's cost is then the bound and raced[i] is
    True. Rows computed one at a time are always exact."""
    X = np.ascontiguousarray(X, dtype=np.float64)
    n = X.shape[0]
    costs = np.empty(n)
    raced = np.zeros(n, dtype=bool)
    args = (plant, eta, opt, dist_start, dist_mag)
    # a raced pass is often what the last pass left: a few candidates, still faster as lanes
    rows = max(n, MIN_BLOCK_ROWS) if thresholds is not None and n >= RACE_MIN_LANE_ROWS else n
    if lanes_apply(opt, rows):
        blocks = max(1, min(max(threads, 1), n // MIN_BLOCK_ROWS), (n + MAX_LANES - 1) // MAX_LANES)
        spans = [(b * n // blocks, (b + 1) * n // blocks) for b in range(blocks)]

        def run(lo: int, hi: int) -> None:
            if thresholds is None:  # the exact batch's entry point (the one heli_core.warmup compiles)
                costs[lo:hi] = fuzzy_costs_lanes(X[lo:hi], *args)
            else:
                limits = np.array(thresholds[lo:hi], dtype=np.float64)  # a contiguous copy for the kernel
                costs[lo:hi], raced[lo:hi] = fuzzy_costs_lanes_raced(X[lo:hi], *args, limits)
    else:
        chunks = max(1, min(threads, n))
        spans = [(c * n // chunks, (c + 1) * n // chunks) for c in range(chunks)]

        def run(lo: int, hi: int) -> None:
            for i in range(lo, hi):
                costs[i] = closed_loop_cost(X[i], *args)
    _spread(run, spans, threads)
    return costs, raced


def _spread(run: Callable[[int, int], None], spans: list[tuple[int, int]], threads: int) -> None:
    """run(lo, hi) for every span, on up to ``threads`` threads (this one included)."""
    if threads <= 1 or len(spans) == 1:
        for lo, hi in spans:
            run(lo, hi)
        return
    pending = list(spans)
    lock = threading.Lock()
    errors: list[BaseException] = []

    def drain() -> None:
        while True:
            with lock:
                if not pending or errors:
                    return
                lo, hi = pending.pop(0)
            try:
                run(lo, hi)
            except BaseException as exc:  # re-raised in the caller's thread
                with lock:
                    errors.append(exc)
                return

    helpers = [threading.Thread(target=drain, daemon=True) for _ in range(min(threads, len(spans)) - 1)]
    for helper in helpers:
        helper.start()
    drain()
    for helper in helpers:
        helper.join()
    if errors:
        raise errors[0]

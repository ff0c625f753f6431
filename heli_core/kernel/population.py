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
from .scenario import reference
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

RACE_EVERY = 50  # samples between two checks of the racing bound (fuzzy_costs_scenarios)
MAX_LANES = 64  # lanes stepped together by one thread; a larger batch is split
MIN_BLOCK_ROWS = 4  # fewer lanes per thread than this go one at a time: 4 lanes cost 25.5 ms where one
# candidate alone costs 7.8 ms (rig, 20 s; 2 lanes cost as much as 4), docs/BENCHMARKS.md "Exact racing"
LANE_MULTIPLE = 4  # the lanes computed are the live ones rounded up to a multiple of this (one AVX2
# vector of doubles): measured on the rig, 4 lanes 25.5 ms, 8 lanes 44.8 ms, 12 lanes 60.9 ms, 16
# lanes 71.0 ms, against 70.6 ms for any of them padded to 16 (LLVM's vector body takes 16 lanes at a
# time and its remainder loop is vectorized by 4): a block whose lanes leave gets cheaper by steps of 4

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
def _rhs_lanes(n: int, t: float, y: np.ndarray, coef: np.ndarray, lp: np.ndarray, eta: np.ndarray,
               opt: np.ndarray, ld: np.ndarray, dy: np.ndarray, sig: np.ndarray, phi: np.ndarray) -> None:
    """closed_loop_rhs (fuzzy) for every lane: dy, and the signals the cost needs in sig. Each
    lane has its own plant (lp, PLANT_SIZE rows) and step disturbances (ld, _lane_disturbances):
    lanes of different scenarios run side by side."""
    r_eps, dr_eps, r_psi, dr_psi = reference(t, opt)
    on_angles = opt[OPT_DIST_ANGLE] > 0.5
    k_role = int(opt[OPT_K_ROLE])
    eps, deps, theta, dtheta, psi, dpsi = y[Y_EPS], y[Y_DEPS], y[Y_THETA], y[Y_DTHETA], y[Y_PSI], y[Y_DPSI]
    e_eps, de_eps, e_psi, de_psi = sig[L_E_EPS], sig[L_DE_EPS], sig[L_E_PSI], sig[L_DE_PSI]
    eps_m = sig[L_EPSM]
    x1, x2, s = sig[L_X1], sig[L_X2], sig[L_S]
    k_eps, k_psi, k_theta, p12, p22 = coef[0], coef[1], coef[2], coef[C_P12], coef[C_P22]
    for j in range(n):
        a_roll, _, a_yaw = _lane_disturbances(t, ld, j)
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
        thm = theta[j] + _lane_disturbances(t, ld, j)[1] if on_angles else theta[j]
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
        _accelerations_lanes(n, t, eps, theta, u1a, u2a, lp, ld, on_angles, dd_e, dd_t, dd_p)
        for j in range(n):
            d_e[j] = deps[j]
            d_t[j] = dtheta[j]
            d_p[j] = dpsi[j]


@njit(cache=True, error_model="numpy", inline="always")
def _lane_disturbances(t: float, ld: np.ndarray, j: int) -> tuple[float, float, float]:
    """step_disturbances of lane j: ld holds each lane's dist_start (rows 0-2) and dist_mag (3-5)."""
    return (ld[3, j] if t >= ld[0, j] else 0.0, ld[4, j] if t >= ld[1, j] else 0.0,
            ld[5, j] if t >= ld[2, j] else 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def _lane_plant(lp: np.ndarray, j: int) -> tuple[float, float, float, float, float, float]:
    """Lane j's plant as the tuple plant_rk4 and accelerations_inline index as they index the array."""
    return lp[0, j], lp[1, j], lp[2, j], lp[3, j], lp[4, j], lp[5, j]


@njit(cache=True, error_model="numpy", inline="always")
def _accelerations_lanes(n: int, t: float, eps: np.ndarray, theta: np.ndarray, u1: np.ndarray, u2: np.ndarray,
                         lp: np.ndarray, ld: np.ndarray, on_angles: bool, dd_eps: np.ndarray,
                         dd_theta: np.ndarray, dd_psi: np.ndarray) -> None:
    """plant_accelerations (eq. 1) for every lane, each with its plant and its torques at t."""
    for j in range(n):
        torque_roll, torque_pitch, torque_yaw = _lane_disturbances(t, ld, j)
        if on_angles:
            torque_roll, torque_pitch, torque_yaw = 0.0, 0.0, 0.0
        dd_eps[j], dd_theta[j], dd_psi[j] = accelerations_inline(eps[j], theta[j], u1[j], u2[j], _lane_plant(lp, j),
                                                                  torque_roll, torque_pitch, torque_yaw)


@njit(cache=True, error_model="numpy", inline="always")
def _plant_rk4_lanes(n: int, y: np.ndarray, t: float, h: float, u1: np.ndarray, u2: np.ndarray,
                     lp: np.ndarray, opt: np.ndarray, ld: np.ndarray) -> None:
    """plant_rk4_step for every lane: one loop over the lanes, plant_rk4 inside it. The lanes share
    one scenario (fuzzy_costs_scenarios), so its plant and disturbances are lane 0's, read once."""
    on_angles = opt[OPT_DIST_ANGLE] > 0.5
    eps, deps, theta, dtheta, psi, dpsi = y[Y_EPS], y[Y_DEPS], y[Y_THETA], y[Y_DTHETA], y[Y_PSI], y[Y_DPSI]
    torque_roll, torque_pitch, torque_yaw = _lane_disturbances(t + 0.5 * h, ld, 0)
    if on_angles:
        torque_roll, torque_pitch, torque_yaw = 0.0, 0.0, 0.0
    plant = _lane_plant(lp, 0)
    for j in range(n):
        eps[j], deps[j], theta[j], dtheta[j], psi[j], dpsi[j] = plant_rk4(
            eps[j], deps[j], theta[j], dtheta[j], psi[j], dpsi[j], h, u1[j], u2[j], plant,
            torque_roll, torque_pitch, torque_yaw)


@njit(cache=True, error_model="numpy", inline="always")
def _plant_rk4_lagged_lanes(n: int, y: np.ndarray, forces: np.ndarray, t: float, h: float, u1: np.ndarray,
                            u2: np.ndarray, lp: np.ndarray, opt: np.ndarray, ld: np.ndarray) -> None:
    """plant_rk4_lagged_step for every lane: the commands are the applied u1, u2's forces. The
    lanes share one scenario, so its plant and disturbances are lane 0's, read once: read per
    lane, this loop did not vectorize (the rig's population 3.96 ms a simulation, against 2.58)."""
    on_angles = opt[OPT_DIST_ANGLE] > 0.5
    eps, deps, theta, dtheta, psi, dpsi = y[Y_EPS], y[Y_DEPS], y[Y_THETA], y[Y_DTHETA], y[Y_PSI], y[Y_DPSI]
    f_front, f_back = forces[0], forces[1]
    lag_half, lag_full = opt[OPT_LAG_HALF], opt[OPT_LAG_FULL]
    torque_roll, torque_pitch, torque_yaw = _lane_disturbances(t + 0.5 * h, ld, 0)
    if on_angles:
        torque_roll, torque_pitch, torque_yaw = 0.0, 0.0, 0.0
    plant = _lane_plant(lp, 0)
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


@njit(cache=True, error_model="numpy", inline="always")
def _no_lift(rows: int) -> np.ndarray:
    """fuzzy_costs_scenarios's lift that changes nothing: max(a, 0) + 0."""
    lift = np.zeros((3, rows))
    lift[1, :] = np.inf
    return lift


@njit(cache=True, error_model="numpy", nogil=True)
def fuzzy_costs_lanes(X: np.ndarray, plant: np.ndarray, eta: np.ndarray, opt: np.ndarray,
                      dist_start: np.ndarray, dist_mag: np.ndarray) -> np.ndarray:
    """closed_loop_cost of every row of X (25-parameter fuzzy vectors; continuous RK4 or
    sampled loop), all rows stepped together on this thread (fuzzy_costs_scenarios with one
    scenario and no thresholds)."""
    out, _, _, _ = fuzzy_costs_scenarios(X, plant.reshape(1, -1), eta, opt,
                                         np.concatenate((dist_start, dist_mag)).reshape(1, -1),
                                         np.full(X.shape[0], np.inf), False, np.full((X.shape[0], 1), np.nan),
                                         _no_lift(X.shape[0]))
    return out[:, 0].copy()


@njit(cache=True, error_model="numpy", nogil=True)
def fuzzy_costs_scenarios(X: np.ndarray, plants: np.ndarray, eta: np.ndarray, opt: np.ndarray,
                          dists: np.ndarray, thresholds: np.ndarray, mean: bool, known: np.ndarray,
                          lift: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """closed_loop_cost of every row of X in each of S scenarios (plants (S, PLANT_SIZE), dists
    (S, 6): dist_start then dist_mag), one lane per row in the scenario that known leaves to simulate (one a call), stepped together on
    this thread, and exact racing (issue 26) against a threshold per row.

    Every RACE_EVERY samples (and when a lane diverges) a row's lower bound of its aggregate
    cost is formed: each scenario's cost so far, sqrt(sum of squares / samples) + lambda IACS /
    T, or the exact cost of a lane that ended, then their worst (or, with ``mean``, their mean,
    summed in scenario order as the exact aggregate is). A row whose bound is above its
    threshold has lost: all its lanes leave, as a diverged lane does. Each of these terms only
    grows with time in floating point too, so the bound never exceeds the exact aggregate.

    ``known`` (rows, S): a row's cost in a scenario already simulated (a finite value: that pair
    gets no lane, and the bound reads the value), NaN for the pairs to simulate. The bound
    counts a pair neither known nor simulated yet as 0. ``lift`` (3, rows): what the row's cost is
    at least, given its aggregate a: max(a, lift[0]) + (lift[2] if a > lift[1] else 0), a
    non-decreasing function of a, so it bounds the cost too (the step check's half-step pass:
    lift[0] the full step's cost, and once a exceeds it by more than the tolerance the penalty
    is certain); 0, inf, 0 for none.

    Returns (costs (rows, S), raced (rows,), bounds (rows,), steps (rows, S)): a finished lane's
    cost bit for bit closed_loop_cost's; a raced row's bound (above its threshold, at most its
    exact aggregate); the samples each lane simulated (the work). An infinite threshold never
    races. The lanes are padded to a multiple of LANE_MULTIPLE with copies of the first, and the
    loops run over the live lanes rounded up to that multiple: padding and lanes that left
    (swapped behind the live ones) are computed along and never read."""
    rows = X.shape[0]
    n_scen = plants.shape[0]
    pairs = rows * n_scen
    flat_known = known.reshape(pairs)
    n_lanes = 0  # pairs to simulate
    for p in range(pairs):
        n_lanes += np.isnan(flat_known[p])
    lanes = _padded(max(n_lanes, 1))
    q = opt[OPT_LYAP_Q]
    coef = np.empty((COEF_FUZZY_SIZE, lanes))
    lp = np.empty((plants.shape[1], lanes))
    ld = np.empty((6, lanes))
    pair = np.empty(lanes, dtype=np.int64)  # (row, scenario) of each lane, row * n_scen + scenario
    out = np.zeros(pairs + 1)  # by pair (the last: the padding lanes')
    steps = np.zeros(pairs + 1, dtype=np.int64)  # by pair
    ended = np.zeros(pairs + 1, dtype=np.bool_)  # by pair: known, or the lane left diverged (its cost exact)
    j = 0
    for p in range(pairs):
        if np.isnan(flat_known[p]):
            pair[j] = p
            j += 1
        else:
            out[p] = flat_known[p]
            ended[p] = True
    first = pair[0] if n_lanes > 0 else 0
    for j in range(n_lanes):  # the plant loops read lane 0's plant and disturbances for every lane
        if pair[j] % n_scen != first % n_scen:
            raise ValueError("fuzzy_costs_scenarios simulates one scenario a call: known must leave NaN in one "
                             "column only")
    for j in range(n_lanes, lanes):  # padding: copies of the first lane, their pair the spare one
        pair[j] = pairs
    for j in range(lanes):
        src = pair[j] if j < n_lanes else first
        c = pack_fuzzy_coef(X[src // n_scen], q)
        for r in range(COEF_FUZZY_SIZE):
            coef[r, j] = c[r]
        for r in range(plants.shape[1]):
            lp[r, j] = plants[src % n_scen, r]
        for r in range(6):
            ld[r, j] = dists[src % n_scen, r]
    state = np.zeros((6, N_STATE_FUZZY, lanes))  # y, k1..k4, ytmp
    signals = np.zeros((2, N_LSIG, lanes))  # sig, scratch
    work = np.zeros((N_WORK, lanes))  # phi (with its max and sum), sums
    bad = np.zeros(lanes, dtype=np.bool_)
    rates = np.zeros((3, lanes))  # the rate filters' states (rate_estimate), from rest
    forces = np.zeros((2, lanes))  # the rotors' lagged forces (motor_time_constant), from rest
    raced = np.zeros(rows, dtype=np.bool_)
    bounds = np.zeros(rows)
    if n_lanes > 0:
        _lanes_loop(rows, n_scen, n_lanes, coef, lp, eta, opt, ld, state, signals, work, bad, pair, out, steps,
                    ended, rates, forces, thresholds, raced, bounds, mean, lift)
    return out[:pairs].copy().reshape(rows, n_scen), raced, bounds, steps[:pairs].copy().reshape(rows, n_scen)


@njit(cache=True, error_model="numpy")
def _lanes_loop(rows: int, n_scen: int, n_lanes: int, coef: np.ndarray, lp: np.ndarray, eta: np.ndarray, opt: np.ndarray,
                ld: np.ndarray, state: np.ndarray, signals: np.ndarray, work: np.ndarray, bad: np.ndarray,
                pair: np.ndarray, out: np.ndarray, steps: np.ndarray, ended: np.ndarray, rates: np.ndarray,
                forces: np.ndarray, limits: np.ndarray, raced: np.ndarray, bounds: np.ndarray, mean: bool,
                lift: np.ndarray) -> None:
    """fuzzy_costs_scenarios's loop, on borrowed views of the arrays it allocated (see borrowed:
    here the dozens of row views a step takes would each cost an atomic reference count)."""
    coef, lp, eta, opt, ld = borrowed(coef), borrowed(lp), borrowed(eta), borrowed(opt), borrowed(ld)
    state, signals, work, bad, pair = borrowed(state), borrowed(signals), borrowed(work), borrowed(bad), borrowed(pair)
    out, steps, ended, rates, forces = borrowed(out), borrowed(steps), borrowed(ended), borrowed(rates), borrowed(forces)
    limits, raced, bounds, lift = borrowed(limits), borrowed(raced), borrowed(bounds), borrowed(lift)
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
    n = n_lanes  # live lanes: 0..n-1
    sensing = sampled and reads_measured(opt)
    lagged = sampled and opt[OPT_MOTOR_LAG] > 0.5
    racing = False
    for i in range(rows):
        racing = racing or limits[i] < np.inf
    partial = np.zeros(rows * n_scen)  # by pair: the race check's cost so far of each lane (0: not begun)
    running = np.zeros(rows, dtype=np.bool_)  # by row: a lane of it still runs
    for k in range(n_steps + 1):
        width = _padded(n)  # lanes computed: the live ones and up to LANE_MULTIPLE - 1 more
        t = k * dt
        sum_sq, iacs = sums[0], sums[1]
        e_eps, e_theta, e_psi = sig[L_E_EPS], sig[L_E_THETA], sig[L_E_PSI]
        if sensing:  # the controller reads the measured state (ytmp: unused by the sampled loop)
            _measure_lanes(width, y, ytmp, rates, opt, k)
            _rhs_lanes(width, t, ytmp, coef, lp, eta, opt, ld, k1, sig, phi)
            for j in range(width):  # the cost's errors on the true angles (loop.true_errors)
                e_eps[j] = e_eps[j] - (ytmp[Y_EPS, j] - y[Y_EPS, j])
                e_theta[j] = e_theta[j] - (ytmp[Y_THETA, j] - y[Y_THETA, j])
                e_psi[j] = e_psi[j] - (ytmp[Y_PSI, j] - y[Y_PSI, j])
        else:
            _rhs_lanes(width, t, y, coef, lp, eta, opt, ld, k1, sig, phi)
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
                    _plant_rk4_lagged_lanes(width, y, forces, t + m * h, h, sig[L_U1A], sig[L_U2A], lp, opt, ld)
                else:
                    _plant_rk4_lanes(width, y, t + m * h, h, sig[L_U1A], sig[L_U2A], lp, opt, ld)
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
            _rhs_lanes(width, t + h, ytmp, coef, lp, eta, opt, ld, k2, scratch_sig, phi)
            _stage(width, ytmp, y, h, k2)
            _rhs_lanes(width, t + h, ytmp, coef, lp, eta, opt, ld, k3, scratch_sig, phi)
            _stage(width, ytmp, y, dt, k3)
            _rhs_lanes(width, t + dt, ytmp, coef, lp, eta, opt, ld, k4, scratch_sig, phi)
            for r in range(N_STATE_FUZZY):  # lanes innermost: contiguous, vectorized
                for j in range(width):
                    y[r, j] += dt / 6.0 * (k1[r, j] + 2.0 * k2[r, j] + 2.0 * k3[r, j] + k4[r, j])
            _limits_lanes(width, y, opt)
        diverged = _any_diverged(n, y, limit, bad)
        if diverged:
            j = 0
            while j < n:
                if bad[j]:
                    t_end = (k + 1) * dt
                    cost = DIVERGED_COST * (2.0 - t_end / t_final)
                    out[pair[j]] = cost + weight * sums[1, j] / t_final if weight > 0.0 else cost
                    steps[pair[j]] = k + 1
                    ended[pair[j]] = True
                    n -= 1
                    if j != n:
                        _drop_lane(j, n, y, coef, sums, rates, forces, pair, lp, ld)
                        bad[j] = bad[n]
                    continue
                j += 1
            if n == 0:
                break
        if racing and (diverged or (k + 1) % RACE_EVERY == 0):
            for i in range(rows):
                running[i] = False
            for j in range(n):  # each live lane's cost so far, a lower bound of its cost
                b = math.sqrt(sums[0, j] / (n_steps + 1))
                if weight > 0.0:
                    b += weight * sums[1, j] / t_final
                partial[pair[j]] = b
                running[pair[j] // n_scen] = True
            for i in range(rows):  # each running row's bound, from its scenarios' in scenario order
                if not running[i] or not limits[i] < np.inf:
                    continue
                bound = 0.0
                for sc in range(n_scen):
                    p = i * n_scen + sc
                    v = out[p] if ended[p] else partial[p]
                    if mean:
                        bound = v if sc == 0 else bound + v
                    else:
                        bound = v if sc == 0 else max(bound, v)
                if mean:
                    bound = bound / n_scen
                lifted = max(bound, lift[0, i])
                if bound > lift[1, i]:
                    lifted += lift[2, i]
                bound = lifted
                if bound > limits[i]:  # lost: its cost is at least the bound
                    raced[i] = True
                    bounds[i] = bound
            j = 0
            while j < n:
                if raced[pair[j] // n_scen]:
                    steps[pair[j]] = k + 1
                    n -= 1
                    if j != n:
                        _drop_lane(j, n, y, coef, sums, rates, forces, pair, lp, ld)
                    continue
                j += 1
            if n == 0:
                break
    for j in range(n):
        rmse = math.sqrt(sums[0, j] / (n_steps + 1))
        out[pair[j]] = rmse + weight * sums[1, j] / t_final if weight > 0.0 else rmse
        steps[pair[j]] = n_steps + 1


@njit(cache=True, error_model="numpy", inline="always")
def _drop_lane(j: int, last: int, y: np.ndarray, coef: np.ndarray, sums: np.ndarray, rates: np.ndarray,
               forces: np.ndarray, pair: np.ndarray, lp: np.ndarray, ld: np.ndarray) -> None:
    """Lane j leaves: the last live lane takes its place (its states, coefficients, sums, plant,
    disturbances, pair)."""
    _swap_columns(y, j, last)
    _swap_columns(coef, j, last)
    _swap_columns(sums, j, last)
    _swap_columns(rates, j, last)
    _swap_columns(forces, j, last)
    _swap_columns(lp, j, last)
    _swap_columns(ld, j, last)
    moved = pair[j]
    pair[j] = pair[last]
    pair[last] = moved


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
    """(costs, raced) of one scenario: population_costs_scenarios with S = 1, a raced row's cost
    its bound."""
    costs, raced, bounds, _ = population_costs_scenarios(
        X, plant.reshape(1, -1), eta, opt, np.concatenate((dist_start, dist_mag)).reshape(1, -1), threads, thresholds)
    return np.where(raced, bounds, costs[:, 0]), raced


def population_costs_scenarios(X: np.ndarray, plants: np.ndarray, eta: np.ndarray, opt: np.ndarray,
                               dists: np.ndarray, threads: int, thresholds: np.ndarray | None,
                               mean: bool = False, known: np.ndarray | None = None,
                               lift: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """closed_loop_cost of every row of X in each scenario (plants (S, 6), dists (S, 6): dist_start
    then dist_mag), bit for bit, spread over ``threads`` threads (the caller passes
    numba.get_num_threads()): (costs (n, S), raced (n,), bounds (n,), steps (n, S)) as
    fuzzy_costs_scenarios returns them. The fuzzy controller's continuous RK4 and sampled loops
    run in blocks of lanes of one scenario each (_scenario_blocks: its plant and disturbances then
    read once per step), spread over the threads; anything else, and a block smaller than
    MIN_BLOCK_ROWS, row by row.

    Python threads, not a numba parfor: the lane and scalar kernels release the GIL (nogil), so
    the blocks run side by side all the same, and the warm-up has no parallel function to
    compile (a parfor here cost 13 s of the one-time compile, and it needed both the scalar and
    the lane trees compiled first, so it could not be compiled beside them).

    ``thresholds`` (n,) or None: a block may stop a row once its worst (``mean``: mean) cost over
    the scenarios is known to exceed its threshold (fuzzy_costs_scenarios), the scenarios this
    call simulates in other blocks counted 0. ``known`` (n, S) or None: costs already simulated
    (NaN: to simulate), and ``lift`` (3, n) or None, as there. Rows computed one at a time are
    exact, and count every sample as simulated."""
    X = np.ascontiguousarray(X, dtype=np.float64)
    if X.shape[0] == 0:
        empty = np.zeros((0, plants.shape[0]))
        return empty, np.zeros(0, dtype=bool), np.zeros(0), empty.astype(np.int64)
    plants = np.ascontiguousarray(plants, dtype=np.float64)
    dists = np.ascontiguousarray(dists, dtype=np.float64)
    n, n_scen = X.shape[0], plants.shape[0]
    costs = np.empty((n, n_scen))
    raced = np.zeros(n, dtype=bool)
    bounds = np.zeros(n)
    known = np.full((n, n_scen), np.nan) if known is None else np.ascontiguousarray(known, dtype=np.float64)
    todo = np.isnan(known)
    if lift is None:
        lift = np.vstack([np.zeros(n), np.full(n, np.inf), np.zeros(n)])
    lift = np.ascontiguousarray(lift, dtype=np.float64)
    steps = np.where(todo, int(opt[OPT_N_STEPS]) + 1, 0).astype(np.int64)
    limits = np.full(n, np.inf) if thresholds is None else np.ascontiguousarray(thresholds, dtype=np.float64)
    jobs = _scenario_blocks(todo, threads)
    results: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None] = [None] * len(jobs)
    starts = [dists[sc, :3].copy() for sc in range(n_scen)]
    mags = [dists[sc, 3:].copy() for sc in range(n_scen)]

    def run(lo: int, hi: int) -> None:
        for k in range(lo, hi):
            sc, rows = jobs[k]
            if not lanes_apply(opt, rows.size):
                results[k] = (np.array([closed_loop_cost(X[i], plants[sc], eta, opt, starts[sc], mags[sc])
                                        for i in rows]), np.zeros(rows.size, dtype=bool), np.zeros(rows.size), None)
            elif thresholds is None and n_scen == 1:  # the exact batch's entry point (heli_core.warmup compiles it)
                results[k] = (fuzzy_costs_lanes(X[rows], plants[0], eta, opt, starts[0], mags[0]),
                              np.zeros(rows.size, dtype=bool), np.zeros(rows.size), None)
            else:  # this scenario's lanes only: the others this call does count 0, known ones as known
                block = np.where(np.isnan(known[rows]), 0.0, known[rows])
                block[:, sc] = np.nan
                out, lost, bound, done = fuzzy_costs_scenarios(X[rows], plants, eta, opt, dists, limits[rows].copy(),
                                                               mean, block, lift[:, rows].copy())
                results[k] = (out[:, sc].copy(), lost, bound, done[:, sc].copy())

    _spread(run, [(k, k + 1) for k in range(len(jobs))], threads)
    for (sc, rows), (out, lost, bound, done) in zip(jobs, results):
        costs[rows, sc] = out
        bounds[rows] = np.where(lost, np.maximum(bounds[rows], bound), bounds[rows])
        raced[rows] |= lost
        if done is not None:
            steps[rows, sc] = done
    return costs, raced, bounds, steps


def _scenario_blocks(todo: np.ndarray, threads: int) -> list[tuple[int, np.ndarray]]:
    """The batch's blocks: (scenario, rows) with one scenario each (the lanes of a block share a
    plant and disturbances, so the plant loops read them once: _plant_rk4_lagged_lanes), at most
    MAX_LANES rows, and the largest split in two while there are fewer blocks than threads and it
    has 2 MIN_BLOCK_ROWS rows or more."""
    blocks: list[tuple[int, np.ndarray]] = []
    for sc in range(todo.shape[1]):
        rows = np.flatnonzero(todo[:, sc])
        parts = (rows.size + MAX_LANES - 1) // MAX_LANES
        blocks += [(sc, rows[c * rows.size // parts:(c + 1) * rows.size // parts]) for c in range(parts)]
    while len(blocks) < threads:
        largest = max(range(len(blocks)), key=lambda k: blocks[k][1].size, default=None)
        if largest is None or blocks[largest][1].size < 2 * MIN_BLOCK_ROWS:
            break
        sc, rows = blocks.pop(largest)
        half = rows.size // 2
        blocks[largest:largest] = [(sc, rows[:half]), (sc, rows[half:])]
    return blocks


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

"""A prototype, not used by heli_core: the fuzzy closed loop of a population stepped lane by
lane (one lane per candidate, every quantity an array over the lanes, loops LLVM vectorizes),
for bench/bench_kernel_lanes.py. Same model and cost as heli_core.kernel.closed_loop_cost
(continuous RK4 or sampled; fuzzy controller only); a candidate that diverges leaves the lanes
at once (its column swapped with the last live one), as the scalar loop stops.

LANE_EXP selects the firing strengths' exponential: "libm" (math.exp: the costs are bit-for-bit
the scalar kernel's, and the loop does not vectorize) or "polynomial" (firing_lanes._exp:
arithmetic only, so the firing vectorizes; below one ulp of libm's exp)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from heli_core.kernel import (C_CDE, C_CE, C_GAMMA_EP, C_GAMMA_T, C_P12, C_P22, COS_FLOOR, DIVERGED_COST,
                              FIRING_CUTOFF, INPUT_CLAMP, N_RULES, N_STATE_FUZZY, OPT_DIST_ANGLE,
                              OPT_DIVERGENCE_ANGLE, OPT_DT, OPT_EFFORT_WEIGHT, OPT_F_MAX, OPT_F_MIN,
                              OPT_FILTER_BW, OPT_K_ROLE, OPT_LYAP_Q, OPT_N_STEPS, OPT_PITCH_LIMIT,
                              OPT_PITCH_RATE_FILTERED, OPT_ROTOR_LIMITS_ON, OPT_SAMPLED, OPT_SUBSTEPS,
                              WEIGHT_LIMIT, Y_CTRL, Y_DEPS, Y_DPSI, Y_DTHETA, Y_EPS, Y_FILTER, Y_PSI,
                              Y_THETA, _plant_rk4_step, apply_limits, pack_fuzzy_coef, reference,
                              step_disturbances, COEF_FUZZY_SIZE)

from firing_lanes import _exp

LANE_EXP = "polynomial"

# per-lane signal rows
L_E_EPS, L_E_THETA, L_E_PSI, L_V1, L_V2, L_U2, L_U1A, L_U2A, L_X1, L_X2, L_S, L_COS, L_SGN, L_EPSM, L_THM, L_PSIM, \
    L_DE_EPS, L_DE_PSI, L_DE_THETA = range(19)
N_LSIG = 19


lane_exp = _exp


@njit(cache=False, error_model="numpy", inline="always")
def _axis_lanes(n, coef, sig, gamma_off, w_off, y, dy, phi, zmax, total, k_role, eta, out_row, k_row):
    """One adaptive fuzzy controller for every lane: inputs sig[L_X1], sig[L_X2] (scaled),
    errors for the robust term in sig[L_S] (s = p12 e + p22 de, precomputed); output into sig[out_row]."""
    x1 = sig[L_X1]
    x2 = sig[L_X2]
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
            if LANE_EXP == "libm":
                e = math.exp(gap) if fires else 0.0
            else:
                e = lane_exp(gap if fires else FIRING_CUTOFF)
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
    kk = coef[k_row]
    if k_role == 1:
        for j in range(n):
            out[j] *= kk[j]
    elif k_role == 2:
        for j in range(n):
            out[j] -= kk[j] * s[j]


@njit(cache=False, error_model="numpy", inline="always")
def _inputs_lanes(n, e, de, k, p12, p22, k_role, x1, x2, s):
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


@njit(cache=False, error_model="numpy", inline="always")
def _rhs_lanes(n, t, y, coef, plant, eta, opt, dist_start, dist_mag, dy, sig, phi, zmax, total):
    r_eps, dr_eps, r_psi, dr_psi = reference(t, opt)
    d_roll, d_pitch, d_yaw = step_disturbances(t, dist_start, dist_mag)
    if opt[OPT_DIST_ANGLE] > 0.5:
        a_roll, a_pitch, a_yaw = d_roll, d_pitch, d_yaw
        d_roll = 0.0
        d_pitch = 0.0
        d_yaw = 0.0
    else:
        a_roll, a_pitch, a_yaw = 0.0, 0.0, 0.0
    k_role = int(opt[OPT_K_ROLE])
    eps, deps, theta, dtheta, psi, dpsi = y[Y_EPS], y[Y_DEPS], y[Y_THETA], y[Y_DTHETA], y[Y_PSI], y[Y_DPSI]
    e_eps, de_eps, e_psi, de_psi = sig[L_E_EPS], sig[L_DE_EPS], sig[L_E_PSI], sig[L_DE_PSI]
    x1, x2, s = sig[L_X1], sig[L_X2], sig[L_S]
    k_eps, k_psi, k_theta, p12, p22 = coef[0], coef[1], coef[2], coef[C_P12], coef[C_P22]
    for j in range(n):
        em = eps[j] + a_roll if a_roll != 0.0 else eps[j]
        e_eps[j] = em - r_eps
        de_eps[j] = deps[j] - dr_eps
        pm = psi[j] + a_yaw if a_yaw != 0.0 else psi[j]
        e_psi[j] = pm - r_psi
        de_psi[j] = dpsi[j] - dr_psi
        sig[L_EPSM][j] = em
    # roll
    _inputs_lanes(n, e_eps, de_eps, k_eps, p12, p22, k_role, x1, x2, s)
    _axis_lanes(n, coef, sig, C_GAMMA_EP, Y_CTRL, y, dy, phi, zmax, total, k_role, eta[0], L_V1, 0)
    # yaw
    _inputs_lanes(n, e_psi, de_psi, k_psi, p12, p22, k_role, x1, x2, s)
    _axis_lanes(n, coef, sig, C_GAMMA_EP, Y_CTRL + N_RULES, y, dy, phi, zmax, total, k_role, eta[1], L_V2, 1)
    # pitch reference, eq. 9 (trig: a scalar loop)
    v1, v2 = sig[L_V1], sig[L_V2]
    lim = opt[OPT_PITCH_LIMIT]
    filtered = opt[OPT_PITCH_RATE_FILTERED] > 0.5
    bw = opt[OPT_FILTER_BW]
    e_theta, de_theta, cos_l, sgn_l = sig[L_E_THETA], sig[L_DE_THETA], sig[L_COS], sig[L_SGN]
    for j in range(n):
        cos_eps = max(math.cos(sig[L_EPSM][j]), COS_FLOOR)
        sgn = 1.0 if v1[j] >= 0.0 else -1.0
        theta_d = math.atan2(sgn * v2[j], cos_eps * abs(v1[j]))
        if theta_d > lim:
            theta_d = lim
        elif theta_d < -lim:
            theta_d = -lim
        if filtered:
            dtheta_d = bw * (theta_d - y[Y_FILTER][j])
        else:
            dtheta_d = 0.0
        dy[Y_FILTER][j] = dtheta_d
        thm = theta[j] + a_pitch if a_pitch != 0.0 else theta[j]
        e_theta[j] = thm - theta_d
        de_theta[j] = dtheta[j] - dtheta_d
        cos_l[j] = cos_eps
        sgn_l[j] = sgn
    _inputs_lanes(n, e_theta, de_theta, k_theta, p12, p22, k_role, x1, x2, s)
    _axis_lanes(n, coef, sig, C_GAMMA_T, Y_CTRL + 2 * N_RULES, y, dy, phi, zmax, total, k_role, eta[2], L_U2, 2)
    u2l, u1a, u2a = sig[L_U2], sig[L_U1A], sig[L_U2A]
    clip = opt[OPT_ROTOR_LIMITS_ON] > 0.5
    fmin = opt[OPT_F_MIN]
    fmax = opt[OPT_F_MAX]
    for j in range(n):
        u1 = sgn_l[j] * math.sqrt(v1[j] * v1[j] + (v2[j] / cos_l[j]) ** 2)
        u2 = u2l[j]
        if clip:
            ff = min(max(0.5 * (u1 + u2), fmin), fmax)
            fb = min(max(0.5 * (u1 - u2), fmin), fmax)
            u1a[j] = ff + fb
            u2a[j] = ff - fb
        else:
            u1a[j] = u1
            u2a[j] = u2
    if opt[OPT_SAMPLED] < 0.5:
        dd_e, dd_t, dd_p = dy[Y_DEPS], dy[Y_DTHETA], dy[Y_DPSI]
        for j in range(n):
            c_eps = math.cos(eps[j])
            dd_e[j] = (plant[0] * c_eps + plant[1] * math.cos(theta[j]) * u1a[j] + d_roll) / plant[3]
            dd_t[j] = (plant[2] * u2a[j] + d_pitch) / plant[4]
            dd_p[j] = (plant[1] * c_eps * math.sin(theta[j]) * u1a[j] + d_yaw) / plant[5]
            dy[Y_EPS][j] = deps[j]
            dy[Y_THETA][j] = dtheta[j]
            dy[Y_PSI][j] = dpsi[j]


@njit(cache=False, error_model="numpy", inline="always")
def _limits_lanes(n, y, opt):
    """kernel.apply_limits on every live lane's column."""
    for j in range(n):
        apply_limits(y[:, j], opt)


@njit(cache=False, error_model="numpy", inline="always")
def _stage(n, yt, y, h, k):
    """An RK4 stage's state, y + h k, on the live lanes."""
    for r in range(y.shape[0]):
        for j in range(n):
            yt[r, j] = y[r, j] + h * k[r, j]


@njit(cache=False, error_model="numpy", inline="always")
def _lane_diverged(y, j, limit):
    for i in range(y.shape[0]):
        if not math.isfinite(y[i, j]):
            return True
    if abs(y[Y_EPS, j]) > limit or abs(y[Y_PSI, j]) > limit:
        return True
    for i in range(Y_CTRL, y.shape[0]):
        if abs(y[i, j]) > WEIGHT_LIMIT:
            return True
    return False


@njit(cache=False, error_model="numpy", inline="always")
def _swap(a, i, j):
    for r in range(a.shape[0]):
        tmp = a[r, i]
        a[r, i] = a[r, j]
        a[r, j] = tmp


@njit(cache=False, error_model="numpy")
def costs_lanes(X, plant, eta, opt, dist_start, dist_mag):
    """closed_loop_cost of every row of X (fuzzy), all rows stepped together."""
    L = X.shape[0]
    q = opt[OPT_LYAP_Q]
    coef = np.empty((COEF_FUZZY_SIZE, L))
    for j in range(L):
        c = pack_fuzzy_coef(X[j], q)
        for r in range(COEF_FUZZY_SIZE):
            coef[r, j] = c[r]
    ns = N_STATE_FUZZY
    y = np.zeros((ns, L))
    k1 = np.zeros((ns, L))
    k2 = np.zeros((ns, L))
    k3 = np.zeros((ns, L))
    k4 = np.zeros((ns, L))
    yt = np.zeros((ns, L))
    sig = np.zeros((N_LSIG, L))
    scr = np.zeros((N_LSIG, L))
    phi = np.zeros((N_RULES, L))
    zmax = np.zeros(L)
    total = np.zeros(L)
    acc = np.zeros((3, L))  # sum_sq, iacs, t_end
    row = np.arange(L)
    ycol = np.zeros(ns)
    out = np.empty(L)
    dt = opt[OPT_DT]
    nsteps = int(opt[OPT_N_STEPS])
    sampled = opt[OPT_SAMPLED] > 0.5
    substeps = max(1, int(opt[OPT_SUBSTEPS]))
    limit = opt[OPT_DIVERGENCE_ANGLE]
    n = L
    T = nsteps * dt
    weight = opt[OPT_EFFORT_WEIGHT]
    for k in range(nsteps + 1):
        t = k * dt
        _rhs_lanes(n, t, y, coef, plant, eta, opt, dist_start, dist_mag, k1, sig, phi, zmax, total)
        ss, ia = acc[0], acc[1]
        for j in range(n):
            ss[j] += sig[L_E_EPS][j] ** 2 + sig[L_E_THETA][j] ** 2 + sig[L_E_PSI][j] ** 2
        if k == nsteps:
            break
        for j in range(n):
            ia[j] += (abs(sig[L_V1][j]) + abs(sig[L_V2][j]) + abs(sig[L_U2][j])) * dt
        if sampled:
            h = dt / substeps
            for j in range(n):
                for r in range(6):
                    ycol[r] = y[r, j]
                for m in range(substeps):
                    _plant_rk4_step(ycol, t + m * h, h, sig[L_U1A][j], sig[L_U2A][j], plant, opt, dist_start, dist_mag)
                    apply_limits(ycol, opt)
                for r in range(6):
                    y[r, j] = ycol[r]
            for r in range(Y_FILTER, ns):
                yr, kr = y[r], k1[r]
                for j in range(n):
                    yr[j] += dt * kr[j]
        else:
            h = 0.5 * dt
            _stage(n, yt, y, h, k1)
            _rhs_lanes(n, t + h, yt, coef, plant, eta, opt, dist_start, dist_mag, k2, scr, phi, zmax, total)
            _stage(n, yt, y, h, k2)
            _rhs_lanes(n, t + h, yt, coef, plant, eta, opt, dist_start, dist_mag, k3, scr, phi, zmax, total)
            _stage(n, yt, y, dt, k3)
            _rhs_lanes(n, t + dt, yt, coef, plant, eta, opt, dist_start, dist_mag, k4, scr, phi, zmax, total)
            for r in range(ns):
                for j in range(n):
                    y[r, j] += dt / 6.0 * (k1[r, j] + 2.0 * k2[r, j] + 2.0 * k3[r, j] + k4[r, j])
            _limits_lanes(n, y, opt)
        j = 0
        while j < n:
            if _lane_diverged(y, j, limit):
                t_end = (k + 1) * dt
                out[row[j]] = DIVERGED_COST * (2.0 - t_end / T) + (weight * acc[1, j] / T if weight > 0.0 else 0.0)
                n -= 1
                if j != n:
                    _swap(y, j, n)
                    _swap(coef, j, n)
                    _swap(acc, j, n)
                    r_ = row[j]
                    row[j] = row[n]
                    row[n] = r_
                continue
            j += 1
        if n == 0:
            break
    for j in range(n):
        rmse = math.sqrt(acc[0, j] / (nsteps + 1))
        out[row[j]] = rmse + (weight * acc[1, j] / T if weight > 0.0 else 0.0)
    return out

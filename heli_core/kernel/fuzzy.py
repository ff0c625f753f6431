"""The adaptive fuzzy controller (eqs. 11-18): P from the Lyapunov equation (eq. 17), the
coefficient packing, the rules' firing strengths (eq. 14), the output (eq. 15) and the
adaptation law (eq. 16)."""

from __future__ import annotations


import numpy as np
from numba import njit

from .layouts import C_CDE, C_CE, C_GAMMA_EP, C_GAMMA_T, C_P12, C_P22, COEF_FUZZY_SIZE, N_RULES
from .mathfn import exp_call


INPUT_CLAMP = 1e300  # fuzzy inputs beyond this are the same as this (inf * 0 would be NaN)
FIRING_CUTOFF = -40.0  # log-strength gap below which a rule contributes nothing
KPD_FLOOR = 1e-3  # K_p, K_d below this are raised to it: P (eq. 17) is singular at 0


@njit(cache=True, error_model="numpy")
def lyapunov_p12_p22(kp: float, kd: float, q: float) -> tuple[float, float]:
    """p12, p22 of the solution of A^T P + P A = -q I, A = [[0, 1], [-kp, -kd]] (closed form)."""
    kp = max(kp, KPD_FLOOR)
    kd = max(kd, KPD_FLOOR)
    p12 = q / (2.0 * kp)
    p22 = (q / kp + q) / (2.0 * kd)
    return p12, p22


@njit(cache=True, error_model="numpy")
def pack_fuzzy_coef(x: np.ndarray, q: float) -> np.ndarray:
    """Kernel coefficients from the 25-parameter decision vector (see decision.py)."""
    c = np.empty(COEF_FUZZY_SIZE)
    c[0] = x[0]
    c[1] = x[1]
    c[2] = x[2]
    p12, p22 = lyapunov_p12_p22(x[3], x[4], q)
    c[C_P12] = p12
    c[C_P22] = p22
    for i in range(N_RULES):
        c[C_GAMMA_EP + i] = x[5 + i]
        c[C_GAMMA_T + i] = x[12 + i]
    # centres mirrored about zero: [-NL, -NM, -NS, 0, NS, NM, NL]
    for j in range(3):
        c[C_CE + j] = -x[19 + j]
        c[C_CE + 6 - j] = x[19 + j]
        c[C_CDE + j] = -x[22 + j]
        c[C_CDE + 6 - j] = x[22 + j]
    c[C_CE + 3] = 0.0
    c[C_CDE + 3] = 0.0
    return c


@njit(cache=True, error_model="numpy", inline="always")
def fuzzy_firing(x1: float, x2: float, coef: np.ndarray, phi: np.ndarray) -> None:
    """Normalised firing strengths (eq. 14) of the 7 diagonal rules, computed in log space.

    Rule i pairs membership i of x1 with membership i of x2 (product t-norm of Gaussians,
    sigma = 1), so its log strength is -((x1 - c_i)^2 + (x2 - d_i)^2) / 2. The term
    -(x1^2 + x2^2) / 2 is common to all rules and cancels in the normalisation, leaving
    x1 c_i + x2 d_i - (c_i^2 + d_i^2) / 2: no square of a huge input can overflow. Subtracting
    the largest before exponentiating keeps the sum >= 1, so nothing underflows to 0/0.
    """
    x1 = min(max(x1, -INPUT_CLAMP), INPUT_CLAMP)
    x2 = min(max(x2, -INPUT_CLAMP), INPUT_CLAMP)
    zmax = -np.inf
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
        # below FIRING_CUTOFF a rule's share is < 1e-17 of the strongest one's: nothing once
        # normalised in float64, so the exp is skipped.
        p = exp_call(gap) if gap > FIRING_CUTOFF else 0.0
        phi[i] = p
        total += p
    inv = 1.0 / total
    for i in range(N_RULES):
        phi[i] *= inv


@njit(cache=True, error_model="numpy", inline="always")
def fuzzy_axis(e: float, de: float, k: float, k_role: int, p12: float, p22: float, eta: float,
                gamma_off: int, y: np.ndarray, w_off: int, dy: np.ndarray, coef: np.ndarray,
                phi: np.ndarray, leakage: float) -> float:
    """One adaptive fuzzy controller: output (eq. 15) and weight derivative (eq. 16) into dy;
    with ``leakage`` sigma > 0 (sigma-modification) each weight's derivative also has -sigma W."""
    if k_role == 0:
        fuzzy_firing(k * e, k * de, coef, phi)
    else:
        fuzzy_firing(e, de, coef, phi)
    s = p12 * e + p22 * de  # B^T P E / eta_hat
    out = 0.0
    for i in range(N_RULES):
        out += phi[i] * y[w_off + i]
        dy[w_off + i] = -coef[gamma_off + i] * phi[i] * eta * s
    if leakage > 0.0:  # a branch, so sigma = 0 is eq. 16 bit for bit
        for i in range(N_RULES):
            dy[w_off + i] -= leakage * y[w_off + i]
    if k_role == 1:
        out *= k
    elif k_role == 2:
        out -= k * s
    return out

"""The firing strengths (kernel eq. 14, 7 rules) of a population lane by lane against the
scalar loop: bench/bench_kernel_variants.py's ground for a population-vectorized kernel.

Lane by lane: each quantity is an array over the candidates and every loop runs over them (a
run-time count, so LLVM's loop vectorizer takes it), with a polynomial exp made of arithmetic
only; the scalar loop is the kernel's own fuzzy_firing, one candidate at a time (libm's exp until
the kernel took its own, arithmetic-only exp_poly on 2026-12-16: the figures in docs/BENCHMARKS.md
were taken on libm's)."""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from heli_core.kernel import C_CDE, C_CE, COEF_FUZZY_SIZE, FIRING_CUTOFF as CUTOFF, N_RULES, fuzzy_firing
from heli_core.kernel.mathfn import _float_from_bits

LANES = 32


@njit(error_model="numpy", inline="always", fastmath={"contract"})
def _exp(x: float) -> float:
    kf = (x * 1.4426950408889634 + 6755399441055744.0) - 6755399441055744.0
    r = (x - kf * 0.6931471803691238) - kf * 1.9082149292705877e-10
    p = 1.0 / 6227020800.0
    for c in (1.0 / 479001600.0, 1.0 / 39916800.0, 1.0 / 3628800.0, 1.0 / 362880.0, 1.0 / 40320.0,
              1.0 / 5040.0, 1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0):
        p = p * r + c
    return p * _float_from_bits((np.int64(kf) + 1023) << 52)


@njit(error_model="numpy", fastmath={"contract"})
def firing_lanes(x1, x2, c, d, phi, zmax, total, reps):
    n = x1.shape[0]
    for _ in range(reps):
        for j in range(n):
            zmax[j] = -np.inf
            total[j] = 0.0
        for i in range(7):
            ci, di, pi = c[i], d[i], phi[i]
            for j in range(n):
                z = x1[j] * ci[j] + x2[j] * di[j] - 0.5 * (ci[j] * ci[j] + di[j] * di[j])
                pi[j] = z
                zmax[j] = z if z > zmax[j] else zmax[j]
        for i in range(7):
            pi = phi[i]
            for j in range(n):
                gap = pi[j] - zmax[j]
                p = _exp(gap if gap > CUTOFF else CUTOFF)
                p = p if gap > CUTOFF else 0.0
                pi[j] = p
                total[j] += p
        for i in range(7):
            pi = phi[i]
            for j in range(n):
                pi[j] /= total[j]
        x1[0] += 1e-12
    return phi


@njit(error_model="numpy")
def firing_scalar(x1, x2, coefs, phi, reps):
    """The kernel's own fuzzy_firing, one candidate at a time (coefs: one kernel coefficient
    vector per candidate, phi: (7, candidates))."""
    n = x1.shape[0]
    one = np.empty(N_RULES)
    for _ in range(reps):
        for j in range(n):
            fuzzy_firing(x1[j], x2[j], coefs[j], one)
            for i in range(N_RULES):
                phi[i, j] = one[i]
        x1[0] += 1e-12
    return phi


def kernel_coefs(c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(candidates, COEF_FUZZY_SIZE) kernel coefficient vectors carrying the centres c, d (7, candidates)."""
    coefs = np.zeros((c.shape[1], COEF_FUZZY_SIZE))
    coefs[:, C_CE:C_CE + N_RULES] = c.T
    coefs[:, C_CDE:C_CDE + N_RULES] = d.T
    return coefs


def compare(reps: int = 100_000) -> tuple[float, float, float]:
    """(scalar ns, lanes ns) per candidate's firing, and the largest difference of the strengths."""
    rng = np.random.default_rng(0)
    x1, x2 = rng.normal(0, 1, LANES), rng.normal(0, 1, LANES)
    c = np.sort(rng.normal(0, 2, (7, LANES)), axis=0)
    d = np.sort(rng.normal(0, 2, (7, LANES)), axis=0)
    coefs = kernel_coefs(c, d)
    a = firing_scalar(x1.copy(), x2.copy(), coefs, np.empty((7, LANES)), 1)
    b = firing_lanes(x1.copy(), x2.copy(), c, d, np.empty((7, LANES)), np.empty(LANES), np.empty(LANES), 1)
    times = []
    runs = ((firing_scalar, (coefs, np.empty((7, LANES)))),
            (firing_lanes, (c, d, np.empty((7, LANES)), np.empty(LANES), np.empty(LANES))))
    for fn, extra in runs:
        best = math.inf
        for _ in range(3):
            t0 = time.thread_time()
            fn(x1, x2, *extra, reps)
            best = min(best, time.thread_time() - t0)
        times.append(best / reps / LANES * 1e9)
    return times[0], times[1], float(np.max(np.abs(a - b)))

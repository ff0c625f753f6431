"""exp, sin, cos and atan2 in arithmetic only, shared by the scalar and the population loops."""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic


# --- exp, sin, cos and atan2 in arithmetic only ------------------------------------------
# Why our own: libm's functions are calls, and a call inside a loop over a population keeps LLVM
# from vectorizing that loop. These are branch-free (selects, no tables, no integer conversion of
# a value that may be NaN), so the population kernel (population_costs) vectorizes them, and the
# scalar closed loop calls the very same arithmetic, so a candidate's cost is bit-for-bit the same
# whichever computes it. Within 2 ulps of libm's over the ranges the closed loop uses
# (tests/core/test_kernel_math.py); the coefficients are fdlibm's (sin, cos, atan) and a Taylor
# series (exp). docs/MODEL.md, "Numerics". (Their callers in other files of the package recompile
# when they change: heli_core/kernel/cache.py keys the cache on every file of the package.)

_ROUND = 6755399441055744.0  # 1.5 * 2**52: x + _ROUND - _ROUND rounds x to an integer (|x| < 2**51)
_LN2_HI = 0.6931471803691238
_LN2_LO = 1.9082149292705877e-10
_INV_LN2 = 1.4426950408889634
EXP_MIN = -700.0  # exp_poly's argument is raised to this (2**-1010: still a normal number)
EXP_MAX = 700.0

_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e+00  # first 33 bits of pi/2: k * _PIO2_1 is exact for |k| < 2**20
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
TRIG_RANGE = 1.0e6  # [rad] beyond this sin_cos's argument reduction loses accuracy

_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11

_AT = (3.33333333333329318027e-01, -1.99999999998764832476e-01, 1.42857142725034663711e-01,
       -1.11111104054623557880e-01, 9.09088713343650656196e-02, -7.69187620504482999495e-02,
       6.66107313738753120669e-02, -5.83357013379057348645e-02, 4.97687799461593236017e-02,
       -3.65315727442169155270e-02, 1.62858201153657823623e-02)
_ATAN_HALF_HI, _ATAN_HALF_LO = 4.63647609000806093515e-01, 2.26987774529616870924e-17
_ATAN_ONE_HI, _ATAN_ONE_LO = 7.85398163397448278999e-01, 3.06161699786838301793e-17
_ATAN_3HALF_HI, _ATAN_3HALF_LO = 9.82793723247329054082e-01, 1.39033110312309984516e-17
_PIO2_HI, _PIO2_LO = 1.57079632679489655800e+00, 6.12323399573676603587e-17


@intrinsic
def _float_from_bits(typingctx, bits):
    """The float64 whose bit pattern is the int64 ``bits``."""
    if not isinstance(bits, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


@njit(cache=True, error_model="numpy", inline="always")
def exp_poly(x: float) -> float:
    """e**x for x in [EXP_MIN, EXP_MAX] (the argument is clamped there; NaN gives NaN):
    x = k ln2 + r with |r| <= ln2 / 2 (Cody-Waite), e**r by its Taylor series to r**13,
    then scaled by 2**k built from its bits."""
    x = EXP_MIN if x < EXP_MIN else x
    x = EXP_MAX if x > EXP_MAX else x
    finite = x == x
    xs = x if finite else 0.0  # the integer conversion below must never see a NaN
    k = (xs * _INV_LN2 + _ROUND) - _ROUND
    r = (xs - k * _LN2_HI) - k * _LN2_LO
    p = 1.0 / 6227020800.0
    p = p * r + 1.0 / 479001600.0
    p = p * r + 1.0 / 39916800.0
    p = p * r + 1.0 / 3628800.0
    p = p * r + 1.0 / 362880.0
    p = p * r + 1.0 / 40320.0
    p = p * r + 1.0 / 5040.0
    p = p * r + 1.0 / 720.0
    p = p * r + 1.0 / 120.0
    p = p * r + 1.0 / 24.0
    p = p * r + 1.0 / 6.0
    p = p * r + 0.5
    p = p * r + 1.0
    p = p * r + 1.0
    value = p * _float_from_bits((np.int64(k) + 1023) << 52)
    return value if finite else x


@njit(cache=True, error_model="numpy", inline="always")
def sin_cos(x: float) -> tuple[float, float]:
    """(sin x, cos x): x = k pi/2 + r with |r| <= pi/4 (pi/2 in three parts, exact for
    |x| < TRIG_RANGE), fdlibm's kernels on r, the quadrant k mod 4 chosen by selects.
    Beyond TRIG_RANGE the result is inaccurate; inf and NaN give inf or NaN."""
    k = (x * _INV_PIO2 + _ROUND) - _ROUND
    k = 0.0 if abs(k) > 2.0 ** 50 else k  # inf, or far beyond any angle the loop survives
    r = ((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3
    z = r * r
    v = z * r
    sr = _S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))
    s = r + v * (_S1 + z * sr)
    cr = z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    c = w + (((1.0 - w) - hz) + z * cr)
    quadrant = k - 4.0 * np.floor(0.25 * k)  # 0, 1, 2 or 3
    swap = (quadrant == 1.0) | (quadrant == 3.0)
    sin_x = c if swap else s
    cos_x = s if swap else c
    sin_x = -sin_x if quadrant >= 2.0 else sin_x
    cos_x = -cos_x if (quadrant == 1.0) | (quadrant == 2.0) else cos_x
    return sin_x, cos_x


@njit(cache=True, error_model="numpy", inline="always")
def cos_poly(x: float) -> float:
    """cos x (see sin_cos)."""
    return sin_cos(x)[1]


@njit(cache=True, error_model="numpy", inline="always")
def atan2_right(y: float, x: float) -> float:
    """atan2(y, x) for x >= 0 (the right half-plane: the pitch reference's only case), in
    [-pi/2, pi/2]; atan2(+-0, 0) = +-0. fdlibm's atan on |y| / x, its five ranges picked by
    selects so that only one division is done."""
    a = abs(y) / x if y != 0.0 else 0.0
    # the reduced argument t = (a - c) / (1 + c a), or -1 / a beyond 39/16, and atan(c)
    big = a >= 2.4375
    mid_hi = a >= 1.1875
    mid = a >= 0.6875
    low = a >= 0.4375
    num = -1.0 if big else (a - 1.5 if mid_hi else (a - 1.0 if mid else (a - 0.5 if low else a)))
    den = a if big else (1.0 + 1.5 * a if mid_hi else (1.0 + a if mid else (1.0 + 0.5 * a if low else 1.0)))
    hi = _PIO2_HI if big else (_ATAN_3HALF_HI if mid_hi else (_ATAN_ONE_HI if mid else (_ATAN_HALF_HI if low else 0.0)))
    lo = _PIO2_LO if big else (_ATAN_3HALF_LO if mid_hi else (_ATAN_ONE_LO if mid else (_ATAN_HALF_LO if low else 0.0)))
    t = num / den
    z = t * t
    w = z * z
    s1 = z * (_AT[0] + w * (_AT[2] + w * (_AT[4] + w * (_AT[6] + w * (_AT[8] + w * _AT[10])))))
    s2 = w * (_AT[1] + w * (_AT[3] + w * (_AT[5] + w * (_AT[7] + w * _AT[9]))))
    angle = hi - ((t * (s1 + s2) - lo) - t)
    angle = angle if y != 0.0 else 0.0
    return math.copysign(angle, y)


# Called, not inlined, by the scalar kernel: the same arithmetic, compiled once
# each instead of at every call site of the inlined closed loop (which took the kernel's cold
# compile from about 35 s to about 120 s for a 1.1x faster single simulation).


@njit(cache=True, error_model="numpy")
def exp_call(x: float) -> float:
    """exp_poly, as a function call."""
    return exp_poly(x)


@njit(cache=True, error_model="numpy")
def sin_cos_call(x: float) -> tuple[float, float]:
    """sin_cos, as a function call."""
    return sin_cos(x)


@njit(cache=True, error_model="numpy")
def cos_call(x: float) -> float:
    """cos_poly, as a function call."""
    return cos_poly(x)


@njit(cache=True, error_model="numpy")
def atan2_right_call(y: float, x: float) -> float:
    """atan2_right, as a function call."""
    return atan2_right(y, x)

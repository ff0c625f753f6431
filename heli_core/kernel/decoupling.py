"""The decoupling (eqs. 4-9, eq. 6-7 corrected): the fuzzy roll and yaw outputs are the virtual
inputs v1 = cos(theta) u1, v2 = cos(eps) sin(theta) u1 (eqs. 4-5); the pitch reference that
realises them (eq. 9, on the cos(theta) > 0 branch, limited to +-pitch_limit) and the total
thrust u1 (corrected eq. 6-7: u1^2 = v1^2 + v2^2 / cos^2(eps), sign(u1) = sign(v1)).

The scalar loop and the population use these same functions; the population's copy of eq. 9
inlines atan2 (pitch_reference_inline) so that its loop over the lanes vectorizes, the scalar
loop calls it (see mathfn's *_call): the same arithmetic either way.
"""

from __future__ import annotations

import math

from numba import njit

from .mathfn import atan2_right, atan2_right_call

COS_FLOOR = 1e-3  # cos(eps) in the decoupling never below this (|eps| < 90 deg branch)


@njit(cache=True, error_model="numpy", inline="always")
def floored_cos(cos_eps: float) -> float:
    """cos(eps) as the decoupling divides by it: never below COS_FLOOR."""
    return max(cos_eps, COS_FLOOR)


@njit(cache=True, error_model="numpy", inline="always")
def thrust_sign(v1: float) -> float:
    """sign(u1) = sign(v1) (eq. 9's branch keeps cos(theta) > 0); +1 at v1 = 0."""
    return 1.0 if v1 >= 0.0 else -1.0


@njit(cache=True, error_model="numpy", inline="always")
def limited_pitch(theta_d: float, limit: float) -> float:
    """theta_d limited to +-limit [rad] (a NaN passes through, and the run diverges)."""
    if theta_d > limit:
        return limit
    if theta_d < -limit:
        return -limit
    return theta_d


@njit(cache=True, error_model="numpy", inline="always")
def pitch_reference(v1: float, v2: float, cos_eps: float, sgn: float, limit: float) -> float:
    """Eq. 9: theta_d = atan2(sign(v1) v2, cos(eps) |v1|), limited (scalar loop: atan2 called)."""
    return limited_pitch(atan2_right_call(sgn * v2, cos_eps * abs(v1)), limit)


@njit(cache=True, error_model="numpy", inline="always")
def pitch_reference_inline(v1: float, v2: float, cos_eps: float, sgn: float, limit: float) -> float:
    """pitch_reference with atan2 inlined (the population's loop over the lanes vectorizes)."""
    return limited_pitch(atan2_right(sgn * v2, cos_eps * abs(v1)), limit)


@njit(cache=True, error_model="numpy", inline="always")
def total_thrust(v1: float, v2: float, cos_eps: float, sgn: float) -> float:
    """Corrected eq. 6-7: u1 = sign(v1) sqrt(v1^2 + (v2 / cos(eps))^2) [N]."""
    return sgn * math.sqrt(v1 * v1 + (v2 / cos_eps) ** 2)

"""The closed loop compiled with numba: plant eq. 1, decoupling eqs. 4-9 (corrected 6-7),
adaptive fuzzy controllers eqs. 11-18, or the PID baseline, with RMSE (eq. 19) and IACS
(eq. 21) accumulated on the fly.

Everything here works on packed float64 arrays so that one compiled function serves the
recorded run and the cost-only run (run_closed_loop, closed_loop_cost), and a second one, the
same operations lane by lane, a whole population (population_costs), both on the same
arithmetic-only exp, sin, cos and atan2 (exp_poly, sin_cos, atan2_right). ``simulate.py`` does
the packing and is the public entry point; nothing outside heli_core should call this module
directly.

Layouts (indices are part of this module's contract with simulate.py and reference.py):

plant  : [g (M_h L_a - M_w L_w), L_a, L_h, J_eps, J_theta, J_psi]
eta    : controller's estimate [eta_eps, eta_psi, eta_theta] (eq. 18, nominal plant)
opt    : see the OPT_* constants
coef   : fuzzy: [K_eps, K_psi, K_theta, p12, p22, gamma_ep(7), gamma_t(7), c_e(7), c_de(7)]
         pid  : [kp, ki, kd] for roll, yaw, pitch
state  : [eps, deps, theta, dtheta, psi, dpsi, z] + W_eps(7) W_psi(7) W_theta(7) (fuzzy)
                                                  + I_eps, I_psi, I_theta       (pid)
         z is the filter state that differentiates theta_d.
signals: see the SIG_* constants.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, prange, types
from numba.core import cgutils
from numba.extending import intrinsic


# --- option vector -----------------------------------------------------------------------
OPT_DT = 0
OPT_N_STEPS = 1
OPT_REF_SHIFT = 2
OPT_REF_RATE = 3
OPT_PITCH_LIMIT = 4  # [rad]
OPT_ROLL_LIMIT_ON = 5
OPT_ROLL_LOW = 6  # [rad]
OPT_ROLL_HIGH = 7  # [rad]
OPT_K_ROLE = 8  # 0 input scaling, 1 output gain, 2 robust term
OPT_PITCH_RATE_FILTERED = 9  # 1 filtered derivative of theta_d, 0 neglected
OPT_FILTER_BW = 10  # [rad/s]
OPT_LYAP_Q = 11
OPT_RK4 = 12  # 1 RK4, 0 explicit Euler
OPT_DIVERGENCE_ANGLE = 13  # [rad]
OPT_DIST_ANGLE = 14  # 1 disturbances add to measured angles, 0 they are torques
OPT_CONTROLLER = 15  # 0 fuzzy, 1 pid
OPT_ROTOR_LIMITS_ON = 16  # 1 clip each rotor's thrust to [OPT_F_MIN, OPT_F_MAX]
OPT_F_MIN = 17  # [N]
OPT_F_MAX = 18  # [N]
OPT_SAMPLED = 19  # 1 sampled controller (zero-order hold every OPT_DT), 0 continuous
OPT_SUBSTEPS = 20  # plant RK4 steps per sample (sampled only)
OPT_REF_AMP_ROLL = 21  # [rad]
OPT_REF_AMP_YAW = 22  # [rad]
OPT_EFFORT_WEIGHT = 23  # lambda of the cost RMSE + lambda IACS / T (closed_loop_cost only)
OPT_SIZE = 24

CONTROLLER_FUZZY = 0
CONTROLLER_PID = 1

# --- coefficient layout (fuzzy) ------------------------------------------------------------
N_RULES = 7
C_K = 0
C_P12 = 3
C_P22 = 4
C_GAMMA_EP = 5
C_GAMMA_T = C_GAMMA_EP + N_RULES
C_CE = C_GAMMA_T + N_RULES
C_CDE = C_CE + N_RULES
COEF_FUZZY_SIZE = C_CDE + N_RULES
COEF_PID_SIZE = 9

INPUT_CLAMP = 1e300  # fuzzy inputs beyond this are the same as this (inf * 0 would be NaN)
FIRING_CUTOFF = -40.0  # log-strength gap below which a rule contributes nothing
KPD_FLOOR = 1e-3  # K_p, K_d below this are raised to it: P (eq. 17) is singular at 0
COS_FLOOR = 1e-3  # cos(eps) in the decoupling never below this (|eps| < 90 deg branch)
WEIGHT_LIMIT = 1e9  # an adaptive weight beyond this counts as divergence
DIVERGED_COST = 100.0  # cost of a diverged run: DIVERGED_COST * (2 - t_fail / T)

# --- state layout -------------------------------------------------------------------------
Y_EPS, Y_DEPS, Y_THETA, Y_DTHETA, Y_PSI, Y_DPSI, Y_FILTER = range(7)
Y_CTRL = 7
N_STATE_FUZZY = Y_CTRL + 3 * N_RULES
N_STATE_PID = Y_CTRL + 3

# --- signal layout ------------------------------------------------------------------------
SIGNAL_NAMES = (
    "t", "eps", "theta", "psi", "eps_d", "theta_d", "psi_d",
    "e_eps", "e_theta", "e_psi", "v1", "v2", "u1", "u2", "de_eps", "de_theta", "de_psi",
    "F_f_demand", "F_b_demand", "F_f", "F_b", "u1_applied", "u2_applied",
)
N_SIG = len(SIGNAL_NAMES)
(SIG_T, SIG_EPS, SIG_THETA, SIG_PSI, SIG_EPS_D, SIG_THETA_D, SIG_PSI_D, SIG_E_EPS, SIG_E_THETA,
 SIG_E_PSI, SIG_V1, SIG_V2, SIG_U1, SIG_U2, SIG_DE_EPS, SIG_DE_THETA, SIG_DE_PSI,
 SIG_FF_DEMAND, SIG_FB_DEMAND, SIG_FF, SIG_FB, SIG_U1_APPLIED, SIG_U2_APPLIED) = range(N_SIG)

# --- result layout (run_closed_loop) -------------------------------------------------------
(RES_COST, RES_IACS, RES_SAMPLES, RES_DIVERGED, RES_T_END, RES_ROWS, RES_SAT_FRONT, RES_SAT_BACK,
 RES_PEAK_FRONT, RES_PEAK_BACK) = range(10)
RES_SIZE = 10


@intrinsic
def _borrowed(typingctx, arr):
    """A view of ``arr`` that does not own it (no NRT meminfo): only for arrays whose owner
    outlives the view (the arguments of the function that makes it).

    Why: numba gives every array argument of an inlined helper its own reference, an atomic
    increment and decrement per array per call. In the closed loop (a right-hand side of
    eight arrays, four times per RK4 step) that was 30 % of a step (perf: NRT_incref and
    NRT_decref). On a view without meminfo both are a null test LLVM folds away. The
    arithmetic is untouched: results stay bit-for-bit those of the owning arrays."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, signature, args):
        view = context.make_array(signature.args[0])(context, builder, value=args[0])
        view.meminfo = cgutils.get_null_value(view.meminfo.type)
        return view._getvalue()

    return arr(arr), codegen


# --- exp, sin, cos and atan2 in arithmetic only ------------------------------------------
# Why our own: libm's functions are calls, and a call inside a loop over a population keeps LLVM
# from vectorizing that loop. These are branch-free (selects, no tables, no integer conversion of
# a value that may be NaN), so the population kernel (population_costs) vectorizes them, and the
# scalar closed loop calls the very same arithmetic, so a candidate's cost is bit-for-bit the same
# whichever computes it. Within 2 ulps of libm's over the ranges the closed loop uses
# (tests/core/test_kernel_math.py); the coefficients are fdlibm's (sin, cos, atan) and a Taylor
# series (exp). docs/MODEL.md, "Numerics". They live in this file, not a module of their own,
# because numba's disk cache is keyed on a function's own file (docs/MODEL.md, "one kernel file").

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
def _fuzzy_axis(e: float, de: float, k: float, k_role: int, p12: float, p22: float, eta: float,
                gamma_off: int, y: np.ndarray, w_off: int, dy: np.ndarray, coef: np.ndarray,
                phi: np.ndarray) -> float:
    """One adaptive fuzzy controller: output (eq. 15) and weight derivative (eq. 16) into dy."""
    if k_role == 0:
        fuzzy_firing(k * e, k * de, coef, phi)
    else:
        fuzzy_firing(e, de, coef, phi)
    s = p12 * e + p22 * de  # B^T P E / eta_hat
    out = 0.0
    for i in range(N_RULES):
        out += phi[i] * y[w_off + i]
        dy[w_off + i] = -coef[gamma_off + i] * phi[i] * eta * s
    if k_role == 1:
        out *= k
    elif k_role == 2:
        out -= k * s
    return out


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
    """Eq. 1 from cos(eps), sin(theta), cos(theta) (plant_accelerations, _accelerations_inline)."""
    dd_eps = (plant[0] * cos_eps + plant[1] * cos_theta * u1 + torque_roll) / plant[3]
    dd_theta = (plant[2] * u2 + torque_pitch) / plant[4]
    dd_psi = (plant[1] * cos_eps * sin_theta * u1 + torque_yaw) / plant[5]
    return dd_eps, dd_theta, dd_psi


@njit(cache=True, error_model="numpy", inline="always")
def reference(t: float, opt: np.ndarray) -> tuple[float, float, float, float]:
    """Eq. 20 and its derivative at t: roll reference and rate, yaw reference and rate [rad, rad/s]."""
    rate = opt[OPT_REF_RATE]
    s_ref = 1.0 / (1.0 + math.exp(-rate * (t + opt[OPT_REF_SHIFT])))
    ds_ref = rate * s_ref * (1.0 - s_ref)
    return (opt[OPT_REF_AMP_ROLL] * s_ref, opt[OPT_REF_AMP_ROLL] * ds_ref,
            opt[OPT_REF_AMP_YAW] * s_ref, opt[OPT_REF_AMP_YAW] * ds_ref)


@njit(cache=True, error_model="numpy", inline="always")
def step_disturbances(t: float, dist_start: np.ndarray, dist_mag: np.ndarray) -> tuple[float, float, float]:
    """The scenario's step disturbances (roll, pitch, yaw) acting at time t, whichever channel."""
    return (dist_mag[0] if t >= dist_start[0] else 0.0, dist_mag[1] if t >= dist_start[1] else 0.0,
            dist_mag[2] if t >= dist_start[2] else 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def closed_loop_rhs(t: float, y: np.ndarray, coef: np.ndarray, plant: np.ndarray, eta: np.ndarray,
                    opt: np.ndarray, dist_start: np.ndarray, dist_mag: np.ndarray, dy: np.ndarray,
                    sig: np.ndarray, phi: np.ndarray) -> None:
    """State derivative dy and the signals sig at (t, y)."""
    r_eps, dr_eps, r_psi, dr_psi = reference(t, opt)
    eps = y[Y_EPS]
    theta = y[Y_THETA]
    psi = y[Y_PSI]
    d_roll, d_pitch, d_yaw = step_disturbances(t, dist_start, dist_mag)
    if opt[OPT_DIST_ANGLE] > 0.5:
        eps_m = eps + d_roll
        theta_m = theta + d_pitch
        psi_m = psi + d_yaw
        d_roll = 0.0
        d_pitch = 0.0
        d_yaw = 0.0
    else:
        eps_m = eps
        theta_m = theta
        psi_m = psi

    # errors eq. 10
    e_eps = eps_m - r_eps
    de_eps = y[Y_DEPS] - dr_eps
    e_psi = psi_m - r_psi
    de_psi = y[Y_DPSI] - dr_psi

    fuzzy = opt[OPT_CONTROLLER] < 0.5
    k_role = int(opt[OPT_K_ROLE])
    if fuzzy:
        p12 = coef[C_P12]
        p22 = coef[C_P22]
        v1 = _fuzzy_axis(e_eps, de_eps, coef[0], k_role, p12, p22, eta[0], C_GAMMA_EP,
                         y, Y_CTRL, dy, coef, phi)
        v2 = _fuzzy_axis(e_psi, de_psi, coef[1], k_role, p12, p22, eta[1], C_GAMMA_EP,
                         y, Y_CTRL + N_RULES, dy, coef, phi)
    else:
        v1 = -(coef[0] * e_eps + coef[1] * y[Y_CTRL] + coef[2] * de_eps)
        v2 = -(coef[3] * e_psi + coef[4] * y[Y_CTRL + 1] + coef[5] * de_psi)
        dy[Y_CTRL] = e_eps
        dy[Y_CTRL + 1] = e_psi

    # pitch reference eq. 9 on the cos(theta) > 0 branch, limited to +-pitch_limit
    cos_eps = max(cos_call(eps_m), COS_FLOOR)
    sgn = 1.0 if v1 >= 0.0 else -1.0
    lim = opt[OPT_PITCH_LIMIT]
    theta_d = atan2_right_call(sgn * v2, cos_eps * abs(v1))
    if theta_d > lim:
        theta_d = lim
    elif theta_d < -lim:
        theta_d = -lim
    if opt[OPT_PITCH_RATE_FILTERED] > 0.5:
        dtheta_d = opt[OPT_FILTER_BW] * (theta_d - y[Y_FILTER])
    else:
        dtheta_d = 0.0
    dy[Y_FILTER] = dtheta_d

    e_theta = theta_m - theta_d
    de_theta = y[Y_DTHETA] - dtheta_d
    if fuzzy:
        u2 = _fuzzy_axis(e_theta, de_theta, coef[2], k_role, coef[C_P12], coef[C_P22], eta[2],
                         C_GAMMA_T, y, Y_CTRL + 2 * N_RULES, dy, coef, phi)
    else:
        u2 = -(coef[6] * e_theta + coef[7] * y[Y_CTRL + 2] + coef[8] * de_theta)
        dy[Y_CTRL + 2] = e_theta

    # corrected eq. 6-7: u1^2 = v1^2 + v2^2 / cos^2(eps), sign(u1) = sign(v1)
    u1 = sgn * math.sqrt(v1 * v1 + (v2 / cos_eps) ** 2)

    # actuators: each rotor's thrust clipped to its range, u1, u2 recomputed from the clipped forces
    f_front = 0.5 * (u1 + u2)
    f_back = 0.5 * (u1 - u2)
    sig[SIG_FF_DEMAND] = f_front
    sig[SIG_FB_DEMAND] = f_back
    if opt[OPT_ROTOR_LIMITS_ON] > 0.5:
        f_front = min(max(f_front, opt[OPT_F_MIN]), opt[OPT_F_MAX])
        f_back = min(max(f_back, opt[OPT_F_MIN]), opt[OPT_F_MAX])
        u1_applied = f_front + f_back
        u2_applied = f_front - f_back
    else:
        u1_applied = u1
        u2_applied = u2
    sig[SIG_FF] = f_front
    sig[SIG_FB] = f_back
    sig[SIG_U1_APPLIED] = u1_applied
    sig[SIG_U2_APPLIED] = u2_applied

    if opt[OPT_SAMPLED] < 0.5:  # a sampled loop integrates the plant on its own (_plant_rk4_step)
        dd_eps, dd_theta, dd_psi = plant_accelerations(eps, theta, u1_applied, u2_applied, plant,
                                                       d_roll, d_pitch, d_yaw)
        dy[Y_EPS] = y[Y_DEPS]
        dy[Y_DEPS] = dd_eps
        dy[Y_THETA] = y[Y_DTHETA]
        dy[Y_DTHETA] = dd_theta
        dy[Y_PSI] = y[Y_DPSI]
        dy[Y_DPSI] = dd_psi

    sig[SIG_T] = t
    sig[SIG_EPS] = eps
    sig[SIG_THETA] = theta
    sig[SIG_PSI] = psi
    sig[SIG_EPS_D] = r_eps
    sig[SIG_THETA_D] = theta_d
    sig[SIG_PSI_D] = r_psi
    sig[SIG_E_EPS] = e_eps
    sig[SIG_E_THETA] = e_theta
    sig[SIG_E_PSI] = e_psi
    sig[SIG_V1] = v1
    sig[SIG_V2] = v2
    sig[SIG_U1] = u1
    sig[SIG_U2] = u2
    sig[SIG_DE_EPS] = de_eps
    sig[SIG_DE_THETA] = de_theta
    sig[SIG_DE_PSI] = de_psi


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
def _diverged(y: np.ndarray, opt: np.ndarray) -> bool:
    limit = opt[OPT_DIVERGENCE_ANGLE]
    for i in range(y.shape[0]):
        if not math.isfinite(y[i]):
            return True
    if abs(y[Y_EPS]) > limit or abs(y[Y_PSI]) > limit:
        return True
    for i in range(Y_CTRL, y.shape[0]):
        if abs(y[i]) > WEIGHT_LIMIT:
            return True
    return False


@njit(cache=True, error_model="numpy", inline="always")
def _torques(t: float, opt: np.ndarray, dist_start: np.ndarray, dist_mag: np.ndarray) -> tuple[float, float, float]:
    """[N m] the step disturbances acting as torques at time t (none on the angle channel)."""
    if opt[OPT_DIST_ANGLE] > 0.5:
        return 0.0, 0.0, 0.0
    return step_disturbances(t, dist_start, dist_mag)


@njit(cache=True, error_model="numpy", inline="always")
def _plant_rk4_step(y: np.ndarray, t: float, h: float, u1: float, u2: float, plant: np.ndarray,
                    opt: np.ndarray, dist_start: np.ndarray, dist_mag: np.ndarray) -> None:
    """One classical RK4 step of eq. 1 alone, inputs u1, u2 [N] held (the sampled loop's plant
    between samples). The disturbance torques are those at the step's midpoint, constant over
    the step, so a step that starts on a step boundary (the scenarios' steps start on sample
    instants) is exact."""
    tr, tp, ty = _torques(t + 0.5 * h, opt, dist_start, dist_mag)
    (y[Y_EPS], y[Y_DEPS], y[Y_THETA], y[Y_DTHETA], y[Y_PSI], y[Y_DPSI]) = _plant_rk4_call(
        y[Y_EPS], y[Y_DEPS], y[Y_THETA], y[Y_DTHETA], y[Y_PSI], y[Y_DPSI], h, u1, u2, plant, tr, tp, ty)


@njit(cache=True, error_model="numpy")
def _plant_rk4_call(e0: float, de0: float, th0: float, dth0: float, p0: float, dp0: float, h: float, u1: float,
                    u2: float, plant: np.ndarray, tr: float, tp: float,
                    ty: float) -> tuple[float, float, float, float, float, float]:
    """_plant_rk4 as a function call, for the scalar loop (see exp_call)."""
    return _plant_rk4(e0, de0, th0, dth0, p0, dp0, h, u1, u2, plant, tr, tp, ty)


@njit(cache=True, error_model="numpy", inline="always")
def _plant_rk4(e0: float, de0: float, th0: float, dth0: float, p0: float, dp0: float, h: float, u1: float,
               u2: float, plant: np.ndarray, tr: float, tp: float, ty: float) -> tuple[float, float, float, float, float, float]:
    """The RK4 step of _plant_rk4_step on scalars (the plant's six states stay in registers),
    for the scalar loop and, lane by lane, the population's (_plant_rk4_lanes)."""
    hh = 0.5 * h
    a1e, a1t, a1p = _accelerations_inline(e0, th0, u1, u2, plant, tr, tp, ty)
    e2, th2, de2, dth2, dp2 = e0 + hh * de0, th0 + hh * dth0, de0 + hh * a1e, dth0 + hh * a1t, dp0 + hh * a1p
    a2e, a2t, a2p = _accelerations_inline(e2, th2, u1, u2, plant, tr, tp, ty)
    e3, th3, de3, dth3, dp3 = e0 + hh * de2, th0 + hh * dth2, de0 + hh * a2e, dth0 + hh * a2t, dp0 + hh * a2p
    a3e, a3t, a3p = _accelerations_inline(e3, th3, u1, u2, plant, tr, tp, ty)
    e4, th4, de4, dth4, dp4 = e0 + h * de3, th0 + h * dth3, de0 + h * a3e, dth0 + h * a3t, dp0 + h * a3p
    a4e, a4t, a4p = _accelerations_inline(e4, th4, u1, u2, plant, tr, tp, ty)
    w = h / 6.0
    return (e0 + w * (de0 + 2.0 * de2 + 2.0 * de3 + de4), de0 + w * (a1e + 2.0 * a2e + 2.0 * a3e + a4e),
            th0 + w * (dth0 + 2.0 * dth2 + 2.0 * dth3 + dth4), dth0 + w * (a1t + 2.0 * a2t + 2.0 * a3t + a4t),
            p0 + w * (dp0 + 2.0 * dp2 + 2.0 * dp3 + dp4), dp0 + w * (a1p + 2.0 * a2p + 2.0 * a3p + a4p))


@njit(cache=True, error_model="numpy", inline="always")
def _accelerations_inline(eps: float, theta: float, u1: float, u2: float, plant: np.ndarray, torque_roll: float,
                          torque_pitch: float, torque_yaw: float) -> tuple[float, float, float]:
    """plant_accelerations with the functions inlined (the same arithmetic): for the plant RK4,
    which each loop holds once, unlike the right-hand side the continuous loop inlines four times."""
    sin_theta, cos_theta = sin_cos(theta)
    return _accelerations(cos_poly(eps), sin_theta, cos_theta, u1, u2, plant, torque_roll, torque_pitch, torque_yaw)


@njit(cache=True, error_model="numpy", inline="always")
def _record_row(out: np.ndarray, row: int, sig: np.ndarray, y: np.ndarray, n_state: int) -> None:
    for j in range(N_SIG):
        out[row, j] = sig[j]
    for j in range(Y_CTRL, n_state):
        out[row, N_SIG + j - Y_CTRL] = y[j]


@njit(cache=True, error_model="numpy")
def run_closed_loop(coef: np.ndarray, plant: np.ndarray, eta: np.ndarray, opt: np.ndarray,
                    dist_start: np.ndarray, dist_mag: np.ndarray, record: bool,
                    out: np.ndarray, record_stride: int = 1) -> np.ndarray:
    """Run the closed loop from rest; return the RES_* vector (cost, IACS, samples, diverged,
    t_end, rows, saturated fraction of each rotor, peak demanded thrust of each rotor).

    The loop is sampled at t_k = k OPT_DT, k = 0..OPT_N_STEPS; RMSE, IACS and the actuator
    figures use every sample. With ``record`` the signals and controller states of every
    ``record_stride``-th sample (and of the last one) go into ``out`` (at least
    n_steps // record_stride + 2 rows of N_SIG + n_state - Y_CTRL); otherwise ``out`` is not
    touched. A diverged run stops at once; its cost slot holds the penalty.

    Continuous controller (OPT_SAMPLED = 0): controller and plant are one ODE, integrated by
    RK4 (or Euler) with step OPT_DT. Sampled controller: at each t_k the controller computes
    u1, u2 from the measured state, they are held (zero-order hold) while the plant alone is
    integrated by OPT_SUBSTEPS RK4 steps to t_k+1, and the controller's own states (filter,
    adaptive weights or PID integrals) take one forward-Euler step of OPT_DT.
    """
    n_state = N_STATE_FUZZY if opt[OPT_CONTROLLER] < 0.5 else N_STATE_PID
    state = np.zeros((6, n_state))  # y, k1..k4, ytmp
    signals = np.zeros((2, N_SIG))  # sig, scratch
    phi = np.zeros(N_RULES)
    return _integrate(coef, plant, eta, opt, dist_start, dist_mag, record, out, record_stride, state, signals, phi)


@njit(cache=True, error_model="numpy")
def _integrate(coef: np.ndarray, plant: np.ndarray, eta: np.ndarray, opt: np.ndarray,
               dist_start: np.ndarray, dist_mag: np.ndarray, record: bool, out: np.ndarray,
               record_stride: int, state: np.ndarray, signals: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """run_closed_loop's loop, on borrowed views of its arguments (see _borrowed) and of the
    scratch arrays it allocated (state: y, k1..k4, ytmp; signals: sig, scratch; phi)."""
    coef, plant, eta, opt = _borrowed(coef), _borrowed(plant), _borrowed(eta), _borrowed(opt)
    dist_start, dist_mag, out = _borrowed(dist_start), _borrowed(dist_mag), _borrowed(out)
    state, signals, phi = _borrowed(state), _borrowed(signals), _borrowed(phi)
    y, k1, k2, k3, k4, ytmp = state[0], state[1], state[2], state[3], state[4], state[5]
    sig, scratch = signals[0], signals[1]
    dt = opt[OPT_DT]
    n = int(opt[OPT_N_STEPS])
    n_state = y.shape[0]
    sampled = opt[OPT_SAMPLED] > 0.5
    rk4 = opt[OPT_RK4] > 0.5
    substeps = max(1, int(opt[OPT_SUBSTEPS]))
    sum_sq = 0.0
    iacs = 0.0
    samples = 0
    held = 0
    sat_front = 0
    sat_back = 0
    peak_front = 0.0
    peak_back = 0.0
    diverged = False
    t_end = n * dt
    rows = 0
    for k in range(n + 1):
        t = k * dt
        # k1 holds the derivative at (t_k, y_k); for the sampled loop only its controller part
        # is used, and sig holds the signals the controller outputs at t_k
        closed_loop_rhs(t, y, coef, plant, eta, opt, dist_start, dist_mag, k1, sig, phi)
        sum_sq += sig[SIG_E_EPS] ** 2 + sig[SIG_E_THETA] ** 2 + sig[SIG_E_PSI] ** 2
        samples += 1
        if record and (k % record_stride == 0 or k == n):
            _record_row(out, rows, sig, y, n_state)
            rows += 1
        if k == n:
            break
        iacs += (abs(sig[SIG_V1]) + abs(sig[SIG_V2]) + abs(sig[SIG_U2])) * dt
        held += 1  # samples whose inputs were applied (the last one, at T, is not)
        if sig[SIG_FF] != sig[SIG_FF_DEMAND]:
            sat_front += 1
        if sig[SIG_FB] != sig[SIG_FB_DEMAND]:
            sat_back += 1
        peak_front = max(peak_front, abs(sig[SIG_FF_DEMAND]))
        peak_back = max(peak_back, abs(sig[SIG_FB_DEMAND]))
        if sampled:
            u1 = sig[SIG_U1_APPLIED]
            u2 = sig[SIG_U2_APPLIED]
            h = dt / substeps
            for m in range(substeps):
                _plant_rk4_step(y, t + m * h, h, u1, u2, plant, opt, dist_start, dist_mag)
                apply_limits(y, opt)
            for j in range(Y_FILTER, n_state):
                y[j] += dt * k1[j]
        elif rk4:
            h = 0.5 * dt
            for j in range(n_state):
                ytmp[j] = y[j] + h * k1[j]
            closed_loop_rhs(t + h, ytmp, coef, plant, eta, opt, dist_start, dist_mag, k2, scratch, phi)
            for j in range(n_state):
                ytmp[j] = y[j] + h * k2[j]
            closed_loop_rhs(t + h, ytmp, coef, plant, eta, opt, dist_start, dist_mag, k3, scratch, phi)
            for j in range(n_state):
                ytmp[j] = y[j] + dt * k3[j]
            closed_loop_rhs(t + dt, ytmp, coef, plant, eta, opt, dist_start, dist_mag, k4, scratch, phi)
            for j in range(n_state):
                y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            apply_limits(y, opt)
        else:
            for j in range(n_state):
                y[j] += dt * k1[j]
            apply_limits(y, opt)
        if _diverged(y, opt):
            diverged = True
            t_end = (k + 1) * dt
            break
    res = np.zeros(RES_SIZE)
    res[RES_ROWS] = rows
    if diverged:
        res[RES_COST] = DIVERGED_COST * (2.0 - t_end / (n * dt))
    else:
        res[RES_COST] = math.sqrt(sum_sq / samples)
    res[RES_IACS] = iacs
    res[RES_SAMPLES] = samples
    res[RES_DIVERGED] = 1.0 if diverged else 0.0
    res[RES_T_END] = t_end
    res[RES_SAT_FRONT] = sat_front / max(held, 1)
    res[RES_SAT_BACK] = sat_back / max(held, 1)
    res[RES_PEAK_FRONT] = peak_front
    res[RES_PEAK_BACK] = peak_back
    return res


@njit(cache=True, error_model="numpy")
def closed_loop_cost(x: np.ndarray, plant: np.ndarray, eta: np.ndarray, opt: np.ndarray,
                     dist_start: np.ndarray, dist_mag: np.ndarray) -> float:
    """RMSE (or the divergence penalty), plus OPT_EFFORT_WEIGHT * IACS / T when that weight is
    positive, of one parameter vector: the optimizers' cost.

    ``x`` is the 25-parameter fuzzy vector, or the 9 PID gains when opt selects the PID.
    """
    if opt[OPT_CONTROLLER] < 0.5:
        coef = pack_fuzzy_coef(x, opt[OPT_LYAP_Q])
    else:
        coef = x.copy()
    dummy = np.empty((1, 1))
    res = run_closed_loop(coef, plant, eta, opt, dist_start, dist_mag, False, dummy)
    weight = opt[OPT_EFFORT_WEIGHT]
    if weight > 0.0:  # J = RMSE + lambda IACS / T (IACS up to t_fail for a diverged run)
        return res[RES_COST] + weight * res[RES_IACS] / (opt[OPT_N_STEPS] * opt[OPT_DT])
    return res[RES_COST]


@njit(cache=True, parallel=True, error_model="numpy")
def closed_loop_cost_batch(X: np.ndarray, plant: np.ndarray, eta: np.ndarray, opt: np.ndarray,
                           dist_start: np.ndarray, dist_mag: np.ndarray) -> np.ndarray:
    """closed_loop_cost of every row of X, one row at a time, rows spread over the cores: the
    reference for population_costs, which the service and the CLI use."""
    n = X.shape[0]
    costs = np.empty(n)
    for i in prange(n):
        costs[i] = closed_loop_cost(X[i], plant, eta, opt, dist_start, dist_mag)
    return costs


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
                dy: np.ndarray, phi: np.ndarray, k_role: int, eta: float, out_row: int, k_row: int) -> None:
    """_fuzzy_axis and fuzzy_firing for every lane: inputs sig[L_X1], sig[L_X2] (scaled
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
    _axis_lanes(n, coef, sig, C_GAMMA_EP, Y_CTRL, y, dy, phi, k_role, eta[0], L_V1, 0)
    _inputs_lanes(n, e_psi, de_psi, k_psi, p12, p22, k_role, x1, x2, s)
    _axis_lanes(n, coef, sig, C_GAMMA_EP, Y_CTRL + N_RULES, y, dy, phi, k_role, eta[1], L_V2, 1)
    # pitch reference, eq. 9
    v1, v2 = sig[L_V1], sig[L_V2]
    lim = opt[OPT_PITCH_LIMIT]
    filtered = opt[OPT_PITCH_RATE_FILTERED] > 0.5
    bw = opt[OPT_FILTER_BW]
    e_theta, de_theta, cos_l, sgn_l = sig[L_E_THETA], sig[L_DE_THETA], sig[L_COS], sig[L_SGN]
    z_filter, dz_filter = y[Y_FILTER], dy[Y_FILTER]
    for j in range(n):
        cos_eps = max(cos_poly(eps_m[j]), COS_FLOOR)
        sgn = 1.0 if v1[j] >= 0.0 else -1.0
        theta_d = atan2_right(sgn * v2[j], cos_eps * abs(v1[j]))
        theta_d = lim if theta_d > lim else (-lim if theta_d < -lim else theta_d)
        dtheta_d = bw * (theta_d - z_filter[j]) if filtered else 0.0
        dz_filter[j] = dtheta_d
        thm = theta[j] + a_pitch if on_angles else theta[j]
        e_theta[j] = thm - theta_d
        de_theta[j] = dtheta[j] - dtheta_d
        cos_l[j] = cos_eps
        sgn_l[j] = sgn
    _inputs_lanes(n, e_theta, de_theta, k_theta, p12, p22, k_role, x1, x2, s)
    _axis_lanes(n, coef, sig, C_GAMMA_T, Y_CTRL + 2 * N_RULES, y, dy, phi, k_role, eta[2], L_U2, 2)
    # corrected eq. 6-7 and the rotors
    u2l, u1a, u2a = sig[L_U2], sig[L_U1A], sig[L_U2A]
    clip = opt[OPT_ROTOR_LIMITS_ON] > 0.5
    f_min = opt[OPT_F_MIN]
    f_max = opt[OPT_F_MAX]
    for j in range(n):
        u1 = sgn_l[j] * math.sqrt(v1[j] * v1[j] + (v2[j] / cos_l[j]) ** 2)
        u2 = u2l[j]
        if clip:
            f_front = min(max(0.5 * (u1 + u2), f_min), f_max)
            f_back = min(max(0.5 * (u1 - u2), f_min), f_max)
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
        dd_eps[j], dd_theta[j], dd_psi[j] = _accelerations_inline(eps[j], theta[j], u1[j], u2[j], plant,
                                                                  torque_roll, torque_pitch, torque_yaw)


@njit(cache=True, error_model="numpy", inline="always")
def _plant_rk4_lanes(n: int, y: np.ndarray, t: float, h: float, u1: np.ndarray, u2: np.ndarray,
                     plant: np.ndarray, opt: np.ndarray, dist_start: np.ndarray, dist_mag: np.ndarray) -> None:
    """_plant_rk4_step for every lane: one loop over the lanes, _plant_rk4 inside it."""
    torque_roll, torque_pitch, torque_yaw = _torques(t + 0.5 * h, opt, dist_start, dist_mag)
    eps, deps, theta, dtheta, psi, dpsi = y[Y_EPS], y[Y_DEPS], y[Y_THETA], y[Y_DTHETA], y[Y_PSI], y[Y_DPSI]
    for j in range(n):
        eps[j], deps[j], theta[j], dtheta[j], psi[j], dpsi[j] = _plant_rk4(
            eps[j], deps[j], theta[j], dtheta[j], psi[j], dpsi[j], h, u1[j], u2[j], plant,
            torque_roll, torque_pitch, torque_yaw)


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


@njit(cache=True, error_model="numpy")
def fuzzy_costs_lanes(X: np.ndarray, plant: np.ndarray, eta: np.ndarray, opt: np.ndarray,
                      dist_start: np.ndarray, dist_mag: np.ndarray) -> np.ndarray:
    """closed_loop_cost of every row of X (25-parameter fuzzy vectors; continuous RK4 or
    sampled loop), all rows stepped together on this thread.

    The lanes are padded to a multiple of LANE_MULTIPLE with copies of the first row, and the
    loops run over the live lanes rounded up to that multiple: padding and diverged lanes (swapped
    behind the live ones) are computed along and never read."""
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
    _lanes_loop(rows, coef, plant, eta, opt, dist_start, dist_mag, state, signals, work, bad, row, out)
    return out[:rows].copy()


@njit(cache=True, error_model="numpy")
def _lanes_loop(rows: int, coef: np.ndarray, plant: np.ndarray, eta: np.ndarray, opt: np.ndarray,
                dist_start: np.ndarray, dist_mag: np.ndarray, state: np.ndarray, signals: np.ndarray,
                work: np.ndarray, bad: np.ndarray, row: np.ndarray, out: np.ndarray) -> None:
    """fuzzy_costs_lanes's loop, on borrowed views of the arrays it allocated (see _borrowed:
    here the dozens of row views a step takes would each cost an atomic reference count)."""
    coef, plant, eta, opt = _borrowed(coef), _borrowed(plant), _borrowed(eta), _borrowed(opt)
    dist_start, dist_mag, state, signals = _borrowed(dist_start), _borrowed(dist_mag), _borrowed(state), _borrowed(signals)
    work, bad, row, out = _borrowed(work), _borrowed(bad), _borrowed(row), _borrowed(out)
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
    for k in range(n_steps + 1):
        width = _padded(n)  # lanes computed: the live ones and up to LANE_MULTIPLE - 1 more
        t = k * dt
        _rhs_lanes(width, t, y, coef, plant, eta, opt, dist_start, dist_mag, k1, sig, phi)
        sum_sq, iacs = sums[0], sums[1]
        e_eps, e_theta, e_psi = sig[L_E_EPS], sig[L_E_THETA], sig[L_E_PSI]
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
                _plant_rk4_lanes(width, y, t + m * h, h, sig[L_U1A], sig[L_U2A], plant, opt, dist_start, dist_mag)
                _limits_lanes(width, y, opt)
            for j in range(width):
                for r in range(Y_FILTER, N_STATE_FUZZY):
                    y[r, j] += dt * k1[r, j]
        else:
            h = 0.5 * dt
            _stage(width, ytmp, y, h, k1)
            _rhs_lanes(width, t + h, ytmp, coef, plant, eta, opt, dist_start, dist_mag, k2, scratch_sig, phi)
            _stage(width, ytmp, y, h, k2)
            _rhs_lanes(width, t + h, ytmp, coef, plant, eta, opt, dist_start, dist_mag, k3, scratch_sig, phi)
            _stage(width, ytmp, y, dt, k3)
            _rhs_lanes(width, t + dt, ytmp, coef, plant, eta, opt, dist_start, dist_mag, k4, scratch_sig, phi)
            for j in range(width):
                for r in range(N_STATE_FUZZY):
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
                        _swap_columns(y, j, n)
                        _swap_columns(coef, j, n)
                        _swap_columns(sums, j, n)
                        bad[j] = bad[n]
                        moved = row[j]
                        row[j] = row[n]
                        row[n] = moved
                    continue
                j += 1
            if n == 0:
                break
    for j in range(n):
        rmse = math.sqrt(sums[0, j] / (n_steps + 1))
        out[row[j]] = rmse + weight * sums[1, j] / t_final if weight > 0.0 else rmse


@njit(cache=True, error_model="numpy", inline="always")
def _padded(n: int) -> int:
    """n rounded up to a multiple of LANE_MULTIPLE."""
    return (n + LANE_MULTIPLE - 1) // LANE_MULTIPLE * LANE_MULTIPLE


@njit(cache=True, error_model="numpy", inline="always")
def _stage(n: int, ytmp: np.ndarray, y: np.ndarray, h: float, k: np.ndarray) -> None:
    """An RK4 stage's state, y + h k, for every lane."""
    for j in range(n):
        for r in range(N_STATE_FUZZY):
            ytmp[r, j] = y[r, j] + h * k[r, j]


@njit(cache=True, error_model="numpy", inline="always")
def lanes_apply(opt: np.ndarray, rows: int = MIN_BLOCK_ROWS) -> bool:
    """Whether population_costs steps a population of ``rows`` lane by lane for these options."""
    return opt[OPT_CONTROLLER] < 0.5 and (opt[OPT_SAMPLED] > 0.5 or opt[OPT_RK4] > 0.5) and rows >= MIN_BLOCK_ROWS


@njit(cache=True, parallel=True, error_model="numpy")
def population_costs(X: np.ndarray, plant: np.ndarray, eta: np.ndarray, opt: np.ndarray,
                     dist_start: np.ndarray, dist_mag: np.ndarray, threads: int) -> np.ndarray:
    """closed_loop_cost of every row of X, bit-for-bit, spread over numba's threads: the fuzzy
    controller's continuous RK4 and sampled loops in blocks of lanes (one block per thread,
    ``threads`` = numba.get_num_threads(), MIN_BLOCK_ROWS to MAX_LANES candidates a block),
    anything else, and a population too small for a block, row by row. (The thread count is an
    argument: read inside, it keeps numba from caching.)"""
    n = X.shape[0]
    costs = np.empty(n)
    if not lanes_apply(opt, n):
        for i in prange(n):
            costs[i] = closed_loop_cost(X[i], plant, eta, opt, dist_start, dist_mag)
        return costs
    blocks = max(min(max(threads, 1), n // MIN_BLOCK_ROWS), (n + MAX_LANES - 1) // MAX_LANES)
    for b in prange(blocks):
        lo = b * n // blocks
        hi = (b + 1) * n // blocks
        costs[lo:hi] = fuzzy_costs_lanes(X[lo:hi], plant, eta, opt, dist_start, dist_mag)
    return costs

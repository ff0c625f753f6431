"""The closed loop compiled with numba: plant eq. 1, decoupling eqs. 4-9 (corrected 6-7),
adaptive fuzzy controllers eqs. 11-18, or the PID baseline, with RMSE (eq. 19) and IACS
(eq. 21) accumulated on the fly.

Everything here works on packed float64 arrays so that one compiled function serves the
recorded run, the cost-only run and the parallel batch. ``simulate.py`` does the packing and
is the public entry point; nothing outside heli_core should call this module directly.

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
        p = math.exp(gap) if gap > FIRING_CUTOFF else 0.0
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
    cos_eps = math.cos(eps)
    dd_eps = (plant[0] * cos_eps + plant[1] * math.cos(theta) * u1 + torque_roll) / plant[3]
    dd_theta = (plant[2] * u2 + torque_pitch) / plant[4]
    dd_psi = (plant[1] * cos_eps * math.sin(theta) * u1 + torque_yaw) / plant[5]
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
    cos_eps = max(math.cos(eps_m), COS_FLOOR)
    sgn = 1.0 if v1 >= 0.0 else -1.0
    lim = opt[OPT_PITCH_LIMIT]
    theta_d = math.atan2(sgn * v2, cos_eps * abs(v1))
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
    between samples). Written on scalars: the plant's six states stay in registers. The
    disturbance torques are those at the step's midpoint, constant over the step, so a step
    that starts on a step boundary (the scenarios' steps start on sample instants) is exact."""
    e0, de0, th0, dth0, p0, dp0 = y[Y_EPS], y[Y_DEPS], y[Y_THETA], y[Y_DTHETA], y[Y_PSI], y[Y_DPSI]
    hh = 0.5 * h
    tr, tp, ty = _torques(t + hh, opt, dist_start, dist_mag)
    a1e, a1t, a1p = plant_accelerations(e0, th0, u1, u2, plant, tr, tp, ty)
    e2, th2, de2, dth2, dp2 = e0 + hh * de0, th0 + hh * dth0, de0 + hh * a1e, dth0 + hh * a1t, dp0 + hh * a1p
    a2e, a2t, a2p = plant_accelerations(e2, th2, u1, u2, plant, tr, tp, ty)
    e3, th3, de3, dth3, dp3 = e0 + hh * de2, th0 + hh * dth2, de0 + hh * a2e, dth0 + hh * a2t, dp0 + hh * a2p
    a3e, a3t, a3p = plant_accelerations(e3, th3, u1, u2, plant, tr, tp, ty)
    e4, th4, de4, dth4, dp4 = e0 + h * de3, th0 + h * dth3, de0 + h * a3e, dth0 + h * a3t, dp0 + h * a3p
    a4e, a4t, a4p = plant_accelerations(e4, th4, u1, u2, plant, tr, tp, ty)
    w = h / 6.0
    y[Y_EPS] = e0 + w * (de0 + 2.0 * de2 + 2.0 * de3 + de4)
    y[Y_DEPS] = de0 + w * (a1e + 2.0 * a2e + 2.0 * a3e + a4e)
    y[Y_THETA] = th0 + w * (dth0 + 2.0 * dth2 + 2.0 * dth3 + dth4)
    y[Y_DTHETA] = dth0 + w * (a1t + 2.0 * a2t + 2.0 * a3t + a4t)
    y[Y_PSI] = p0 + w * (dp0 + 2.0 * dp2 + 2.0 * dp3 + dp4)
    y[Y_DPSI] = dp0 + w * (a1p + 2.0 * a2p + 2.0 * a3p + a4p)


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
    """closed_loop_cost of every row of X, rows spread over the cores."""
    n = X.shape[0]
    costs = np.empty(n)
    for i in prange(n):
        costs[i] = closed_loop_cost(X[i], plant, eta, opt, dist_start, dist_mag)
    return costs

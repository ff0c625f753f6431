"""The scalar closed loop: its right-hand side (references, the decoupling eqs. 4-9 with eq.
6-7 corrected, the fuzzy or PID controller, the rotor limits, the plant), the continuous and
sampled integrations, the recorded run, RMSE (eq. 19) and IACS (eq. 21) and the optimizers'
cost of one candidate (closed_loop_cost) and of a batch row by row."""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .layouts import (
    C_GAMMA_EP, C_GAMMA_T, C_P12, C_P22, N_RULES, N_SIG, N_STATE_FUZZY, N_STATE_PID, OPT_CONTROLLER,
    OPT_ALLOCATION, OPT_DIST_ANGLE, OPT_ENCODERS, OPT_NOISE, OPT_NOISE_SEED, OPT_Q_EPS, OPT_Q_PSI, OPT_Q_THETA, OPT_RATE_BW, OPT_RATE_FILTERED, OPT_DIVERGENCE_ANGLE, OPT_DT, OPT_EFFORT_WEIGHT, OPT_F_MAX, OPT_F_MIN,
    OPT_FILTER_BW, OPT_GAIN_BACK, OPT_GAIN_FRONT, OPT_K_ROLE, OPT_LEAKAGE, OPT_LYAP_Q, OPT_MOTOR_LAG, OPT_N_STEPS, OPT_PID_ANTI_WINDUP, OPT_PID_DERIVATIVE, OPT_PITCH_LIMIT, OPT_PITCH_RATE_FILTERED,
    OPT_REVERSE_FACTOR, OPT_RK4, OPT_ROTOR_LIMITS_ON, OPT_SAMPLED, OPT_SUBSTEPS, RES_COST, RES_DIVERGED, RES_IACS,
    RES_PEAK_BACK, RES_PEAK_FRONT, RES_ROWS, RES_SAMPLES, RES_SAT_BACK, RES_SAT_FRONT, RES_SIZE,
    RES_T_END, SIG_DE_EPS, SIG_DE_PSI, SIG_DE_THETA, SIG_E_EPS, SIG_E_PSI, SIG_E_THETA, SIG_EPS,
    SIG_DEPS_MEAS, SIG_DPSI_MEAS, SIG_DTHETA_MEAS, SIG_EPS_D, SIG_EPS_MEAS, SIG_FB, SIG_FB_DEMAND, SIG_FB_ROTOR, SIG_FF, SIG_FF_DEMAND, SIG_FF_ROTOR, SIG_PSI, SIG_PSI_D, SIG_PSI_MEAS, SIG_T, SIG_THETA,
    SIG_THETA_MEAS,
    SIG_THETA_D, SIG_U1, SIG_U1_APPLIED, SIG_U2, SIG_U2_APPLIED, SIG_V1, SIG_V2, Y_CTRL, Y_DEPS, Y_DPSI,
    Y_DTHETA, Y_EPS, Y_FILTER, Y_PSI, Y_THETA,
)
from .views import borrowed
from .mathfn import cos_call
from .decoupling import floored_cos, pitch_reference, thrust_sign, total_thrust
from .pid import pid_hold_saturated, pid_output
from .fuzzy import fuzzy_axis, pack_fuzzy_coef
from .plant import (apply_limits, commanded_forces, plant_accelerations, plant_rk4_lagged_step, plant_rk4_step,
                    propeller_forces)
from .scenario import reference, step_disturbances


WEIGHT_LIMIT = 1e9  # an adaptive weight beyond this counts as divergence
DIVERGED_COST = 100.0  # cost of a diverged run: DIVERGED_COST * (2 - t_fail / T)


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
        v1 = fuzzy_axis(e_eps, de_eps, coef[0], k_role, p12, p22, eta[0], C_GAMMA_EP,
                         y, Y_CTRL, dy, coef, phi, opt[OPT_LEAKAGE])
        v2 = fuzzy_axis(e_psi, de_psi, coef[1], k_role, p12, p22, eta[1], C_GAMMA_EP,
                         y, Y_CTRL + N_RULES, dy, coef, phi, opt[OPT_LEAKAGE])
    else:
        on_measurement = opt[OPT_PID_DERIVATIVE] > 0.5  # the references' rates left out
        v1 = pid_output(coef[0], coef[1], coef[2], e_eps, y[Y_CTRL], y[Y_DEPS] if on_measurement else de_eps)
        v2 = pid_output(coef[3], coef[4], coef[5], e_psi, y[Y_CTRL + 1], y[Y_DPSI] if on_measurement else de_psi)
        dy[Y_CTRL] = e_eps
        dy[Y_CTRL + 1] = e_psi

    # pitch reference eq. 9 on the cos(theta) > 0 branch, limited to +-pitch_limit
    cos_eps = floored_cos(cos_call(eps_m))
    sgn = thrust_sign(v1)
    theta_d = pitch_reference(v1, v2, cos_eps, sgn, opt[OPT_PITCH_LIMIT])
    if opt[OPT_PITCH_RATE_FILTERED] > 0.5:
        dtheta_d = opt[OPT_FILTER_BW] * (theta_d - y[Y_FILTER])
    else:
        dtheta_d = 0.0
    dy[Y_FILTER] = dtheta_d

    e_theta = theta_m - theta_d
    de_theta = y[Y_DTHETA] - dtheta_d
    if fuzzy:
        u2 = fuzzy_axis(e_theta, de_theta, coef[2], k_role, coef[C_P12], coef[C_P22], eta[2],
                         C_GAMMA_T, y, Y_CTRL + 2 * N_RULES, dy, coef, phi, opt[OPT_LEAKAGE])
    else:
        u2 = pid_output(coef[6], coef[7], coef[8], e_theta, y[Y_CTRL + 2],
                        y[Y_DTHETA] if opt[OPT_PID_DERIVATIVE] > 0.5 else de_theta)
        dy[Y_CTRL + 2] = e_theta

    # corrected eq. 6-7: u1^2 = v1^2 + v2^2 / cos^2(eps), sign(u1) = sign(v1)
    u1 = total_thrust(v1, v2, cos_eps, sgn)

    # actuators: the rotors' commanded forces within their range (commanded_forces: per rotor or
    # collective first), the propellers' forces of those (propeller_forces: the reverse factor and
    # the gains), u1, u2 recomputed from the propellers'. A command that differs from its demand is
    # a saturation (the PID's conditional integration, the saturated fractions), a gain is not.
    f_front = 0.5 * (u1 + u2)
    f_back = 0.5 * (u1 - u2)
    sig[SIG_FF_DEMAND] = f_front
    sig[SIG_FB_DEMAND] = f_back
    if opt[OPT_ROTOR_LIMITS_ON] > 0.5:
        f_front, f_back = commanded_forces(u1, u2, opt[OPT_F_MIN], opt[OPT_F_MAX], opt[OPT_ALLOCATION] > 0.5)
        sig[SIG_FF] = f_front
        sig[SIG_FB] = f_back
        f_front, f_back = propeller_forces(f_front, f_back, opt[OPT_REVERSE_FACTOR], opt[OPT_GAIN_FRONT],
                                           opt[OPT_GAIN_BACK])
        u1_applied = f_front + f_back
        u2_applied = f_front - f_back
    else:
        sig[SIG_FF] = f_front
        sig[SIG_FB] = f_back
        u1_applied = u1
        u2_applied = u2
    saturated = sig[SIG_FF] != sig[SIG_FF_DEMAND] or sig[SIG_FB] != sig[SIG_FB_DEMAND]
    sig[SIG_FF_ROTOR] = f_front  # the propellers' forces: these, unless the sampled loop lags them
    sig[SIG_FB_ROTOR] = f_back
    sig[SIG_U1_APPLIED] = u1_applied
    sig[SIG_U2_APPLIED] = u2_applied
    if not fuzzy and opt[OPT_PID_ANTI_WINDUP] > 0.5:
        pid_hold_saturated(y, dy, opt, e_eps, e_psi, e_theta, saturated)

    if opt[OPT_SAMPLED] < 0.5:  # a sampled loop integrates the plant on its own (plant_rk4_step)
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
    sig[SIG_EPS_MEAS] = eps  # what the controller read: these y (measured ones, with sensing)
    sig[SIG_THETA_MEAS] = theta
    sig[SIG_PSI_MEAS] = psi
    sig[SIG_DEPS_MEAS] = y[Y_DEPS]
    sig[SIG_DTHETA_MEAS] = y[Y_DTHETA]
    sig[SIG_DPSI_MEAS] = y[Y_DPSI]


@njit(cache=True, error_model="numpy", inline="always")
def quantized(angle: float, quantum: float) -> float:
    """An encoder's reading: the angle rounded to the nearest count (ties upward)."""
    return math.floor(angle / quantum + 0.5) * quantum


@njit(cache=True, error_model="numpy", inline="always")
def noise_sample(seed: float, k: int, axis: int) -> float:
    """Zero-mean, unit-variance noise of sample k on one axis (0 elevation, 1 pitch, 2 travel):
    splitmix64 of (seed, k, axis) cut into four 16-bit uniforms, their sum centred and scaled
    (Irwin-Hall of order 4: within +-2 sqrt 3). Arithmetic only, so the scalar loop and every
    lane of the population kernel draw the same numbers; the same for every candidate."""
    x = np.uint64(seed) * np.uint64(4294967296) + np.uint64(k) * np.uint64(4) + np.uint64(axis)
    z = x + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    total = 0.0
    for i in range(4):
        total += (float((z >> np.uint64(16 * i)) & np.uint64(0xFFFF)) + 0.5) / 65536.0
    return (total - 2.0) * math.sqrt(3.0)


@njit(cache=True, error_model="numpy", inline="always")
def read_angles(y: np.ndarray, ym: np.ndarray, opt: np.ndarray, k: int) -> None:
    """The angles the controller reads at sample k: the true ones plus measurement_noise, then
    rounded to the encoder's counts (sensing = encoders)."""
    sigma = opt[OPT_NOISE]
    if sigma > 0.0:
        seed = opt[OPT_NOISE_SEED]
        ym[Y_EPS] = y[Y_EPS] + sigma * noise_sample(seed, k, 0)
        ym[Y_THETA] = y[Y_THETA] + sigma * noise_sample(seed, k, 1)
        ym[Y_PSI] = y[Y_PSI] + sigma * noise_sample(seed, k, 2)
    if opt[OPT_ENCODERS] > 0.5:
        ym[Y_EPS] = quantized(ym[Y_EPS], opt[OPT_Q_EPS])
        ym[Y_THETA] = quantized(ym[Y_THETA], opt[OPT_Q_THETA])
        ym[Y_PSI] = quantized(ym[Y_PSI], opt[OPT_Q_PSI])


@njit(cache=True, error_model="numpy", inline="always")
def reads_measured(opt: np.ndarray) -> bool:
    """Whether a sampled controller reads anything but the exact state (encoders, rate filters,
    measurement noise): then it runs on measure()'s state."""
    return opt[OPT_ENCODERS] > 0.5 or opt[OPT_RATE_FILTERED] > 0.5 or opt[OPT_NOISE] > 0.0


@njit(cache=True, error_model="numpy", inline="always")
def measure(y: np.ndarray, ym: np.ndarray, rates: np.ndarray, opt: np.ndarray, n_state: int, k: int) -> None:
    """The state as the sampled controller reads it at sample k (measurement_noise, sensing,
    rate_estimate): ym = y with the angles as read_angles gives them and the rates a filtered
    derivative of the measured angles, w (angle_m - x), x the filter's states in ``rates``
    (updated by update_rate_filters)."""
    for j in range(n_state):
        ym[j] = y[j]
    read_angles(y, ym, opt, k)
    if opt[OPT_RATE_FILTERED] > 0.5:
        w = opt[OPT_RATE_BW]
        ym[Y_DEPS] = w * (ym[Y_EPS] - rates[0])
        ym[Y_DTHETA] = w * (ym[Y_THETA] - rates[1])
        ym[Y_DPSI] = w * (ym[Y_PSI] - rates[2])


@njit(cache=True, error_model="numpy", inline="always")
def true_errors(sig: np.ndarray, y: np.ndarray, ym: np.ndarray) -> None:
    """The signals the cost and the record use, back on the true angles: each tracking error
    less its measurement error, the angles the plant's (the controller's reading stays in the
    *_measured signals)."""
    sig[SIG_E_EPS] = sig[SIG_E_EPS] - (ym[Y_EPS] - y[Y_EPS])
    sig[SIG_E_THETA] = sig[SIG_E_THETA] - (ym[Y_THETA] - y[Y_THETA])
    sig[SIG_E_PSI] = sig[SIG_E_PSI] - (ym[Y_PSI] - y[Y_PSI])
    sig[SIG_EPS] = y[Y_EPS]
    sig[SIG_THETA] = y[Y_THETA]
    sig[SIG_PSI] = y[Y_PSI]


@njit(cache=True, error_model="numpy", inline="always")
def update_rate_filters(rates: np.ndarray, ym: np.ndarray, opt: np.ndarray, dt: float) -> None:
    """One forward-Euler step of the rate filters, x += dt w (angle_m - x) (rate_estimate)."""
    w = opt[OPT_RATE_BW]
    rates[0] += dt * (w * (ym[Y_EPS] - rates[0]))
    rates[1] += dt * (w * (ym[Y_THETA] - rates[1]))
    rates[2] += dt * (w * (ym[Y_PSI] - rates[2]))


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
    """run_closed_loop's loop, on borrowed views of its arguments (see borrowed) and of the
    scratch arrays it allocated (state: y, k1..k4, ytmp; signals: sig, scratch; phi)."""
    coef, plant, eta, opt = borrowed(coef), borrowed(plant), borrowed(eta), borrowed(opt)
    dist_start, dist_mag, out = borrowed(dist_start), borrowed(dist_mag), borrowed(out)
    state, signals, phi = borrowed(state), borrowed(signals), borrowed(phi)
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
    sensing = sampled and reads_measured(opt)
    rates = np.zeros(3)  # the rate filters' states (from rest, as the rig's encoders are zeroed)
    lagged = sampled and opt[OPT_MOTOR_LAG] > 0.5
    forces = np.zeros(2)  # the rotors' lagged forces (motor_time_constant): from rest, 0 N
    for k in range(n + 1):
        t = k * dt
        # k1 holds the derivative at (t_k, y_k); for the sampled loop only its controller part
        # is used, and sig holds the signals the controller outputs at t_k
        if sensing:  # the controller reads the measured state (ytmp: unused by the sampled loop)
            measure(y, ytmp, rates, opt, n_state, k)
            closed_loop_rhs(t, ytmp, coef, plant, eta, opt, dist_start, dist_mag, k1, sig, phi)
            true_errors(sig, y, ytmp)
        else:
            closed_loop_rhs(t, y, coef, plant, eta, opt, dist_start, dist_mag, k1, sig, phi)
        if lagged:
            sig[SIG_FF_ROTOR] = forces[0]
            sig[SIG_FB_ROTOR] = forces[1]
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
            if lagged:  # the propellers follow the commanded forces (those u1, u2 are made of)
                c_front = 0.5 * (u1 + u2)
                c_back = 0.5 * (u1 - u2)
                for m in range(substeps):
                    plant_rk4_lagged_step(y, forces, t + m * h, h, c_front, c_back, plant, opt, dist_start, dist_mag)
                    apply_limits(y, opt)
            else:
                for m in range(substeps):
                    plant_rk4_step(y, t + m * h, h, u1, u2, plant, opt, dist_start, dist_mag)
                    apply_limits(y, opt)
            for j in range(Y_FILTER, n_state):
                y[j] += dt * k1[j]
            if sensing:
                update_rate_filters(rates, ytmp, opt, dt)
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


@njit(cache=True, error_model="numpy", nogil=True)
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
    # record and record_stride as run-time values (np.bool_, np.int64), the types simulate()'s call
    # from Python has: a literal False or 1 here is a type of its own to numba, which compiled
    # run_closed_loop and _integrate (the largest compile) a second time for it
    res = run_closed_loop(coef, plant, eta, opt, dist_start, dist_mag, np.bool_(False), dummy, np.int64(1))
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

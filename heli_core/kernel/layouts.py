"""The packed arrays the kernel works on: option, coefficient, state, signal and result
indices (the contract with heli_core.simulate and heli_core.reference).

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
OPT_ALLOCATION = 24  # 0 per rotor (each rotor clipped), 1 collective first (rotor_allocation)
OPT_REVERSE_FACTOR = 25  # a reversed rotor's share of its force (reverse_thrust_factor)
OPT_PID_DERIVATIVE = 26  # PID: 0 derivative of the error, 1 of the measurement (pid_derivative)
OPT_PID_ANTI_WINDUP = 27  # PID: 0 none, 1 conditional integration (pid_anti_windup)
OPT_ENCODERS = 28  # 1 the sampled controller reads encoder-quantized angles (sensing = encoders)
OPT_Q_EPS = 29  # [rad] one encoder count: elevation, pitch, travel
OPT_Q_THETA = 30
OPT_Q_PSI = 31
OPT_RATE_FILTERED = 32  # 1 rates from a filtered derivative of the measured angles (rate_estimate)
OPT_RATE_BW = 33  # [rad/s] that filter's bandwidth
OPT_MOTOR_LAG = 34  # 1 the rotors' forces follow their commands with a first-order lag (motor_time_constant > 0)
OPT_LAG_HALF = 35  # exp(-h / 2 tau), exp(-h / tau) for the plant step h (simulate.pack)
OPT_LAG_FULL = 36
OPT_GAIN_FRONT = 37  # the front and back propellers' force multipliers (rotor_gain_front, rotor_gain_back)
OPT_GAIN_BACK = 38
OPT_LEAKAGE = 39  # [1/s] sigma of the adaptation law's sigma-modification (adaptation_leakage)
OPT_NOISE = 40  # [rad] std of the noise on each angle the sampled controller reads (measurement_noise)
OPT_NOISE_SEED = 41  # its seed (noise_seed), a whole number stored as a float
OPT_SIZE = 42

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
    "eps_measured", "theta_measured", "psi_measured", "deps_measured", "dtheta_measured", "dpsi_measured",
    "F_f_rotor", "F_b_rotor",
)
N_SIG = len(SIGNAL_NAMES)
(SIG_T, SIG_EPS, SIG_THETA, SIG_PSI, SIG_EPS_D, SIG_THETA_D, SIG_PSI_D, SIG_E_EPS, SIG_E_THETA,
 SIG_E_PSI, SIG_V1, SIG_V2, SIG_U1, SIG_U2, SIG_DE_EPS, SIG_DE_THETA, SIG_DE_PSI,
 SIG_FF_DEMAND, SIG_FB_DEMAND, SIG_FF, SIG_FB, SIG_U1_APPLIED, SIG_U2_APPLIED,
 SIG_EPS_MEAS, SIG_THETA_MEAS, SIG_PSI_MEAS, SIG_DEPS_MEAS, SIG_DTHETA_MEAS, SIG_DPSI_MEAS,
 SIG_FF_ROTOR, SIG_FB_ROTOR) = range(N_SIG)

# --- result layout (run_closed_loop) -------------------------------------------------------
(RES_COST, RES_IACS, RES_SAMPLES, RES_DIVERGED, RES_T_END, RES_ROWS, RES_SAT_FRONT, RES_SAT_BACK,
 RES_PEAK_FRONT, RES_PEAK_BACK) = range(10)
RES_SIZE = 10

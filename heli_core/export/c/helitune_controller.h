/* HeliTune's adaptive fuzzy (or PID) controller of the 3-DOF helicopter, sampled.
 *
 * The same controller as HeliTune's simulation kernel runs when it tunes and judges it
 * (heli_core/kernel/loop.py, a sampled controller), bit for bit: the same operations in the
 * same order, and the kernel's own arithmetic-only exp, cos and atan2 instead of libm's.
 * C99, no allocation, no globals: the caller owns the state, params.h gives the constants.
 *
 * Axes and signs (the kernel's): eps the elevation (the paper's "roll") [rad], theta the pitch
 * [rad], psi the travel (the paper's "yaw") [rad], each 0 where the rig starts (encoders zeroed at
 * rest) and positive as in eq. 1 of the paper. Forces [N] are the front and back rotors' thrusts,
 * u1 = F_f + F_b, u2 = F_f - F_b; voltages [V] are the forces over the propellers' K_f.
 */
#ifndef HELITUNE_CONTROLLER_H
#define HELITUNE_CONTROLLER_H

#include <stdint.h>

#define HELITUNE_N_RULES 7
#define HELITUNE_N_COEF 40 /* fuzzy: 40 packed coefficients; PID: the first 9 */
#define HELITUNE_FUZZY 0
#define HELITUNE_PID 1

/* The constants: params.h's HELITUNE_PARAMS_INIT fills one. */
typedef struct {
    int controller;               /* HELITUNE_FUZZY or HELITUNE_PID */
    double coef[HELITUNE_N_COEF]; /* fuzzy: K_eps, K_psi, K_theta, p12, p22, Gamma_eps_psi[7], Gamma_theta[7],
                                     c_e[7], c_de[7]; PID: kp, ki, kd of eps, psi, theta */
    double eta[3];                /* eta_eps, eta_psi, eta_theta (eq. 18) */
    double sample_time;           /* [s] call helitune_step once per sample_time */
    int k_role;                   /* 0: K scales the inputs, 1: K scales the output, 2: robust term */
    int pitch_rate_filtered;      /* 1: theta_d's rate from a filtered derivative, 0: neglected */
    double pitch_filter_bandwidth;/* [rad/s] */
    double adaptation_leakage;    /* [1/s] sigma-modification of eq. 16 (0: none) */
    double pitch_limit;           /* [rad] theta_d within +-pitch_limit; the pitch stops */
    int roll_limit_on;            /* 1: the elevation stops at roll_low, roll_high */
    double roll_low, roll_high;   /* [rad] */
    int rotor_limits_on;          /* 1: each commanded force within [thrust_min, thrust_max] */
    double thrust_min, thrust_max;/* [N] */
    int collective_first;         /* 1: u1 clamped first, u2 to what keeps both forces in range */
    int pid_derivative_on_measurement; /* PID: 1 derivative of the measurement, 0 of the error */
    int pid_anti_windup;          /* PID: 1 conditional integration */
    int encoders;                 /* 1: helitune_step reads counts[], 0: angles[] */
    double count_angle[3];        /* [rad] one encoder count: elevation, pitch, travel */
    int rate_filtered;            /* 1: rates from a filtered derivative of the angles, 0: rates[] read */
    double rate_filter_bandwidth; /* [rad/s] */
    double force_per_volt;        /* [N/V] K_f */
} helitune_params;

/* What the controller carries from one sample to the next. */
typedef struct {
    helitune_params p;
    double weights[3 * HELITUNE_N_RULES]; /* the adaptive weights W_eps[7], W_psi[7], W_theta[7] */
    double integrals[3];                  /* PID: the integrals of e_eps, e_psi, e_theta */
    double pitch_filter;                  /* the filter state z of theta_d's derivative */
    double rate_filters[3];               /* the rate filters' states */
    uint64_t k;                           /* samples taken */
} helitune_state;

/* One sample's readings. */
typedef struct {
    int32_t counts[3]; /* encoders (params.encoders = 1): elevation, pitch, travel, counts from rest */
    double angles[3];  /* [rad] (params.encoders = 0): eps, theta, psi */
    double rates[3];   /* [rad/s] (params.rate_filtered = 0): deps, dtheta, dpsi */
} helitune_measurements;

/* The references at this sample (eq. 20 and its derivative). */
typedef struct {
    double eps, deps; /* [rad], [rad/s] */
    double psi, dpsi; /* [rad], [rad/s] */
} helitune_references;

/* The commands to hold until the next sample, and what they were made from. */
typedef struct {
    double v1, v2;                        /* the roll and yaw virtual inputs (eqs. 4-5) [N] */
    double u1, u2;                        /* F_f + F_b, F_f - F_b demanded [N] */
    double theta_d;                       /* the pitch reference (eq. 9) [rad] */
    double e_eps, e_theta, e_psi;         /* the errors on the readings [rad] */
    double f_front_demand, f_back_demand; /* [N] before the limits */
    double f_front, f_back;               /* [N] commanded: after the allocation and the limits */
    double volts_front, volts_back;       /* [V] the commanded forces / K_f */
    int saturated;                        /* 1: a commanded force differs from its demand */
} helitune_outputs;

/* From rest: weights, integrals and filters 0. Copies *params into the state. */
void helitune_init(helitune_state *state, const helitune_params *params);

/* One sample: the commands from the readings and references, then the controller's states one
 * forward-Euler step of sample_time on. */
void helitune_step(helitune_state *state, const helitune_measurements *measurements,
                   const helitune_references *references, helitune_outputs *out);

/* The kernel's arithmetic-only functions (exported for tests). */
double helitune_exp(double x);
double helitune_cos(double x);
double helitune_atan2_right(double y, double x);

#endif

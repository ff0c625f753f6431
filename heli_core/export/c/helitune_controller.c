/* HeliTune's sampled controller: see helitune_controller.h. Each function names the kernel
 * function it follows (heli_core/kernel/...); keep the operation order when editing, or the
 * outputs stop being the kernel's bit for bit (compile without -ffast-math and with
 * -ffp-contract=off: a fused multiply-add rounds once where the kernel rounds twice). */
#include "helitune_controller.h"

#include <math.h> /* sqrt only: IEEE 754 rounds it correctly everywhere, like + - * / */
#include <string.h>

#define N_RULES HELITUNE_N_RULES
#define C_P12 3
#define C_P22 4
#define C_GAMMA_EP 5
#define C_GAMMA_T (C_GAMMA_EP + N_RULES)
#define C_CE (C_GAMMA_T + N_RULES)
#define C_CDE (C_CE + N_RULES)

static const double INPUT_CLAMP = 1e300;
static const double FIRING_CUTOFF = -40.0;
static const double COS_FLOOR = 1e-3;

static const double ROUND_ = 6755399441055744.0; /* 1.5 * 2^52 */
static const double LN2_HI = 0.6931471803691238;
static const double LN2_LO = 1.9082149292705877e-10;
static const double INV_LN2 = 1.4426950408889634;
static const double EXP_MIN = -700.0;
static const double EXP_MAX = 700.0;
static const double INV_PIO2 = 6.36619772367581382433e-01;
static const double PIO2_1 = 1.57079632673412561417e+00;
static const double PIO2_2 = 6.07710050630396597660e-11;
static const double PIO2_3 = 2.02226624871116645580e-21;
static const double S1 = -1.66666666666666324348e-01, S2 = 8.33333333332248946124e-03,
                    S3 = -1.98412698298579493134e-04, S4 = 2.75573137070700676789e-06,
                    S5 = -2.50507602534068634195e-08, S6 = 1.58969099521155010221e-10;
static const double C1 = 4.16666666666666019037e-02, C2 = -1.38888888888741095749e-03,
                    C3 = 2.48015872894767294178e-05, C4 = -2.75573143513906633035e-07,
                    C5 = 2.08757232129817482790e-09, C6 = -1.13596475577881948265e-11;
static const double AT[11] = {3.33333333333329318027e-01, -1.99999999998764832476e-01,
                              1.42857142725034663711e-01, -1.11111104054623557880e-01,
                              9.09088713343650656196e-02, -7.69187620504482999495e-02,
                              6.66107313738753120669e-02, -5.83357013379057348645e-02,
                              4.97687799461593236017e-02, -3.65315727442169155270e-02,
                              1.62858201153657823623e-02};
static const double ATAN_HALF_HI = 4.63647609000806093515e-01, ATAN_HALF_LO = 2.26987774529616870924e-17;
static const double ATAN_ONE_HI = 7.85398163397448278999e-01, ATAN_ONE_LO = 3.06161699786838301793e-17;
static const double ATAN_3HALF_HI = 9.82793723247329054082e-01, ATAN_3HALF_LO = 1.39033110312309984516e-17;
static const double PIO2_HI = 1.57079632679489655800e+00, PIO2_LO = 6.12323399573676603587e-17;

/* Python's max(a, b) and min(a, b), as the kernel's numba code has them */
static double max2(double a, double b) { return b > a ? b : a; }
static double min2(double a, double b) { return b < a ? b : a; }

static double from_bits(uint64_t bits) {
    double d;
    memcpy(&d, &bits, sizeof d);
    return d;
}

static double copy_sign(double magnitude, double sign) {
    uint64_t m, s;
    memcpy(&m, &magnitude, sizeof m);
    memcpy(&s, &sign, sizeof s);
    return from_bits((m & 0x7FFFFFFFFFFFFFFFULL) | (s & 0x8000000000000000ULL));
}

static double abs_value(double x) {
    uint64_t m;
    memcpy(&m, &x, sizeof m);
    return from_bits(m & 0x7FFFFFFFFFFFFFFFULL);
}

/* kernel/mathfn.py exp_poly */
double helitune_exp(double x) {
    double k, r, p;
    x = x < EXP_MIN ? EXP_MIN : x;
    x = x > EXP_MAX ? EXP_MAX : x;
    if (x != x) return x;
    k = (x * INV_LN2 + ROUND_) - ROUND_;
    r = (x - k * LN2_HI) - k * LN2_LO;
    p = 1.0 / 6227020800.0;
    p = p * r + 1.0 / 479001600.0;
    p = p * r + 1.0 / 39916800.0;
    p = p * r + 1.0 / 3628800.0;
    p = p * r + 1.0 / 362880.0;
    p = p * r + 1.0 / 40320.0;
    p = p * r + 1.0 / 5040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    return p * from_bits((uint64_t)((int64_t)k + 1023) << 52);
}

/* kernel/mathfn.py cos_poly (sin_cos's cosine) */
double helitune_cos(double x) {
    double k, r, z, v, sr, s, cr, hz, w, c, cos_x;
    int quadrant = 0;
    k = (x * INV_PIO2 + ROUND_) - ROUND_;
    k = (k > 1125899906842624.0 || k < -1125899906842624.0) ? 0.0 : k; /* |k| > 2^50 */
    r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
    z = r * r;
    v = z * r;
    sr = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    s = r + v * (S1 + z * sr);
    cr = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    hz = 0.5 * z;
    w = 1.0 - hz;
    c = w + (((1.0 - w) - hz) + z * cr);
    if (k == k) quadrant = (int)((int64_t)k & 3);
    cos_x = (quadrant == 1 || quadrant == 3) ? s : c;
    return (quadrant == 1 || quadrant == 2) ? -cos_x : cos_x;
}

/* kernel/mathfn.py atan2_right: atan2(y, x) for x >= 0 */
double helitune_atan2_right(double y, double x) {
    double a, num, den, hi, lo, t, z, w, s1, s2, angle;
    a = y != 0.0 ? abs_value(y) / x : 0.0;
    if (a >= 2.4375) {
        num = -1.0; den = a; hi = PIO2_HI; lo = PIO2_LO;
    } else if (a >= 1.1875) {
        num = a - 1.5; den = 1.0 + 1.5 * a; hi = ATAN_3HALF_HI; lo = ATAN_3HALF_LO;
    } else if (a >= 0.6875) {
        num = a - 1.0; den = 1.0 + a; hi = ATAN_ONE_HI; lo = ATAN_ONE_LO;
    } else if (a >= 0.4375) {
        num = a - 0.5; den = 1.0 + 0.5 * a; hi = ATAN_HALF_HI; lo = ATAN_HALF_LO;
    } else {
        num = a; den = 1.0; hi = 0.0; lo = 0.0;
    }
    t = num / den;
    z = t * t;
    w = z * z;
    s1 = z * (AT[0] + w * (AT[2] + w * (AT[4] + w * (AT[6] + w * (AT[8] + w * AT[10])))));
    s2 = w * (AT[1] + w * (AT[3] + w * (AT[5] + w * (AT[7] + w * AT[9]))));
    angle = hi - ((t * (s1 + s2) - lo) - t);
    angle = y != 0.0 ? angle : 0.0;
    return copy_sign(angle, y);
}

/* kernel/fuzzy.py fuzzy_firing and fuzzy_axis: the output (eq. 15), the weights' rates (eq. 16) */
static double fuzzy_axis(const helitune_state *st, double e, double de, double k, double eta, int gamma_off,
                         int w_off, double *rates) {
    const helitune_params *p = &st->p;
    const double *coef = p->coef;
    double x1 = e, x2 = de, zmax = -INFINITY, total = 0.0, inv, s, out = 0.0;
    double phi[N_RULES];
    int i;
    if (p->k_role == 0) {
        x1 = k * e;
        x2 = k * de;
    }
    x1 = min2(max2(x1, -INPUT_CLAMP), INPUT_CLAMP);
    x2 = min2(max2(x2, -INPUT_CLAMP), INPUT_CLAMP);
    for (i = 0; i < N_RULES; i++) {
        double c = coef[C_CE + i], d = coef[C_CDE + i];
        double z = x1 * c + x2 * d - 0.5 * (c * c + d * d);
        phi[i] = z;
        if (z > zmax) zmax = z;
    }
    for (i = 0; i < N_RULES; i++) {
        double gap = phi[i] - zmax;
        double q = gap > FIRING_CUTOFF ? helitune_exp(gap) : 0.0;
        phi[i] = q;
        total += q;
    }
    inv = 1.0 / total;
    for (i = 0; i < N_RULES; i++) phi[i] *= inv;
    s = coef[C_P12] * e + coef[C_P22] * de;
    for (i = 0; i < N_RULES; i++) {
        out += phi[i] * st->weights[w_off + i];
        rates[w_off + i] = -coef[gamma_off + i] * phi[i] * eta * s;
    }
    if (p->adaptation_leakage > 0.0)
        for (i = 0; i < N_RULES; i++) rates[w_off + i] -= p->adaptation_leakage * st->weights[w_off + i];
    if (p->k_role == 1)
        out *= k;
    else if (p->k_role == 2)
        out -= k * s;
    return out;
}

void helitune_init(helitune_state *state, const helitune_params *params) {
    memset(state, 0, sizeof *state);
    state->p = *params;
}

/* kernel/loop.py: measure, closed_loop_rhs (the controller's part), then the controller's
 * states as _integrate steps them (forward Euler) and update_rate_filters */
void helitune_step(helitune_state *state, const helitune_measurements *m, const helitune_references *r,
                   helitune_outputs *out) {
    const helitune_params *p = &state->p;
    const double *coef = p->coef;
    const double dt = p->sample_time;
    const int fuzzy = p->controller == HELITUNE_FUZZY;
    double eps, theta, psi, deps, dtheta, dpsi;
    double e_eps, de_eps, e_psi, de_psi, e_theta, de_theta;
    double v1, v2, u1, u2, cos_eps, sgn, theta_d, dtheta_d, q;
    double f_front_demand, f_back_demand, f_front, f_back;
    double weight_rates[3 * N_RULES];
    double integral_rates[3] = {0.0, 0.0, 0.0};
    int saturated, j;

    if (p->encoders) {
        eps = (double)m->counts[0] * p->count_angle[0];
        theta = (double)m->counts[1] * p->count_angle[1];
        psi = (double)m->counts[2] * p->count_angle[2];
    } else {
        eps = m->angles[0];
        theta = m->angles[1];
        psi = m->angles[2];
    }
    if (p->rate_filtered) {
        const double w = p->rate_filter_bandwidth;
        deps = w * (eps - state->rate_filters[0]);
        dtheta = w * (theta - state->rate_filters[1]);
        dpsi = w * (psi - state->rate_filters[2]);
    } else {
        deps = m->rates[0];
        dtheta = m->rates[1];
        dpsi = m->rates[2];
    }
    e_eps = eps - r->eps; /* eq. 10 */
    de_eps = deps - r->deps;
    e_psi = psi - r->psi;
    de_psi = dpsi - r->dpsi;

    for (j = 0; j < 3 * N_RULES; j++) weight_rates[j] = 0.0;
    if (fuzzy) {
        v1 = fuzzy_axis(state, e_eps, de_eps, coef[0], p->eta[0], C_GAMMA_EP, 0, weight_rates);
        v2 = fuzzy_axis(state, e_psi, de_psi, coef[1], p->eta[1], C_GAMMA_EP, N_RULES, weight_rates);
    } else { /* kernel/pid.py pid_output */
        const int on_measurement = p->pid_derivative_on_measurement == 1;
        v1 = -(coef[0] * e_eps + coef[1] * state->integrals[0] + coef[2] * (on_measurement ? deps : de_eps));
        v2 = -(coef[3] * e_psi + coef[4] * state->integrals[1] + coef[5] * (on_measurement ? dpsi : de_psi));
        integral_rates[0] = e_eps;
        integral_rates[1] = e_psi;
    }

    /* kernel/decoupling.py: eq. 9 on the cos(theta) > 0 branch, limited; corrected eq. 6-7 */
    cos_eps = max2(helitune_cos(eps), COS_FLOOR);
    sgn = v1 >= 0.0 ? 1.0 : -1.0;
    theta_d = helitune_atan2_right(sgn * v2, cos_eps * abs_value(v1));
    if (theta_d > p->pitch_limit)
        theta_d = p->pitch_limit;
    else if (theta_d < -p->pitch_limit)
        theta_d = -p->pitch_limit;
    dtheta_d = p->pitch_rate_filtered ? p->pitch_filter_bandwidth * (theta_d - state->pitch_filter) : 0.0;
    e_theta = theta - theta_d;
    de_theta = dtheta - dtheta_d;
    if (fuzzy) {
        u2 = fuzzy_axis(state, e_theta, de_theta, coef[2], p->eta[2], C_GAMMA_T, 2 * N_RULES, weight_rates);
    } else {
        u2 = -(coef[6] * e_theta + coef[7] * state->integrals[2]
               + coef[8] * (p->pid_derivative_on_measurement == 1 ? dtheta : de_theta));
        integral_rates[2] = e_theta;
    }
    q = v2 / cos_eps;
    u1 = sgn * sqrt(v1 * v1 + q * q);

    /* kernel/plant.py rotor_forces: the allocation and the limits */
    f_front_demand = 0.5 * (u1 + u2);
    f_back_demand = 0.5 * (u1 - u2);
    if (p->rotor_limits_on) {
        const double f_min = p->thrust_min, f_max = p->thrust_max;
        if (p->collective_first) {
            double u1c = min2(max2(u1, 2.0 * f_min), 2.0 * f_max);
            double low = max2(2.0 * f_min - u1c, u1c - 2.0 * f_max);
            double high = min2(2.0 * f_max - u1c, u1c - 2.0 * f_min);
            double u2c = min2(max2(u2, low), high);
            f_front = min2(max2(0.5 * (u1c + u2c), f_min), f_max);
            f_back = min2(max2(0.5 * (u1c - u2c), f_min), f_max);
        } else {
            f_front = min2(max2(0.5 * (u1 + u2), f_min), f_max);
            f_back = min2(max2(0.5 * (u1 - u2), f_min), f_max);
        }
    } else {
        f_front = f_front_demand;
        f_back = f_back_demand;
    }
    saturated = f_front != f_front_demand || f_back != f_back_demand;
    if (!fuzzy && p->pid_anti_windup == 1) { /* kernel/pid.py pid_hold_saturated, on the readings */
        const int roll_stop = p->roll_limit_on == 1 && (eps >= p->roll_high || eps <= p->roll_low);
        const int pitch_stop = abs_value(theta) >= p->pitch_limit;
        if ((saturated || roll_stop) && e_eps * state->integrals[0] > 0.0) integral_rates[0] = 0.0;
        if (saturated && e_psi * state->integrals[1] > 0.0) integral_rates[1] = 0.0;
        if ((saturated || pitch_stop) && e_theta * state->integrals[2] > 0.0) integral_rates[2] = 0.0;
    }

    out->v1 = v1;
    out->v2 = v2;
    out->u1 = u1;
    out->u2 = u2;
    out->theta_d = theta_d;
    out->e_eps = e_eps;
    out->e_theta = e_theta;
    out->e_psi = e_psi;
    out->f_front_demand = f_front_demand;
    out->f_back_demand = f_back_demand;
    out->f_front = f_front;
    out->f_back = f_back;
    out->volts_front = f_front / p->force_per_volt;
    out->volts_back = f_back / p->force_per_volt;
    out->saturated = saturated;

    /* the controller's states, one forward-Euler step of the sample period */
    state->pitch_filter += dt * dtheta_d;
    if (fuzzy)
        for (j = 0; j < 3 * N_RULES; j++) state->weights[j] += dt * weight_rates[j];
    else
        for (j = 0; j < 3; j++) state->integrals[j] += dt * integral_rates[j];
    if (p->rate_filtered) {
        const double w = p->rate_filter_bandwidth;
        state->rate_filters[0] += dt * (w * (eps - state->rate_filters[0]));
        state->rate_filters[1] += dt * (w * (theta - state->rate_filters[1]));
        state->rate_filters[2] += dt * (w * (psi - state->rate_filters[2]));
    }
    state->k++;
}

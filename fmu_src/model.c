/*
 * Tri-rotor UAV attitude model: physics core (see model.h).
 *
 *   J W Theta'' + J W' Theta' + (W Theta') x (J W Theta') = tau + tau_d          eq. (1)
 *   => Theta'' = (J W)^-1 (tau + tau_d - J W' Theta' - w x J w) + h,  w = W Theta'  eq. (8)
 *
 * with W(phi, theta) from eq. (2) (det W = cos theta) and the rotor torques of eqs. (3)-(5).
 * The paper's printed f(x) has J W Theta' where eq. (1) has J W' Theta'; eq. (1) is used.
 *
 * Actuators (ideal by default): the thrust and tilt inputs are commands, clipped to
 * [f_min, f_max] and [alpha_min, alpha_max]; with a lag the applied value is a state,
 *   f_i_motor'   = (clamp(f_i, f_min, f_max) - f_i_motor) / tau_motor
 *   alpha_servo' = clamp((clamp(alpha, alpha_min, alpha_max) - alpha_servo) / tau_servo,
 *                        -alpha_rate_max, alpha_rate_max),
 * without one (lag 0) the applied value is the clipped command and the state is inert (derivative 0).
 * With the defaults the attitude path performs exactly the operations of the ideal model: the
 * applied values are then the commands themselves (a clamp to +-inf is two comparisons, no arithmetic).
 */
#include <math.h>
#include <stdio.h>

#include "model.h"
#include "trig.h"

#define HALF_PI 1.5707963267948966

static double clamp(double v, double lo, double hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* Tangent of clamp(v, lo, hi): that of the branch taken; on a bound (v == lo or v == hi) the inside
 * branch, so the derivative is 1 in v and 0 in the bound. */
static double clamp_tangent(double v, double lo, double hi, double t_v, double t_lo, double t_hi)
{
    return v < lo ? t_lo : (v > hi ? t_hi : t_v);
}

void model_set_start_values(TriRotorModel *m)
{
    int i;
    for (i = 0; i < MODEL_NX; i++) {
        m->x[i] = 0.0;
    }
    for (i = 0; i < MODEL_NX_ATTITUDE; i++) {
        m->x0[i] = 0.0;
    }
    for (i = 0; i < 3; i++) {
        m->f[i] = 0.0;
        m->tau_d[i] = 0.0;
        m->h[i] = 0.0;
    }
    m->alpha = MODEL_DEFAULT_ALPHA;
    m->Ix = MODEL_DEFAULT_IX;
    m->Iy = MODEL_DEFAULT_IY;
    m->Iz = MODEL_DEFAULT_IZ;
    m->l1 = MODEL_DEFAULT_L1;
    m->l2 = MODEL_DEFAULT_L2;
    m->l3 = MODEL_DEFAULT_L3;
    m->pitch_limit = MODEL_DEFAULT_PITCH_LIMIT;
    m->cs_max_step = MODEL_DEFAULT_CS_MAX_STEP;
    m->f_min = -HUGE_VAL;
    m->f_max = HUGE_VAL;
    m->tau_motor = MODEL_DEFAULT_TAU_MOTOR;
    m->alpha_min = -HUGE_VAL;
    m->alpha_max = HUGE_VAL;
    m->alpha_rate_max = HUGE_VAL;
    m->tau_servo = MODEL_DEFAULT_TAU_SERVO;
    for (i = 0; i < MODEL_NU; i++) {
        m->du[i] = 0.0;
    }
    model_init_actuators(m);
}

void model_init_actuators(TriRotorModel *m)
{
    int i;
    for (i = 0; i < 3; i++) {
        m->x[MODEL_NX_ATTITUDE + i] = clamp(m->f[i], m->f_min, m->f_max);
    }
    m->x[MODEL_NX_ATTITUDE + 3] = clamp(m->alpha, m->alpha_min, m->alpha_max);
}

void model_applied(const TriRotorModel *m, double fa[3], double *alpha_applied)
{
    int i;
    for (i = 0; i < 3; i++) {
        fa[i] = m->tau_motor > 0.0 ? m->x[MODEL_NX_ATTITUDE + i] : clamp(m->f[i], m->f_min, m->f_max);
    }
    *alpha_applied = m->tau_servo > 0.0 ? m->x[MODEL_NX_ATTITUDE + 3] : clamp(m->alpha, m->alpha_min, m->alpha_max);
}

unsigned int model_state_vr(int i)
{
    return i < MODEL_NX_ATTITUDE ? (unsigned int)i : (unsigned int)(VR_F1_MOTOR + (i - MODEL_NX_ATTITUDE));
}

int model_derivative_index(unsigned int vr)
{
    if (vr >= VR_DER_PHI && vr <= VR_DER_PSI_DOT) {
        return (int)(vr - VR_DER_PHI);
    }
    if (vr >= VR_DER_F1_MOTOR && vr <= VR_DER_ALPHA_SERVO) {
        return MODEL_NX_ATTITUDE + (int)(vr - VR_DER_F1_MOTOR);
    }
    return -1;
}

const char *model_check_combination(const TriRotorModel *m, char *buf, size_t size)
{
    if (!(m->f_min <= m->f_max)) {
        snprintf(buf, size, "the thrust range is empty: f_min = %.17g N > f_max = %.17g N", m->f_min, m->f_max);
        return buf;
    }
    if (!(m->alpha_min <= m->alpha_max)) {
        snprintf(buf, size, "the tilt range is empty: alpha_min = %.17g rad > alpha_max = %.17g rad", m->alpha_min,
                 m->alpha_max);
        return buf;
    }
    if (isfinite(m->alpha_rate_max) && !(m->tau_servo > 0.0)) {
        snprintf(buf, size, "alpha_rate_max = %.17g rad/s needs tau_servo > 0: the rate limit acts on the servo's "
                 "lag state (a servo lag of 1-20 ms is typical)", m->alpha_rate_max);
        return buf;
    }
    return NULL;
}

void model_get_states(const TriRotorModel *m, double x[MODEL_NX])
{
    int i;
    for (i = 0; i < MODEL_NX; i++) {
        x[i] = m->x[i];
    }
}

void model_set_states(TriRotorModel *m, const double x[MODEL_NX])
{
    int i;
    for (i = 0; i < MODEL_NX; i++) {
        m->x[i] = x[i];
    }
}

int model_is_singular(const TriRotorModel *m)
{
    /* written so that a NaN theta also counts as singular */
    return !(fabs(m->x[1]) < m->pitch_limit);
}

void model_torques(const TriRotorModel *m, double tau[3])
{
    double fa[3], alpha, f1, f2, f3;
    double sa, ca;
    model_applied(m, fa, &alpha);
    f1 = fa[0];
    f2 = fa[1];
    f3 = fa[2];
    trig_sincos(alpha, &sa, &ca);
    tau[0] = m->l2 * (f1 - f2);                                    /* eq. (3) */
    tau[1] = -m->l1 * (f1 + f2) + m->l3 * f3 * ca;                 /* eq. (4) */
    tau[2] = -m->l3 * f3 * sa;                                     /* eq. (5) */
}

/* w = W(phi, theta) Theta' from the sines and cosines of phi and theta (computed once by the caller:
 * sincos was a third of a derivative evaluation when each function computed its own). */
static void body_rates(const TriRotorModel *m, double sphi, double cphi, double sth, double cth, double w[3])
{
    const double dphi = m->x[3], dth = m->x[4], dpsi = m->x[5];
    w[0] = dphi - sth * dpsi;
    w[1] = cphi * dth + cth * sphi * dpsi;
    w[2] = -sphi * dth + cth * cphi * dpsi;
}

void model_body_rates(const TriRotorModel *m, double w[3])
{
    double sphi, cphi, sth, cth;
    trig_sincos(m->x[0], &sphi, &cphi);
    trig_sincos(m->x[1], &sth, &cth);
    body_rates(m, sphi, cphi, sth, cth, w);
}

ModelStatus model_derivatives(const TriRotorModel *m, double dx[MODEL_NX])
{
    double sphi, cphi, sth, cth, dphi, dth, dpsi;
    double w[3], tau[3], wdot_theta[3], b[3], s;
    int i;

    if (model_is_singular(m)) {
        return MODEL_SINGULAR;
    }
    trig_sincos(m->x[0], &sphi, &cphi);
    trig_sincos(m->x[1], &sth, &cth);
    dphi = m->x[3];
    dth = m->x[4];
    dpsi = m->x[5];

    body_rates(m, sphi, cphi, sth, cth, w);
    model_torques(m, tau);

    /* W' Theta', W' the time derivative of eq. (2) */
    wdot_theta[0] = -cth * dth * dpsi;
    wdot_theta[1] = -sphi * dphi * dth + (cth * cphi * dphi - sth * sphi * dth) * dpsi;
    wdot_theta[2] = -cphi * dphi * dth - (cth * sphi * dphi + sth * cphi * dth) * dpsi;

    /* b = J^-1 (tau + tau_d - w x J w) - W' Theta', so that W Theta'' = b (before h) */
    b[0] = (tau[0] + m->tau_d[0] - (m->Iz - m->Iy) * w[1] * w[2]) / m->Ix - wdot_theta[0];
    b[1] = (tau[1] + m->tau_d[1] - (m->Ix - m->Iz) * w[2] * w[0]) / m->Iy - wdot_theta[1];
    b[2] = (tau[2] + m->tau_d[2] - (m->Iy - m->Ix) * w[0] * w[1]) / m->Iz - wdot_theta[2];

    /* Theta'' = W^-1 b + h, closed-form inverse of eq. (2) */
    s = sphi * b[1] + cphi * b[2];
    dx[0] = dphi;
    dx[1] = dth;
    dx[2] = dpsi;
    dx[3] = b[0] + s * sth / cth + m->h[0];
    dx[4] = cphi * b[1] - sphi * b[2] + m->h[1];
    dx[5] = s / cth + m->h[2];

    /* actuator states: kept out of the attitude arithmetic above */
    for (i = 0; i < 3; i++) {
        dx[MODEL_NX_ATTITUDE + i] = m->tau_motor > 0.0
            ? (clamp(m->f[i], m->f_min, m->f_max) - m->x[MODEL_NX_ATTITUDE + i]) / m->tau_motor : 0.0;
    }
    dx[MODEL_NX_ATTITUDE + 3] = m->tau_servo > 0.0
        ? clamp((clamp(m->alpha, m->alpha_min, m->alpha_max) - m->x[MODEL_NX_ATTITUDE + 3]) / m->tau_servo,
                -m->alpha_rate_max, m->alpha_rate_max)
        : 0.0;
    return MODEL_OK;
}

int model_is_known(unsigned int vr)
{
    return vr <= VR_PSI_DOT || (vr >= VR_F1 && vr <= VR_H_PSI) || (vr >= VR_IX && vr <= VR_CS_MAX_STEP)
           || (vr >= VR_F_MIN && vr <= VR_TAU_SERVO) || (vr >= VR_F1_MOTOR && vr <= VR_ALPHA_SERVO)
           || (vr >= VR_PHI_0 && vr <= VR_PSI_DOT_0);
}

int model_is_unknown(unsigned int vr)
{
    return vr <= VR_DER_PSI_DOT || (vr >= VR_TAU_PHI && vr <= VR_R) || (vr >= VR_F1_APPLIED && vr <= VR_DER_ALPHA_SERVO);
}

void model_initial_seed(const TriRotorModel *m, double seed[VR_COUNT])
{
    int i;
    for (i = 0; i < MODEL_NX_ATTITUDE; i++) {
        seed[i] += seed[VR_PHI_0 + i]; /* phi_0 .. psi_dot_0 are the states' start values */
    }
    for (i = 0; i < 3; i++) {
        seed[VR_F1_MOTOR + i] = clamp_tangent(m->f[i], m->f_min, m->f_max, seed[VR_F1 + i], seed[VR_F_MIN],
                                              seed[VR_F_MAX]);
    }
    seed[VR_ALPHA_SERVO] = clamp_tangent(m->alpha, m->alpha_min, m->alpha_max, seed[VR_ALPHA], seed[VR_ALPHA_MIN],
                                         seed[VR_ALPHA_MAX]);
}

/* Applied thrusts and tilt with their tangents (model_applied, differentiated). */
static void applied_tangents(const TriRotorModel *m, const double seed[VR_COUNT], double fa[3], double t_fa[3],
                             double *aa, double *t_aa)
{
    int i;
    for (i = 0; i < 3; i++) {
        if (m->tau_motor > 0.0) {
            fa[i] = m->x[MODEL_NX_ATTITUDE + i];
            t_fa[i] = seed[VR_F1_MOTOR + i];
        } else {
            fa[i] = clamp(m->f[i], m->f_min, m->f_max);
            t_fa[i] = clamp_tangent(m->f[i], m->f_min, m->f_max, seed[VR_F1 + i], seed[VR_F_MIN], seed[VR_F_MAX]);
        }
    }
    if (m->tau_servo > 0.0) {
        *aa = m->x[MODEL_NX_ATTITUDE + 3];
        *t_aa = seed[VR_ALPHA_SERVO];
    } else {
        *aa = clamp(m->alpha, m->alpha_min, m->alpha_max);
        *t_aa = clamp_tangent(m->alpha, m->alpha_min, m->alpha_max, seed[VR_ALPHA], seed[VR_ALPHA_MIN],
                              seed[VR_ALPHA_MAX]);
    }
}

/* Tangents of the actuator states' derivatives (the tail of model_derivatives). */
static void actuator_derivative_tangents(const TriRotorModel *m, const double seed[VR_COUNT], double sens[VR_COUNT])
{
    const double tm = m->tau_motor, ts = m->tau_servo;
    double target, t_target, n, t_n, r, t_r;
    int i;
    for (i = 0; i < 3; i++) {
        if (tm > 0.0) {
            target = clamp(m->f[i], m->f_min, m->f_max);
            t_target = clamp_tangent(m->f[i], m->f_min, m->f_max, seed[VR_F1 + i], seed[VR_F_MIN], seed[VR_F_MAX]);
            n = target - m->x[MODEL_NX_ATTITUDE + i];
            t_n = t_target - seed[VR_F1_MOTOR + i];
            sens[VR_DER_F1_MOTOR + i] = t_n / tm - n * seed[VR_TAU_MOTOR] / (tm * tm);
        } else {
            sens[VR_DER_F1_MOTOR + i] = 0.0;
        }
    }
    if (ts > 0.0) {
        target = clamp(m->alpha, m->alpha_min, m->alpha_max);
        t_target = clamp_tangent(m->alpha, m->alpha_min, m->alpha_max, seed[VR_ALPHA], seed[VR_ALPHA_MIN],
                                 seed[VR_ALPHA_MAX]);
        n = target - m->x[MODEL_NX_ATTITUDE + 3];
        t_n = t_target - seed[VR_ALPHA_SERVO];
        r = n / ts;
        t_r = t_n / ts - n * seed[VR_TAU_SERVO] / (ts * ts);
        sens[VR_DER_ALPHA_SERVO] = clamp_tangent(r, -m->alpha_rate_max, m->alpha_rate_max, t_r,
                                                 -seed[VR_ALPHA_RATE_MAX], seed[VR_ALPHA_RATE_MAX]);
    } else {
        sens[VR_DER_ALPHA_SERVO] = 0.0;
    }
}

/*
 * Forward-mode derivative of model_torques, model_body_rates and model_derivatives, written by
 * hand: every intermediate quantity v of those functions has a tangent t_v = dv/ds along the seed
 * direction s, computed with the product and quotient rules in the same order as v itself.
 */
ModelStatus model_directional(const TriRotorModel *m, const double seed[VR_COUNT], double sens[VR_COUNT],
                              int with_derivatives)
{
    const double dphi = m->x[3], dth = m->x[4], dpsi = m->x[5];
    double fa[3], t_fa[3], alpha, t_a, f1, f2, f3, t_f1, t_f2, t_f3;
    const double Ix = m->Ix, Iy = m->Iy, Iz = m->Iz, l1 = m->l1, l2 = m->l2, l3 = m->l3;
    const double t_phi = seed[VR_PHI], t_th = seed[VR_THETA];
    const double t_dphi = seed[VR_PHI_DOT], t_dth = seed[VR_THETA_DOT], t_dpsi = seed[VR_PSI_DOT];
    const double t_Ix = seed[VR_IX], t_Iy = seed[VR_IY], t_Iz = seed[VR_IZ];
    const double t_l1 = seed[VR_L1], t_l2 = seed[VR_L2], t_l3 = seed[VR_L3];
    double sphi, cphi, sth, cth, sa, ca;
    double t_sphi, t_cphi, t_sth, t_cth;
    double w[3], t_w[3], tau[3], t_tau[3];
    double A, t_A, B, t_B, wd[3], t_wd[3], N[3], t_N[3], b[3], t_b[3], s, t_s;
    const double I[3] = { m->Ix, m->Iy, m->Iz };
    const double t_I[3] = { seed[VR_IX], seed[VR_IY], seed[VR_IZ] };
    int i;

    applied_tangents(m, seed, fa, t_fa, &alpha, &t_a);
    f1 = fa[0];
    f2 = fa[1];
    f3 = fa[2];
    t_f1 = t_fa[0];
    t_f2 = t_fa[1];
    t_f3 = t_fa[2];
    trig_sincos(m->x[0], &sphi, &cphi);
    trig_sincos(m->x[1], &sth, &cth);
    trig_sincos(alpha, &sa, &ca);
    t_sphi = cphi * t_phi;
    t_cphi = -sphi * t_phi;
    t_sth = cth * t_th;
    t_cth = -sth * t_th;

    /* torques, eqs. (3)-(5) */
    tau[0] = l2 * (f1 - f2);
    tau[1] = -l1 * (f1 + f2) + l3 * f3 * ca;
    tau[2] = -l3 * f3 * sa;
    t_tau[0] = t_l2 * (f1 - f2) + l2 * (t_f1 - t_f2);
    t_tau[1] = -(t_l1 * (f1 + f2) + l1 * (t_f1 + t_f2)) + (t_l3 * f3 + l3 * t_f3) * ca - l3 * f3 * sa * t_a;
    t_tau[2] = -((t_l3 * f3 + l3 * t_f3) * sa + l3 * f3 * ca * t_a);

    /* body rates w = W Theta', eq. (2) */
    w[0] = dphi - sth * dpsi;
    w[1] = cphi * dth + cth * sphi * dpsi;
    w[2] = -sphi * dth + cth * cphi * dpsi;
    t_w[0] = t_dphi - (t_sth * dpsi + sth * t_dpsi);
    t_w[1] = t_cphi * dth + cphi * t_dth + (t_cth * sphi + cth * t_sphi) * dpsi + cth * sphi * t_dpsi;
    t_w[2] = -(t_sphi * dth + sphi * t_dth) + (t_cth * cphi + cth * t_cphi) * dpsi + cth * cphi * t_dpsi;

    for (i = 0; i < MODEL_NX; i++) {
        sens[model_state_vr(i)] = seed[model_state_vr(i)]; /* the states as unknowns: identity */
    }
    for (i = 0; i < 3; i++) {
        sens[VR_TAU_PHI + i] = t_tau[i];
        sens[VR_P + i] = t_w[i];
        sens[VR_F1_APPLIED + i] = t_fa[i];
    }
    sens[VR_ALPHA_APPLIED] = t_a;
    if (!with_derivatives) {
        return MODEL_OK;
    }
    if (model_is_singular(m)) {
        return MODEL_SINGULAR;
    }

    /* tangent of W' Theta' (wdot_theta in model_derivatives) */
    t_wd[0] = -(t_cth * dth * dpsi + cth * t_dth * dpsi + cth * dth * t_dpsi);
    A = cth * cphi * dphi - sth * sphi * dth;
    t_A = (t_cth * cphi + cth * t_cphi) * dphi + cth * cphi * t_dphi
          - ((t_sth * sphi + sth * t_sphi) * dth + sth * sphi * t_dth);
    t_wd[1] = -(t_sphi * dphi * dth + sphi * t_dphi * dth + sphi * dphi * t_dth) + t_A * dpsi + A * t_dpsi;
    B = cth * sphi * dphi + sth * cphi * dth;
    t_B = (t_cth * sphi + cth * t_sphi) * dphi + cth * sphi * t_dphi
          + (t_sth * cphi + sth * t_cphi) * dth + sth * cphi * t_dth;
    t_wd[2] = -(t_cphi * dphi * dth + cphi * t_dphi * dth + cphi * dphi * t_dth) - (t_B * dpsi + B * t_dpsi);

    /* b = J^-1 (tau + tau_d - w x J w) - W' Theta' */
    N[0] = tau[0] + m->tau_d[0] - (Iz - Iy) * w[1] * w[2];
    N[1] = tau[1] + m->tau_d[1] - (Ix - Iz) * w[2] * w[0];
    N[2] = tau[2] + m->tau_d[2] - (Iy - Ix) * w[0] * w[1];
    t_N[0] = t_tau[0] + seed[VR_TAU_D_PHI] - ((t_Iz - t_Iy) * w[1] * w[2] + (Iz - Iy) * (t_w[1] * w[2] + w[1] * t_w[2]));
    t_N[1] = t_tau[1] + seed[VR_TAU_D_THETA] - ((t_Ix - t_Iz) * w[2] * w[0] + (Ix - Iz) * (t_w[2] * w[0] + w[2] * t_w[0]));
    t_N[2] = t_tau[2] + seed[VR_TAU_D_PSI] - ((t_Iy - t_Ix) * w[0] * w[1] + (Iy - Ix) * (t_w[0] * w[1] + w[0] * t_w[1]));
    wd[0] = -cth * dth * dpsi;
    wd[1] = -sphi * dphi * dth + A * dpsi;
    wd[2] = -cphi * dphi * dth - B * dpsi;
    for (i = 0; i < 3; i++) {
        b[i] = N[i] / I[i] - wd[i];
        t_b[i] = t_N[i] / I[i] - N[i] * t_I[i] / (I[i] * I[i]) - t_wd[i];
    }

    /* Theta'' = W^-1 b + h */
    s = sphi * b[1] + cphi * b[2];
    t_s = t_sphi * b[1] + sphi * t_b[1] + t_cphi * b[2] + cphi * t_b[2];
    sens[VR_DER_PHI] = t_dphi;
    sens[VR_DER_THETA] = t_dth;
    sens[VR_DER_PSI] = t_dpsi;
    /* d(tan theta) = d theta / cos^2 theta, d(1 / cos theta) = sin theta d theta / cos^2 theta */
    sens[VR_DER_PHI_DOT] = t_b[0] + t_s * sth / cth + s * t_th / (cth * cth) + seed[VR_H_PHI];
    sens[VR_DER_THETA_DOT] = t_cphi * b[1] + cphi * t_b[1] - (t_sphi * b[2] + sphi * t_b[2]) + seed[VR_H_THETA];
    sens[VR_DER_PSI_DOT] = t_s / cth + s * sth * t_th / (cth * cth) + seed[VR_H_PSI];
    actuator_derivative_tangents(m, seed, sens);
    return MODEL_OK;
}

/*
 * smc_tde.c - SMC + TDE attitude controller (Kali et al., section III); see smc_tde.h.
 *
 * The step is a statement-by-statement transcription of SmcTdeController.step in
 * controller/trirotor_control/smc_tde.py: the same operations on the same operands in the same order, so that with
 * IEEE double arithmetic, no FMA contraction (-ffp-contract=off) and the same libm (sin, cos,
 * tanh) the results are bit-identical. Keep the two in step when either changes.
 */
#include "smc_tde.h"

#include <math.h>

#define SMC_TDE_MAGIC 0x534d4354 /* "SMCT" */
#define SMC_TDE_PI 3.14159265358979323846 /* the double nearest pi, equal to Python's math.pi */
#define INT_RTOL 1e-9 /* relative tolerance on L/Ts being an integer (params.py: _INT_RTOL) */

/* Buffer slot layout (SMC_TDE_SLOT doubles), the tuple smc_tde.py stores per sample. */
enum { B_P, B_Q, B_R, B_N1, B_N2, B_N3, B_SF, B_CF, B_TT, B_SEC, B_U1, B_U2, B_U3 };

/* The public result block is read by bindings as 15 consecutive doubles. */
typedef char smc_tde_result_has_no_padding[(sizeof(smc_tde_result) == 15 * sizeof(double)) ? 1 : -1];
typedef char smc_tde_slot_fits[(B_U3 + 1 == SMC_TDE_SLOT) ? 1 : -1];

static int is_positive(double x) { return isfinite(x) && x > 0.0; }

static int is_ready(const smc_tde_controller *c) { return c != 0 && c->magic == SMC_TDE_MAGIC; }

static int all_finite3(const double v[3]) { return isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]); }

void smc_tde_params_default(smc_tde_params *p)
{
    int i;
    if (p == 0) {
        return;
    }
    for (i = 0; i < 3; i++) {
        p->lam[i] = 10.0;
        p->K[i] = 2.0;
    }
    p->Ts = 0.003;
    p->L = 0.003;
    p->Ix = 0.111132;
    p->Iy = 0.13282;
    p->Iz = 0.249039;
    p->l1 = 0.275;
    p->l2 = 0.42;
    p->l3 = 0.52;
    p->alpha = SMC_TDE_PI / 6;
    p->phi_b = 0.0;
    p->cos_theta_min = 0.05;
    p->switching = SMC_TDE_SIGN;
    p->use_tde = 1;
    p->tde_filter_tau = 0.0;
}

/* SmcTdeParams.__post_init__, same rules and order; returns the first failure. *n receives L/Ts. */
static int validate(const smc_tde_params *p, double time_tolerance, int *n)
{
    double ratio, nr;
    int i;
    for (i = 0; i < 3; i++) {
        if (!is_positive(p->lam[i])) {
            return SMC_TDE_ERR_LAM;
        }
    }
    for (i = 0; i < 3; i++) {
        if (!is_positive(p->K[i])) {
            return SMC_TDE_ERR_K;
        }
    }
    if (!is_positive(p->Ts)) return SMC_TDE_ERR_TS;
    if (!is_positive(p->L)) return SMC_TDE_ERR_L;
    if (!is_positive(p->Ix)) return SMC_TDE_ERR_IX;
    if (!is_positive(p->Iy)) return SMC_TDE_ERR_IY;
    if (!is_positive(p->Iz)) return SMC_TDE_ERR_IZ;
    if (!is_positive(p->l1)) return SMC_TDE_ERR_L1;
    if (!is_positive(p->l2)) return SMC_TDE_ERR_L2;
    if (!is_positive(p->l3)) return SMC_TDE_ERR_L3;
    ratio = p->L / p->Ts;
    if (!isfinite(ratio)) {
        return SMC_TDE_ERR_L_NOT_MULTIPLE;
    }
    nr = floor(ratio + 0.5); /* round(); the ties it rounds differently fail the tolerance anyway */
    if (nr < 1.0 || fabs(ratio - nr) > INT_RTOL * fmax(1.0, ratio)) {
        return SMC_TDE_ERR_L_NOT_MULTIPLE;
    }
    if (nr > (double)SMC_TDE_MAX_DELAY) {
        return SMC_TDE_ERR_DELAY_TOO_LONG;
    }
    *n = (int)nr;
    if (!isfinite(p->alpha) || !(0.0 < p->alpha && p->alpha < SMC_TDE_PI) || fabs(sin(p->alpha)) < 1e-9) {
        return SMC_TDE_ERR_ALPHA;
    }
    if (p->switching != SMC_TDE_SIGN && p->switching != SMC_TDE_SAT && p->switching != SMC_TDE_TANH) {
        return SMC_TDE_ERR_SWITCHING;
    }
    /* phi_b == 0 stands for Python's None: allowed for sign only; any other value must be > 0. */
    if (p->switching == SMC_TDE_SIGN ? (p->phi_b != 0.0 && !is_positive(p->phi_b)) : !is_positive(p->phi_b)) {
        return SMC_TDE_ERR_PHI_B;
    }
    if (p->use_tde != 0 && p->use_tde != 1) {
        return SMC_TDE_ERR_USE_TDE;
    }
    if (!isfinite(p->cos_theta_min) || !(0.0 < p->cos_theta_min && p->cos_theta_min < 1.0)) {
        return SMC_TDE_ERR_COS_THETA_MIN;
    }
    if (!isfinite(p->tde_filter_tau) || p->tde_filter_tau < 0.0) {
        return SMC_TDE_ERR_TDE_FILTER_TAU;
    }
    if (isnan(time_tolerance) || !(time_tolerance > 0.0)) {
        return SMC_TDE_ERR_TIME_TOLERANCE;
    }
    return SMC_TDE_OK;
}

int smc_tde_init(smc_tde_controller *c, const smc_tde_params *p, double time_tolerance)
{
    int n = 1;
    int st;
    if (c == 0) {
        return SMC_TDE_ERR_NULL;
    }
    c->magic = 0;
    if (p == 0) {
        return SMC_TDE_ERR_NULL;
    }
    st = validate(p, time_tolerance, &n);
    if (st != SMC_TDE_OK) {
        return st;
    }
    c->p = *p;
    c->n = n;
    c->inv_I[0] = 1.0 / p->Ix;
    c->inv_I[1] = 1.0 / p->Iy;
    c->inv_I[2] = 1.0 / p->Iz;
    c->dI[0] = p->Iz - p->Iy;
    c->dI[1] = p->Ix - p->Iz;
    c->dI[2] = p->Iy - p->Ix;
    c->inv_Ts = 1.0 / p->Ts;
    c->inv_phi_b = p->phi_b != 0.0 ? 1.0 / p->phi_b : 0.0;
    /* expm1: 1 - a without cancellation when tau >> Ts (as smc_tde.py computes it) */
    c->filt_a = p->tde_filter_tau > 0.0 ? exp(-p->Ts / p->tde_filter_tau) : 0.0;
    c->filt_b = p->tde_filter_tau > 0.0 ? -expm1(-p->Ts / p->tde_filter_tau) : 0.0;
    c->tol = isinf(time_tolerance) ? time_tolerance : time_tolerance * p->Ts;
    c->reserved = 0;
    c->magic = SMC_TDE_MAGIC;
    return smc_tde_reset(c);
}

int smc_tde_reset(smc_tde_controller *c)
{
    int i, j;
    if (!is_ready(c)) {
        return c == 0 ? SMC_TDE_ERR_NULL : SMC_TDE_ERR_NOT_INITIALISED;
    }
    for (i = 0; i < SMC_TDE_MAX_DELAY; i++) {
        for (j = 0; j < SMC_TDE_SLOT; j++) {
            c->buf[i][j] = 0.0;
        }
    }
    for (i = 0; i < 3; i++) {
        c->last.u[i] = c->last.S[i] = c->last.e[i] = c->last.h_hat[i] = c->last.u_applied[i] = 0.0;
    }
    c->steps = 0;
    c->head = 0;
    c->t_prev = 0.0;
    return SMC_TDE_OK;
}

/* Which argument is non-finite (the slow path, only when the sum of all inputs is not finite);
 * SMC_TDE_OK when every one is finite and only their sum overflowed. */
static int first_nonfinite(double t, const double x1[3], const double x2[3], const double x1d[3],
                           const double x2d[3], const double x2d_dot[3])
{
    if (!isfinite(t)) return SMC_TDE_ERR_NONFINITE_T;
    if (!all_finite3(x1)) return SMC_TDE_ERR_NONFINITE_X1;
    if (!all_finite3(x2)) return SMC_TDE_ERR_NONFINITE_X2;
    if (!all_finite3(x1d)) return SMC_TDE_ERR_NONFINITE_X1D;
    if (!all_finite3(x2d)) return SMC_TDE_ERR_NONFINITE_X2D;
    if (!all_finite3(x2d_dot)) return SMC_TDE_ERR_NONFINITE_X2D_DOT;
    return SMC_TDE_OK;
}

/* K_i sw(S_i), eqs. (13)-(14). */
static double switching_term(int mode, double K, double S, double inv_phib)
{
    double y;
    if (mode == SMC_TDE_SIGN) {
        return S > 0.0 ? K : (S < 0.0 ? -K : 0.0);
    }
    if (mode == SMC_TDE_TANH) {
        return K * tanh(S * inv_phib);
    }
    y = S * inv_phib;
    return y >= 1.0 ? K : (y <= -1.0 ? -K : K * y);
}

/* The hot path; one function so that it reads next to smc_tde.py line by line. */
int smc_tde_step(smc_tde_controller *c, double t, const double x1[3], const double x2[3],
                 const double x1d[3], const double x2d[3], const double x2d_dot[3], double u[3])
{
    const smc_tde_params *p;
    double chk, phi, th, psi, dphi, dth, dpsi, sf, cf, st, ct, ctmin;
    double e1, e2, e3, ed1, ed2, ed3, S1, S2, S3, hh1, hh2, hh3, sw1, sw2, sw3, w1, w2, w3;
    double cs, cc, pb, qb, rb, N1, N2, N3, u1, u2, u3;
    double *slot;
    int k_ge_n, i;

    if (!is_ready(c)) {
        return c == 0 ? SMC_TDE_ERR_NULL : SMC_TDE_ERR_NOT_INITIALISED;
    }
    if (x1 == 0 || x2 == 0 || x1d == 0 || x2d == 0 || x2d_dot == 0) {
        return SMC_TDE_ERR_NULL;
    }
    p = &c->p;
    chk = t + x1[0] + x1[1] + x1[2] + x2[0] + x2[1] + x2[2] + x1d[0] + x1d[1] + x1d[2]
          + x2d[0] + x2d[1] + x2d[2] + x2d_dot[0] + x2d_dot[1] + x2d_dot[2];
    if (chk - chk != 0.0) { /* some input is NaN/inf (or only the sum overflowed) */
        int bad = first_nonfinite(t, x1, x2, x1d, x2d, x2d_dot);
        if (bad != SMC_TDE_OK) {
            return bad;
        }
    }
    if (c->steps != 0 && fabs(t - c->t_prev - p->Ts) > c->tol) {
        return SMC_TDE_ERR_SAMPLE_TIME;
    }
    phi = x1[0];
    th = x1[1];
    psi = x1[2];
    dphi = x2[0];
    dth = x2[1];
    dpsi = x2[2];
    sf = sin(phi);
    cf = cos(phi);
    st = sin(th);
    ct = cos(th);
    ctmin = p->cos_theta_min;
    if (-ctmin < ct && ct < ctmin) {
        return SMC_TDE_ERR_EULER_SINGULARITY;
    }
    /* Surface (9). */
    e1 = phi - x1d[0];
    e2 = th - x1d[1];
    e3 = psi - x1d[2];
    ed1 = dphi - x2d[0];
    ed2 = dth - x2d[1];
    ed3 = dpsi - x2d[2];
    S1 = ed1 + p->lam[0] * e1;
    S2 = ed2 + p->lam[1] * e2;
    S3 = ed3 + p->lam[2] * e3;
    /* TDE (15): once k >= n, slot head = k % n holds sample k-n and slot (k+1) % n sample k-n+1
     * (for n = 1: the current measurement). h_hat = h(t - L) over [t_{k-n}, t_{k-n+1}). */
    k_ge_n = c->steps >= (unsigned long long)c->n;
    if (p->use_tde && k_ge_n) {
        const double *o = c->buf[c->head];
        double p1, q1, r1, v1, v2, v3, m;
        if (c->n == 1) {
            p1 = dphi;
            q1 = dth;
            r1 = dpsi;
        } else {
            const double *nxt = c->buf[c->head + 1 == c->n ? 0 : c->head + 1];
            p1 = nxt[B_P];
            q1 = nxt[B_Q];
            r1 = nxt[B_R];
        }
        v1 = (o[B_U1] - o[B_N1]) * c->inv_I[0];
        v2 = (o[B_U2] - o[B_N2]) * c->inv_I[1];
        v3 = (o[B_U3] - o[B_N3]) * c->inv_I[2];
        m = o[B_SF] * v2 + o[B_CF] * v3;
        hh1 = (p1 - o[B_P]) * c->inv_Ts - (v1 + o[B_TT] * m);
        hh2 = (q1 - o[B_Q]) * c->inv_Ts - (o[B_CF] * v2 - o[B_SF] * v3);
        hh3 = (r1 - o[B_R]) * c->inv_Ts - o[B_SEC] * m;
        if (p->tde_filter_tau > 0.0 && c->steps > (unsigned long long)c->n) {
            /* low-pass; the first estimate (k = n) starts the filter */
            hh1 = c->filt_a * c->last.h_hat[0] + c->filt_b * hh1;
            hh2 = c->filt_a * c->last.h_hat[1] + c->filt_b * hh2;
            hh3 = c->filt_a * c->last.h_hat[2] + c->filt_b * hh3;
        }
    } else {
        hh1 = hh2 = hh3 = 0.0;
    }
    /* Switching term K sw(S), eqs. (13)-(14). */
    sw1 = switching_term(p->switching, p->K[0], S1, c->inv_phi_b);
    sw2 = switching_term(p->switching, p->K[1], S2, c->inv_phi_b);
    sw3 = switching_term(p->switching, p->K[2], S3, c->inv_phi_b);
    w1 = x2d_dot[0] - p->lam[0] * ed1 - hh1 - sw1;
    w2 = x2d_dot[1] - p->lam[1] * ed2 - hh2 - sw2;
    w3 = x2d_dot[2] - p->lam[2] * ed3 - hh3 - sw3;
    /* Nonlinear torque N = J W' x2 + omega x J omega, omega = W x2 = (pb, qb, rb). */
    cs = ct * sf;
    cc = ct * cf;
    pb = dphi - st * dpsi;
    qb = cf * dth + cs * dpsi;
    rb = cc * dpsi - sf * dth;
    N1 = c->dI[0] * qb * rb - p->Ix * ct * dth * dpsi;
    N2 = c->dI[1] * rb * pb + p->Iy * ((cc * dphi - st * sf * dth) * dpsi - sf * dphi * dth);
    N3 = c->dI[2] * pb * qb - p->Iz * (cf * dphi * dth + (st * cf * dth + cs * dphi) * dpsi);
    /* u = J W w + N  (= g^-1 (w - f)). */
    u1 = p->Ix * (w1 - st * w3) + N1;
    u2 = p->Iy * (cf * w2 + cs * w3) + N2;
    u3 = p->Iz * (cc * w3 - sf * w2) + N3;
    chk = u1 + u2 + u3;
    if (chk - chk != 0.0) {
        return SMC_TDE_ERR_NONFINITE_OUTPUT;
    }
    /* Commit: nothing above wrote to c. */
    if (p->use_tde) {
        double sec = 1.0 / ct;
        slot = c->buf[c->head];
        slot[B_P] = dphi;
        slot[B_Q] = dth;
        slot[B_R] = dpsi;
        slot[B_N1] = N1;
        slot[B_N2] = N2;
        slot[B_N3] = N3;
        slot[B_SF] = sf;
        slot[B_CF] = cf;
        slot[B_TT] = st * sec;
        slot[B_SEC] = sec;
        slot[B_U1] = u1;
        slot[B_U2] = u2;
        slot[B_U3] = u3;
    }
    c->head = c->head + 1 == c->n ? 0 : c->head + 1;
    c->steps += 1;
    c->t_prev = t;
    c->last.S[0] = S1;
    c->last.S[1] = S2;
    c->last.S[2] = S3;
    c->last.e[0] = e1;
    c->last.e[1] = e2;
    c->last.e[2] = e3;
    c->last.h_hat[0] = hh1;
    c->last.h_hat[1] = hh2;
    c->last.h_hat[2] = hh3;
    c->last.u[0] = c->last.u_applied[0] = u1;
    c->last.u[1] = c->last.u_applied[1] = u2;
    c->last.u[2] = c->last.u_applied[2] = u3;
    if (u != 0) {
        for (i = 0; i < 3; i++) {
            u[i] = c->last.u[i];
        }
    }
    return SMC_TDE_OK;
}

int smc_tde_step_packed(smc_tde_controller *c, const double in[SMC_TDE_N_INPUTS], double u[3])
{
    if (in == 0) {
        return SMC_TDE_ERR_NULL;
    }
    return smc_tde_step(c, in[0], in + 1, in + 4, in + 7, in + 10, in + 13, u);
}

int smc_tde_report_applied(smc_tde_controller *c, const double tau_applied[3])
{
    int i;
    if (!is_ready(c)) {
        return c == 0 ? SMC_TDE_ERR_NULL : SMC_TDE_ERR_NOT_INITIALISED;
    }
    if (tau_applied == 0) {
        return SMC_TDE_ERR_NULL;
    }
    if (c->steps == 0) {
        return SMC_TDE_ERR_NO_STEP;
    }
    if (!all_finite3(tau_applied)) {
        return SMC_TDE_ERR_NONFINITE_TAU_APPLIED;
    }
    for (i = 0; i < 3; i++) {
        c->last.u_applied[i] = tau_applied[i];
    }
    if (c->p.use_tde) {
        /* the slot of the last step, (k - 1) % n */
        double *slot = c->buf[c->head == 0 ? c->n - 1 : c->head - 1];
        slot[B_U1] = tau_applied[0];
        slot[B_U2] = tau_applied[1];
        slot[B_U3] = tau_applied[2];
    }
    return SMC_TDE_OK;
}

const smc_tde_result *smc_tde_last(const smc_tde_controller *c) { return c == 0 ? 0 : &c->last; }

unsigned long long smc_tde_steps(const smc_tde_controller *c) { return c == 0 ? 0 : c->steps; }

double smc_tde_last_time(const smc_tde_controller *c) { return c == 0 ? 0.0 : c->t_prev; }

int smc_tde_thrusts(const smc_tde_controller *c, double f[3])
{
    if (!is_ready(c)) {
        return c == 0 ? SMC_TDE_ERR_NULL : SMC_TDE_ERR_NOT_INITIALISED;
    }
    return smc_tde_torques_to_thrusts(c->last.u, c->p.l1, c->p.l2, c->p.l3, c->p.alpha, f);
}

int smc_tde_torques_to_thrusts(const double tau[3], double l1, double l2, double l3, double alpha,
                               double f[3])
{
    double s, a, b, ty;
    if (tau == 0 || f == 0) {
        return SMC_TDE_ERR_NULL;
    }
    s = sin(alpha);
    if (s == 0.0 || l1 == 0.0 || l2 == 0.0 || l3 == 0.0) {
        return SMC_TDE_ERR_ALLOCATION_SINGULAR;
    }
    ty = tau[2];
    a = tau[0] / l2;
    b = -(tau[1] + (cos(alpha) / s) * ty) / l1; /* = f1 + f2 */
    f[0] = 0.5 * (a + b);
    f[1] = 0.5 * (b - a);
    f[2] = -ty / (l3 * s);
    return SMC_TDE_OK;
}

void smc_tde_thrusts_to_torques(const double f[3], double l1, double l2, double l3, double alpha,
                                double tau[3])
{
    double f1, f2, f3;
    if (f == 0 || tau == 0) {
        return;
    }
    f1 = f[0];
    f2 = f[1];
    f3 = f[2];
    tau[0] = l2 * (f1 - f2);
    tau[1] = -l1 * (f1 + f2) + l3 * cos(alpha) * f3;
    tau[2] = -l3 * sin(alpha) * f3;
}

int smc_tde_body_to_euler_rates(double phi, double theta, const double pqr[3], double cos_theta_min,
                                double euler_rates[3])
{
    double sf, cf, ct, tt, p, q, r;
    if (pqr == 0 || euler_rates == 0) {
        return SMC_TDE_ERR_NULL;
    }
    sf = sin(phi);
    cf = cos(phi);
    ct = cos(theta);
    if (!(fabs(ct) >= cos_theta_min)) {
        return SMC_TDE_ERR_EULER_SINGULARITY;
    }
    tt = sin(theta) / ct;
    p = pqr[0];
    q = pqr[1];
    r = pqr[2];
    euler_rates[0] = p + sf * tt * q + cf * tt * r;
    euler_rates[1] = cf * q - sf * r;
    euler_rates[2] = (sf * q + cf * r) / ct;
    return SMC_TDE_OK;
}

void smc_tde_euler_to_body_rates(double phi, double theta, const double euler_rates[3], double pqr[3])
{
    double sf, cf, st, ct, dphi, dth, dpsi;
    if (euler_rates == 0 || pqr == 0) {
        return;
    }
    sf = sin(phi);
    cf = cos(phi);
    st = sin(theta);
    ct = cos(theta);
    dphi = euler_rates[0];
    dth = euler_rates[1];
    dpsi = euler_rates[2];
    pqr[0] = dphi - st * dpsi;
    pqr[1] = cf * dth + ct * sf * dpsi;
    pqr[2] = -sf * dth + ct * cf * dpsi;
}

int smc_tde_tde_error_bound(double L, const double delta_H[3], double delta[3])
{
    int i;
    if (delta_H == 0 || delta == 0) {
        return SMC_TDE_ERR_NULL;
    }
    if (!is_positive(L)) {
        return SMC_TDE_ERR_L;
    }
    for (i = 0; i < 3; i++) {
        if (!isfinite(delta_H[i])) return SMC_TDE_ERR_BOUND_NONFINITE;
        if (!(delta_H[i] >= 0.0)) return SMC_TDE_ERR_BOUND_DELTA;
    }
    for (i = 0; i < 3; i++) {
        delta[i] = L * delta_H[i];
    }
    return SMC_TDE_OK;
}

int smc_tde_reaching_time_bound(const double S0[3], const double K[3], const double delta[3],
                                double T[3], int *axis)
{
    double out[3];
    int i;
    if (axis != 0) {
        *axis = -1;
    }
    if (S0 == 0 || K == 0 || delta == 0 || T == 0) {
        return SMC_TDE_ERR_NULL;
    }
    for (i = 0; i < 3; i++) {
        int st = SMC_TDE_OK;
        if (!isfinite(S0[i]) || !isfinite(K[i]) || !isfinite(delta[i])) {
            st = SMC_TDE_ERR_BOUND_NONFINITE;
        } else if (delta[i] < 0.0) {
            st = SMC_TDE_ERR_BOUND_DELTA;
        } else if (K[i] <= delta[i]) {
            st = SMC_TDE_ERR_GAIN_CONDITION;
        }
        if (st != SMC_TDE_OK) {
            if (axis != 0) {
                *axis = i;
            }
            return st;
        }
        out[i] = fabs(S0[i]) / (K[i] - delta[i]);
    }
    for (i = 0; i < 3; i++) {
        T[i] = out[i];
    }
    return SMC_TDE_OK;
}

const char *smc_tde_status_string(int status)
{
    switch (status) {
    case SMC_TDE_OK: return "ok";
    case SMC_TDE_ERR_NULL: return "a required pointer is NULL";
    case SMC_TDE_ERR_NOT_INITIALISED: return "controller not initialised (smc_tde_init failed or was not called)";
    case SMC_TDE_ERR_LAM: return "lam[i] must be finite and > 0";
    case SMC_TDE_ERR_K: return "K[i] must be finite and > 0";
    case SMC_TDE_ERR_TS: return "Ts must be finite and > 0";
    case SMC_TDE_ERR_L: return "L must be finite and > 0";
    case SMC_TDE_ERR_IX: return "Ix must be finite and > 0";
    case SMC_TDE_ERR_IY: return "Iy must be finite and > 0";
    case SMC_TDE_ERR_IZ: return "Iz must be finite and > 0";
    case SMC_TDE_ERR_L1: return "l1 must be finite and > 0";
    case SMC_TDE_ERR_L2: return "l2 must be finite and > 0";
    case SMC_TDE_ERR_L3: return "l3 must be finite and > 0";
    case SMC_TDE_ERR_L_NOT_MULTIPLE: return "L must be a positive integer multiple of Ts";
    case SMC_TDE_ERR_DELAY_TOO_LONG: return "L/Ts exceeds SMC_TDE_MAX_DELAY (recompile with a larger one)";
    case SMC_TDE_ERR_ALPHA: return "alpha must be in (0, pi) with sin(alpha) != 0";
    case SMC_TDE_ERR_SWITCHING: return "switching must be SMC_TDE_SIGN, SMC_TDE_SAT or SMC_TDE_TANH";
    case SMC_TDE_ERR_PHI_B: return "phi_b must be > 0 (required for sat and tanh switching)";
    case SMC_TDE_ERR_USE_TDE: return "use_tde must be 0 or 1";
    case SMC_TDE_ERR_COS_THETA_MIN: return "cos_theta_min must be in (0, 1)";
    case SMC_TDE_ERR_TIME_TOLERANCE: return "time_tolerance must be > 0 (INFINITY disables the check)";
    case SMC_TDE_ERR_TDE_FILTER_TAU: return "tde_filter_tau must be finite and >= 0 (0: no filter)";
    case SMC_TDE_ERR_NONFINITE_T: return "non-finite input t; controller state left untouched";
    case SMC_TDE_ERR_NONFINITE_X1: return "non-finite input x1; controller state left untouched";
    case SMC_TDE_ERR_NONFINITE_X2: return "non-finite input x2; controller state left untouched";
    case SMC_TDE_ERR_NONFINITE_X1D: return "non-finite input x1d; controller state left untouched";
    case SMC_TDE_ERR_NONFINITE_X2D: return "non-finite input x2d; controller state left untouched";
    case SMC_TDE_ERR_NONFINITE_X2D_DOT: return "non-finite input x2d_dot; controller state left untouched";
    case SMC_TDE_ERR_NONFINITE_TAU_APPLIED: return "non-finite input tau_applied; controller state left untouched";
    case SMC_TDE_ERR_NONFINITE_OUTPUT: return "torque overflowed from finite inputs (state untouched)";
    case SMC_TDE_ERR_EULER_SINGULARITY: return "|cos(theta)| < cos_theta_min: Euler matrix W (2) not safely invertible (state untouched)";
    case SMC_TDE_ERR_SAMPLE_TIME: return "t must advance by Ts per step (state untouched; reset after a gap)";
    case SMC_TDE_ERR_NO_STEP: return "report_applied called before the first step (or after reset)";
    case SMC_TDE_ERR_ALLOCATION_SINGULAR: return "allocation (6) is singular: need sin(alpha) != 0 and l1, l2, l3 != 0";
    case SMC_TDE_ERR_BOUND_NONFINITE: return "S0, K, delta and delta_H must be finite";
    case SMC_TDE_ERR_BOUND_DELTA: return "delta and delta_H must be >= 0";
    case SMC_TDE_ERR_GAIN_CONDITION: return "gain condition (16) violated: K[i] <= delta[i]";
    default: return "unknown status";
    }
}

unsigned long smc_tde_sizeof(void) { return (unsigned long)sizeof(smc_tde_controller); }

int smc_tde_max_delay(void) { return SMC_TDE_MAX_DELAY; }

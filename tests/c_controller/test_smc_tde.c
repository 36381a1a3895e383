/*
 * Unit tests of the C controller (controller/trirotor_control/c/smc_tde.c), compiled and run by
 * tests/test_controller_c.py with -std=c99 -Wall -Wextra -Wpedantic -Wconversion -Wshadow -Werror
 * (and -fanalyzer, and again under AddressSanitizer + UBSan).
 *
 *   test_smc_tde        exit code 0: every check passed; 1: at least one failed (each is printed)
 *
 * The equality with the Python implementation is tested from Python (scenario replays, fuzz);
 * this program checks the C API on its own: status codes, state untouched after errors, reset,
 * the TDE on a matched discrete plant, the helpers.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "smc_tde.h"

static int n_checks = 0;
static int n_failed = 0;

#define CHECK(cond)                                                                      \
    do {                                                                                 \
        n_checks++;                                                                      \
        if (!(cond)) {                                                                   \
            n_failed++;                                                                  \
            printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);                       \
        }                                                                                \
    } while (0)

#define CHECK_EQ_INT(a, b)                                                               \
    do {                                                                                 \
        int a_ = (a), b_ = (b);                                                          \
        n_checks++;                                                                      \
        if (a_ != b_) {                                                                  \
            n_failed++;                                                                  \
            printf("FAIL %s:%d: %s == %d, expected %d (%s)\n", __FILE__, __LINE__, #a,   \
                   a_, b_, smc_tde_status_string(a_));                                   \
        }                                                                                \
    } while (0)

#define CHECK_CLOSE(a, b, tol)                                                           \
    do {                                                                                 \
        double a_ = (a), b_ = (b);                                                       \
        n_checks++;                                                                      \
        if (!(fabs(a_ - b_) <= (tol) * (1.0 + fabs(b_)))) {                              \
            n_failed++;                                                                  \
            printf("FAIL %s:%d: %s = %.17g, expected %.17g\n", __FILE__, __LINE__, #a,   \
                   a_, b_);                                                              \
        }                                                                                \
    } while (0)

static const double Z[3] = {0.0, 0.0, 0.0};
static const double TS = 0.003;

/* A zero-filled controller, so that memcmp also sees equal padding (the library itself never
 * needs this). */
static int init_zeroed(smc_tde_controller *c, const smc_tde_params *p, double tol)
{
    memset(c, 0, sizeof *c);
    return smc_tde_init(c, p, tol);
}

/* A few steps along a varying trajectory (like run_steps in tests/test_controller_api.py). */
static void run_steps(smc_tde_controller *c, int k0, int k1, double out[][3])
{
    int k;
    for (k = k0; k < k1; k++) {
        double x1[3] = {-0.4363 + 0.01 * k, 0.3142 - 0.005 * k, 0.3491};
        double x2[3] = {0.2 * (1 + 0.1 * k), -0.1 * (1 + 0.1 * k), 0.3 * (1 + 0.1 * k)};
        double x2d[3] = {0.1, 0.0, 0.0};
        double u[3];
        int st = smc_tde_step(c, k * TS, x1, x2, Z, x2d, Z, u);
        CHECK_EQ_INT(st, SMC_TDE_OK);
        if (out != 0) {
            memcpy(out[k - k0], u, sizeof u);
        }
    }
}

static void test_defaults(void)
{
    smc_tde_params p;
    smc_tde_controller c;
    smc_tde_params_default(&p);
    CHECK(p.lam[0] == 10.0 && p.lam[2] == 10.0 && p.K[1] == 2.0);
    CHECK(p.Ts == 0.003 && p.L == 0.003 && p.Ix == 0.111132 && p.Iy == 0.13282 && p.Iz == 0.249039);
    CHECK(p.l1 == 0.275 && p.l2 == 0.42 && p.l3 == 0.52);
    CHECK_CLOSE(p.alpha, 0.52359877559829882, 1e-16);
    CHECK(p.switching == SMC_TDE_SIGN && p.use_tde == 1 && p.phi_b == 0.0 && p.cos_theta_min == 0.05);
    CHECK(p.tde_filter_tau == 0.0);
    CHECK_EQ_INT(smc_tde_init(&c, &p, 1e-3), SMC_TDE_OK);
    CHECK(smc_tde_steps(&c) == 0 && smc_tde_last_time(&c) == 0.0);
    CHECK(smc_tde_last(&c)->u[0] == 0.0 && smc_tde_last(&c)->h_hat[2] == 0.0);
    CHECK(smc_tde_sizeof() == sizeof(smc_tde_controller));
    CHECK(smc_tde_max_delay() == SMC_TDE_MAX_DELAY);
    CHECK(strcmp(SMC_TDE_VERSION, "0.2.0") == 0 || SMC_TDE_VERSION[0] != '\0');
}

/* One bad field -> its status code; the controller is then refused everywhere. */
static void expect_param_error(void (*spoil)(smc_tde_params *), double tol, int expected, int line)
{
    smc_tde_params p;
    smc_tde_controller c;
    double u[3];
    int st;
    smc_tde_params_default(&p);
    spoil(&p);
    st = smc_tde_init(&c, &p, tol);
    n_checks++;
    if (st != expected) {
        n_failed++;
        printf("FAIL line %d: init returned %d (%s), expected %d (%s)\n", line, st,
               smc_tde_status_string(st), expected, smc_tde_status_string(expected));
    }
    if (expected != SMC_TDE_OK) {
        CHECK_EQ_INT(smc_tde_step(&c, 0.0, Z, Z, Z, Z, Z, u), SMC_TDE_ERR_NOT_INITIALISED);
        CHECK_EQ_INT(smc_tde_reset(&c), SMC_TDE_ERR_NOT_INITIALISED);
        CHECK_EQ_INT(smc_tde_report_applied(&c, Z), SMC_TDE_ERR_NOT_INITIALISED);
    }
}

static void s_lam_neg(smc_tde_params *p) { p->lam[1] = -1.0; }
static void s_lam_nan(smc_tde_params *p) { p->lam[2] = NAN; }
static void s_k_zero(smc_tde_params *p) { p->K[0] = 0.0; }
static void s_k_inf(smc_tde_params *p) { p->K[2] = INFINITY; }
static void s_ts_zero(smc_tde_params *p) { p->Ts = 0.0; }
static void s_ts_inf(smc_tde_params *p) { p->Ts = INFINITY; }
static void s_l_neg(smc_tde_params *p) { p->L = -0.003; }
static void s_ix(smc_tde_params *p) { p->Ix = -0.1; }
static void s_iy(smc_tde_params *p) { p->Iy = NAN; }
static void s_iz(smc_tde_params *p) { p->Iz = 0.0; }
static void s_l1(smc_tde_params *p) { p->l1 = 0.0; }
static void s_l2(smc_tde_params *p) { p->l2 = -1.0; }
static void s_l3(smc_tde_params *p) { p->l3 = INFINITY; }
static void s_l_half(smc_tde_params *p) { p->L = 0.0045; }
static void s_l_third(smc_tde_params *p) { p->L = 0.001; }
static void s_l_huge(smc_tde_params *p) { p->L = 1e300; p->Ts = 1e-300; }
static void s_l_rounding(smc_tde_params *p) { p->Ts = 0.001; p->L = 0.007; }
static void s_l_max(smc_tde_params *p) { p->L = SMC_TDE_MAX_DELAY * 0.003; }
static void s_l_too_long(smc_tde_params *p) { p->L = (SMC_TDE_MAX_DELAY + 1) * 0.003; }
static void s_alpha_zero(smc_tde_params *p) { p->alpha = 0.0; }
static void s_alpha_pi(smc_tde_params *p) { p->alpha = 3.14159265358979323846; }
static void s_alpha_nan(smc_tde_params *p) { p->alpha = NAN; }
static void s_switching(smc_tde_params *p) { p->switching = 3; }
static void s_tanh_no_phib(smc_tde_params *p) { p->switching = SMC_TDE_TANH; }
static void s_sat_neg_phib(smc_tde_params *p) { p->switching = SMC_TDE_SAT; p->phi_b = -1.0; }
static void s_sign_neg_phib(smc_tde_params *p) { p->phi_b = -0.1; }
static void s_sign_nan_phib(smc_tde_params *p) { p->phi_b = NAN; }
static void s_sign_phib(smc_tde_params *p) { p->phi_b = 0.1; }
static void s_tanh_phib(smc_tde_params *p) { p->switching = SMC_TDE_TANH; p->phi_b = 0.05; }
static void s_use_tde(smc_tde_params *p) { p->use_tde = 2; }
static void s_ctmin_zero(smc_tde_params *p) { p->cos_theta_min = 0.0; }
static void s_ctmin_one(smc_tde_params *p) { p->cos_theta_min = 1.0; }
static void s_filt_neg(smc_tde_params *p) { p->tde_filter_tau = -0.01; }
static void s_filt_nan(smc_tde_params *p) { p->tde_filter_tau = NAN; }
static void s_filt_inf(smc_tde_params *p) { p->tde_filter_tau = INFINITY; }
static void s_filt_ok(smc_tde_params *p) { p->tde_filter_tau = 0.01; }
static void s_none(smc_tde_params *p) { (void)p; }

static void test_parameter_errors(void)
{
    smc_tde_params p;
    smc_tde_controller c;
    expect_param_error(s_lam_neg, 1e-3, SMC_TDE_ERR_LAM, __LINE__);
    expect_param_error(s_lam_nan, 1e-3, SMC_TDE_ERR_LAM, __LINE__);
    expect_param_error(s_k_zero, 1e-3, SMC_TDE_ERR_K, __LINE__);
    expect_param_error(s_k_inf, 1e-3, SMC_TDE_ERR_K, __LINE__);
    expect_param_error(s_ts_zero, 1e-3, SMC_TDE_ERR_TS, __LINE__);
    expect_param_error(s_ts_inf, 1e-3, SMC_TDE_ERR_TS, __LINE__);
    expect_param_error(s_l_neg, 1e-3, SMC_TDE_ERR_L, __LINE__);
    expect_param_error(s_ix, 1e-3, SMC_TDE_ERR_IX, __LINE__);
    expect_param_error(s_iy, 1e-3, SMC_TDE_ERR_IY, __LINE__);
    expect_param_error(s_iz, 1e-3, SMC_TDE_ERR_IZ, __LINE__);
    expect_param_error(s_l1, 1e-3, SMC_TDE_ERR_L1, __LINE__);
    expect_param_error(s_l2, 1e-3, SMC_TDE_ERR_L2, __LINE__);
    expect_param_error(s_l3, 1e-3, SMC_TDE_ERR_L3, __LINE__);
    expect_param_error(s_l_half, 1e-3, SMC_TDE_ERR_L_NOT_MULTIPLE, __LINE__);
    expect_param_error(s_l_third, 1e-3, SMC_TDE_ERR_L_NOT_MULTIPLE, __LINE__);
    expect_param_error(s_l_huge, 1e-3, SMC_TDE_ERR_L_NOT_MULTIPLE, __LINE__);
    expect_param_error(s_l_rounding, 1e-3, SMC_TDE_OK, __LINE__);
    expect_param_error(s_l_max, 1e-3, SMC_TDE_OK, __LINE__);
    expect_param_error(s_l_too_long, 1e-3, SMC_TDE_ERR_DELAY_TOO_LONG, __LINE__);
    expect_param_error(s_alpha_zero, 1e-3, SMC_TDE_ERR_ALPHA, __LINE__);
    expect_param_error(s_alpha_pi, 1e-3, SMC_TDE_ERR_ALPHA, __LINE__);
    expect_param_error(s_alpha_nan, 1e-3, SMC_TDE_ERR_ALPHA, __LINE__);
    expect_param_error(s_switching, 1e-3, SMC_TDE_ERR_SWITCHING, __LINE__);
    expect_param_error(s_tanh_no_phib, 1e-3, SMC_TDE_ERR_PHI_B, __LINE__);
    expect_param_error(s_sat_neg_phib, 1e-3, SMC_TDE_ERR_PHI_B, __LINE__);
    expect_param_error(s_sign_neg_phib, 1e-3, SMC_TDE_ERR_PHI_B, __LINE__);
    expect_param_error(s_sign_nan_phib, 1e-3, SMC_TDE_ERR_PHI_B, __LINE__);
    expect_param_error(s_sign_phib, 1e-3, SMC_TDE_OK, __LINE__);
    expect_param_error(s_tanh_phib, 1e-3, SMC_TDE_OK, __LINE__);
    expect_param_error(s_use_tde, 1e-3, SMC_TDE_ERR_USE_TDE, __LINE__);
    expect_param_error(s_ctmin_zero, 1e-3, SMC_TDE_ERR_COS_THETA_MIN, __LINE__);
    expect_param_error(s_ctmin_one, 1e-3, SMC_TDE_ERR_COS_THETA_MIN, __LINE__);
    expect_param_error(s_filt_neg, 1e-3, SMC_TDE_ERR_TDE_FILTER_TAU, __LINE__);
    expect_param_error(s_filt_nan, 1e-3, SMC_TDE_ERR_TDE_FILTER_TAU, __LINE__);
    expect_param_error(s_filt_inf, 1e-3, SMC_TDE_ERR_TDE_FILTER_TAU, __LINE__);
    expect_param_error(s_filt_ok, 1e-3, SMC_TDE_OK, __LINE__);
    expect_param_error(s_filt_neg, 0.0, SMC_TDE_ERR_TDE_FILTER_TAU, __LINE__); /* before the tolerance */
    expect_param_error(s_none, 0.0, SMC_TDE_ERR_TIME_TOLERANCE, __LINE__);
    expect_param_error(s_none, -1.0, SMC_TDE_ERR_TIME_TOLERANCE, __LINE__);
    expect_param_error(s_none, NAN, SMC_TDE_ERR_TIME_TOLERANCE, __LINE__);
    expect_param_error(s_none, -INFINITY, SMC_TDE_ERR_TIME_TOLERANCE, __LINE__);
    expect_param_error(s_none, INFINITY, SMC_TDE_OK, __LINE__);
    /* the first failure in SmcTdeParams' order wins */
    smc_tde_params_default(&p);
    p.K[0] = -1.0;
    p.alpha = 0.0;
    CHECK_EQ_INT(smc_tde_init(&c, &p, 1e-3), SMC_TDE_ERR_K);
    CHECK_EQ_INT(smc_tde_init(0, &p, 1e-3), SMC_TDE_ERR_NULL);
    CHECK_EQ_INT(smc_tde_init(&c, 0, 1e-3), SMC_TDE_ERR_NULL);
    /* a failed init marks a previously good controller as not initialised */
    smc_tde_params_default(&p);
    CHECK_EQ_INT(smc_tde_init(&c, &p, 1e-3), SMC_TDE_OK);
    p.Ts = -1.0;
    CHECK_EQ_INT(smc_tde_init(&c, &p, 1e-3), SMC_TDE_ERR_TS);
    CHECK_EQ_INT(smc_tde_reset(&c), SMC_TDE_ERR_NOT_INITIALISED);
}

/* First step: h_hat = 0, and with x2 = 0 (N = 0) u = J W w, w = x2d' - lam e' - K sign(S). */
static void test_first_step_by_hand(void)
{
    smc_tde_params p;
    smc_tde_controller c;
    const double x1[3] = {-0.4363, 0.3142, 0.3491};
    const double x2d[3] = {0.05, -0.02, 0.01};
    const double a[3] = {0.3, -0.1, 0.2};
    double u[3], w[3], S, sf, cf, st, ct;
    int i;
    smc_tde_params_default(&p);
    CHECK_EQ_INT(smc_tde_init(&c, &p, 1e-3), SMC_TDE_OK);
    CHECK_EQ_INT(smc_tde_step(&c, 1.0, x1, Z, Z, x2d, a, u), SMC_TDE_OK);
    for (i = 0; i < 3; i++) {
        S = -x2d[i] + 10.0 * x1[i];
        w[i] = a[i] - 10.0 * (-x2d[i]) - 2.0 * (S > 0 ? 1.0 : -1.0);
        CHECK_CLOSE(smc_tde_last(&c)->S[i], S, 1e-15);
        CHECK(smc_tde_last(&c)->h_hat[i] == 0.0);
        CHECK(smc_tde_last(&c)->e[i] == x1[i]);
    }
    sf = sin(x1[0]);
    cf = cos(x1[0]);
    st = sin(x1[1]);
    ct = cos(x1[1]);
    CHECK_CLOSE(u[0], p.Ix * (w[0] - st * w[2]), 1e-14);
    CHECK_CLOSE(u[1], p.Iy * (cf * w[1] + ct * sf * w[2]), 1e-14);
    CHECK_CLOSE(u[2], p.Iz * (-sf * w[1] + ct * cf * w[2]), 1e-14);
    CHECK(smc_tde_steps(&c) == 1 && smc_tde_last_time(&c) == 1.0);
    /* sign(0) = 0: on the surface with zero reference acceleration the switching term vanishes */
    CHECK_EQ_INT(smc_tde_reset(&c), SMC_TDE_OK);
    CHECK_EQ_INT(smc_tde_step(&c, 0.0, Z, Z, Z, Z, Z, u), SMC_TDE_OK);
    CHECK(u[0] == 0.0 && u[1] == 0.0 && u[2] == 0.0);
}

/* x2' = f + g u + h = W^-1 J^-1 (u - N) + h, the matched model. */
static void plant_accel(const smc_tde_params *p, const double x1[3], const double x2[3], const double u[3],
                        const double h[3], double acc[3])
{
    double sf = sin(x1[0]), cf = cos(x1[0]), st = sin(x1[1]), ct = cos(x1[1]);
    double dphi = x2[0], dth = x2[1], dpsi = x2[2];
    double pb = dphi - st * dpsi, qb = cf * dth + ct * sf * dpsi, rb = -sf * dth + ct * cf * dpsi;
    double N1 = p->Ix * (-ct * dth * dpsi) + (p->Iz - p->Iy) * qb * rb;
    double N2 = p->Iy * (-sf * dphi * dth + (ct * cf * dphi - st * sf * dth) * dpsi) + (p->Ix - p->Iz) * rb * pb;
    double N3 = p->Iz * (-cf * dphi * dth - (st * cf * dth + ct * sf * dphi) * dpsi) + (p->Iy - p->Ix) * pb * qb;
    double v1 = (u[0] - N1) / p->Ix, v2 = (u[1] - N2) / p->Iy, v3 = (u[2] - N3) / p->Iz;
    double tt = st / ct;
    acc[0] = v1 + sf * tt * v2 + cf * tt * v3 + h[0];
    acc[1] = cf * v2 - sf * v3 + h[1];
    acc[2] = (sf * v2 + cf * v3) / ct + h[2];
}

/* On a discrete plant x2_{k+1} = x2_k + Ts (f + g u_k + h) with the nominal model, h_hat equals h
 * (to rounding) from step n on, for every delay; and the closed loop stabilises. */
static void test_tde_recovers_constant_disturbance(void)
{
    const double h[3] = {1.0, -0.8, 0.5};
    int n, k, i;
    for (n = 1; n <= 4; n++) {
        smc_tde_params p;
        smc_tde_controller c;
        double x1[3] = {-0.4363, 0.3142, 0.3491}, x2[3] = {0.0, 0.0, 0.0}, u[3], acc[3];
        double worst = 0.0;
        smc_tde_params_default(&p);
        p.L = n * TS;
        CHECK_EQ_INT(smc_tde_init(&c, &p, 1e-3), SMC_TDE_OK);
        for (k = 0; k < 1500; k++) {
            CHECK_EQ_INT(smc_tde_step(&c, k * TS, x1, x2, Z, Z, Z, u), SMC_TDE_OK);
            if (k < n) {
                for (i = 0; i < 3; i++) {
                    CHECK(smc_tde_last(&c)->h_hat[i] == 0.0);
                }
            } else {
                for (i = 0; i < 3; i++) {
                    double d = fabs(smc_tde_last(&c)->h_hat[i] - h[i]);
                    worst = d > worst ? d : worst;
                }
            }
            plant_accel(&p, x1, x2, u, h, acc);
            for (i = 0; i < 3; i++) {
                x1[i] += TS * x2[i];
                x2[i] += TS * acc[i];
            }
        }
        CHECK(worst < 1e-9);
        for (i = 0; i < 3; i++) {
            CHECK(fabs(x1[i]) < 2e-3); /* sign switching chatters within about K Ts^2 */
        }
    }
}

static void test_step_errors_leave_state_untouched(void)
{
    smc_tde_params p;
    smc_tde_controller a, b, before;
    const double good[3] = {0.1, 0.2, 0.3};
    double out_a[5][3], out_b[5][3], u[3] = {7.0, 7.0, 7.0};
    const double bad_values[3] = {NAN, INFINITY, -INFINITY};
    const int codes[6] = {SMC_TDE_ERR_NONFINITE_T, SMC_TDE_ERR_NONFINITE_X1, SMC_TDE_ERR_NONFINITE_X2,
                          SMC_TDE_ERR_NONFINITE_X1D, SMC_TDE_ERR_NONFINITE_X2D, SMC_TDE_ERR_NONFINITE_X2D_DOT};
    int arg, comp, j;
    smc_tde_params_default(&p);
    p.L = 2 * TS;
    CHECK_EQ_INT(init_zeroed(&a, &p, 1e-3), SMC_TDE_OK);
    CHECK_EQ_INT(init_zeroed(&b, &p, 1e-3), SMC_TDE_OK);
    run_steps(&a, 0, 4, 0);
    run_steps(&b, 0, 4, 0);
    memcpy(&before, &a, sizeof a);
    for (j = 0; j < 3; j++) {
        for (arg = 0; arg < 6; arg++) {
            for (comp = 0; comp < (arg == 0 ? 1 : 3); comp++) {
                double v[5][3];
                double t = 4 * TS;
                int i;
                for (i = 0; i < 5; i++) {
                    memcpy(v[i], good, sizeof good);
                }
                if (arg == 0) {
                    t = bad_values[j];
                } else {
                    v[arg - 1][comp] = bad_values[j];
                }
                CHECK_EQ_INT(smc_tde_step(&a, t, v[0], v[1], v[2], v[3], v[4], u), codes[arg]);
                CHECK(memcmp(&a, &before, sizeof a) == 0);
                CHECK(u[0] == 7.0 && u[1] == 7.0 && u[2] == 7.0);
            }
        }
    }
    {
        /* finite but overflowing: the torque is refused, not returned */
        const double huge[3] = {1e200, 1e200, -1e200};
        const double x1[3] = {0.1, 0.2, 0.3};
        const double big[3] = {1.7e308, 1.7e308, 1.7e308};
        const double sing[3] = {0.0, 1.5697963, 0.0}; /* cos = 1e-3 */
        const double sing2[3] = {0.0, -1.5707963267948966, 0.0};
        int st;
        CHECK_EQ_INT(smc_tde_step(&a, 4 * TS, x1, huge, Z, Z, Z, u), SMC_TDE_ERR_NONFINITE_OUTPUT);
        st = smc_tde_step(&a, 4 * TS, x1, big, Z, Z, Z, u); /* the input sum overflows */
        CHECK(st == SMC_TDE_ERR_NONFINITE_OUTPUT || st == SMC_TDE_ERR_NONFINITE_X2);
        CHECK_EQ_INT(smc_tde_step(&a, 4 * TS, sing, good, Z, Z, Z, u), SMC_TDE_ERR_EULER_SINGULARITY);
        CHECK_EQ_INT(smc_tde_step(&a, 4 * TS, sing2, good, Z, Z, Z, u), SMC_TDE_ERR_EULER_SINGULARITY);
        /* sample time: repeated, skipped, half-way, backwards */
        CHECK_EQ_INT(smc_tde_step(&a, 3 * TS, x1, good, Z, Z, Z, u), SMC_TDE_ERR_SAMPLE_TIME);
        CHECK_EQ_INT(smc_tde_step(&a, 5 * TS, x1, good, Z, Z, Z, u), SMC_TDE_ERR_SAMPLE_TIME);
        CHECK_EQ_INT(smc_tde_step(&a, 4.5 * TS, x1, good, Z, Z, Z, u), SMC_TDE_ERR_SAMPLE_TIME);
        CHECK_EQ_INT(smc_tde_step(&a, 0.0, x1, good, Z, Z, Z, u), SMC_TDE_ERR_SAMPLE_TIME);
        CHECK_EQ_INT(smc_tde_step(&a, 4 * TS, 0, good, Z, Z, Z, u), SMC_TDE_ERR_NULL);
        CHECK_EQ_INT(smc_tde_step(0, 4 * TS, x1, good, Z, Z, Z, u), SMC_TDE_ERR_NULL);
        CHECK_EQ_INT(smc_tde_step_packed(&a, 0, u), SMC_TDE_ERR_NULL);
        CHECK_EQ_INT(smc_tde_report_applied(&a, 0), SMC_TDE_ERR_NULL);
        {
            const double nan_tau[3] = {0.0, NAN, 0.0};
            CHECK_EQ_INT(smc_tde_report_applied(&a, nan_tau), SMC_TDE_ERR_NONFINITE_TAU_APPLIED);
        }
        CHECK(memcmp(&a, &before, sizeof a) == 0);
        CHECK(u[0] == 7.0);
    }
    /* after all refusals, a continues exactly like its twin that never saw them */
    run_steps(&a, 4, 9, out_a);
    run_steps(&b, 4, 9, out_b);
    CHECK(memcmp(out_a, out_b, sizeof out_a) == 0);
    CHECK(memcmp(&a, &b, sizeof a) == 0);
}

static void test_timing(void)
{
    smc_tde_params p;
    smc_tde_controller c;
    double u[3], t;
    const double x1[3] = {0.1, 0.2, 0.3};
    int k;
    smc_tde_params_default(&p);
    CHECK_EQ_INT(smc_tde_init(&c, &p, 1e-3), SMC_TDE_OK);
    CHECK_EQ_INT(smc_tde_step(&c, 10.0, x1, Z, Z, Z, Z, u), SMC_TDE_OK);       /* any start time */
    CHECK_EQ_INT(smc_tde_step(&c, 10.0 + TS + 2e-6, x1, Z, Z, Z, Z, u), SMC_TDE_OK); /* 2 us jitter */
    CHECK_EQ_INT(smc_tde_step(&c, 10.0 + 2 * TS + 6e-6, x1, Z, Z, Z, Z, u), SMC_TDE_ERR_SAMPLE_TIME); /* 4 us */
    CHECK_EQ_INT(smc_tde_step(&c, 10.0 + 2 * TS + 4e-6, x1, Z, Z, Z, Z, u), SMC_TDE_OK);
    CHECK_EQ_INT(smc_tde_reset(&c), SMC_TDE_OK);
    t = 0.0;
    for (k = 0; k < 5000; k++) { /* accumulated float time passes */
        CHECK_EQ_INT(smc_tde_step(&c, t, x1, Z, Z, Z, Z, u), SMC_TDE_OK);
        t += TS;
    }
    CHECK_EQ_INT(smc_tde_init(&c, &p, INFINITY), SMC_TDE_OK); /* check off */
    CHECK_EQ_INT(smc_tde_step(&c, 0.0, x1, Z, Z, Z, Z, u), SMC_TDE_OK);
    CHECK_EQ_INT(smc_tde_step(&c, 5.0, x1, Z, Z, Z, Z, u), SMC_TDE_OK);
    CHECK_EQ_INT(smc_tde_step(&c, 5.0, x1, Z, Z, Z, Z, u), SMC_TDE_OK);
}

static void test_reset_equals_fresh(void)
{
    smc_tde_params p;
    smc_tde_controller used, fresh;
    double out_u[8][3], out_f[8][3];
    const double tau[3] = {0.0, 0.0, 0.0};
    smc_tde_params_default(&p);
    p.L = 3 * TS;
    p.switching = SMC_TDE_TANH;
    p.phi_b = 0.1;
    CHECK_EQ_INT(init_zeroed(&used, &p, 1e-3), SMC_TDE_OK);
    CHECK_EQ_INT(init_zeroed(&fresh, &p, 1e-3), SMC_TDE_OK);
    run_steps(&used, 0, 7, 0);
    CHECK_EQ_INT(smc_tde_report_applied(&used, tau), SMC_TDE_OK);
    CHECK_EQ_INT(smc_tde_reset(&used), SMC_TDE_OK);
    CHECK(memcmp(&used, &fresh, sizeof used) == 0);
    CHECK_EQ_INT(smc_tde_report_applied(&used, tau), SMC_TDE_ERR_NO_STEP);
    run_steps(&used, 0, 8, out_u);
    run_steps(&fresh, 0, 8, out_f);
    CHECK(memcmp(out_u, out_f, sizeof out_u) == 0);
}

/* Reporting u_applied instead of u adds g(x_0) (u - u_applied) = W^-1 J^-1 (u - u_applied) to h_hat. */
static void test_report_applied(void)
{
    int n;
    for (n = 1; n <= 4; n++) {
        smc_tde_params p;
        smc_tde_controller a, b;
        double ua[3], ub[3], applied[3], d[3], x1[3], x2[3], expect[3];
        double sf, cf, tt, ct;
        int k, i;
        smc_tde_params_default(&p);
        p.L = n * TS;
        CHECK_EQ_INT(smc_tde_init(&a, &p, 1e-3), SMC_TDE_OK);
        CHECK_EQ_INT(smc_tde_init(&b, &p, 1e-3), SMC_TDE_OK);
        for (k = 0; k <= n; k++) {
            x1[0] = 0.1 * k;
            x1[1] = -0.05 * k;
            x1[2] = 0.02 * k;
            x2[0] = 0.3;
            x2[1] = -0.2 + 0.1 * k;
            x2[2] = 0.1;
            CHECK_EQ_INT(smc_tde_step(&a, k * TS, x1, x2, Z, Z, Z, ua), SMC_TDE_OK);
            CHECK_EQ_INT(smc_tde_step(&b, k * TS, x1, x2, Z, Z, Z, ub), SMC_TDE_OK);
            if (k == 0) {
                applied[0] = 0.5 * ub[0];
                applied[1] = ub[1] - 0.1;
                applied[2] = fmax(fmin(ub[2], 0.05), -0.05);
                CHECK_EQ_INT(smc_tde_report_applied(&b, ub), SMC_TDE_OK); /* overridden below */
                CHECK_EQ_INT(smc_tde_report_applied(&b, applied), SMC_TDE_OK);
                CHECK(memcmp(smc_tde_last(&b)->u, ub, sizeof ub) == 0);
                CHECK(memcmp(smc_tde_last(&b)->u_applied, applied, sizeof applied) == 0);
                CHECK(memcmp(smc_tde_last(&a)->u_applied, ua, sizeof ua) == 0);
                for (i = 0; i < 3; i++) {
                    d[i] = (ub[i] - applied[i]) / (i == 0 ? p.Ix : i == 1 ? p.Iy : p.Iz);
                }
            }
        }
        sf = sin(0.0);
        cf = cos(0.0);
        ct = cos(0.0);
        tt = tan(0.0);
        expect[0] = smc_tde_last(&a)->h_hat[0] + d[0] + sf * tt * d[1] + cf * tt * d[2];
        expect[1] = smc_tde_last(&a)->h_hat[1] + cf * d[1] - sf * d[2];
        expect[2] = smc_tde_last(&a)->h_hat[2] + (sf * d[1] + cf * d[2]) / ct;
        for (i = 0; i < 3; i++) {
            CHECK_CLOSE(smc_tde_last(&b)->h_hat[i], expect[i], 1e-12);
        }
    }
}

static void test_use_tde_off_and_modes(void)
{
    smc_tde_params p;
    smc_tde_controller c;
    double out[6][3];
    int k, i, mode;
    for (mode = 0; mode < 3; mode++) {
        smc_tde_params_default(&p);
        p.use_tde = 0;
        p.L = 2 * TS;
        p.switching = mode;
        p.phi_b = mode == SMC_TDE_SIGN ? 0.0 : 0.05;
        CHECK_EQ_INT(smc_tde_init(&c, &p, 1e-3), SMC_TDE_OK);
        run_steps(&c, 0, 6, out);
        for (i = 0; i < 3; i++) {
            CHECK(smc_tde_last(&c)->h_hat[i] == 0.0);
        }
        for (k = 0; k < 6; k++) {
            CHECK(isfinite(out[k][0]) && isfinite(out[k][1]) && isfinite(out[k][2]));
        }
    }
    /* sat: |S| >= phi_b saturates at K; inside the layer linear */
    {
        const double x1a[3] = {0.001, 0.0, -0.001}, x1b[3] = {0.5, 0.0, -0.5};
        double ua[3], ub[3];
        smc_tde_params_default(&p);
        p.switching = SMC_TDE_SAT;
        p.phi_b = 0.05;
        CHECK_EQ_INT(smc_tde_init(&c, &p, INFINITY), SMC_TDE_OK);
        CHECK_EQ_INT(smc_tde_step(&c, 0.0, x1a, Z, Z, Z, Z, ua), SMC_TDE_OK);
        /* S = 10 * 0.001 = 0.01, sw = K * 0.2 = 0.4; u_phi = Ix * (-sw) with theta = 0 */
        CHECK_CLOSE(ua[0], -0.111132 * 0.4, 1e-14);
        CHECK_CLOSE(ua[2], 0.249039 * cos(0.001) * 0.4, 1e-14);
        CHECK_EQ_INT(smc_tde_reset(&c), SMC_TDE_OK); /* h_hat = 0 again */
        CHECK_EQ_INT(smc_tde_step(&c, 0.0, x1b, Z, Z, Z, Z, ub), SMC_TDE_OK);
        CHECK_CLOSE(ub[0], -0.111132 * 2.0, 1e-14);
        CHECK_CLOSE(ub[2], 0.249039 * cos(0.5) * 2.0, 1e-14);
    }
}

static void test_two_controllers_are_independent(void)
{
    smc_tde_params p, q;
    smc_tde_controller a, b, a2, b2;
    double oa[6][3], ob[6][3], oa2[6][3], ob2[6][3];
    int k;
    smc_tde_params_default(&p);
    p.L = 2 * TS;
    smc_tde_params_default(&q);
    q.switching = SMC_TDE_TANH;
    q.phi_b = 0.2;
    CHECK_EQ_INT(smc_tde_init(&a, &p, 1e-3), SMC_TDE_OK);
    CHECK_EQ_INT(smc_tde_init(&b, &q, 1e-3), SMC_TDE_OK);
    for (k = 0; k < 6; k++) { /* interleaved */
        run_steps(&a, k, k + 1, oa + k);
        run_steps(&b, k, k + 1, ob + k);
    }
    CHECK_EQ_INT(smc_tde_init(&a2, &p, 1e-3), SMC_TDE_OK);
    CHECK_EQ_INT(smc_tde_init(&b2, &q, 1e-3), SMC_TDE_OK);
    run_steps(&a2, 0, 6, oa2);
    run_steps(&b2, 0, 6, ob2);
    CHECK(memcmp(oa, oa2, sizeof oa) == 0 && memcmp(ob, ob2, sizeof ob) == 0);
}

static void test_allocation(void)
{
    const double alphas[4] = {0.3, 0.52359877559829882, 1.2, 2.5};
    const double tau[3] = {0.3, -0.7, 0.45};
    double f[3], back[3];
    int i, j;
    for (j = 0; j < 4; j++) {
        CHECK_EQ_INT(smc_tde_torques_to_thrusts(tau, 0.275, 0.42, 0.52, alphas[j], f), SMC_TDE_OK);
        smc_tde_thrusts_to_torques(f, 0.275, 0.42, 0.52, alphas[j], back);
        for (i = 0; i < 3; i++) {
            CHECK_CLOSE(back[i], tau[i], 1e-12);
        }
    }
    /* eq. (3)-(5) by hand */
    {
        const double ff[3] = {2.0, 1.0, 3.0};
        double a = 0.5;
        smc_tde_thrusts_to_torques(ff, 0.275, 0.42, 0.52, a, back);
        CHECK_CLOSE(back[0], 0.42 * (2.0 - 1.0), 1e-15);
        CHECK_CLOSE(back[1], -0.275 * 3.0 + 0.52 * cos(a) * 3.0, 1e-15);
        CHECK_CLOSE(back[2], -0.52 * sin(a) * 3.0, 1e-15);
    }
    CHECK_EQ_INT(smc_tde_torques_to_thrusts(tau, 0.275, 0.0, 0.52, 0.5, f), SMC_TDE_ERR_ALLOCATION_SINGULAR);
    CHECK_EQ_INT(smc_tde_torques_to_thrusts(tau, 0.275, 0.42, 0.52, 0.0, f), SMC_TDE_ERR_ALLOCATION_SINGULAR);
    CHECK_EQ_INT(smc_tde_torques_to_thrusts(0, 0.275, 0.42, 0.52, 0.5, f), SMC_TDE_ERR_NULL);
    {
        smc_tde_params p;
        smc_tde_controller c;
        const double x1[3] = {0.1, -0.2, 0.3};
        double u[3], fc[3], fd[3];
        smc_tde_params_default(&p);
        CHECK_EQ_INT(smc_tde_init(&c, &p, 1e-3), SMC_TDE_OK);
        CHECK_EQ_INT(smc_tde_step(&c, 0.0, x1, Z, Z, Z, Z, u), SMC_TDE_OK);
        CHECK_EQ_INT(smc_tde_thrusts(&c, fc), SMC_TDE_OK);
        CHECK_EQ_INT(smc_tde_torques_to_thrusts(u, p.l1, p.l2, p.l3, p.alpha, fd), SMC_TDE_OK);
        CHECK(memcmp(fc, fd, sizeof fc) == 0);
    }
}

static void test_euler_rates(void)
{
    const double att[3][2] = {{0.3, -0.4}, {-1.0, 1.2}, {2.5, 0.1}};
    const double pqr[3] = {0.2, -0.7, 1.1};
    double er[3], back[3];
    int j, i;
    for (j = 0; j < 3; j++) {
        CHECK_EQ_INT(smc_tde_body_to_euler_rates(att[j][0], att[j][1], pqr, 0.05, er), SMC_TDE_OK);
        smc_tde_euler_to_body_rates(att[j][0], att[j][1], er, back);
        for (i = 0; i < 3; i++) {
            CHECK_CLOSE(back[i], pqr[i], 1e-13);
        }
    }
    /* level attitude: body rates are Euler rates */
    CHECK_EQ_INT(smc_tde_body_to_euler_rates(0.0, 0.0, pqr, 0.05, er), SMC_TDE_OK);
    CHECK(er[0] == pqr[0] && er[1] == pqr[1] && er[2] == pqr[2]);
    /* pure yaw at pitch theta: psi_dot = r / cos(theta), phi_dot = tan(theta) r */
    {
        const double r_only[3] = {0.0, 0.0, 1.0};
        CHECK_EQ_INT(smc_tde_body_to_euler_rates(0.0, 0.5, r_only, 0.05, er), SMC_TDE_OK);
        CHECK_CLOSE(er[0], tan(0.5), 1e-15);
        CHECK_CLOSE(er[2], 1.0 / cos(0.5), 1e-15);
    }
    CHECK_EQ_INT(smc_tde_body_to_euler_rates(0.0, 1.5707963267948966, pqr, 0.05, er),
                 SMC_TDE_ERR_EULER_SINGULARITY);
    CHECK_EQ_INT(smc_tde_body_to_euler_rates(0.0, 0.0, pqr, NAN, er), SMC_TDE_ERR_EULER_SINGULARITY);
    CHECK_EQ_INT(smc_tde_body_to_euler_rates(0.0, 0.0, 0, 0.05, er), SMC_TDE_ERR_NULL);
}

static void test_theory(void)
{
    const double S0[3] = {-4.363, 3.142, 3.491}, K[3] = {2.0, 2.0, 2.0}, dH[3] = {10.0, 0.0, 100.0};
    double delta[3], T[3] = {-1.0, -1.0, -1.0};
    int axis = 99;
    CHECK_EQ_INT(smc_tde_tde_error_bound(0.003, dH, delta), SMC_TDE_OK);
    CHECK(delta[0] == 0.003 * 10.0 && delta[1] == 0.0 && delta[2] == 0.003 * 100.0);
    CHECK_EQ_INT(smc_tde_reaching_time_bound(S0, K, Z, T, &axis), SMC_TDE_OK);
    CHECK(axis == -1);
    CHECK_CLOSE(T[0], 4.363 / 2.0, 1e-15);
    CHECK_CLOSE(T[1], 3.142 / 2.0, 1e-15);
    CHECK_CLOSE(T[2], 3.491 / 2.0, 1e-15);
    CHECK_EQ_INT(smc_tde_reaching_time_bound(S0, K, delta, T, &axis), SMC_TDE_OK);
    CHECK_CLOSE(T[2], 3.491 / (2.0 - 0.3), 1e-15);
    {
        const double d2[3] = {0.1, 2.0, 0.1}, dneg[3] = {0.0, 0.0, -1.0}, dnan[3] = {NAN, 0.0, 0.0};
        T[0] = -1.0;
        CHECK_EQ_INT(smc_tde_reaching_time_bound(S0, K, d2, T, &axis), SMC_TDE_ERR_GAIN_CONDITION);
        CHECK(axis == 1 && T[0] == -1.0); /* nothing written on failure */
        CHECK_EQ_INT(smc_tde_reaching_time_bound(S0, K, dneg, T, &axis), SMC_TDE_ERR_BOUND_DELTA);
        CHECK(axis == 2);
        CHECK_EQ_INT(smc_tde_reaching_time_bound(S0, K, dnan, T, 0), SMC_TDE_ERR_BOUND_NONFINITE);
        CHECK_EQ_INT(smc_tde_tde_error_bound(0.0, dH, delta), SMC_TDE_ERR_L);
        CHECK_EQ_INT(smc_tde_tde_error_bound(0.003, dneg, delta), SMC_TDE_ERR_BOUND_DELTA);
        CHECK_EQ_INT(smc_tde_tde_error_bound(0.003, dnan, delta), SMC_TDE_ERR_BOUND_NONFINITE);
    }
}

static void test_status_strings(void)
{
    int s;
    for (s = -70; s <= 0; s++) {
        const char *text = smc_tde_status_string(s);
        CHECK(text != 0 && text[0] != '\0');
    }
    CHECK(strcmp(smc_tde_status_string(SMC_TDE_OK), "ok") == 0);
    CHECK(strcmp(smc_tde_status_string(-3), "unknown status") == 0);
    CHECK(strcmp(smc_tde_status_string(SMC_TDE_ERR_L_NOT_MULTIPLE), "unknown status") != 0);
    CHECK(smc_tde_last(0) == 0 && smc_tde_steps(0) == 0 && smc_tde_last_time(0) == 0.0);
}

/* The h_hat low-pass: with the same reported torques, the filtered controller's h_hat is the
 * recurrence a y + (1 - a) x applied to the unfiltered one's, started at the first estimate; reset
 * restarts it; an error leaves it untouched. */
static void test_tde_filter(void)
{
    smc_tde_params p;
    smc_tde_controller raw, filt, again;
    double y[3] = {0.0, 0.0, 0.0};
    double a, b;
    int k, i, n = 3;
    smc_tde_params_default(&p);
    p.L = n * TS;
    CHECK_EQ_INT(init_zeroed(&raw, &p, 1e-3), SMC_TDE_OK);
    p.tde_filter_tau = 0.012;
    CHECK_EQ_INT(init_zeroed(&filt, &p, 1e-3), SMC_TDE_OK);
    CHECK_EQ_INT(init_zeroed(&again, &p, 1e-3), SMC_TDE_OK);
    a = exp(-TS / 0.012);
    b = -expm1(-TS / 0.012);
    CHECK_CLOSE(a + b, 1.0, 1e-15);
    for (k = 0; k < 40; k++) {
        double x1[3] = {0.1 * sin(0.3 * k), 0.2 - 0.004 * k, 0.05};
        double x2[3] = {0.5 * cos(0.7 * k), -0.3 * sin(1.1 * k), 0.01 * k};
        double tau[3] = {0.05 * sin(0.9 * k), -0.02, 0.03 * cos(0.4 * k)};
        const double *hr, *hf;
        CHECK_EQ_INT(smc_tde_step(&raw, k * TS, x1, x2, Z, Z, Z, 0), SMC_TDE_OK);
        CHECK_EQ_INT(smc_tde_step(&filt, k * TS, x1, x2, Z, Z, Z, 0), SMC_TDE_OK);
        CHECK_EQ_INT(smc_tde_report_applied(&raw, tau), SMC_TDE_OK);
        CHECK_EQ_INT(smc_tde_report_applied(&filt, tau), SMC_TDE_OK);
        hr = smc_tde_last(&raw)->h_hat;
        hf = smc_tde_last(&filt)->h_hat;
        for (i = 0; i < 3; i++) {
            if (k < n) {
                CHECK(hf[i] == 0.0 && hr[i] == 0.0);
            } else {
                y[i] = k == n ? hr[i] : a * y[i] + b * hr[i];
                CHECK(hf[i] == y[i]);
            }
        }
        if (k == 20) { /* a refused step changes nothing, the filter state included */
            smc_tde_controller before = filt;
            double bad[3] = {NAN, 0.0, 0.0};
            CHECK_EQ_INT(smc_tde_step(&filt, (k + 1) * TS, bad, x2, Z, Z, Z, 0), SMC_TDE_ERR_NONFINITE_X1);
            CHECK(memcmp(&before, &filt, sizeof filt) == 0);
        }
    }
    CHECK(y[0] != 0.0 && y[2] != 0.0);
    CHECK_EQ_INT(smc_tde_reset(&filt), SMC_TDE_OK);
    CHECK(memcmp(&filt, &again, sizeof filt) == 0);
}

int main(void)
{
    test_defaults();
    test_parameter_errors();
    test_first_step_by_hand();
    test_tde_recovers_constant_disturbance();
    test_step_errors_leave_state_untouched();
    test_timing();
    test_reset_equals_fresh();
    test_report_applied();
    test_use_tde_off_and_modes();
    test_tde_filter();
    test_two_controllers_are_independent();
    test_allocation();
    test_euler_rates();
    test_theory();
    test_status_strings();
    printf("%d checks, %d failed\n", n_checks, n_failed);
    return n_failed == 0 ? 0 : 1;
}

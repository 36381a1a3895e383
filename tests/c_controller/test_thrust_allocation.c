/*
 * Unit tests of the C thrust allocator (controller/trirotor_control/c/thrust_allocation.c), compiled and run by
 * tests/test_controller_c.py with the strict warning set (and -fanalyzer, and under AddressSanitizer
 * + UBSan). Exit code 0: every check passed. The equality with the Python ThrustAllocator is tested
 * from Python (tests/test_thrust_allocation.py); this program checks the C API on its own: status
 * codes, the round trip inside the limits, the saturation priority, no NaN on extreme demands.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "thrust_allocation.h"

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
                   a_, b_, thrust_alloc_status_string(a_));                              \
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

/* The limits of tests/test_thrust_allocation.py (LIMITS). */
static void limits(thrust_alloc_params *p)
{
    thrust_alloc_params_default(p);
    p->f_min = 0.5;
    p->f_max = 9.0;
    p->alpha_min = -0.6;
    p->alpha_max = 0.6;
}

/* A deterministic uniform draw in [lo, hi) (64-bit LCG; no rand() state shared with anyone). */
static double uniform(unsigned long long *s, double lo, double hi)
{
    *s = *s * 6364136223846793005ULL + 1442695040888963407ULL;
    return lo + (hi - lo) * (double)(*s >> 11) / 9007199254740992.0;
}

static int inside(const thrust_alloc_params *p, const thrust_alloc_result *r)
{
    double tol = 1e-9;
    return r->f[0] >= p->f_min - tol && r->f[0] <= p->f_max + tol && r->f[1] >= p->f_min - tol
           && r->f[1] <= p->f_max + tol && r->f[2] >= p->f_min - tol && r->f[2] <= p->f_max + tol
           && r->alpha >= p->alpha_min - tol && r->alpha <= p->alpha_max + tol;
}

static void test_hover(void)
{
    thrust_alloc_params p;
    thrust_alloc a;
    thrust_alloc_result r;
    double T;
    thrust_alloc_params_default(&p);
    CHECK_EQ_INT(thrust_alloc_init(&a, &p), THRUST_ALLOC_OK);
    T = thrust_alloc_hover_thrust(&a);
    CHECK_CLOSE(T, 1.5 * 9.80665, 1e-15);
    CHECK_EQ_INT(thrust_alloc_allocate(&a, Z, T, &r), THRUST_ALLOC_OK);
    CHECK_CLOSE(r.f[0], T * 0.52 / (2 * (0.275 + 0.52)), 1e-15);
    CHECK(r.f[0] == r.f[1] && r.alpha == 0.0 && !signbit(r.alpha) && r.limited == 0);
    CHECK_CLOSE(r.f[2], T * 0.275 / (0.275 + 0.52), 1e-15);
    CHECK_CLOSE(r.T, T, 1e-15);
}

static void test_round_trip_inside_limits(void)
{
    thrust_alloc_params p;
    thrust_alloc a;
    unsigned long long s = 12;
    int k, i;
    limits(&p);
    CHECK_EQ_INT(thrust_alloc_init(&a, &p), THRUST_ALLOC_OK);
    for (k = 0; k < 3000; k++) {
        double f[3], tau[3], T, alpha;
        thrust_alloc_result r;
        for (i = 0; i < 3; i++) {
            f[i] = uniform(&s, 0.5, 9.0);
        }
        alpha = uniform(&s, -0.6, 0.6);
        CHECK_EQ_INT(thrust_alloc_forward(f, alpha, p.l1, p.l2, p.l3, tau, &T), THRUST_ALLOC_OK);
        CHECK_EQ_INT(thrust_alloc_allocate(&a, tau, T, &r), THRUST_ALLOC_OK);
        CHECK(r.limited == 0);
        for (i = 0; i < 3; i++) {
            CHECK(fabs(r.f[i] - f[i]) <= 1e-12 && fabs(r.tau[i] - tau[i]) <= 1e-12);
        }
        CHECK(fabs(r.alpha - alpha) <= 1e-12 && fabs(r.T - T) <= 1e-12);
    }
}

static void test_priority(void)
{
    thrust_alloc_params p;
    thrust_alloc a;
    thrust_alloc_result r;
    const double yaw[3] = {0.2, -0.1, 3.0}, roll[3] = {5.0, -1.0, 0.0};
    limits(&p);
    CHECK_EQ_INT(thrust_alloc_init(&a, &p), THRUST_ALLOC_OK);
    /* thrust gives way first */
    CHECK_EQ_INT(thrust_alloc_allocate(&a, Z, 40.0, &r), THRUST_ALLOC_OK);
    CHECK(r.limited == THRUST_ALLOC_THRUST && r.T < 40.0 && fabs(r.tau[0]) + fabs(r.tau[1]) + fabs(r.tau[2]) < 1e-12);
    /* yaw before roll and pitch: 3 N m needs more than f_max sin(0.6) at the tail */
    CHECK_EQ_INT(thrust_alloc_allocate(&a, yaw, thrust_alloc_hover_thrust(&a), &r), THRUST_ALLOC_OK);
    CHECK((r.limited & THRUST_ALLOC_YAW) && !(r.limited & (THRUST_ALLOC_ROLL | THRUST_ALLOC_PITCH)));
    CHECK_CLOSE(r.tau[0], 0.2, 1e-12);
    CHECK_CLOSE(r.tau[1], -0.1, 1e-12);
    CHECK_CLOSE(r.alpha, -0.6, 1e-12);
    CHECK_CLOSE(r.tau[2], 0.52 * 9.0 * sin(0.6), 1e-12);
    /* roll beyond the rotors: roll and pitch scaled together, direction kept */
    CHECK_EQ_INT(thrust_alloc_allocate(&a, roll, thrust_alloc_hover_thrust(&a), &r), THRUST_ALLOC_OK);
    CHECK((r.limited & THRUST_ALLOC_ROLL) && (r.limited & THRUST_ALLOC_PITCH));
    CHECK_CLOSE(r.tau[0], 0.42 * 8.5, 1e-9);
    CHECK_CLOSE(r.tau[1] / r.tau[0], -1.0 / 5.0, 1e-9);
    CHECK(inside(&p, &r));
}

static void test_extremes_never_nan(void)
{
    thrust_alloc_params p;
    thrust_alloc a;
    static const double demands[][4] = {{0, 0, 0, 0}, {1, -2, 3, 0}, {0, 0, 0, -10}, {50, 50, 50, 1e4},
                                        {-50, 30, -40, 0}, {0, 0, 1e-300, 0}, {1e6, -1e6, 1e6, 1e6}};
    int cfg, k;
    for (cfg = 0; cfg < 4; cfg++) {
        limits(&p);
        if (cfg == 1) {
            p.alpha_min = 0.0;
            p.alpha_max = 0.5;
            p.f_min = 0.0;
        } else if (cfg == 2) {
            p.alpha_min = -0.5;
            p.alpha_max = 0.0;
            p.f_min = 1.0;
        } else if (cfg == 3) {
            p.f_min = -INFINITY;
            p.alpha_min = -INFINITY;
            p.alpha_max = INFINITY;
        }
        CHECK_EQ_INT(thrust_alloc_init(&a, &p), THRUST_ALLOC_OK);
        for (k = 0; k < (int)(sizeof demands / sizeof demands[0]); k++) {
            thrust_alloc_result r;
            CHECK_EQ_INT(thrust_alloc_allocate(&a, demands[k], demands[k][3], &r), THRUST_ALLOC_OK);
            CHECK(isfinite(r.f[0]) && isfinite(r.f[1]) && isfinite(r.f[2]) && isfinite(r.alpha));
            CHECK(isfinite(r.tau[0]) && isfinite(r.tau[1]) && isfinite(r.tau[2]) && isfinite(r.T));
            if (cfg != 3) {
                CHECK(inside(&a.p, &r));
            }
        }
    }
}


static int init_with(double *field, double value, thrust_alloc_params *p, thrust_alloc *a)
{
    *field = value;
    return thrust_alloc_init(a, p);
}

static void test_parameter_and_input_errors(void)
{
    thrust_alloc_params p;
    thrust_alloc a;
    thrust_alloc_result r, before;
    const double nan_tau[3] = {0.0, NAN, 0.0};
#define BAD(field, value, code)                                                          \
    do {                                                                                 \
        limits(&p);                                                                      \
        CHECK_EQ_INT(init_with(&p.field, value, &p, &a), code);                          \
        CHECK_EQ_INT(thrust_alloc_allocate(&a, Z, 1.0, &r), THRUST_ALLOC_ERR_NOT_INITIALISED); \
    } while (0)
    BAD(l1, 0.0, THRUST_ALLOC_ERR_L1);
    BAD(l2, -1.0, THRUST_ALLOC_ERR_L2);
    BAD(l3, INFINITY, THRUST_ALLOC_ERR_L3);
    BAD(mass, 0.0, THRUST_ALLOC_ERR_MASS);
    BAD(g, NAN, THRUST_ALLOC_ERR_G);
    BAD(f_min, NAN, THRUST_ALLOC_ERR_F_MIN);
    BAD(f_min, INFINITY, THRUST_ALLOC_ERR_F_MIN);
    BAD(f_max, -INFINITY, THRUST_ALLOC_ERR_F_MAX);
    BAD(f_max, 0.4, THRUST_ALLOC_ERR_F_MAX); /* <= f_min */
    BAD(alpha_min, -2.0, THRUST_ALLOC_ERR_ALPHA_MIN);
    BAD(alpha_min, INFINITY, THRUST_ALLOC_ERR_ALPHA_MIN);
    BAD(alpha_max, 2.0, THRUST_ALLOC_ERR_ALPHA_MAX);
    BAD(alpha_max, -0.7, THRUST_ALLOC_ERR_ALPHA_MAX); /* <= alpha_min */
    BAD(alpha_rest, NAN, THRUST_ALLOC_ERR_ALPHA_REST);
#undef BAD
    thrust_alloc_params_default(&p);
    p.f_max = 0.0; /* f_max > max(f_min, 0) even without f_min */
    CHECK_EQ_INT(thrust_alloc_init(&a, &p), THRUST_ALLOC_ERR_F_MAX);
    thrust_alloc_params_default(&p);
    p.alpha_min = 5.0; /* a given alpha_min makes the allocator limited, so its range is checked */
    CHECK_EQ_INT(thrust_alloc_init(&a, &p), THRUST_ALLOC_ERR_ALPHA_MIN);
    CHECK_EQ_INT(thrust_alloc_init(0, &p), THRUST_ALLOC_ERR_NULL);
    CHECK_EQ_INT(thrust_alloc_init(&a, 0), THRUST_ALLOC_ERR_NULL);
    CHECK(isnan(thrust_alloc_hover_thrust(&a)) && isnan(thrust_alloc_hover_thrust(0)));
    /* bad inputs: nothing written */
    limits(&p);
    CHECK_EQ_INT(thrust_alloc_init(&a, &p), THRUST_ALLOC_OK);
    memset(&r, 0x5a, sizeof r);
    before = r;
    CHECK_EQ_INT(thrust_alloc_allocate(&a, nan_tau, 1.0, &r), THRUST_ALLOC_ERR_NONFINITE_TAU);
    CHECK_EQ_INT(thrust_alloc_allocate(&a, Z, INFINITY, &r), THRUST_ALLOC_ERR_NONFINITE_T);
    CHECK_EQ_INT(thrust_alloc_allocate(&a, 0, 1.0, &r), THRUST_ALLOC_ERR_NULL);
    CHECK_EQ_INT(thrust_alloc_allocate(&a, Z, 1.0, 0), THRUST_ALLOC_ERR_NULL);
    CHECK(memcmp(&r, &before, sizeof r) == 0);
    CHECK_EQ_INT(thrust_alloc_forward(0, 0.0, 1.0, 1.0, 1.0, r.tau, 0), THRUST_ALLOC_ERR_NULL);
    CHECK_EQ_INT(thrust_alloc_closed_form(Z, 1.0, 1.0, 1.0, 1.0, 0.0, r.f, 0), THRUST_ALLOC_ERR_NULL);
    CHECK(strcmp(thrust_alloc_status_string(THRUST_ALLOC_ERR_ALPHA_MAX), "unknown status") != 0);
    CHECK(strcmp(thrust_alloc_status_string(12345), "unknown status") == 0);
}

/* thrust_alloc_norm2: exact cases, signed zeros, NaN, and the scaled branches (no overflow or
 * underflow of the squares); the equality with Python's norm2 on random inputs is tested from Python. */
static void test_norm2(void)
{
    CHECK(thrust_alloc_norm2(3.0, 4.0) == 5.0);
    CHECK(thrust_alloc_norm2(-3.0, 4.0) == 5.0);
    CHECK(thrust_alloc_norm2(0.0, -2.5) == 2.5);
    CHECK(thrust_alloc_norm2(0.0, 0.0) == 0.0 && !signbit(thrust_alloc_norm2(-0.0, -0.0)));
    CHECK(isnan(thrust_alloc_norm2(NAN, 1.0)));
    CHECK(thrust_alloc_norm2(1e308, 1e308) == 1.4142135623730951e308);
    CHECK(thrust_alloc_norm2(ldexp(3.0, 600), ldexp(4.0, 600)) == ldexp(5.0, 600));
    CHECK(thrust_alloc_norm2(ldexp(3.0, -600), ldexp(-4.0, -600)) == ldexp(5.0, -600));
    CHECK(thrust_alloc_norm2(3e-320, 4e-320) == 5e-320);
}

int main(void)
{
    test_norm2();
    test_hover();
    test_round_trip_inside_limits();
    test_priority();
    test_extremes_never_nan();
    test_parameter_and_input_errors();
    printf("%d checks, %d failed\n", n_checks, n_failed);
    return n_failed == 0 ? 0 : 1;
}

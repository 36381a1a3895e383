/*
 * The control law of the controller FMU: controller/trirotor_control/c/smc_tde.c, compiled here
 * with its libm functions referenced weakly, so that a binary linked without -lm (fmpy's CMake
 * build of sources/ links none) loads in a process without libm, as the plant's does (trig.c):
 *   - where the process has libm (every Python, every tool linked with it), the law calls libm's
 *     own functions: the commands are bit for bit those of the -lm build and of the Python law;
 *   - where it has not (FMUComplianceChecker, tests/c importers), our fallbacks run: sin and cos of
 *     trig.c (1 ulp), exp, expm1, tanh within a few ulp, floor and fmax exact.
 * The law's calls are redirected to the wrappers below by function-like macros defined after
 * <math.h> (smc_tde.c's own #include <math.h> is then a no-op); nothing else of smc_tde.c changes.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "trig.h"

#if defined(__GNUC__) && defined(__ELF__) && !defined(TRIROTOR_NO_WEAK_LIBM)
#define LAW_WEAK_LIBM 1
#pragma weak exp
#pragma weak expm1
#pragma weak tanh
#pragma weak floor
#pragma weak fmax
#define HAS(f) (&f != NULL)
#else
#define HAS(f) 1
#endif

#define LN2_HI 6.93147180369123816490e-01 /* fdlibm's split of ln 2: LN2_HI has 32 bits */
#define LN2_LO 1.90821492927058770002e-10
#define INV_LN2 1.44269504088896338700e+00

/* 2^k for -1022 <= k <= 1023, by its bits. */
static double pow2(int k)
{
    const uint64_t bits = (uint64_t)(k + 1023) << 52;
    double v;
    memcpy(&v, &bits, sizeof(v));
    return v;
}

/* exp(r) - 1 for |r| <= 0.35: Taylor to r^14 (remainder < 1e-19 relative), Horner. */
static double expm1_small(double r)
{
    double p = 1.0 / 87178291200.0; /* 1/14! */
    static const double inv_fact[13] = {1.0 / 6227020800.0, 1.0 / 479001600.0, 1.0 / 39916800.0, 1.0 / 3628800.0,
                                        1.0 / 362880.0, 1.0 / 40320.0, 1.0 / 5040.0, 1.0 / 720.0, 1.0 / 120.0,
                                        1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0};
    int i;
    for (i = 0; i < 13; i++) {
        p = p * r + inv_fact[i];
    }
    return p * r;
}

FMU_INTERNAL double law_fallback_exp(double x)
{
    double k, r, y;
    if (isnan(x) || x > 709.782712893384) {
        return x + HUGE_VAL; /* NaN stays NaN */
    }
    if (x < -745.1332191019412) {
        return 0.0;
    }
    k = x * INV_LN2;
    k = (double)(long)(k < 0.0 ? k - 0.5 : k + 0.5);
    r = (x - k * LN2_HI) - k * LN2_LO;
    y = 1.0 + expm1_small(r);
    if (k > 1023.0) {
        return y * pow2((int)k - 1) * 2.0;
    }
    if (k < -1022.0) {
        return y * pow2((int)k + 1000) * pow2(-1000);
    }
    return y * pow2((int)k);
}

FMU_INTERNAL double law_fallback_expm1(double x)
{
    if (fabs(x) <= 0.35) {
        return expm1_small(x);
    }
    return x < -40.0 ? -1.0 : law_fallback_exp(x) - 1.0;
}

FMU_INTERNAL double law_fallback_tanh(double x)
{
    double t;
    if (isnan(x) || fabs(x) < 1e-9) {
        return x; /* tanh x = x - x^3/3: below 1e-9 the cube is under half an ulp */
    }
    if (fabs(x) > 22.0) {
        return x > 0.0 ? 1.0 : -1.0;
    }
    t = law_fallback_expm1(2.0 * fabs(x));
    t = t / (t + 2.0);
    return x > 0.0 ? t : -t;
}

FMU_INTERNAL double law_fallback_floor(double x)
{
    double t;
    if (!(fabs(x) < 4503599627370496.0) || x == 0.0) {
        return x; /* 2^52 and beyond: an integer already; NaN, infinities, zeros as they are */
    }
    t = (double)(long long)x;
    return t > x ? t - 1.0 : t;
}

FMU_INTERNAL double law_fallback_fmax(double a, double b)
{
    if (isnan(a)) {
        return b;
    }
    if (isnan(b)) {
        return a;
    }
    return a > b ? a : b;
}

static double law_exp(double x)
{
    return HAS(exp) ? exp(x) : law_fallback_exp(x);
}

static double law_expm1(double x)
{
    return HAS(expm1) ? expm1(x) : law_fallback_expm1(x);
}

static double law_tanh(double x)
{
    return HAS(tanh) ? tanh(x) : law_fallback_tanh(x);
}

static double law_floor(double x)
{
    return HAS(floor) ? floor(x) : law_fallback_floor(x);
}

static double law_fmax(double a, double b)
{
    return HAS(fmax) ? fmax(a, b) : law_fallback_fmax(a, b);
}

static double law_sin(double x)
{
    double s, c;
    trig_sincos(x, &s, &c);
    return s;
}

static double law_cos(double x)
{
    double s, c;
    trig_sincos(x, &s, &c);
    return c;
}

#define exp(x) law_exp(x)
#define expm1(x) law_expm1(x)
#define tanh(x) law_tanh(x)
#define floor(x) law_floor(x)
#define fmax(a, b) law_fmax(a, b)
#define sin(x) law_sin(x)
#define cos(x) law_cos(x)

#include "smc_tde.c"

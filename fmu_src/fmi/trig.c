/*
 * sin and cos, robust to a binary linked without libm (see trig.h).
 *
 * The fallback's polynomial coefficients are the minimax ones of fdlibm's __kernel_sin and
 * __kernel_cos (Sun Microsystems, "Permission to use, copy, modify, and distribute this software
 * is freely granted, provided that this notice is preserved."), and the argument reduction is
 * fdlibm's three-part Cody-Waite reduction by pi/2 (exact while |x| < 2^20 pi/2); the code is ours.
 */
#include <math.h>

#include "trig.h"

#if defined(__GNUC__) && defined(__ELF__) && !defined(TRIROTOR_NO_WEAK_LIBM)
#define TRIROTOR_WEAK_LIBM 1
/* Weak references: a shared library linked without -lm loads anyway (they are then NULL). sincos
 * is declared because gcc fuses sin/cos pairs into calls of it (a GNU extension, not in C99). */
void sincos(double x, double *s, double *c);
#pragma weak sin
#pragma weak cos
#pragma weak sincos
#endif

int trig_libm_present(void)
{
#ifdef TRIROTOR_WEAK_LIBM
    return &sin != NULL && &cos != NULL && &sincos != NULL;
#else
    return 1;
#endif
}

void trig_sincos(double x, double *s, double *c)
{
#ifdef TRIROTOR_WEAK_LIBM
    if (!trig_libm_present()) {
        trig_fallback_sincos(x, s, c);
        return;
    }
#endif
    *s = sin(x);
    *c = cos(x);
}

/* sin(x + y) and cos(x + y) for |x + y| <= pi/4, y a tail much smaller than x. */
static double kernel_sin(double x, double y)
{
    static const double S1 = -1.66666666666666324348e-01, S2 = 8.33333333332248946124e-03,
                        S3 = -1.98412698298579493134e-04, S4 = 2.75573137070700676789e-06,
                        S5 = -2.50507602534068634195e-08, S6 = 1.58969099521155010221e-10;
    const double z = x * x;
    const double v = z * x;
    const double r = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    return x - ((z * (0.5 * y - v * r) - y) - v * S1);
}

static double kernel_cos(double x, double y)
{
    static const double C1 = 4.16666666666666019037e-02, C2 = -1.38888888888741095749e-03,
                        C3 = 2.48015872894767294178e-05, C4 = -2.75573143513906633035e-07,
                        C5 = 2.08757232129817482790e-09, C6 = -1.13596475577881948265e-11;
    const double z = x * x;
    const double w2 = z * z;
    const double r = z * (C1 + z * (C2 + z * C3)) + w2 * w2 * (C4 + z * (C5 + z * C6));
    const double hz = 0.5 * z;
    const double w = 1.0 - hz;
    return w + (((1.0 - w) - hz) + (z * r - x * y));
}

/* x = n pi/2 + (*y0 + *y1), |*y0 + *y1| <= pi/4 (about), returns n mod 4. Three 33-bit parts of
 * pi/2 keep every product fn * pio2_k exact while |fn| < 2^20; beyond that the absolute error grows
 * like |x| 2^-53 (documented in docs/fmu.md). */
static int reduce(double x, double *y0, double *y1)
{
    static const double invpio2 = 6.36619772367581382433e-01,
                        pio2_1 = 1.57079632673412561417e+00,
                        pio2_2 = 6.07710050630396597660e-11, pio2_2t = 2.02226624879595063154e-21,
                        pio2_3 = 2.02226624871116645580e-21, pio2_3t = 8.47842766036889956997e-32;
    double fn, r, w, t, y;
    long n;

    if (fabs(x) <= 0.78539816339744830962) { /* pi/4: no reduction */
        *y0 = x;
        *y1 = 0.0;
        return 0;
    }
    n = (long)(x * invpio2 + (x >= 0.0 ? 0.5 : -0.5));
    fn = (double)n;
    /* three rounds, each subtracting the next 33 bits of pi/2 (always: it costs nothing here) */
    r = x - fn * pio2_1;
    t = r;
    w = fn * pio2_2;
    r = t - w;
    w = fn * pio2_2t - ((t - r) - w);
    t = r;
    w = fn * pio2_3;
    r = t - w;
    w = fn * pio2_3t - ((t - r) - w);
    y = r - w;
    *y0 = y;
    *y1 = (r - y) - w;
    return (int)(n & 3L);
}

void trig_fallback_sincos(double x, double *s, double *c)
{
    double y0, y1, sy, cy;
    int quadrant;

    if (!(fabs(x) < 9.0e18)) { /* NaN, infinities, and beyond what a long can hold */
        *s = *c = x - x;        /* NaN */
        return;
    }
    quadrant = reduce(x, &y0, &y1);
    sy = kernel_sin(y0, y1);
    cy = kernel_cos(y0, y1);
    switch (quadrant) {
    case 0: *s = sy; *c = cy; break;
    case 1: *s = cy; *c = -sy; break;
    case 2: *s = -sy; *c = -cy; break;
    default: *s = -cy; *c = sy; break;
    }
}

/*
 * Accuracy of the controller FMU's libm fallbacks (fmu_src/controller/law.c, used only where the
 * process has no libm) against libm: prints "<function> <max ulp error>" per line over N
 * pseudo-random arguments per function, in the ranges the law uses and beyond.
 *
 *   law_fallback_check [N]
 */
#include <stdio.h>
#include <stdlib.h>

#include "law.c" /* the fallbacks are static there; (f)(x) below is libm's f, not law.c's macro */

static double ulps(double got, double want)
{
    const double ulp = nextafter(fabs(want), HUGE_VAL) - fabs(want);
    if (got == want) {
        return 0.0;
    }
    return fabs(got - want) / ulp;
}

static double uniform(double lo, double hi)
{
    return lo + (hi - lo) * ((double)rand() / RAND_MAX);
}

int main(int argc, char **argv)
{
    const long n = argc > 1 ? atol(argv[1]) : 100000;
    double worst[5] = {0.0, 0.0, 0.0, 0.0, 0.0};
    long i;
    srand(12345);
    for (i = 0; i < n; i++) {
        const double x = uniform(-745.0, 709.0), s = uniform(-3.0, 3.0), t = uniform(-30.0, 30.0);
        const double f = uniform(-1e6, 1e6), g = uniform(-1e6, 1e6);
        double e;
        e = ulps(law_fallback_exp(x), (exp)(x));
        worst[0] = e > worst[0] ? e : worst[0];
        e = ulps(law_fallback_expm1(s), (expm1)(s));
        worst[1] = e > worst[1] ? e : worst[1];
        e = ulps(law_fallback_tanh(t * 0.1), (tanh)(t * 0.1));
        worst[2] = e > worst[2] ? e : worst[2];
        worst[3] += law_fallback_floor(f) != (floor)(f);
        worst[4] += law_fallback_fmax(f, g) != (fmax)(f, g);
    }
    printf("exp %g\nexpm1 %g\ntanh %g\nfloor %g\nfmax %g\n", worst[0], worst[1], worst[2], worst[3], worst[4]);
    return 0;
}

/*
 * Accuracy of trig_fallback_sincos (fmu_src/trig.c) against libm: for each range, N pseudo-random
 * arguments; prints "<range> <max ulp error of sin> <max ulp error of cos>" per line.
 *
 *   trig_check [N]
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "trig.h"

static double ulps(double got, double want)
{
    const double ulp = nextafter(fabs(want), HUGE_VAL) - fabs(want);
    return fabs(got - want) / ulp;
}

int main(int argc, char **argv)
{
    static const double ranges[] = { 0.5, 4.0, 100.0, 1.0e4, 1.0e6 };
    const unsigned long n = argc > 1 ? strtoul(argv[1], NULL, 10) : 1000000ul;
    unsigned long long state = 88172645463325252ull;
    size_t r;
    unsigned long i;

    if (!trig_libm_present()) {
        fprintf(stderr, "libm is not resolved in this process\n");
        return 1;
    }
    for (r = 0; r < sizeof(ranges) / sizeof(ranges[0]); r++) {
        double worst_s = 0.0, worst_c = 0.0;
        for (i = 0; i < n; i++) {
            double x, s, c, e;
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            x = ((double)(state >> 11) / 9007199254740992.0 * 2.0 - 1.0) * ranges[r];
            trig_fallback_sincos(x, &s, &c);
            e = ulps(s, sin(x));
            worst_s = e > worst_s ? e : worst_s;
            e = ulps(c, cos(x));
            worst_c = e > worst_c ? e : worst_c;
        }
        printf("%g %.3f %.3f\n", ranges[r], worst_s, worst_c);
    }
    return 0;
}

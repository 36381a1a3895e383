/*
 * sin and cos for the model core, robust to a binary that was linked without libm.
 *
 * gcc turns sin(x), cos(x) pairs into one call of sincos(), and a tool that rebuilds the FMU from
 * sources/ without -lm (fmpy's CMake build does that) gets a shared library whose sin/cos/sincos
 * are undefined: loading it in a process without libm fails ("undefined symbol: sincos").
 * trig.c therefore refers to libm's functions weakly (ELF, gcc/clang): when the process has libm
 * they are libm's own (bit for bit what a -lm build computes); when it has not, trig_sincos falls
 * back to trig_fallback_sincos, our own implementation (within 1 ulp of libm's for |x| <= 1e6 rad,
 * tests/c/trig_check.c). docs/fmu.md, "Rebuilding from sources/", explains.
 */
#ifndef TRIROTOR_TRIG_H
#define TRIROTOR_TRIG_H

#include "instance.h"

/* *s = sin(x), *c = cos(x): libm's when it is loaded in the process, else the fallback. */
FMU_INTERNAL void trig_sincos(double x, double *s, double *c);

/* Our own sin and cos (Cody-Waite reduction by pi/2, minimax polynomials on [-pi/4, pi/4]). */
FMU_INTERNAL void trig_fallback_sincos(double x, double *s, double *c);

/* 1 when libm's sin, cos and sincos are resolved in this process (always 1 off ELF). */
FMU_INTERNAL int trig_libm_present(void);

#endif /* TRIROTOR_TRIG_H */

/*
 * Co-Simulation step (see cosim.h).
 *
 * The RK4 formula is written with exactly the operations, in exactly the order, of the harness's
 * own RK4 (harness/master.py): stage states x + (h/2) k1, x + (h/2) k2, x + h k3 and the update
 * x + (h/6) (k1 + 2 (k2 + k3) + k4), with h/2 computed as 0.5 h and h/6 as h / 6. With the FMU
 * built without floating-point contraction (the build passes -ffp-contract=off; C99 mode implies
 * it in gcc), a Co-Simulation step of Ts with cs_max_step >= Ts reproduces the harness's RK4 path
 * bit for bit.
 */
#include <math.h>
#include <string.h>

#include "cosim.h"

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

unsigned long cosim_substeps(double h, double max_step)
{
    const double q = h / max_step;
    double n;
    if (!(q <= COSIM_MAX_SUBSTEPS)) {
        return 0ul;
    }
    n = ceil(q - 1e-9);
    return n < 1.0 ? 1ul : (unsigned long)n;
}

/* Inputs of the model at offset dt from the start of the step. */
static void set_inputs(TriRotorModel *m, const TriRotorModel *start, const double du[MODEL_NU], double dt)
{
    int i;
    if (du == NULL) {
        return;
    }
    for (i = 0; i < 3; i++) {
        m->f[i] = start->f[i] + du[i] * dt;
        m->tau_d[i] = start->tau_d[i] + du[4 + i] * dt;
        m->h[i] = start->h[i] + du[7 + i] * dt;
    }
    m->alpha = start->alpha + du[3] * dt;
}

/* Derivatives at state x and offset dt; MODEL_SINGULAR at or beyond the pitch limit. */
static ModelStatus eval(TriRotorModel *work, const TriRotorModel *start, const double du[MODEL_NU],
                        double dt, const double x[MODEL_NX], double k[MODEL_NX])
{
    set_inputs(work, start, du, dt);
    model_set_states(work, x);
    return model_derivatives(work, k);
}

/* One RK4 step of length h from state x at offset t0; x_new must stay regular and finite. */
static ModelStatus rk4(TriRotorModel *work, const TriRotorModel *start, const double du[MODEL_NU], double t0,
                       double h, const double x[MODEL_NX], double x_new[MODEL_NX])
{
    double k1[MODEL_NX], k2[MODEL_NX], k3[MODEL_NX], k4[MODEL_NX], xs[MODEL_NX];
    const double h2 = 0.5 * h, h6 = h / 6.0;
    int i;

    if (eval(work, start, du, t0, x, k1) != MODEL_OK) {
        return MODEL_SINGULAR;
    }
    for (i = 0; i < MODEL_NX; i++) {
        xs[i] = x[i] + h2 * k1[i];
    }
    if (eval(work, start, du, t0 + h2, xs, k2) != MODEL_OK) {
        return MODEL_SINGULAR;
    }
    for (i = 0; i < MODEL_NX; i++) {
        xs[i] = x[i] + h2 * k2[i];
    }
    if (eval(work, start, du, t0 + h2, xs, k3) != MODEL_OK) {
        return MODEL_SINGULAR;
    }
    for (i = 0; i < MODEL_NX; i++) {
        xs[i] = x[i] + h * k3[i];
    }
    if (eval(work, start, du, t0 + h, xs, k4) != MODEL_OK) {
        return MODEL_SINGULAR;
    }
    for (i = 0; i < MODEL_NX; i++) {
        x_new[i] = x[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        if (!isfinite(x_new[i])) {
            return MODEL_INVALID_VALUE;
        }
    }
    model_set_states(work, x_new);
    return model_is_singular(work) ? MODEL_SINGULAR : MODEL_OK;
}

static int any_nonzero(const double du[MODEL_NU])
{
    int i;
    for (i = 0; du != NULL && i < MODEL_NU; i++) {
        if (du[i] != 0.0) {
            return 1;
        }
    }
    return 0;
}

CosimResult cosim_integrate(const TriRotorModel *m, const double du[MODEL_NU], double h,
                            TriRotorModel *out, double *reached)
{
    const unsigned long n = cosim_substeps(h, m->cs_max_step);
    const double hs = h / (double)n;
    const double *d = any_nonzero(du) ? du : NULL; /* held inputs: not even + 0 * dt */
    TriRotorModel work = *m;
    double x[MODEL_NX], x_new[MODEL_NX];
    unsigned long j;
    ModelStatus st;

    model_get_states(m, x);
    for (j = 0; j < n; j++) {
        const double t0 = (double)j * hs;
        st = rk4(&work, m, d, t0, hs, x, x_new);
        if (st == MODEL_INVALID_VALUE) {
            *out = *m;
            *reached = t0;
            return COSIM_NON_FINITE;
        }
        if (st != MODEL_OK) {
            /* bisect the substep length: lo always lands regular, hi never does */
            double lo = 0.0, hi = hs, x_lo[MODEL_NX];
            int it;
            memcpy(x_lo, x, sizeof(x_lo));
            for (it = 0; it < 60 && lo < hi; it++) {
                const double mid = 0.5 * (lo + hi);
                if (mid <= lo || mid >= hi) {
                    break;
                }
                if (rk4(&work, m, d, t0, mid, x, x_new) == MODEL_OK) {
                    lo = mid;
                    memcpy(x_lo, x_new, sizeof(x_lo));
                } else {
                    hi = mid;
                }
            }
            *out = *m;
            model_set_states(out, x_lo);
            set_inputs(out, m, d, t0 + lo);
            *reached = t0 + lo;
            return COSIM_PITCH_LIMIT;
        }
        memcpy(x, x_new, sizeof(x));
    }
    *out = *m;
    model_set_states(out, x);
    set_inputs(out, m, d, h);
    *reached = h;
    return COSIM_COMPLETED;
}

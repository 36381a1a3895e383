/*
 * The Co-Simulation step of the tri-rotor model, shared by the FMI 2.0 and FMI 3.0 wrappers:
 * fixed-step RK4 over equal substeps, inputs held or extrapolated to first order, and the early
 * end of a step where |theta| reaches pitch_limit. No FMI types here.
 */
#ifndef TRIROTOR_COSIM_H
#define TRIROTOR_COSIM_H

#include "model.h"

/* Most substeps one communication step may be divided into. */
#define COSIM_MAX_SUBSTEPS 100000000.0

typedef enum {
    COSIM_COMPLETED = 0, /* integrated over the whole step */
    COSIM_PITCH_LIMIT,   /* ended early: the next instant would have |theta| >= pitch_limit */
    COSIM_NON_FINITE     /* the state became NaN or infinite: nothing was changed */
} CosimResult;

/* Number of equal RK4 substeps for a step h: n = ceil(h / max_step - 1e-9), at least 1 (the 1e-9
 * keeps h = k max_step computed with rounding at k substeps). 0 when it would exceed
 * COSIM_MAX_SUBSTEPS. */
TRIROTOR_INTERNAL unsigned long cosim_substeps(double h, double max_step);

/*
 * Integrate m over a communication step of length h > 0 with cosim_substeps(h, m->cs_max_step)
 * RK4 substeps. du (may be NULL: inputs held) holds the first time derivatives of the inputs f1..h_psi
 * at the start of the step; input i is then u_i + du_i (t - t_start) at every stage.
 *
 * On COSIM_COMPLETED, *out is m advanced by h (inputs extrapolated to the end) and *reached = h.
 * On COSIM_PITCH_LIMIT, *out is m advanced to the crossing (found by bisection of the last
 * substep to 2^-60 of its length, |theta| still below pitch_limit) and *reached < h is the offset
 * of that instant from the start of the step. On COSIM_NON_FINITE, *out = *m and *reached = the
 * offset of the last finite state.
 */
TRIROTOR_INTERNAL CosimResult cosim_integrate(const TriRotorModel *m, const double du[MODEL_NU], double h,
                                              TriRotorModel *out, double *reached);

#endif /* TRIROTOR_COSIM_H */

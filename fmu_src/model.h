/*
 * Tri-rotor UAV attitude model (Kali et al., eqs. (1)-(5) and (8)): the physics only.
 *
 * Plain C99, no FMI types, no global state: everything an instance needs lives in one
 * TriRotorModel struct, so any number of instances can coexist and an FMI 2.0 or 3.0,
 * Model Exchange or Co-Simulation wrapper can be put on top without touching this file.
 */
#ifndef TRIROTOR_MODEL_H
#define TRIROTOR_MODEL_H

#include <stddef.h>

#include "config.h"

/* Functions shared between the FMU's translation units but not part of the FMI API: hidden from
 * the shared library's symbol table even when a tool compiles the sources without
 * -fvisibility=hidden (fmpy's CMake build, for example), so that only fmi2.../fmi3... are exported. */
#if defined(__GNUC__) && (defined(__ELF__) || defined(__APPLE__))
#define TRIROTOR_INTERNAL __attribute__((visibility("hidden")))
#else
#define TRIROTOR_INTERNAL
#endif

/* Default values (Table I of the paper; alpha and pitch_limit are our choices). */
#define MODEL_DEFAULT_IX 0.111132          /* kg.m2 */
#define MODEL_DEFAULT_IY 0.13282           /* kg.m2 */
#define MODEL_DEFAULT_IZ 0.249039          /* kg.m2 */
#define MODEL_DEFAULT_L1 0.275             /* m */
#define MODEL_DEFAULT_L2 0.42              /* m */
#define MODEL_DEFAULT_L3 0.52              /* m */
#define MODEL_DEFAULT_ALPHA 0.52359877559829882   /* pi/6 rad (30 deg) */
#define MODEL_DEFAULT_PITCH_LIMIT 1.5533430342749532 /* 89 deg in rad */
/* Longest RK4 substep of a Co-Simulation step [s]: above the paper's Ts = 3 ms, so that a
 * communication step of Ts is one RK4 step of Ts, exactly the harness's own RK4. */
#define MODEL_DEFAULT_CS_MAX_STEP 0.005
/* Actuator defaults: the paper's ideal actuators (no limit, no lag). The limits are +-inf (HUGE_VAL
 * in model.c), the lags 0: a zero lag is a direct feed-through of the saturated command. */
#define MODEL_DEFAULT_TAU_MOTOR 0.0
#define MODEL_DEFAULT_TAU_SERVO 0.0

typedef struct TriRotorModel {
    /* continuous states: phi, theta, psi [rad], phi_dot, theta_dot, psi_dot [rad/s], then the
     * actuator states f1_motor, f2_motor, f3_motor [N] and alpha_servo [rad] */
    double x[MODEL_NX];
    /* inputs */
    double f[3];      /* commanded rotor thrusts f1, f2, f3 [N] */
    double alpha;     /* commanded tail-rotor tilt angle [rad] */
    double tau_d[3];  /* external body torques [N.m] */
    double h[3];      /* uncertain term h(t) of eq. (8), added to Theta'' [rad/s2] */
    /* fixed parameters */
    double Ix, Iy, Iz;  /* principal moments of inertia [kg.m2] */
    double l1, l2, l3;  /* arm lengths [m] */
    double pitch_limit; /* |theta| >= pitch_limit is refused as singular [rad] */
    /* numerical parameter, used by the Co-Simulation step only */
    double cs_max_step; /* longest internal RK4 substep [s] */
    /* actuator limits and lags (fixed parameters) */
    double f_min, f_max;       /* thrust range of every rotor [N]; -inf / +inf: no limit */
    double tau_motor;          /* first-order motor lag [s]; 0: none */
    double alpha_min, alpha_max; /* tail-servo range [rad]; -inf / +inf: no limit */
    double alpha_rate_max;     /* tail-servo rate limit [rad/s] (> 0); +inf: none; needs tau_servo > 0 */
    double tau_servo;          /* first-order servo lag [s]; 0: none */
    /* initial attitude state (parameters phi_0 .. psi_dot_0) [rad, rad/s]. Before initialization,
     * setting the start value of a state or its parameter sets both x[i] and x0[i] (the later Set
     * wins), so the initial state is x0 whichever way an importer gives it; afterwards x0 stays fixed. */
    double x0[MODEL_NX_ATTITUDE];
    /* FMI 2.0 Co-Simulation: first time derivatives of the inputs f1 .. h_psi (0: held) */
    double du[MODEL_NU];
} TriRotorModel;

typedef enum {
    MODEL_OK = 0,
    MODEL_SINGULAR,      /* |theta| >= pitch_limit: W (det W = cos theta) is (nearly) singular */
    MODEL_INVALID_VALUE, /* a value outside its admissible range (non-finite included) */
    MODEL_UNKNOWN_VR     /* no variable has this value reference */
} ModelStatus;

/* Reset every state, input and parameter to its start value. */
TRIROTOR_INTERNAL void model_set_start_values(TriRotorModel *m);

/* NULL when the parameters agree with each other (f_min <= f_max, alpha_min <= alpha_max, a finite
 * alpha_rate_max only with tau_servo > 0), else the reason, written into buf. */
TRIROTOR_INTERNAL const char *model_check_combination(const TriRotorModel *m, char *buf, size_t size);

/* Value reference of state i (0 <= i < MODEL_NX); the state index of a derivative's value
 * reference (-1 for other variables). */
TRIROTOR_INTERNAL unsigned int model_state_vr(int i);
TRIROTOR_INTERNAL int model_derivative_index(unsigned int vr);

/* The actuator states' initial values: the saturated commands (initial = "calculated"). */
TRIROTOR_INTERNAL void model_init_actuators(TriRotorModel *m);

/* The applied thrusts [N] and tail tilt [rad]: the actuator states where there is a lag, else the
 * commands clipped to their ranges (the commands themselves with the ideal defaults). */
TRIROTOR_INTERNAL void model_applied(const TriRotorModel *m, double fa[3], double *alpha_applied);

/* In Initialization Mode the actuator states are functions of the commands: fill their seeds in
 * seed[] (VR_F1_MOTOR..VR_ALPHA_SERVO) from those of the commands and the limits; the attitude
 * states are their parameters phi_0 .. psi_dot_0: add those seeds to the states'. */
TRIROTOR_INTERNAL void model_initial_seed(const TriRotorModel *m, double seed[VR_COUNT]);

TRIROTOR_INTERNAL void model_get_states(const TriRotorModel *m, double x[MODEL_NX]);
TRIROTOR_INTERNAL void model_set_states(TriRotorModel *m, const double x[MODEL_NX]);

/* 1 when |theta| >= pitch_limit, else 0. */
TRIROTOR_INTERNAL int model_is_singular(const TriRotorModel *m);

/* Rotor-thrust torques tau_phi, tau_theta, tau_psi [N.m], eqs. (3)-(5), of the applied thrusts and tilt. */
TRIROTOR_INTERNAL void model_torques(const TriRotorModel *m, double tau[3]);

/* Body rates p, q, r [rad/s] = W(phi, theta) * Theta_dot, W from eq. (2). */
TRIROTOR_INTERNAL void model_body_rates(const TriRotorModel *m, double w[3]);

/* State derivatives in state order; MODEL_SINGULAR (dx untouched) when |theta| >= pitch_limit. */
TRIROTOR_INTERNAL ModelStatus model_derivatives(const TriRotorModel *m, double dx[MODEL_NX]);

/* Exact first-order sensitivities (forward mode, derived by hand from the equations above).
 *
 * seed[vr] is the direction in the knowns: states (VR 0-5, 48-51), inputs (12-21) and parameters
 * Ix..l3 (28-33), f_min..tau_servo (37-43); every other entry is ignored (phi_0 .. psi_dot_0 (56-61)
 * enter through the states, model_initial_seed) (pitch_limit and
 * cs_max_step enter no value). On return sens[vr] holds the directional derivative of each unknown:
 * the states (0-5, 48-51: identity), tau_* (22-24), p, q, r (25-27), f*_applied, alpha_applied
 * (44-47) and, when with_derivatives is nonzero, der(...) (6-11, 52-55). Where a clamp (a limit)
 * sits exactly at its bound, the derivative is that of the inside branch (1 for the clamped value,
 * 0 for the bound).
 * Other entries are left untouched. MODEL_SINGULAR (der(...) not computed, the outputs are)
 * when with_derivatives is set and |theta| >= pitch_limit. */
TRIROTOR_INTERNAL ModelStatus model_directional(const TriRotorModel *m, const double seed[VR_COUNT], double sens[VR_COUNT],
                              int with_derivatives);

/* True for the value references that can be knowns / unknowns of model_directional (the actuator
 * states count as unknowns here; the wrapper allows them only in Initialization Mode). */
TRIROTOR_INTERNAL int model_is_known(unsigned int vr);
TRIROTOR_INTERNAL int model_is_unknown(unsigned int vr);

#endif /* TRIROTOR_MODEL_H */

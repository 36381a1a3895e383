/*
 * thrust_allocation.h - thrust-aware allocation of a tri-rotor with the tail servo as a fourth
 * actuator (issue 12). The same algorithm, operation for operation, as the Python class
 * trirotor_control.ThrustAllocator (controller/trirotor_control/thrust_allocation.py, where the derivation is
 * written out); tests/test_thrust_allocation.py asks for bit identity on thousands of random
 * demands, saturated ones included.
 *
 * C99, no allocation, no globals, no I/O, reentrant; it uses only <math.h>. Independent of
 * smc_tde.h: compile thrust_allocation.c on its own or next to smc_tde.c.
 *
 * ---------------------------------------------------------------------------------------------
 * Units and frames (SI, angles in radians)
 *   tau = (tau_phi, tau_theta, tau_psi)  body torque demand [N m] (e.g. smc_tde_step()'s u)
 *   T                                    total vertical thrust demand [N] (hover: m g)
 *   f = (f1, f2, f3)                     rotor thrusts [N]: front right, front left, tail
 *   alpha                                tail tilt [rad], 0 = tail rotor vertical
 *
 * Closed form (eqs. (3)-(5) with the tail's vertical part Z = f3 cos(alpha) and lateral part
 * Y = f3 sin(alpha), plus T = f1 + f2 + Z):
 *   Z = (tau_theta + l1 T) / (l1 + l3),   f1 + f2 = T - Z,   f1 - f2 = tau_phi / l2,
 *   Y = -tau_psi / l3,   f3 = |(Z, Y)| >= 0,   alpha = atan2(Y, Z)   (alpha_rest when f3 = 0).
 * With limits (f_min <= f_i <= f_max, the tail's f3 >= max(f_min, 0), alpha_min <= alpha <=
 * alpha_max within [-pi/2, pi/2]) a demand outside them is saturated by priority, each stage in
 * closed form: 1. roll and pitch scaled together by the largest s in [0, 1] that some tail state
 * and total thrust realise (direction kept); 2. yaw: the feasible Y closest to the demand; 3. total
 * thrust: the feasible Z closest to the one giving T. The result holds the torque and thrust
 * actually achieved (the forward map of the returned f and alpha): report that torque to the TDE
 * (smc_tde_report_applied()) so that saturation does not corrupt h_hat.
 *
 * Errors: every function returns THRUST_ALLOC_OK (0) or a negative code below; on error nothing
 * is written. A NaN or infinity in tau or T is rejected. thrust_alloc_status_string() names each.
 *
 * Build: any C99 compiler; link with -lm; -ffp-contract=off (no fused multiply-add; GCC's default
 * in its ISO C modes such as -std=c99): then every result equals the Python package's bit for bit,
 * on any interpreter version (the tail's thrust f3 is one IEEE expression in both, thrust_alloc_norm2()).
 */
#ifndef THRUST_ALLOCATION_H
#define THRUST_ALLOCATION_H

#ifdef __cplusplus
extern "C" {
#endif

/* Bits of thrust_alloc_result.limited: the demands not met (0: all met). */
enum thrust_alloc_limited {
    THRUST_ALLOC_ROLL = 1,
    THRUST_ALLOC_PITCH = 2,
    THRUST_ALLOC_YAW = 4,
    THRUST_ALLOC_THRUST = 8
};

enum thrust_alloc_status {
    THRUST_ALLOC_OK = 0,
    THRUST_ALLOC_ERR_NULL = -1,            /* a required pointer is NULL */
    THRUST_ALLOC_ERR_NOT_INITIALISED = -2, /* allocator not (successfully) initialised */
    /* parameters, in the order ThrustAllocator checks them */
    THRUST_ALLOC_ERR_L1 = -10,         /* l1 finite and > 0 */
    THRUST_ALLOC_ERR_L2 = -11,         /* l2 finite and > 0 */
    THRUST_ALLOC_ERR_L3 = -12,         /* l3 finite and > 0 */
    THRUST_ALLOC_ERR_MASS = -13,       /* mass finite and > 0 */
    THRUST_ALLOC_ERR_G = -14,          /* g finite and > 0 */
    THRUST_ALLOC_ERR_F_MIN = -15,      /* f_min finite, or -INFINITY (none) */
    THRUST_ALLOC_ERR_F_MAX = -16,      /* f_max finite, or +INFINITY (none); f_max > max(f_min, 0) */
    THRUST_ALLOC_ERR_ALPHA_MIN = -17,  /* alpha_min finite in [-pi/2, pi/2], or -INFINITY (not given) */
    THRUST_ALLOC_ERR_ALPHA_MAX = -18,  /* alpha_max finite in [-pi/2, pi/2], or +INFINITY; > alpha_min */
    THRUST_ALLOC_ERR_ALPHA_REST = -19, /* alpha_rest finite */
    /* allocate */
    THRUST_ALLOC_ERR_NONFINITE_TAU = -40,
    THRUST_ALLOC_ERR_NONFINITE_T = -41
};

/* The keyword arguments of ThrustAllocator; "None" is an infinity of the open side. */
typedef struct thrust_alloc_params {
    double l1, l2, l3;  /* lever arms [m] of eqs. (3)-(5) (Table I: 0.275, 0.42, 0.52) */
    double mass;        /* vehicle mass [kg] (hover thrust m g); default 1.5, see thrust_allocation.py */
    double g;           /* gravity [m/s^2] (default 9.80665) */
    double f_min;       /* lower rotor thrust limit [N]; -INFINITY: none (the tail's stays >= 0) */
    double f_max;       /* upper rotor thrust limit [N]; +INFINITY: none */
    double alpha_min;   /* lower tail tilt limit [rad]; -INFINITY: not given (-pi/2 when limited) */
    double alpha_max;   /* upper tail tilt limit [rad]; +INFINITY: not given (+pi/2 when limited) */
    double alpha_rest;  /* tilt reported when f3 = 0 [rad] (clipped to the limits when limited) */
} thrust_alloc_params;

/* The allocator. Caller-owned; initialise with thrust_alloc_init(); every field private. */
typedef struct thrust_alloc {
    thrust_alloc_params p; /* validated; alpha limits resolved, alpha_rest clipped when limited */
    int limited;           /* 1 when any of f_min, f_max, alpha_min, alpha_max is given */
    int magic;             /* set by a successful init */
} thrust_alloc;

/* What thrust_alloc_allocate() gives. */
typedef struct thrust_alloc_result {
    double f[3];   /* rotor thrusts (f1, f2, f3) [N] */
    double alpha;  /* tail tilt [rad] */
    double tau[3]; /* torque achieved [N m]: eqs. (3)-(5) of f and alpha */
    double T;      /* total vertical thrust achieved [N] */
    int limited;   /* enum thrust_alloc_limited bits of the demands not met; 0 = all met */
    int reserved;  /* keeps the struct free of tail padding */
} thrust_alloc_result;

/* Table I lever arms, mass 1.5 kg, g = 9.80665 m/s^2, no limits, alpha_rest = 0. */
void thrust_alloc_params_default(thrust_alloc_params *p);

/* Validate p (ThrustAllocator's rules and order; the first failure is returned) and initialise a.
 * On failure a is marked not initialised. */
int thrust_alloc_init(thrust_alloc *a, const thrust_alloc_params *p);

/* Torque demand tau [N m] and total thrust demand T [N] -> *out (see above). */
int thrust_alloc_allocate(const thrust_alloc *a, const double tau[3], double T, thrust_alloc_result *out);

/* m g [N] of an initialised allocator (NAN if a is NULL or not initialised). */
double thrust_alloc_hover_thrust(const thrust_alloc *a);

/* Unlimited closed form: torques [N m] and T [N] -> f [N] and *alpha [rad] (alpha_rest if f3 = 0). */
int thrust_alloc_closed_form(const double tau[3], double T, double l1, double l2, double l3,
                             double alpha_rest, double f[3], double *alpha);

/* Forward map, eqs. (3)-(5) and T: f [N], alpha [rad] -> tau [N m] and *T [N] (T may be NULL). */
int thrust_alloc_forward(const double f[3], double alpha, double l1, double l2, double l3, double tau[3],
                         double *T);

/* sqrt(x*x + y*y), the allocator's f3 (the tail thrust from its vertical and lateral parts):
 * the IEEE expression thrust_allocation.py's norm2 evaluates, in the same order, scaled by a power
 * of two where a square would overflow or underflow; below 2 ulp of the exact length. */
double thrust_alloc_norm2(double x, double y);

/* A short, static English description of a status code. */
const char *thrust_alloc_status_string(int status);

#ifdef __cplusplus
}
#endif

#endif /* THRUST_ALLOCATION_H */

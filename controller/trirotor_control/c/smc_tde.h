/*
 * smc_tde.h - sliding-mode attitude controller with time-delay estimation (SMC + TDE) of a
 * tri-rotor UAV, Kali et al., section III. The same law, operation for operation, as the Python
 * class trirotor_control.SmcTdeController (controller/trirotor_control/smc_tde.py); a test replays every shipped
 * scenario through both and asks for 1e-12 relative agreement (they are bit-identical on glibc).
 *
 * C99, no allocation, no globals, no I/O, reentrant; it uses only <math.h>. All state lives in a
 * caller-owned smc_tde_controller, so any number of controllers can run side by side (one per
 * thread, or guarded by the caller: a controller is not safe to share between threads unlocked).
 *
 * ---------------------------------------------------------------------------------------------
 * Units and frames (SI, angles in radians)
 *   x1 = (phi, theta, psi)               ZYX Euler angles [rad]
 *   x2 = (phi_dot, theta_dot, psi_dot)   their time derivatives, the EULER-ANGLE RATES [rad/s].
 *                                        NOT the gyro's body rates (p, q, r); convert those with
 *                                        smc_tde_body_to_euler_rates() (W^-1 of eq. (2)).
 *   x1d, x2d, x2d_dot                    reference angles [rad], rates [rad/s] and their
 *                                        derivatives [rad/s^2]
 *   u = (tau_phi, tau_theta, tau_psi)    commanded body torque [N m], eq. (1)
 *   S                                    sliding variable e' + lam e [rad/s], eq. (9)
 *   h_hat                                TDE estimate of the lumped disturbance [rad/s^2], eq. (15)
 *   f = (f1, f2, f3)                     rotor thrusts [N] of eq. (6) (attitude part only: no
 *                                        collective/hover thrust, so they may be negative)
 *
 * The law, per sample k (t_k = t_0 + k Ts):
 *   e = x1 - x1d, e' = x2 - x2d, S = e' + lam e                                       (9)
 *   w = x2d' - lam e' - h_hat - K sw(S),   u = J W w + N(x)                     (11)-(13)
 *   h_hat = (x2_{k-n+1} - x2_{k-n}) / Ts - f(x_{k-n}) - g(x_{k-n}) u_{k-n}            (15)
 * with J = diag(Ix, Iy, Iz) the NOMINAL inertia, W the Euler matrix of eq. (2), omega = W x2,
 * N = J W' x2 + omega x (J omega), f = -W^-1 J^-1 N, g = W^-1 J^-1 and L = n Ts. h_hat is the
 * disturbance over [t_{k-n}, t_{k-n+1}), the one interval on which u_{k-n} acted (for n = 1 the
 * backward difference (x2_k - x2_{k-1}) / L); h_hat = 0 for the first n steps after init/reset and
 * always when use_tde = 0. sw is sign (sign(0) = 0, eq. (14)), sat(S/phi_b) or tanh(S/phi_b).
 * Optional low-pass on the estimate (tde_filter_tau = tau > 0; 0 = off, the default):
 *   h_hat_k = a h_hat_{k-1} + (1 - a) h_raw_k,  a = exp(-Ts/tau),  1 - a = -expm1(-Ts/tau),
 * h_raw the estimate (15), started with h_hat_n = h_raw_n at the first estimate (and again after
 * reset): the exact response of 1/(tau s + 1) to h_raw_k held over the interval before t_k. It
 * divides the noise the rate difference amplifies (about sqrt(2)/Ts times the rate noise) and adds
 * about tau - Ts/2 of delay; see docs/controller.md.
 *
 * ---------------------------------------------------------------------------------------------
 * Timing: sample-time assumptions and jitter
 *   - Call smc_tde_step() once per period Ts with the sample time t [s]. The law itself uses the
 *     nominal Ts (in the TDE rate difference), never the measured interval.
 *   - Apply u (or the torque that really acted, reported with smc_tde_report_applied()) from t_k
 *     until t_{k+1}: zero-order hold. The TDE subtracts exactly that torque.
 *   - Jitter: if t_k - t_{k-1} differs from Ts by more than time_tolerance * Ts (init argument, a
 *     fraction of Ts; 1e-3 matches the Python default), the step is refused with
 *     SMC_TDE_ERR_SAMPLE_TIME and the state left untouched (a repeated, skipped or out-of-order
 *     sample would corrupt the TDE difference). Jitter within the tolerance is accepted and
 *     ignored: it enters h_hat as a relative error of about jitter/Ts on the rate difference.
 *   - On a real-time target whose scheduler jitters by more than that, pass the SCHEDULED time
 *     t_0 + k Ts (not a timestamp read from a clock), or pass time_tolerance = INFINITY to switch
 *     the check off; after a genuine gap (missed samples) call smc_tde_reset().
 *   - The first step after init/reset accepts any t.
 *
 * Errors: every function returns SMC_TDE_OK (0) or one of the negative codes below; on any error
 * of smc_tde_step() or smc_tde_report_applied() the controller (TDE buffer, last values, sample
 * clock) is exactly as before the call, and u[] is not written: hold the last command
 * (smc_tde_last(c)->u) and go on with the next sample. smc_tde_status_string() names each code.
 * A NaN or infinity is rejected where it enters; finite inputs so large that the torque overflows
 * give SMC_TDE_ERR_NONFINITE_OUTPUT; |cos(theta)| < cos_theta_min gives
 * SMC_TDE_ERR_EULER_SINGULARITY (W of eq. (2) has det cos(theta)).
 *
 * Build: any C99 compiler; link with -lm. Use -ffp-contract=off (GCC, Clang) when results must
 * equal the Python package bit for bit: fused multiply-adds change the last bits. The maximum TDE
 * delay n = L/Ts is a compile-time constant, SMC_TDE_MAX_DELAY (default 16; -DSMC_TDE_MAX_DELAY=N to
 * change it: it sets sizeof(smc_tde_controller), so compile every unit that includes this header
 * with the same value).
 */
#ifndef SMC_TDE_H
#define SMC_TDE_H

#ifdef __cplusplus
extern "C" {
#endif

#define SMC_TDE_VERSION "0.2.0" /* kept equal to trirotor_control.__version__ (a test checks) */

#ifndef SMC_TDE_MAX_DELAY
#define SMC_TDE_MAX_DELAY 16 /* largest n = L/Ts a controller accepts */
#endif
#if SMC_TDE_MAX_DELAY < 1
#error "SMC_TDE_MAX_DELAY must be >= 1"
#endif

/* Number of doubles smc_tde_step_packed() reads: t, x1[3], x2[3], x1d[3], x2d[3], x2d_dot[3]. */
#define SMC_TDE_N_INPUTS 16
/* Doubles kept per past sample: x2[3], N[3], sin phi, cos phi, tan theta, sec theta, u[3]. */
#define SMC_TDE_SLOT 13

/* Switching function sw(S) of eqs. (13)-(14) (values equal the Python mode indices). */
enum smc_tde_switching {
    SMC_TDE_SIGN = 0, /* sign(S), sign(0) = 0: the paper's eq. (14) */
    SMC_TDE_SAT = 1,  /* sat(S / phi_b): boundary layer of width phi_b */
    SMC_TDE_TANH = 2  /* tanh(S / phi_b) */
};

/* Status codes. Parameter codes (init) name the field of SmcTdeParams that is wrong. */
enum smc_tde_status {
    SMC_TDE_OK = 0,
    SMC_TDE_ERR_NULL = -1,             /* a required pointer is NULL */
    SMC_TDE_ERR_NOT_INITIALISED = -2,  /* controller not (successfully) initialised */
    /* parameters: each must be finite; the rule of SmcTdeParams in brackets */
    SMC_TDE_ERR_LAM = -10,             /* lam[i] (> 0) */
    SMC_TDE_ERR_K = -11,               /* K[i] (> 0) */
    SMC_TDE_ERR_TS = -12,              /* Ts (> 0) */
    SMC_TDE_ERR_L = -13,               /* L (> 0) */
    SMC_TDE_ERR_IX = -14,              /* Ix (> 0) */
    SMC_TDE_ERR_IY = -15,              /* Iy (> 0) */
    SMC_TDE_ERR_IZ = -16,              /* Iz (> 0) */
    SMC_TDE_ERR_L1 = -17,              /* l1 (> 0) */
    SMC_TDE_ERR_L2 = -18,              /* l2 (> 0) */
    SMC_TDE_ERR_L3 = -19,              /* l3 (> 0) */
    SMC_TDE_ERR_L_NOT_MULTIPLE = -20,  /* L a positive integer multiple n of Ts (rel. tol. 1e-9) */
    SMC_TDE_ERR_DELAY_TOO_LONG = -21,  /* n <= SMC_TDE_MAX_DELAY (C only) */
    SMC_TDE_ERR_ALPHA = -22,           /* alpha in (0, pi), |sin(alpha)| >= 1e-9 */
    SMC_TDE_ERR_SWITCHING = -23,       /* one of enum smc_tde_switching */
    SMC_TDE_ERR_PHI_B = -24,           /* phi_b > 0; required (not 0) for SAT and TANH */
    SMC_TDE_ERR_USE_TDE = -25,         /* use_tde is 0 or 1 */
    SMC_TDE_ERR_COS_THETA_MIN = -26,   /* cos_theta_min in (0, 1) */
    SMC_TDE_ERR_TIME_TOLERANCE = -27,  /* time_tolerance > 0 (finite, or +INFINITY: no check) */
    SMC_TDE_ERR_TDE_FILTER_TAU = -28,  /* tde_filter_tau >= 0 (0: no filter) */
    /* step / report_applied: state untouched */
    SMC_TDE_ERR_NONFINITE_T = -40,
    SMC_TDE_ERR_NONFINITE_X1 = -41,
    SMC_TDE_ERR_NONFINITE_X2 = -42,
    SMC_TDE_ERR_NONFINITE_X1D = -43,
    SMC_TDE_ERR_NONFINITE_X2D = -44,
    SMC_TDE_ERR_NONFINITE_X2D_DOT = -45,
    SMC_TDE_ERR_NONFINITE_TAU_APPLIED = -46,
    SMC_TDE_ERR_NONFINITE_OUTPUT = -47,   /* finite inputs, but the torque overflowed */
    SMC_TDE_ERR_EULER_SINGULARITY = -48,  /* |cos(theta)| < cos_theta_min */
    SMC_TDE_ERR_SAMPLE_TIME = -49,        /* t did not advance by Ts within the tolerance */
    SMC_TDE_ERR_NO_STEP = -50,            /* report_applied before the first step (after reset) */
    /* helpers */
    SMC_TDE_ERR_ALLOCATION_SINGULAR = -60, /* sin(alpha) == 0 or a lever arm == 0 */
    SMC_TDE_ERR_BOUND_NONFINITE = -61,     /* S0, K or delta not finite */
    SMC_TDE_ERR_BOUND_DELTA = -62,         /* delta[i] < 0 (or DeltaH[i] < 0) */
    SMC_TDE_ERR_GAIN_CONDITION = -63       /* K[i] <= delta[i]: eq. (16) violated */
};

/* Gains, sampling and nominal model; the fields and rules of SmcTdeParams (params.py). */
typedef struct smc_tde_params {
    double lam[3];        /* sliding-surface slopes lambda_i [1/s], eq. (9) */
    double K[3];          /* switching gains K_i [rad/s^2], eq. (13) */
    double Ts;            /* sample period [s] */
    double L;             /* TDE delay [s], a positive integer multiple n of Ts */
    double Ix, Iy, Iz;    /* nominal principal inertias [kg m^2] */
    double l1, l2, l3;    /* lever arms [m] of eq. (6) (allocation only) */
    double alpha;         /* tail-rotor tilt [rad], in (0, pi) (allocation only) */
    double phi_b;         /* boundary-layer width [rad/s]; 0 = not given (allowed for SIGN only) */
    double cos_theta_min; /* smallest accepted |cos(theta)|, in (0, 1) */
    int switching;        /* enum smc_tde_switching */
    int use_tde;          /* 1: TDE on; 0: h_hat = 0 always (plain SMC) */
    double tde_filter_tau; /* time constant [s] of the low-pass on h_hat; 0 = no filter (the paper's).
                            * Last field, so that an initialiser of the fields above leaves it 0. */
} smc_tde_params;

/* Values of the last successful step (zeros after init/reset). Read-only for the caller. */
typedef struct smc_tde_result {
    double u[3];         /* commanded torque [N m] */
    double S[3];         /* sliding variable [rad/s] */
    double e[3];         /* angle error x1 - x1d [rad] */
    double h_hat[3];     /* TDE estimate used in the step [rad/s^2] */
    double u_applied[3]; /* torque the TDE will use for the step: the reported one, else u */
} smc_tde_result;

/* The controller. Caller-owned (stack, static or inside the caller's own struct); initialise with
 * smc_tde_init() and treat every field as private (read results with smc_tde_last()). */
typedef struct smc_tde_controller {
    smc_tde_params p;      /* validated copy */
    double inv_I[3];       /* 1/Ix, 1/Iy, 1/Iz */
    double dI[3];          /* Iz - Iy, Ix - Iz, Iy - Ix */
    double inv_Ts;         /* 1/Ts */
    double inv_phi_b;      /* 1/phi_b, 0 when not given */
    double filt_a;         /* h_hat low-pass pole exp(-Ts/tde_filter_tau), 0 without the filter */
    double filt_b;         /* its gain 1 - a = -expm1(-Ts/tde_filter_tau), 0 without the filter */
    double tol;            /* time_tolerance * Ts [s] (+inf: no check) */
    double t_prev;         /* time of the last successful step [s] */
    smc_tde_result last;
    double buf[SMC_TDE_MAX_DELAY][SMC_TDE_SLOT]; /* ring buffer of the last n samples */
    unsigned long long steps; /* successful steps since init/reset */
    int n;                 /* L / Ts */
    int head;              /* slot of sample k - n, which sample k overwrites: steps % n */
    int magic;             /* set by a successful init */
    int reserved;          /* keeps the struct free of tail padding */
} smc_tde_controller;

/* The paper's parameters (section IV, Table I): lam = 10, K = 2, Ts = L = 0.003 s, sign. */
void smc_tde_params_default(smc_tde_params *p);

/* Validate p (SmcTdeParams' rules, in its order; the first failure is returned) and initialise c
 * as a fresh controller. time_tolerance: allowed |t_k - t_{k-1} - Ts| as a fraction of Ts; +INFINITY
 * disables the check. On failure c is marked not initialised (every other call then returns
 * SMC_TDE_ERR_NOT_INITIALISED). */
int smc_tde_init(smc_tde_controller *c, const smc_tde_params *p, double time_tolerance);

/* Forget the TDE history, the sample clock and the last values (as after init). */
int smc_tde_reset(smc_tde_controller *c);

/* One control sample at time t [s] (see the units above). Writes the torque to u[3] (u may be NULL:
 * read smc_tde_last(c)->u) and returns SMC_TDE_OK, or an error code with nothing changed. */
int smc_tde_step(smc_tde_controller *c, double t, const double x1[3], const double x2[3],
                 const double x1d[3], const double x2d[3], const double x2d_dot[3], double u[3]);

/* smc_tde_step() with its inputs in one array: in = {t, x1[3], x2[3], x1d[3], x2d[3], x2d_dot[3]}. */
int smc_tde_step_packed(smc_tde_controller *c, const double in[SMC_TDE_N_INPUTS], double u[3]);

/* The torque [N m] that really acted after the LAST step (e.g. after actuator saturation): the TDE
 * of the next n steps uses it instead of the command (smc_tde_last(c)->u keeps the command). Call
 * it between step k and step k+1; a second call overrides the first. */
int smc_tde_report_applied(smc_tde_controller *c, const double tau_applied[3]);

/* Results of the last successful step (a pointer into c; NULL if c is NULL). */
const smc_tde_result *smc_tde_last(const smc_tde_controller *c);
/* Successful steps since init/reset (0 if c is NULL). */
unsigned long long smc_tde_steps(const smc_tde_controller *c);
/* Time [s] of the last successful step (0 before the first, or if c is NULL). */
double smc_tde_last_time(const smc_tde_controller *c);

/* Thrusts (f1, f2, f3) [N] of the last command through the exact inverse of eq. (6) with the
 * nominal l1, l2, l3, alpha. */
int smc_tde_thrusts(const smc_tde_controller *c, double f[3]);

/* Exact inverse of eq. (6): torques [N m] -> thrusts [N]. (The matrix printed as eq. (7) in the
 * paper is the negative of this inverse, a misprint; see docs/controller.md.) */
int smc_tde_torques_to_thrusts(const double tau[3], double l1, double l2, double l3, double alpha,
                               double f[3]);
/* Eq. (6): thrusts [N] -> torques [N m]. */
void smc_tde_thrusts_to_torques(const double f[3], double l1, double l2, double l3, double alpha,
                                double tau[3]);

/* Gyro body rates (p, q, r) [rad/s] -> Euler-angle rates x2 [rad/s]: x2 = W^-1 omega, eq. (2), at the
 * attitude (phi, theta) [rad]. SMC_TDE_ERR_EULER_SINGULARITY if |cos(theta)| < cos_theta_min. */
int smc_tde_body_to_euler_rates(double phi, double theta, const double pqr[3], double cos_theta_min,
                                double euler_rates[3]);
/* Euler-angle rates [rad/s] -> body rates (p, q, r) [rad/s]: omega = W x2, eq. (2). */
void smc_tde_euler_to_body_rates(double phi, double theta, const double euler_rates[3], double pqr[3]);

/* delta_i = L * DeltaH_i [rad/s^2]: the TDE error bound of Theorem 3.1 (DeltaH_i: Lipschitz bound
 * of h_i [rad/s^3], Assumption 3). */
int smc_tde_tde_error_bound(double L, const double delta_H[3], double delta[3]);
/* Eq. (17): T_i = |S0_i| / (K_i - delta_i) [s]. SMC_TDE_ERR_GAIN_CONDITION if K_i <= delta_i (eq. (16)
 * violated); *axis (may be NULL) receives the offending axis, or -1. T is written only on success. */
int smc_tde_reaching_time_bound(const double S0[3], const double K[3], const double delta[3],
                                double T[3], int *axis);

/* A short, static English description of a status code ("ok", "lam must be finite and > 0", ...). */
const char *smc_tde_status_string(int status);

/* sizeof(smc_tde_controller) and SMC_TDE_MAX_DELAY as compiled (for bindings). */
unsigned long smc_tde_sizeof(void);
int smc_tde_max_delay(void);

#ifdef __cplusplus
}
#endif

#endif /* SMC_TDE_H */

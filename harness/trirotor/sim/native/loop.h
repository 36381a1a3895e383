/*
 * loop.h - the compiled closed loop of the native engine (trirotor.native_engine): a whole
 * scenario's sample loop, operation for operation as trirotor.master.Simulator._loop with the
 * integrators.Rk4 integrator and the actuation of master.make_actuation, so that every recorded
 * column equals the Python master's bit for bit.
 *
 * Per sample t_k = k Ts (k = 0 .. N):
 *   1. bounds: |phi|, |theta|, |psi| <= max_abs_angle and the rates <= max_abs_rate, else DIVERGED;
 *   2. the sensors (trirotor.sensors.make_sensors), when on: the state of sample k - delay through
 *      bias, the noise drawn in Python, quantization and (gyro) the body-rate conversion;
 *   3. controller step (the C SMC+TDE law of controller/trirotor_control/c/smc_tde.c, or zero torque) on the first
 *      TRN_N_ATTITUDE states, or on the sensors' output;
 *   4. actuation: thrust mode allocates the torque with the nominal geometry (inverse of eq. (6)),
 *      clips the thrusts to [f_min, f_max] and reports the achieved torque (eq. (6) of the clipped
 *      thrusts) to the controller, sets f1..f3 and reads tau_phi..tau_psi back from the FMU;
 *      tail-servo mode allocates f1..f3 and the tilt alpha with the thrust-aware allocator
 *      (controller/trirotor_control/c/thrust_allocation.c), reports the achieved torque when it saturated, sets
 *      f1, f2, f3, alpha and reads the torques back; torque mode sets the command on tau_d_*;
 *   5. the row: trirotor.master.COLUMNS (31 doubles, the first TRN_N_ATTITUDE states only; NaN
 *      where the Python master records NaN), then the measured y (6, sensors on), the actuators'
 *      f1_applied..alpha_applied read from the FMU (4, plant actuator limits or lags on) and the
 *      commanded alpha (1, tail servo), as the Python master appends them;
 *   6. unless k = N: `substeps` RK4 steps over all nx continuous states (the attitude states
 *      first, then any the plant adds, e.g. actuator lags) through the FMU's own fmi2 functions, in the Python
 *      master's call sequence (the first stage of a run sets time and disturbances; later first
 *      stages do not, the FMU already holds them; the third stage shares the second's time).
 *
 * The loop runs in segments (trn_run_samples(r, k_end)) so that the caller can report progress;
 * all its state lives in the caller's trn_run. No allocation, no globals, no I/O. On an error the
 * function returns with the rows before the failing sample written, and the fields under
 * "outcome" say what failed; the caller builds the message (the FMU's log lives in the caller).
 *
 * Build: C99 with -ffp-contract=off (no fused multiply-add: the Python master does none).
 */
#ifndef TRIROTOR_NATIVE_LOOP_H
#define TRIROTOR_NATIVE_LOOP_H

#include <stddef.h>

#include "smc_tde.h"
#include "thrust_allocation.h"

#ifdef __cplusplus
extern "C" {
#endif

#define TRN_N_ATTITUDE 6 /* phi, theta, psi, their rates: the first states of every plant */
#define TRN_MAX_NX 16 /* the most continuous states a plant may have (the binding mirrors it) */
#define TRN_N_COLUMNS 31 /* len(trirotor.master.COLUMNS) */
#define TRN_MAX_COLUMNS (TRN_N_COLUMNS + 6 + 4 + 1) /* with the measured, applied and alpha columns */
#define TRN_MAX_VARYING 6 /* len(trirotor.scenario.DISTURBANCE_INPUTS) */

/* The fmi2 functions the loop calls, with the FMI 2.0 signatures (fmi2Status is returned as int,
 * fmi2ValueReference is unsigned int, fmi2Real double, fmi2Component void *). */
typedef int (*trn_set_real_fn)(void *c, const unsigned int vr[], size_t nvr, const double value[]);
typedef int (*trn_get_real_fn)(void *c, const unsigned int vr[], size_t nvr, double value[]);
typedef int (*trn_set_time_fn)(void *c, double time);
typedef int (*trn_set_states_fn)(void *c, const double x[], size_t nx);
typedef int (*trn_get_derivatives_fn)(void *c, double dx[], size_t nx);

/* A loaded FMU instance, in Continuous-Time Mode. */
typedef struct trn_plant {
    void *component;
    trn_set_real_fn set_real;
    trn_get_real_fn get_real;
    trn_set_time_fn set_time;
    trn_set_states_fn set_states;
    trn_get_derivatives_fn get_derivatives;
} trn_plant;

enum trn_controller { TRN_CONTROLLER_SMC_TDE = 0, TRN_CONTROLLER_ZERO = 1 };
enum trn_actuation { TRN_ACTUATION_THRUST = 0, TRN_ACTUATION_TORQUE = 1, TRN_ACTUATION_TAIL_SERVO = 2 };

/* Return values of trn_run_samples. */
enum trn_result {
    TRN_OK = 0,
    TRN_DIVERGED = 1,          /* the state at sample k left the bounds (state in x) */
    TRN_NONFINITE_STATE = 2,   /* fmi2SetContinuousStates refused a non-finite stage state */
    TRN_FMU_ERROR = 3,         /* an fmi2 call returned > fmi2Warning: error_call, fmi_status */
    TRN_CONTROLLER_ERROR = 4,  /* smc_tde_step refused sample k: controller_status */
    TRN_REPORT_ERROR = 5,      /* smc_tde_report_applied refused the achieved torque */
    TRN_NONFINITE_COMMAND = 6, /* the controller returned a non-finite torque (u) */
    TRN_ALLOCATION_ERROR = 7,  /* the allocation refused the demand (controller_status) */
    TRN_SENSOR_ERROR = 8,      /* the sensor model raised where Python's would: controller_status */
    TRN_BAD_RUN = -1           /* a NULL pointer, k_end out of range or a bad field */
};

/* Which fmi2 call failed (TRN_FMU_ERROR, TRN_NONFINITE_STATE). */
enum trn_call {
    TRN_CALL_NONE = 0,
    TRN_CALL_SET_TIME = 1,        /* integrator stage: fmi2SetTime(error_t) */
    TRN_CALL_SET_DISTURBANCE = 2, /* integrator stage: fmi2SetReal of the varying disturbances */
    TRN_CALL_SET_STATES = 3,      /* integrator stage at error_t */
    TRN_CALL_GET_DERIVATIVES = 4, /* integrator stage at error_t */
    TRN_CALL_SET_ACTUATORS = 5,   /* fmi2SetReal(f1, f2, f3 [, alpha]) or (tau_d_*) at sample time error_t */
    TRN_CALL_GET_TORQUES = 6,     /* fmi2GetReal(tau_phi, tau_theta, tau_psi) */
    TRN_CALL_GET_APPLIED = 7      /* fmi2GetReal(f1_applied, f2_applied, f3_applied, alpha_applied) */
};

/* controller_status of TRN_SENSOR_ERROR: the exception trirotor.sensors raises there. */
enum trn_sensor_error {
    TRN_SENSOR_ROUND_INFINITY = 1, /* round() of an infinite v / step: OverflowError */
    TRN_SENSOR_ROUND_NAN = 2,      /* round() of a NaN v / step: ValueError */
    TRN_SENSOR_DOMAIN = 3          /* sin/cos/tan of an infinite measured angle (gyro): ValueError */
};

/* The sensor model (trirotor.sensors.make_sensors), per axis i = 0..2; noise drawn in Python. */
typedef struct trn_sensors {
    const double *angle_noise, *rate_noise; /* (n_samples + 1) x 3 each: n_a, n_r [rad, rad/s] */
    double angle_bias[3], rate_bias[3];     /* b_a [rad], b_r [rad/s] (body rates with gyro) */
    double angle_step[3], rate_step[3];     /* quantization steps (0: none) */
    long long delay;                        /* d [samples] */
    int gyro;                               /* 1: rates measured as body rates p, q, r */
    int reserved;
} trn_sensors;

/* One run. The caller fills the configuration and the state, then calls trn_run_samples until
 * k = n_samples + 1 or an error. */
typedef struct trn_run {
    /* -- configuration ------------------------------------------------------------------------ */
    trn_plant plant;
    smc_tde_controller *controller; /* initialised with smc_tde_init (TRN_CONTROLLER_SMC_TDE) */
    const double *x1d, *x2d, *x2d_dot; /* (n_samples + 1) x 3: reference at t_k [rad, rad/s, rad/s^2] */
    const double *at_samples;          /* (n_samples + 1) x 6: disturbance inputs at t_k (row columns) */
    const double *stage_values;        /* (2 substeps n_samples + 1) x n_varying: at t_i = i h / 2 */
    double *rows;                      /* (n_samples + 1) x row_width, written row by row */
    double Ts;                         /* sample period [s] */
    double max_abs_angle, max_abs_rate; /* bounds [rad], [rad/s] */
    double f_min, f_max;               /* thrust limits [N] (-inf / +inf: none) */
    double geometry[4];                /* nominal l1, l2, l3 [m], alpha [rad] of the allocation */
    long long n_samples;               /* N: samples 0 .. N */
    int substeps;                      /* RK4 steps per Ts (>= 1) */
    int n_varying;                     /* disturbance inputs set at every stage (0 .. 6) */
    int actuation;                     /* enum trn_actuation */
    int controller_kind;               /* enum trn_controller */
    int nx;                            /* the plant's continuous states, TRN_N_ATTITUDE .. TRN_MAX_NX */
    int reserved0;
    unsigned int vr_actuators[4];      /* f1, f2, f3 [, alpha] (thrust, tail servo) or tau_d_phi.. (torque) */
    unsigned int vr_torques[3];        /* tau_phi, tau_theta, tau_psi (thrust mode) */
    unsigned int vr_varying[TRN_MAX_VARYING];
    unsigned int vr_applied[4];        /* f1_applied .. alpha_applied (record_applied) */
    int row_width;                     /* doubles a row: TRN_N_COLUMNS + 6 sensors + 4 applied + 1 servo */
    int use_sensors;                   /* 1: the controller sees the sensor model's output, recorded */
    int record_applied;                /* 1: read and record the actuators' applied values */
    int reserved1;
    trn_sensors sensors;               /* used when use_sensors */
    const thrust_alloc *servo;         /* the tail-servo allocator (TRN_ACTUATION_TAIL_SERVO) */
    double servo_thrust;               /* its total thrust demand T [N] */
    /* -- state -------------------------------------------------------------------------------- */
    double x[TRN_MAX_NX]; /* state at sample k, nx values (initially the FMU's start state) */
    long long k;      /* next sample to run (initially 0) */
    int fresh;        /* the FMU holds the time and inputs of the next step's first stage (initially 0) */
    int reserved;
    double y[6];      /* what the controller was given at sample k (the state, or measured) */
    /* -- outcome of the last call (written on an error) --------------------------------------- */
    int error_call;        /* enum trn_call */
    int fmi_status;        /* the failing call's fmi2Status */
    int controller_status; /* the smc_tde status (or the allocation's, or enum trn_sensor_error) */
    int reserved2;
    double error_t;        /* time [s] of the failing call (stage time for the integrator) */
} trn_run;

/* Run samples r->k .. k_end - 1 (k_end <= n_samples + 1). Returns TRN_OK or a trn_result. */
int trn_run_samples(trn_run *r, long long k_end);

/* -- batches: many runs on one FMU instance in one call ------------------------------------------ */

/* fmi2EventInfo of FMI 2.0 (fmi2Boolean is int). */
typedef struct trn_event_info {
    int new_discrete_states_needed, terminate_simulation, nominals_changed, values_changed, next_event_time_defined;
    double next_event_time;
} trn_event_info;

/* The fmi2 functions that restart the instance between runs, as PlantFMU.configure calls them:
 * fmi2Reset, fmi2SetReal of the start values, fmi2SetupExperiment(no tolerance, t0, no stop),
 * fmi2EnterInitializationMode, fmi2ExitInitializationMode, fmi2NewDiscreteStates until none is
 * needed, fmi2EnterContinuousTimeMode, then fmi2GetContinuousStates for the run's first state. */
typedef struct trn_restart {
    int (*reset)(void *c);
    int (*setup_experiment)(void *c, int tolerance_defined, double tolerance, double start, int stop_defined,
                            double stop);
    int (*enter_initialization_mode)(void *c);
    int (*exit_initialization_mode)(void *c);
    int (*new_discrete_states)(void *c, trn_event_info *info);
    int (*enter_continuous_time_mode)(void *c);
    int (*get_continuous_states)(void *c, double x[], size_t nx);
} trn_restart;

/* One run of a batch: its trn_run (configured, but for its state: x, k and fresh are set here),
 * the start values set on the FMU after the reset (parameters, start states, inputs, in the order
 * of PlantFMU.configure), and the controller's parameters (smc_tde_init into run->controller). */
typedef struct trn_batch_run {
    trn_run *run;
    const unsigned int *start_vr;
    const double *start_values;
    long long n_start;
    const smc_tde_params *controller_params; /* TRN_CONTROLLER_SMC_TDE only */
    double time_tolerance;                    /* smc_tde_init's */
    double start_time;                        /* t0 [s] of fmi2SetupExperiment */
    int restart;                              /* 0: the caller has configured the FMU for this run */
    int result;                               /* out: TRN_OK, a trn_result or TRN_RESTART_ERROR */
    int restart_status;                       /* out: the failing restart call's status (or smc_tde's) */
    int reserved;
} trn_batch_run;

#define TRN_RESTART_ERROR 9 /* result: the restart or the controller's init failed (caller redoes the run) */

/* Run the n runs one after the other on the same FMU instance (restarted between runs): each to its
 * end or its first failure (result). Returns the number of runs done (n, or fewer on TRN_BAD_RUN). */
long long trn_run_batch(trn_batch_run *runs, long long n, const trn_restart *fmu);

/* sizeof(trn_run), SMC_TDE_MAX_DELAY and TRN_MAX_NX as compiled (for bindings to check their layout). */
unsigned long trn_sizeof_run(void);
int trn_max_delay(void);
int trn_max_nx(void);

#ifdef __cplusplus
}
#endif

#endif /* TRIROTOR_NATIVE_LOOP_H */

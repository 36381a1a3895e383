/*
 * The FMI machinery shared by every wrapper (FMI 2.0 and 3.0, Model Exchange and Co-Simulation):
 * the instance, its modes and the call-sequence check, statuses, the error state, logging with
 * the standard's escaping, FMU-state snapshots and the operations behind the API functions.
 *
 * No FMI header is included here: statuses use the numbering that fmi2Status and fmi3Status share
 * (OK 0, Warning 1, Discard 2, Error 3, Fatal 4), and the importer's logger is kept as an untyped
 * function pointer that each wrapper's adapter casts back to its own callback type. The wrappers
 * (fmi2_wrapper.c, fmi3_wrapper.c) only check modes and translate arguments.
 */
#ifndef TRIROTOR_INSTANCE_H
#define TRIROTOR_INSTANCE_H

#include <stddef.h>

#include "model.h"

typedef enum {
    STATUS_OK = 0,
    STATUS_WARNING = 1,
    STATUS_DISCARD = 2,
    STATUS_ERROR = 3,
    STATUS_FATAL = 4
} Status;

typedef enum { INTERFACE_ME = 0, INTERFACE_CS = 1 } InterfaceType;

/* Modes (one bit each); every API function has a mask of the modes it may be called in. */
enum {
    MODE_INSTANTIATED = 1 << 0,
    MODE_INITIALIZATION = 1 << 1,
    MODE_EVENT = 1 << 2,
    MODE_CONTINUOUS_TIME = 1 << 3, /* Model Exchange */
    MODE_STEP = 1 << 4,            /* Co-Simulation: FMI 2.0 stepComplete, FMI 3.0 Step Mode */
    MODE_STEP_FAILED = 1 << 5,     /* FMI 2.0 stepFailed: fmi2DoStep returned fmi2Discard */
    MODE_TERMINATED = 1 << 6,
    MODE_ERROR = 1 << 7
};
#define MODES_ANY 0xFFu

/* Log categories, in the order of <LogCategories> in both model descriptions. */
enum { CAT_EVENTS, CAT_WARNING, CAT_DISCARD, CAT_ERROR, CAT_FATAL, CAT_ALL, CAT_COUNT };

typedef void (*GenericFunction)(void);
typedef struct Instance Instance;
/* Hands one finished (escaped) message to the importer's logger. */
typedef void LogAdapter(const Instance *inst, Status status, const char *category, const char *message);

/* Everything an FMU state saves and restores (only doubles after the unsigned header: no padding). */
typedef struct {
    unsigned int mode;
    unsigned int interface_type;
    unsigned int terminate_requested; /* a Co-Simulation step ended at the pitch limit */
    unsigned int fmi_version;
    double time;                    /* [s] */
    double stop_time;               /* [s]; +inf when not defined */
    double input_der[MODEL_NU];     /* FMI 2.0 CS: first time derivatives of f1..h_psi */
    TriRotorModel model;
} InstanceData;

struct Instance {
    unsigned int magic;
    int fmi_version;            /* 2 or 3 */
    char *name;
    GenericFunction logger;     /* the importer's callback, cast back by `emit` */
    void *environment;
    LogAdapter *emit;
    int category_on[CAT_COUNT];
    int event_mode_used;        /* FMI 3.0 CS */
    int early_return_allowed;   /* FMI 3.0 CS */
    InstanceData d;
};

/* ---- creation, logging, checks -------------------------------------------------------------- */

/* NULL when out of memory. loggingOn switches every category on. */
TRIROTOR_INTERNAL Instance *inst_create(int fmi_version, InterfaceType type, const char *name,
                                        GenericFunction logger, void *environment, LogAdapter *emit,
                                        int logging_on);
TRIROTOR_INTERNAL void inst_destroy(Instance *inst);
/* The instance behind an FMI handle, or NULL for NULL and foreign pointers. */
TRIROTOR_INTERNAL Instance *inst_from(void *handle);

/* Log while no instance exists (failed instantiation): as an error, if logging may happen. */
TRIROTOR_INTERNAL void inst_log_orphan(int fmi_version, const char *name, GenericFunction logger,
                                       void *environment, LogAdapter *emit, int logging_on,
                                       const char *format, ...);

/* Log an error, move to the Error mode and return STATUS_ERROR. */
TRIROTOR_INTERNAL Status inst_fail(Instance *inst, const char *format, ...);
/* Log a warning / a discard reason and return that status (the mode is unchanged). */
TRIROTOR_INTERNAL Status inst_warn(Instance *inst, const char *format, ...);
TRIROTOR_INTERNAL Status inst_discard(Instance *inst, const char *format, ...);
/* Informational message in a category (shown only when that category or logAll is on). */
TRIROTOR_INTERNAL void inst_debug(const Instance *inst, int category, const char *format, ...);

TRIROTOR_INTERNAL const char *inst_mode_name(const Instance *inst, unsigned int mode);
/* STATUS_OK when the instance's mode is in `allowed`, else "Illegal call sequence". */
TRIROTOR_INTERNAL Status inst_check_mode(Instance *inst, const char *function, unsigned int allowed);
/* STATUS_OK when the instance was created for `required`, else an error naming both. */
TRIROTOR_INTERNAL Status inst_check_interface(Instance *inst, const char *function, InterfaceType required);
TRIROTOR_INTERNAL Status worst(Status a, Status b);

/* ---- operations (each checks its arguments; the caller has checked mode and interface) ------- */

TRIROTOR_INTERNAL Status op_set_debug_logging(Instance *inst, const char *function, int logging_on,
                                              size_t n, const char *const categories[]);
TRIROTOR_INTERNAL Status op_setup_experiment(Instance *inst, const char *function, double start_time,
                                             int stop_time_defined, double stop_time);
TRIROTOR_INTERNAL Status op_enter_initialization(Instance *inst, const char *function);
/* to_mode: where the instance goes (Event Mode, or Step Mode for Co-Simulation). */
TRIROTOR_INTERNAL Status op_exit_initialization(Instance *inst, const char *function, unsigned int to_mode);
TRIROTOR_INTERNAL Status op_set_mode(Instance *inst, const char *function, unsigned int mode);
TRIROTOR_INTERNAL Status op_terminate(Instance *inst, const char *function);
TRIROTOR_INTERNAL Status op_reset(Instance *inst, const char *function);

TRIROTOR_INTERNAL Status op_get_real(Instance *inst, const char *function, const unsigned int vr[], size_t nvr,
                                     double value[]);
TRIROTOR_INTERNAL Status op_set_real(Instance *inst, const char *function, const unsigned int vr[], size_t nvr,
                                     const double value[]);
/* Get/Set of a type the model has no variables of (type_name e.g. "Integer"). */
TRIROTOR_INTERNAL Status op_no_variables(Instance *inst, const char *function, const char *type_name,
                                         const unsigned int vr[], size_t nvr, const void *value);

TRIROTOR_INTERNAL Status op_set_time(Instance *inst, const char *function, double time);
TRIROTOR_INTERNAL Status op_set_states(Instance *inst, const char *function, const double x[], size_t nx);
TRIROTOR_INTERNAL Status op_get_states(Instance *inst, const char *function, double x[], size_t nx);
TRIROTOR_INTERNAL Status op_get_derivatives(Instance *inst, const char *function, double derivatives[], size_t nx);
TRIROTOR_INTERNAL Status op_get_nominals(Instance *inst, const char *function, double x_nominal[], size_t nx);
TRIROTOR_INTERNAL Status op_get_event_indicators(Instance *inst, const char *function, double z[], size_t nz);

TRIROTOR_INTERNAL Status op_get_fmu_state(Instance *inst, const char *function, void **state);
TRIROTOR_INTERNAL Status op_set_fmu_state(Instance *inst, const char *function, void *state);
TRIROTOR_INTERNAL Status op_free_fmu_state(Instance *inst, const char *function, void **state);
TRIROTOR_INTERNAL Status op_serialized_size(Instance *inst, const char *function, void *state, size_t *size);
TRIROTOR_INTERNAL Status op_serialize(Instance *inst, const char *function, void *state, unsigned char bytes[],
                                      size_t size);
TRIROTOR_INTERNAL Status op_deserialize(Instance *inst, const char *function, const unsigned char bytes[],
                                        size_t size, void **state);

/* sensitivity = J seed (nSeed = nKnowns, nSensitivity = nUnknowns). */
TRIROTOR_INTERNAL Status op_directional(Instance *inst, const char *function, const unsigned int unknowns[],
                                        size_t n_unknowns, const unsigned int knowns[], size_t n_knowns,
                                        const double seed[], double sensitivity[]);
/* sensitivity^T = seed^T J (nSeed = nUnknowns, nSensitivity = nKnowns). */
TRIROTOR_INTERNAL Status op_adjoint(Instance *inst, const char *function, const unsigned int unknowns[],
                                    size_t n_unknowns, const unsigned int knowns[], size_t n_knowns,
                                    const double seed[], double sensitivity[]);

TRIROTOR_INTERNAL Status op_set_input_derivatives(Instance *inst, const char *function, const unsigned int vr[],
                                                  size_t nvr, const int order[], const double value[]);

/*
 * One Co-Simulation step from current_point over step_size. When the step reaches the pitch limit
 * it ends early: with commit_early_end the instance moves to the crossing and terminate_requested
 * is set, otherwise nothing changes. *ended_early tells which; *t_end is the time reached (or that
 * would have been reached). Errors (bad arguments, a non-finite state) return STATUS_ERROR.
 */
TRIROTOR_INTERNAL Status op_do_step(Instance *inst, const char *function, double current_point, double step_size,
                                    int commit_early_end, int *ended_early, double *t_end);

/* The message of a singular derivative evaluation, as an error. */
TRIROTOR_INTERNAL Status inst_fail_singular(Instance *inst, const char *function);

#endif /* TRIROTOR_INSTANCE_H */

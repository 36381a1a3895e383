/*
 * The one FMI layer of every FMU built here (the plant in fmu_src/, the controller in
 * fmu_src/controller/, the signal source in fmu_src/source/): the instance, its modes and the
 * call-sequence check, statuses, the error state, logging with the standard's escaping, the typed
 * Get/Set of variables, FMU-state snapshots and the Co-Simulation step's status handling. The
 * wrappers fmi2_wrapper.c and fmi3_wrapper.c only check modes and translate arguments.
 *
 * A model sits behind a small contract, as in modelica/Reference-FMUs (config.h + model.c):
 *   - its config.h: identifier, GUID, capabilities (MODEL_ME, MODEL_FMU_STATE, ... below), the number
 *     of value references VR_COUNT and `typedef ... ModelData;` (everything Reset restores);
 *   - the functions declared under "what each model provides" below: the variable table, start
 *     values, the check, Set and Get of values by value reference, leaving Initialization Mode and
 *     the step; Model Exchange models also their states and derivatives.
 * Every value passes the contract as a double (Real, Integer, Enumeration and Boolean: an int32
 * is exact in a double); the wrappers convert.
 *
 * No FMI header is included here: statuses use the numbering that fmi2Status and fmi3Status share
 * (OK 0, Warning 1, Discard 2, Error 3, Fatal 4), and the importer's logger is kept as an untyped
 * function pointer that each wrapper's adapter casts back to its own callback type.
 */
#ifndef FMU_INSTANCE_H
#define FMU_INSTANCE_H

#include <stddef.h>

/* Functions shared between the FMU's translation units but not part of the FMI API: hidden from
 * the shared library's symbol table even when a tool compiles the sources without
 * -fvisibility=hidden (fmpy's CMake build, for example), so that only fmi2.../fmi3... are exported. */
#if defined(__GNUC__) && (defined(__ELF__) || defined(__APPLE__))
#define FMU_INTERNAL __attribute__((visibility("hidden")))
#else
#define FMU_INTERNAL
#endif

#include "config.h"

/* Capabilities a model's config.h may switch on (1); off (0) by default: Model Exchange (with
 * MODEL_NX states, MODEL_NZ event indicators), FMU states, exact Jacobians (op_directional,
 * op_adjoint), first-order input interpolation (op_set_input_derivatives), Event Mode in FMI 3.0
 * Co-Simulation, the independent variable in FMI 2.0 too, resources read at instantiation. */
#ifndef MODEL_ME
#define MODEL_ME 0
#endif
#ifndef MODEL_NX
#define MODEL_NX 0
#endif
#ifndef MODEL_NZ
#define MODEL_NZ 0
#endif
#ifndef MODEL_FMU_STATE
#define MODEL_FMU_STATE 0
#endif
#ifndef MODEL_JACOBIANS
#define MODEL_JACOBIANS 0
#endif
#ifndef MODEL_INTERPOLATE_INPUTS
#define MODEL_INTERPOLATE_INPUTS 0
#endif
#ifndef MODEL_EVENT_MODE
#define MODEL_EVENT_MODE 0
#endif
#ifndef MODEL_FMI2_TIME
#define MODEL_FMI2_TIME 0
#endif
#ifndef MODEL_RESOURCES
#define MODEL_RESOURCES 0
#endif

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
#define MODES_BEFORE_INIT (MODE_INSTANTIATED | MODE_INITIALIZATION)

/* Log categories, in the order of <LogCategories> in every model description. */
enum { CAT_EVENTS, CAT_WARNING, CAT_DISCARD, CAT_ERROR, CAT_FATAL, CAT_ALL, CAT_COUNT };

/* ---- variables: one table a model, by value reference ---------------------------------------- */

typedef enum { TYPE_REAL, TYPE_INTEGER, TYPE_ENUMERATION, TYPE_BOOLEAN } VarType;

/* What a variable is; the layer decides from this when it may be set. */
typedef enum {
    VAR_STATE,            /* continuous state: start value settable before initialization */
    VAR_CALCULATED_STATE, /* continuous state calculated at initialization (never set through Set) */
    VAR_DERIVATIVE,       /* derivative of a state: calculated */
    VAR_INPUT,            /* input: settable at any time */
    VAR_OUTPUT,           /* calculated output */
    VAR_PARAMETER,        /* fixed parameter: settable before initialization */
    VAR_INDEPENDENT       /* time: kept by the layer, never set */
} VariableKind;

typedef struct {
    const char *name;
    VarType type;
    VariableKind kind;
    int accepts_infinity; /* a limit: +-inf means "no limit" */
} Variable;

/* Everything an FMU state saves and Reset restores (no pointers the layer follows). */
typedef struct {
    unsigned int mode;
    unsigned int interface_type;
    unsigned int terminate_requested; /* a Co-Simulation step ended early and the FMU asks to stop */
    unsigned int fmi_version;
    double time;       /* [s] */
    double start_time; /* [s] */
    double stop_time;  /* [s]; +inf when not defined */
    ModelData model;
} InstanceData;

typedef void (*GenericFunction)(void);
typedef struct Instance Instance;
/* Hands one finished (escaped) message to the importer's logger. */
typedef void LogAdapter(const Instance *inst, Status status, const char *category, const char *message);

struct Instance {
    unsigned int magic;
    int fmi_version;          /* 2 or 3 */
    char *name;
    GenericFunction logger;   /* the importer's callback, cast back by `emit` */
    void *environment;
    LogAdapter *emit;
    int category_on[CAT_COUNT];
    int event_mode_used;      /* FMI 3.0 CS */
    int early_return_allowed; /* FMI 3.0 CS */
    InstanceData d;
};

/* ---- what each model provides ------------------------------------------------------------------ */

/* The variable of a value reference, NULL for none. */
FMU_INTERNAL const Variable *model_variable(unsigned int vr);
/* Every variable at its start value. `resources` (MODEL_RESOURCES only) survive a Reset. */
FMU_INTERNAL void model_reset(ModelData *m);
/* NULL when `value` is admissible for variable vr (finite, or infinite where accepts_infinity),
 * else the reason, e.g. "must be > 0". */
FMU_INTERNAL const char *model_check(const ModelData *m, unsigned int vr, double value);
/* Store a checked value. */
FMU_INTERNAL void model_set(Instance *inst, unsigned int vr, double value);
/* Values of n known variables of the model (the layer fills the independent variable itself). */
FMU_INTERNAL Status model_get(Instance *inst, const char *function, const unsigned int vr[], size_t n,
                              double value[]);
/* Called by ExitInitializationMode: check the parameters together, compute the initial values. */
FMU_INTERNAL Status model_exit_initialization(Instance *inst, const char *function);
/*
 * One Co-Simulation step from current_point over step_size (the model checks both). A step that
 * has to end early (at a singularity) ends at *t_end with *ended_early set: with commit_early_end
 * the instance moves there, otherwise nothing changes. *early_reason then says why, e.g. "|theta|
 * reached pitch_limit = 1.55 rad" (the wrappers add " at t = ... s"). Errors return STATUS_ERROR.
 */
FMU_INTERNAL Status model_do_step(Instance *inst, const char *function, double current_point, double step_size,
                                  int commit_early_end, int *ended_early, double *t_end, char *early_reason,
                                  size_t reason_size);
#if MODEL_RESOURCES
/* Read the model's resources from the folder `resource_dir` (ends with '/'); a refusal is logged. */
FMU_INTERNAL Status model_load_resources(Instance *inst, const char *function, const char *resource_dir);
FMU_INTERNAL void model_free_resources(ModelData *m);
#endif
#if MODEL_FMU_STATE
/* True when every stored value is admissible (a restored snapshot). */
FMU_INTERNAL int model_is_consistent(const ModelData *m);
#endif
#if MODEL_ME
FMU_INTERNAL void model_get_states(const ModelData *m, double x[MODEL_NX]);
FMU_INTERNAL void model_set_states(ModelData *m, const double x[MODEL_NX]);
FMU_INTERNAL unsigned int model_state_vr(int i);
FMU_INTERNAL Status model_get_derivatives(Instance *inst, const char *function, double dx[MODEL_NX]);
#endif
#if MODEL_JACOBIANS
/* sensitivity = J seed (nSeed = nKnowns, nSensitivity = nUnknowns). */
FMU_INTERNAL Status op_directional(Instance *inst, const char *function, const unsigned int unknowns[],
                                   size_t n_unknowns, const unsigned int knowns[], size_t n_knowns,
                                   const double seed[], double sensitivity[]);
/* sensitivity^T = seed^T J (nSeed = nUnknowns, nSensitivity = nKnowns). */
FMU_INTERNAL Status op_adjoint(Instance *inst, const char *function, const unsigned int unknowns[],
                               size_t n_unknowns, const unsigned int knowns[], size_t n_knowns,
                               const double seed[], double sensitivity[]);
#endif
#if MODEL_INTERPOLATE_INPUTS
FMU_INTERNAL Status op_set_input_derivatives(Instance *inst, const char *function, const unsigned int vr[],
                                             size_t nvr, const int order[], const double value[]);
#endif

/* ---- creation, logging, checks ------------------------------------------------------------------- */

/* NULL when out of memory. loggingOn switches every category on. */
FMU_INTERNAL Instance *inst_create(int fmi_version, InterfaceType type, const char *name, GenericFunction logger,
                                   void *environment, LogAdapter *emit, int logging_on);
FMU_INTERNAL void inst_destroy(Instance *inst);
#define INSTANCE_MAGIC 0x464d4931u /* "FMI1" */

/* A function defined in this header (older MSVC spells C99's inline __inline). */
#if defined(_MSC_VER) && !defined(__cplusplus)
#define FMU_INLINE static __inline
#else
#define FMU_INLINE static inline
#endif

/* The instance behind an FMI handle, or NULL for NULL and foreign pointers. (This and the two
 * checks below are inline: every FMI call makes them, and as calls into another file they were a
 * tenth of the layer's cost in a Model Exchange loop; their messages stay out of line.) */
FMU_INLINE Instance *inst_from(void *handle)
{
    Instance *inst = (Instance *)handle;
    return inst != NULL && inst->magic == INSTANCE_MAGIC ? inst : NULL;
}

/* Log while no instance exists (failed instantiation): as an error, if logging may happen. */
FMU_INTERNAL void inst_log_orphan(int fmi_version, const char *name, GenericFunction logger, void *environment,
                                  LogAdapter *emit, int logging_on, const char *format, ...);

/* Log an error, move to the Error mode and return STATUS_ERROR. */
FMU_INTERNAL Status inst_fail(Instance *inst, const char *format, ...);
/* Log a warning / a discard reason and return that status (the mode is unchanged). */
FMU_INTERNAL Status inst_warn(Instance *inst, const char *format, ...);
FMU_INTERNAL Status inst_discard(Instance *inst, const char *format, ...);
/* Informational message in a category (shown only when that category or logAll is on). */
FMU_INTERNAL void inst_debug(const Instance *inst, int category, const char *format, ...);

FMU_INTERNAL const char *inst_mode_name(const Instance *inst, unsigned int mode);
/* The errors of the two checks below. */
FMU_INTERNAL Status inst_mode_refused(Instance *inst, const char *function);
FMU_INTERNAL Status inst_interface_refused(Instance *inst, const char *function, InterfaceType required);

/* STATUS_OK when the instance's mode is in `allowed`, else "Illegal call sequence". */
FMU_INLINE Status inst_check_mode(Instance *inst, const char *function, unsigned int allowed)
{
    return (inst->d.mode & allowed) ? STATUS_OK : inst_mode_refused(inst, function);
}

/* STATUS_OK when the instance was created for `required`, else an error naming both. */
FMU_INLINE Status inst_check_interface(Instance *inst, const char *function, InterfaceType required)
{
    return inst->d.interface_type == (unsigned int)required ? STATUS_OK
                                                           : inst_interface_refused(inst, function, required);
}
FMU_INTERNAL Status worst(Status a, Status b);
/* The variable of vr in this instance's FMI version (FMI 2.0 may lack the independent variable). */
FMU_INTERNAL const Variable *inst_variable(const Instance *inst, unsigned int vr);
/* The checks of a variable-step Co-Simulation step: finite, step > 0, from the FMU's time (to 1e-9
 * relative), not past stopTime. */
FMU_INTERNAL Status inst_check_step(Instance *inst, const char *function, double current_point, double step_size);
/* A function the model does not provide, as an error naming the capability flag. */
FMU_INTERNAL Status inst_not_provided(Instance *inst, const char *function, const char *flag);

#define REQUIRE_POINTER(pointer)                                                                \
    if ((pointer) == NULL) {                                                                    \
        return inst_fail(inst, "%s: argument %s must not be NULL.", function, #pointer);        \
    }

#define REQUIRE_COUNT(what, given, expected)                                                    \
    if ((given) != (expected)) {                                                                \
        return inst_fail(inst, "%s: %s = %lu, but this model has %lu.", function, what,          \
                         (unsigned long)(given), (unsigned long)(expected));                     \
    }

/* ---- operations (each checks its arguments; the caller has checked mode and interface) ------------ */

FMU_INTERNAL Status op_set_debug_logging(Instance *inst, const char *function, int logging_on, size_t n,
                                         const char *const categories[]);
FMU_INTERNAL Status op_setup_experiment(Instance *inst, const char *function, double start_time,
                                        int stop_time_defined, double stop_time);
FMU_INTERNAL Status op_enter_initialization(Instance *inst, const char *function);
/* to_mode: where the instance goes (Event Mode, or Step Mode for Co-Simulation). */
FMU_INTERNAL Status op_exit_initialization(Instance *inst, const char *function, unsigned int to_mode);
FMU_INTERNAL Status op_set_mode(Instance *inst, const char *function, unsigned int mode);
FMU_INTERNAL Status op_reset(Instance *inst, const char *function);

/* How the caller's value array is laid out: double, int (fmi2Integer, fmi2Boolean, fmi3Int32),
 * long long (fmi3Int64) or unsigned char/bool (fmi3Boolean). */
typedef enum { FORMAT_DOUBLE, FORMAT_INT, FORMAT_INT64, FORMAT_BOOL } ValueFormat;

/* Typed Get/Set: `type` is the variable type the function accesses (FMI 2.0 Integer also reaches
 * Enumerations), `type_name` its name in messages ("Integer", "Int32"). */
FMU_INTERNAL Status op_get(Instance *inst, const char *function, VarType type, const char *type_name,
                           const unsigned int vr[], size_t nvr, void *value, ValueFormat format);
FMU_INTERNAL Status op_set(Instance *inst, const char *function, VarType type, const char *type_name,
                           const unsigned int vr[], size_t nvr, const void *value, ValueFormat format);
/* Get/Set of a type no model has variables of (type_name e.g. "Int8"). */
FMU_INTERNAL Status op_no_variables(Instance *inst, const char *function, const char *type_name,
                                    const unsigned int vr[], size_t nvr, const void *value);

/* Co-Simulation step: the model's step plus the early end's bookkeeping (see model_do_step). */
FMU_INTERNAL Status op_do_step(Instance *inst, const char *function, double current_point, double step_size,
                               int commit_early_end, int *ended_early, double *t_end, char *early_reason,
                               size_t reason_size);

FMU_INTERNAL Status op_set_time(Instance *inst, const char *function, double time);
FMU_INTERNAL Status op_set_states(Instance *inst, const char *function, const double x[], size_t nx);
FMU_INTERNAL Status op_get_states(Instance *inst, const char *function, double x[], size_t nx);
FMU_INTERNAL Status op_get_derivatives(Instance *inst, const char *function, double derivatives[], size_t nx);
FMU_INTERNAL Status op_get_nominals(Instance *inst, const char *function, double x_nominal[], size_t nx);
FMU_INTERNAL Status op_get_event_indicators(Instance *inst, const char *function, double z[], size_t nz);

FMU_INTERNAL Status op_get_fmu_state(Instance *inst, const char *function, void **state);
FMU_INTERNAL Status op_set_fmu_state(Instance *inst, const char *function, void *state);
FMU_INTERNAL Status op_free_fmu_state(Instance *inst, const char *function, void **state);
FMU_INTERNAL Status op_serialized_size(Instance *inst, const char *function, void *state, size_t *size);
FMU_INTERNAL Status op_serialize(Instance *inst, const char *function, void *state, unsigned char bytes[],
                                 size_t size);
FMU_INTERNAL Status op_deserialize(Instance *inst, const char *function, const unsigned char bytes[], size_t size,
                                   void **state);

#endif /* FMU_INSTANCE_H */

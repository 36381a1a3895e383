/*
 * The SmcTdeController FMU without FMI types: instance, modes, call-sequence checks, statuses,
 * logging with the standards' escaping, the variables and the sampled controller (one
 * smc_tde_controller, controller/c/smc_tde.c, per instance). The FMI wrappers (ctl_fmi2.c) only
 * check modes and translate arguments.
 *
 * Sample semantics (docs/controller_fmu.md):
 *   - the instance is at sample k, time t_k = startTime + k Ts;
 *   - the outputs are the controller's command u_k for the inputs set at t_k: the first getter of
 *     an output after an input was set runs the control law on a scratch copy of the controller
 *     (direct feedthrough); until an input is set again the outputs hold their values, so after
 *     DoStep they still show u_k (zero-order hold) until the inputs of t_(k+1) arrive;
 *   - DoStep(t_k, Ts) commits sample k (with the inputs held at their last values when none was set
 *     since), reports tau_*_applied to the TDE when tau_applied_valid is true, and moves to k+1.
 */
#ifndef CTL_INSTANCE_H
#define CTL_INSTANCE_H

#include <stddef.h>

#include "ctl_config.h"
#include "smc_tde.h"

#if defined(__GNUC__) && (defined(__ELF__) || defined(__APPLE__))
#define CTL_INTERNAL __attribute__((visibility("hidden")))
#else
#define CTL_INTERNAL
#endif

/* Status numbering shared by fmi2Status and fmi3Status. */
typedef enum { CST_OK = 0, CST_WARNING = 1, CST_DISCARD = 2, CST_ERROR = 3, CST_FATAL = 4 } CtlStatus;

enum {
    CMODE_INSTANTIATED = 1 << 0,
    CMODE_INITIALIZATION = 1 << 1,
    CMODE_STEP = 1 << 2, /* FMI 2.0 stepComplete, FMI 3.0 Step Mode */
    CMODE_EVENT = 1 << 3, /* FMI 3.0 Event Mode (no events: accepted and left at once) */
    CMODE_TERMINATED = 1 << 4,
    CMODE_ERROR = 1 << 5
};
#define CMODES_ANY 0x3Fu

enum { CCAT_EVENTS, CCAT_WARNING, CCAT_DISCARD, CCAT_ERROR, CCAT_FATAL, CCAT_ALL, CCAT_COUNT };

/* Variable types as the FMI API sees them. */
typedef enum { CTYPE_REAL, CTYPE_INTEGER, CTYPE_ENUMERATION, CTYPE_BOOLEAN } CtlType;

typedef void (*CtlGenericFunction)(void);
typedef struct CtlInstance CtlInstance;
typedef void CtlLogAdapter(const CtlInstance *inst, CtlStatus status, const char *category, const char *message);

/* Everything that Reset restores (no pointers: copied as a whole). */
typedef struct {
    unsigned int mode;
    unsigned int reserved;
    unsigned long long k;       /* sample index: time t_k = start_time + k Ts */
    double start_time;          /* [s] */
    double stop_time;           /* [s]; +inf when not defined */
    double real[CTL_N_REAL];    /* Real inputs and parameters by value reference (outputs unused) */
    double out[CTL_N_OUTPUTS];  /* the outputs shown: tau, f, S, h_hat of the last evaluation */
    int delay_samples;          /* n = L / Ts */
    int switching;              /* 1 sign, 2 sat, 3 tanh */
    int use_tde;                /* 0 / 1 */
    int tau_applied_valid;      /* 0 / 1 */
    int params_dirty;           /* a parameter was set since the controller was initialised */
    int inputs_changed;         /* an input was set since the last evaluation */
    int pending_ok;             /* `pending` holds sample k for the current inputs */
    int ready;                  /* `committed` was initialised with the current parameters */
    smc_tde_controller committed; /* the controller after sample k-1 */
    smc_tde_controller pending;   /* scratch: the controller after sample k (not yet committed) */
} CtlData;

struct CtlInstance {
    unsigned int magic;
    int fmi_version; /* 2 or 3 */
    char *name;
    CtlGenericFunction logger;
    void *environment;
    CtlLogAdapter *emit;
    int category_on[CCAT_COUNT];
    CtlData d;
};

/* ---- creation, logging, checks ---- */
CTL_INTERNAL CtlInstance *ctl_create(int fmi_version, const char *name, CtlGenericFunction logger,
                                     void *environment, CtlLogAdapter *emit, int logging_on);
CTL_INTERNAL void ctl_destroy(CtlInstance *inst);
CTL_INTERNAL CtlInstance *ctl_from(void *handle);
CTL_INTERNAL void ctl_log_orphan(int fmi_version, const char *name, CtlGenericFunction logger, void *environment,
                                 CtlLogAdapter *emit, int logging_on, const char *format, ...);
CTL_INTERNAL CtlStatus ctl_fail(CtlInstance *inst, const char *format, ...);
CTL_INTERNAL CtlStatus ctl_warn(CtlInstance *inst, const char *format, ...);
CTL_INTERNAL CtlStatus ctl_discard(CtlInstance *inst, const char *format, ...);
CTL_INTERNAL void ctl_debug(const CtlInstance *inst, int category, const char *format, ...);
CTL_INTERNAL const char *ctl_mode_name(const CtlInstance *inst, unsigned int mode);
/* CST_OK when the mode is in `allowed`, else an error "Illegal call sequence". */
CTL_INTERNAL CtlStatus ctl_check_mode(CtlInstance *inst, const char *function, unsigned int allowed);

/* ---- operations ---- */
CTL_INTERNAL CtlStatus ctl_set_debug_logging(CtlInstance *inst, const char *function, int logging_on, size_t n,
                                             const char *const categories[]);
CTL_INTERNAL CtlStatus ctl_setup_experiment(CtlInstance *inst, const char *function, double start_time,
                                            int stop_time_defined, double stop_time);
CTL_INTERNAL CtlStatus ctl_enter_initialization(CtlInstance *inst, const char *function);
CTL_INTERNAL CtlStatus ctl_exit_initialization(CtlInstance *inst, const char *function);
CTL_INTERNAL CtlStatus ctl_set_mode(CtlInstance *inst, const char *function, unsigned int mode);
CTL_INTERNAL CtlStatus ctl_reset(CtlInstance *inst, const char *function);

/* Get/Set of `type`; values as double (Real), int (Integer, Enumeration) or int 0/1 (Boolean):
 * the wrappers convert. n_values: the number of values the caller passed (FMI 3.0; FMI 2.0 nvr). */
CTL_INTERNAL CtlStatus ctl_get_real(CtlInstance *inst, const char *function, const unsigned int vr[], size_t nvr,
                                    double value[]);
CTL_INTERNAL CtlStatus ctl_set_real(CtlInstance *inst, const char *function, const unsigned int vr[], size_t nvr,
                                    const double value[]);
CTL_INTERNAL CtlStatus ctl_get_int(CtlInstance *inst, const char *function, CtlType type, const unsigned int vr[],
                                   size_t nvr, int value[]);
CTL_INTERNAL CtlStatus ctl_set_int(CtlInstance *inst, const char *function, CtlType type, const unsigned int vr[],
                                   size_t nvr, const int value[]);
/* Get/Set of a type the FMU has no variables of (type_name e.g. "String"). */
CTL_INTERNAL CtlStatus ctl_no_variables(CtlInstance *inst, const char *function, const char *type_name,
                                        const unsigned int vr[], size_t nvr, const void *value);

/* One communication step: must start at t_k and last Ts. */
CTL_INTERNAL CtlStatus ctl_do_step(CtlInstance *inst, const char *function, double current_point, double step_size);
/* Time of the current sample t_k [s]. */
CTL_INTERNAL double ctl_time(const CtlInstance *inst);

#endif /* CTL_INSTANCE_H */

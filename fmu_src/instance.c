/*
 * Shared FMI machinery (see instance.h).
 *
 * Rules kept throughout:
 *  - a call outside the modes of its function returns an error and logs "Illegal call sequence";
 *  - every error moves the instance to the Error mode (FMI 2.0 2.1.3, FMI 3.0 2.2.4), from which
 *    only getters, the FMU-state functions, Reset and FreeInstance lead on;
 *  - a refused call changes nothing (arguments are checked before anything is stored);
 *  - messages are formatted here and escaped for the logger: '#' always doubled ('#' starts a
 *    variable reference such as #12# in both standards), '%' doubled for FMI 2.0, whose logger
 *    reads the message as a printf format.
 *  - FMI 2.0 logs every non-OK status whatever the categories (the status promises a message);
 *    FMI 3.0 logs only in enabled categories, as its standard requires ("logMessage must only be
 *    called for log categories that were enabled").
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cosim.h"
#include "instance.h"

#define INSTANCE_MAGIC 0x54524932u /* "TRI2" */
#define SNAPSHOT_MAGIC 0x54525332u /* "TRS2" */
#define SNAPSHOT_VERSION 3u /* 3: the actuator states and parameters */

static const char *const category_names[CAT_COUNT] = {
    "logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"
};

/* Serialized byte for byte (valid for the same binary only); no padding: 4 x 4 bytes, then doubles. */
typedef struct {
    unsigned int magic;
    unsigned int version;
    unsigned int size;
    unsigned int reserved;
    InstanceData d;
} Snapshot;

/* ---- logging ------------------------------------------------------------------------------- */

static void emit(const Instance *inst, Status status, int category, const char *format, va_list args)
{
    char text[1024];
    char escaped[2 * sizeof(text)];
    size_t i, j = 0;

    if (inst->emit == NULL || inst->logger == NULL) {
        return;
    }
    vsnprintf(text, sizeof(text), format, args);
    for (i = 0; text[i] != '\0' && j + 2 < sizeof(escaped); i++) {
        if (text[i] == '#' || (text[i] == '%' && inst->fmi_version == 2)) {
            escaped[j++] = text[i];
        }
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    inst->emit(inst, status, category_names[category], escaped);
}

static int category_enabled(const Instance *inst, int category)
{
    return inst->category_on[category] || inst->category_on[CAT_ALL];
}

/* Messages of a status: always in FMI 2.0, only in enabled categories in FMI 3.0. */
static int status_logged(const Instance *inst, int category)
{
    return inst->fmi_version == 2 || category_enabled(inst, category);
}

void inst_log_orphan(int fmi_version, const char *name, GenericFunction logger, void *environment,
                     LogAdapter *emit_fn, int logging_on, const char *format, ...)
{
    Instance tmp;
    va_list args;
    memset(&tmp, 0, sizeof(tmp));
    tmp.fmi_version = fmi_version;
    tmp.name = (char *)(name != NULL ? name : "");
    tmp.logger = logger;
    tmp.environment = environment;
    tmp.emit = emit_fn;
    if (fmi_version != 2 && !logging_on) {
        return;
    }
    va_start(args, format);
    emit(&tmp, STATUS_ERROR, CAT_ERROR, format, args);
    va_end(args);
}

void inst_debug(const Instance *inst, int category, const char *format, ...)
{
    va_list args;
    if (!category_enabled(inst, category)) {
        return;
    }
    va_start(args, format);
    emit(inst, STATUS_OK, category, format, args);
    va_end(args);
}

Status inst_fail(Instance *inst, const char *format, ...)
{
    va_list args;
    if (status_logged(inst, CAT_ERROR)) {
        va_start(args, format);
        emit(inst, STATUS_ERROR, CAT_ERROR, format, args);
        va_end(args);
    }
    inst->d.mode = MODE_ERROR;
    return STATUS_ERROR;
}

Status inst_warn(Instance *inst, const char *format, ...)
{
    va_list args;
    if (status_logged(inst, CAT_WARNING)) {
        va_start(args, format);
        emit(inst, STATUS_WARNING, CAT_WARNING, format, args);
        va_end(args);
    }
    return STATUS_WARNING;
}

Status inst_discard(Instance *inst, const char *format, ...)
{
    va_list args;
    if (status_logged(inst, CAT_DISCARD)) {
        va_start(args, format);
        emit(inst, STATUS_DISCARD, CAT_DISCARD, format, args);
        va_end(args);
    }
    return STATUS_DISCARD;
}

Status worst(Status a, Status b)
{
    return a > b ? a : b;
}

/* ---- instances and checks -------------------------------------------------------------------- */

static void reset_data(Instance *inst)
{
    int i;
    inst->d.mode = MODE_INSTANTIATED;
    inst->d.terminate_requested = 0u;
    inst->d.time = 0.0;
    inst->d.stop_time = HUGE_VAL;
    for (i = 0; i < MODEL_NU; i++) {
        inst->d.input_der[i] = 0.0;
    }
    model_set_start_values(&inst->d.model);
}

Instance *inst_create(int fmi_version, InterfaceType type, const char *name, GenericFunction logger,
                      void *environment, LogAdapter *emit_fn, int logging_on)
{
    const size_t length = strlen(name);
    Instance *inst = (Instance *)calloc(1, sizeof(Instance));
    int k;

    if (inst == NULL) {
        return NULL;
    }
    inst->name = (char *)malloc(length + 1);
    if (inst->name == NULL) {
        free(inst);
        return NULL;
    }
    memcpy(inst->name, name, length + 1);
    inst->magic = INSTANCE_MAGIC;
    inst->fmi_version = fmi_version;
    inst->logger = logger;
    inst->environment = environment;
    inst->emit = emit_fn;
    for (k = 0; k < CAT_COUNT; k++) {
        inst->category_on[k] = logging_on ? 1 : 0;
    }
    inst->d.interface_type = (unsigned int)type;
    inst->d.fmi_version = (unsigned int)fmi_version;
    reset_data(inst);
    return inst;
}

void inst_destroy(Instance *inst)
{
    if (inst == NULL) {
        return;
    }
    inst->magic = 0u; /* a second free of the same pointer is then refused by inst_from */
    free(inst->name);
    free(inst);
}

Instance *inst_from(void *handle)
{
    Instance *inst = (Instance *)handle;
    if (inst == NULL || inst->magic != INSTANCE_MAGIC) {
        return NULL;
    }
    return inst;
}

const char *inst_mode_name(const Instance *inst, unsigned int mode)
{
    switch (mode) {
    case MODE_INSTANTIATED: return "Instantiated";
    case MODE_INITIALIZATION: return "Initialization Mode";
    case MODE_EVENT: return "Event Mode";
    case MODE_CONTINUOUS_TIME: return "Continuous-Time Mode";
    case MODE_STEP: return inst->fmi_version == 2 ? "stepComplete" : "Step Mode";
    case MODE_STEP_FAILED: return "stepFailed";
    case MODE_TERMINATED: return "Terminated";
    case MODE_ERROR: return "Error";
    default: return "an unknown mode";
    }
}

static const char *interface_name(unsigned int type)
{
    return type == INTERFACE_CS ? "Co-Simulation" : "Model Exchange";
}

Status inst_check_mode(Instance *inst, const char *function, unsigned int allowed)
{
    if (inst->d.mode & allowed) {
        return STATUS_OK;
    }
    return inst_fail(inst, "%s: Illegal call sequence: not allowed in %s.", function,
                     inst_mode_name(inst, inst->d.mode));
}

Status inst_check_interface(Instance *inst, const char *function, InterfaceType required)
{
    if (inst->d.interface_type == (unsigned int)required) {
        return STATUS_OK;
    }
    return inst_fail(inst, "%s: a %s function, but this instance was created for %s.", function,
                     interface_name((unsigned int)required), interface_name(inst->d.interface_type));
}

Status inst_fail_singular(Instance *inst, const char *function)
{
    return inst_fail(inst,
                     "%s: |theta| = %.17g rad reached pitch_limit = %.17g rad (t = %.17g s): Euler-angle "
                     "singularity, W (det W = cos(theta)) is singular, so the derivatives are not computed.",
                     function, fabs(inst->d.model.x[VR_THETA]), inst->d.model.pitch_limit, inst->d.time);
}

#define REQUIRE_POINTER(pointer)                                                                \
    if ((pointer) == NULL) {                                                                    \
        return inst_fail(inst, "%s: argument %s must not be NULL.", function, #pointer);        \
    }

#define REQUIRE_COUNT(what, given, expected)                                                    \
    if ((given) != (expected)) {                                                                \
        return inst_fail(inst, "%s: %s = %lu, but this model has %lu.", function, what,          \
                         (unsigned long)(given), (unsigned long)(expected));                     \
    }

/* ---- logging control, life cycle ---------------------------------------------------------------- */

Status op_set_debug_logging(Instance *inst, const char *function, int logging_on, size_t n,
                            const char *const categories[])
{
    size_t i;
    int k;
    Status status = STATUS_OK;

    if (n == 0) {
        for (k = 0; k < CAT_COUNT; k++) {
            inst->category_on[k] = logging_on ? 1 : 0;
        }
        return STATUS_OK;
    }
    REQUIRE_POINTER(categories)
    for (i = 0; i < n; i++) {
        if (categories[i] == NULL) {
            return inst_fail(inst, "%s: categories[%lu] must not be NULL.", function, (unsigned long)i);
        }
    }
    for (i = 0; i < n; i++) {
        int found = 0;
        for (k = 0; k < CAT_COUNT; k++) {
            if (strcmp(categories[i], category_names[k]) == 0) {
                inst->category_on[k] = logging_on ? 1 : 0;
                found = 1;
            }
        }
        if (!found) {
            status = worst(status, inst_warn(inst, "%s: unknown log category \"%s\" ignored.", function,
                                             categories[i]));
        }
    }
    return status;
}

Status op_setup_experiment(Instance *inst, const char *function, double start_time, int stop_time_defined,
                           double stop_time)
{
    if (!isfinite(start_time)) {
        return inst_fail(inst, "%s: startTime = %g is not finite.", function, start_time);
    }
    if (stop_time_defined && !(stop_time >= start_time)) {
        return inst_fail(inst, "%s: stopTime = %g is before startTime = %g.", function, stop_time, start_time);
    }
    inst->d.time = start_time;
    inst->d.stop_time = stop_time_defined ? stop_time : HUGE_VAL;
    return STATUS_OK;
}

Status op_enter_initialization(Instance *inst, const char *function)
{
    inst->d.mode = MODE_INITIALIZATION;
    inst_debug(inst, CAT_EVENTS, "%s: t = %g s.", function, inst->d.time);
    return STATUS_OK;
}

Status op_exit_initialization(Instance *inst, const char *function, unsigned int to_mode)
{
    char why[256];
    /* parameters that are each admissible but not together (they are fixed from here on) */
    if (model_check_combination(&inst->d.model, why, sizeof(why)) != NULL) {
        return inst_fail(inst, "%s: %s.", function, why);
    }
    /* the initial unknowns include the derivatives: they must be computable */
    if (model_is_singular(&inst->d.model)) {
        return inst_fail_singular(inst, function);
    }
    model_init_actuators(&inst->d.model);
    inst->d.mode = to_mode;
    inst_debug(inst, CAT_EVENTS, "%s: now in %s.", function, inst_mode_name(inst, to_mode));
    return STATUS_OK;
}

Status op_set_mode(Instance *inst, const char *function, unsigned int mode)
{
    inst->d.mode = mode;
    inst_debug(inst, CAT_EVENTS, "%s: t = %g s, now in %s.", function, inst->d.time, inst_mode_name(inst, mode));
    return STATUS_OK;
}

Status op_terminate(Instance *inst, const char *function)
{
    return op_set_mode(inst, function, MODE_TERMINATED);
}

Status op_reset(Instance *inst, const char *function)
{
    reset_data(inst);
    inst_debug(inst, CAT_EVENTS, "%s: start values restored.", function);
    return STATUS_OK;
}

/* ---- variables ----------------------------------------------------------------------------------- */

Status op_get_real(Instance *inst, const char *function, const unsigned int vr[], size_t nvr, double value[])
{
    size_t i;
    double dx[MODEL_NX];
    int have_dx = 0;

    if (nvr == 0) {
        return STATUS_OK;
    }
    REQUIRE_POINTER(vr)
    REQUIRE_POINTER(value)
    for (i = 0; i < nvr; i++) {
        if (!model_is_valid_vr(vr[i])) {
            return inst_fail(inst, "%s: unknown value reference %u (vr[%lu]).", function, vr[i], (unsigned long)i);
        }
    }
    for (i = 0; i < nvr; i++) {
        if (model_variable_kind(vr[i]) == VAR_DERIVATIVE) {
            if (!have_dx) {
                if (model_derivatives(&inst->d.model, dx) != MODEL_OK) {
                    return inst_fail_singular(inst, function);
                }
                have_dx = 1;
            }
            value[i] = dx[model_derivative_index(vr[i])];
        } else if (vr[i] == VR_TIME) {
            value[i] = inst->d.time;
        } else {
            model_get_real(&inst->d.model, vr[i], &value[i]);
        }
    }
    return STATUS_OK;
}

/* Modes in which a variable of each kind may be set. */
#define SETTABLE_BEFORE_INIT (MODE_INSTANTIATED | MODE_INITIALIZATION)
#define SETTABLE_INPUT (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP)

Status op_set_real(Instance *inst, const char *function, const unsigned int vr[], size_t nvr, const double value[])
{
    size_t i;
    if (nvr == 0) {
        return STATUS_OK;
    }
    REQUIRE_POINTER(vr)
    REQUIRE_POINTER(value)

    /* check everything first, so that a refused call changes nothing */
    for (i = 0; i < nvr; i++) {
        const unsigned int r = vr[i];
        const char *name = model_variable_name(r);
        unsigned int settable = 0;
        const char *why = "";

        if (!model_is_valid_vr(r)) {
            return inst_fail(inst, "%s: unknown value reference %u (vr[%lu]).", function, r, (unsigned long)i);
        }
        switch (model_variable_kind(r)) {
        case VAR_STATE:
            settable = SETTABLE_BEFORE_INIT;
            why = inst->d.interface_type == INTERFACE_ME
                      ? "the start value of a state can only be set before ExitInitializationMode "
                        "(use SetContinuousStates in Continuous-Time Mode)"
                      : "the start value of a state can only be set before ExitInitializationMode";
            break;
        case VAR_PARAMETER:
            settable = SETTABLE_BEFORE_INIT;
            why = "a fixed parameter can only be set before ExitInitializationMode";
            break;
        case VAR_INPUT:
            settable = SETTABLE_INPUT;
            why = "inputs cannot be set here";
            break;
        case VAR_DERIVATIVE:
        case VAR_OUTPUT:
            return inst_fail(inst, "%s: %s (vr %u) is calculated by the model and cannot be set.", function,
                             name, r);
        case VAR_ACTUATOR_STATE:
            return inst_fail(inst, "%s: %s (vr %u) is calculated at initialization from its command (the "
                             "command clipped to its range) and cannot be set; in Continuous-Time Mode use "
                             "SetContinuousStates.", function, name, r);
        case VAR_INDEPENDENT:
            return inst_fail(inst, "%s: %s (vr %u) is the independent variable: it advances with SetTime "
                             "(Model Exchange) or DoStep (Co-Simulation) and cannot be set.", function, name, r);
        }
        if (!(inst->d.mode & settable)) {
            return inst_fail(inst, "%s: cannot set %s (vr %u) in %s: %s.", function, name, r,
                             inst_mode_name(inst, inst->d.mode), why);
        }
        if (isnan(value[i]) || (!isfinite(value[i]) && !model_accepts_infinity(r))) {
            return inst_fail(inst, "%s: %s (vr %u) = %g refused: not a finite number.", function, name, r, value[i]);
        }
        if (model_check_value(r, value[i]) != MODEL_OK) {
            return inst_fail(inst, "%s: %s (vr %u) = %.17g refused: %s.", function, name, r, value[i],
                             model_variable_constraint(r));
        }
    }
    for (i = 0; i < nvr; i++) {
        model_set_real(&inst->d.model, vr[i], value[i]);
    }
    if (inst->d.mode & SETTABLE_BEFORE_INIT) {
        model_init_actuators(&inst->d.model); /* initial = "calculated": they follow the commands */
    }
    return STATUS_OK;
}

Status op_no_variables(Instance *inst, const char *function, const char *type_name, const unsigned int vr[],
                       size_t nvr, const void *value)
{
    if (nvr == 0) {
        return STATUS_OK;
    }
    REQUIRE_POINTER(vr)
    REQUIRE_POINTER(value)
    return inst_fail(inst, "%s: unknown value reference %u: the model has no %s variables.", function, vr[0],
                     type_name);
}

/* ---- Model Exchange ------------------------------------------------------------------------------ */

Status op_set_time(Instance *inst, const char *function, double time)
{
    if (!isfinite(time)) {
        return inst_fail(inst, "%s: time = %g refused: not a finite number.", function, time);
    }
    inst->d.time = time;
    return STATUS_OK;
}

Status op_set_states(Instance *inst, const char *function, const double x[], size_t nx)
{
    size_t i;
    REQUIRE_COUNT("nx", nx, MODEL_NX)
    REQUIRE_POINTER(x)
    for (i = 0; i < MODEL_NX; i++) {
        if (!isfinite(x[i])) {
            return inst_fail(inst, "%s: x[%lu] (%s) = %g refused: not a finite number.", function, (unsigned long)i,
                             model_variable_name(model_state_vr((int)i)), x[i]);
        }
    }
    model_set_states(&inst->d.model, x);
    return STATUS_OK;
}

Status op_get_states(Instance *inst, const char *function, double x[], size_t nx)
{
    REQUIRE_COUNT("nx", nx, MODEL_NX)
    REQUIRE_POINTER(x)
    model_get_states(&inst->d.model, x);
    return STATUS_OK;
}

Status op_get_derivatives(Instance *inst, const char *function, double derivatives[], size_t nx)
{
    REQUIRE_COUNT("nx", nx, MODEL_NX)
    REQUIRE_POINTER(derivatives)
    if (model_derivatives(&inst->d.model, derivatives) != MODEL_OK) {
        return inst_fail_singular(inst, function);
    }
    return STATUS_OK;
}

Status op_get_nominals(Instance *inst, const char *function, double x_nominal[], size_t nx)
{
    size_t i;
    REQUIRE_COUNT("nx", nx, MODEL_NX)
    REQUIRE_POINTER(x_nominal)
    for (i = 0; i < MODEL_NX; i++) {
        x_nominal[i] = 1.0;
    }
    return STATUS_OK;
}

Status op_get_event_indicators(Instance *inst, const char *function, double z[], size_t nz)
{
    (void)z;
    REQUIRE_COUNT("ni", nz, MODEL_NZ)
    return STATUS_OK;
}

/* ---- FMU state --------------------------------------------------------------------------------- */

static int is_single_mode(unsigned int mode)
{
    return mode != 0u && (mode & (mode - 1u)) == 0u && (mode & MODES_ANY) == mode;
}

/* Modes a snapshot of each interface can hold. */
static unsigned int modes_of(unsigned int interface_type)
{
    return interface_type == INTERFACE_ME
               ? (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED
                  | MODE_ERROR)
               : (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_STEP | MODE_STEP_FAILED
                  | MODE_TERMINATED | MODE_ERROR);
}

static Snapshot *as_snapshot(void *state)
{
    Snapshot *s = (Snapshot *)state;
    if (s == NULL || s->magic != SNAPSHOT_MAGIC || s->version != SNAPSHOT_VERSION
        || s->size != (unsigned int)sizeof(Snapshot)) {
        return NULL;
    }
    return s;
}

/* The snapshot must come from an instance of the same FMI version and interface. */
static Status check_owner(Instance *inst, const char *function, const InstanceData *d)
{
    if (d->interface_type != inst->d.interface_type || d->fmi_version != inst->d.fmi_version) {
        return inst_fail(inst, "%s: the FMU state belongs to an FMI %u %s instance, this is an FMI %d %s instance.",
                         function, d->fmi_version, interface_name(d->interface_type), inst->fmi_version,
                         interface_name(inst->d.interface_type));
    }
    return STATUS_OK;
}

static Snapshot *new_or_reused(Instance *inst, const char *function, void **state, Status *status)
{
    Snapshot *s;
    *status = STATUS_OK;
    if (*state != NULL) {
        s = as_snapshot(*state);
        if (s == NULL) {
            *status = inst_fail(inst, "%s: *FMUstate is neither NULL nor a state of this FMU.", function);
        }
        return s;
    }
    s = (Snapshot *)calloc(1, sizeof(Snapshot));
    if (s == NULL) {
        *status = inst_fail(inst, "%s: out of memory.", function);
    }
    return s;
}

Status op_get_fmu_state(Instance *inst, const char *function, void **state)
{
    Snapshot *s;
    Status status;
    REQUIRE_POINTER(state)
    s = new_or_reused(inst, function, state, &status);
    if (s == NULL) {
        return status;
    }
    s->magic = SNAPSHOT_MAGIC;
    s->version = SNAPSHOT_VERSION;
    s->size = (unsigned int)sizeof(Snapshot);
    s->reserved = 0u;
    s->d = inst->d;
    *state = s;
    return STATUS_OK;
}

Status op_set_fmu_state(Instance *inst, const char *function, void *state)
{
    const Snapshot *s;
    REQUIRE_POINTER(state)
    s = as_snapshot(state);
    if (s == NULL) {
        return inst_fail(inst, "%s: FMUstate is not a state of this FMU.", function);
    }
    if (check_owner(inst, function, &s->d) != STATUS_OK) {
        return STATUS_ERROR;
    }
    inst->d = s->d;
    return STATUS_OK;
}

Status op_free_fmu_state(Instance *inst, const char *function, void **state)
{
    Snapshot *s;
    REQUIRE_POINTER(state)
    if (*state == NULL) {
        return STATUS_OK;
    }
    s = as_snapshot(*state);
    if (s == NULL) {
        return inst_fail(inst, "%s: *FMUstate is not a state of this FMU.", function);
    }
    s->magic = 0u;
    free(s);
    *state = NULL;
    return STATUS_OK;
}

Status op_serialized_size(Instance *inst, const char *function, void *state, size_t *size)
{
    REQUIRE_POINTER(state)
    REQUIRE_POINTER(size)
    if (as_snapshot(state) == NULL) {
        return inst_fail(inst, "%s: FMUstate is not a state of this FMU.", function);
    }
    *size = sizeof(Snapshot);
    return STATUS_OK;
}

Status op_serialize(Instance *inst, const char *function, void *state, unsigned char bytes[], size_t size)
{
    const Snapshot *s;
    REQUIRE_POINTER(state)
    REQUIRE_POINTER(bytes)
    s = as_snapshot(state);
    if (s == NULL) {
        return inst_fail(inst, "%s: FMUstate is not a state of this FMU.", function);
    }
    REQUIRE_COUNT("size", size, sizeof(Snapshot))
    memcpy(bytes, s, sizeof(Snapshot));
    return STATUS_OK;
}

static int finite_all(const double *v, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

Status op_deserialize(Instance *inst, const char *function, const unsigned char bytes[], size_t size, void **state)
{
    Snapshot incoming;
    Snapshot *s;
    Status status;
    REQUIRE_POINTER(bytes)
    REQUIRE_POINTER(state)
    REQUIRE_COUNT("size", size, sizeof(Snapshot))
    memcpy(&incoming, bytes, sizeof(Snapshot));
    if (incoming.magic != SNAPSHOT_MAGIC || incoming.version != SNAPSHOT_VERSION
        || incoming.size != (unsigned int)sizeof(Snapshot)) {
        return inst_fail(inst, "%s: the bytes are not a serialized state of this FMU.", function);
    }
    if (check_owner(inst, function, &incoming.d) != STATUS_OK) {
        return STATUS_ERROR;
    }
    if (!is_single_mode(incoming.d.mode) || !(incoming.d.mode & modes_of(incoming.d.interface_type))
        || incoming.d.terminate_requested > 1u || !isfinite(incoming.d.time) || isnan(incoming.d.stop_time)
        || !finite_all(incoming.d.input_der, MODEL_NU) || !model_is_consistent(&incoming.d.model)) {
        return inst_fail(inst, "%s: the serialized state is corrupt (mode, time or a variable out of range).",
                         function);
    }
    s = new_or_reused(inst, function, state, &status);
    if (s == NULL) {
        return status;
    }
    *s = incoming;
    *state = s;
    return STATUS_OK;
}

/* ---- partial derivatives ----------------------------------------------------------------------- */

/* Checks shared by the directional and the adjoint derivative; *with_der: a der(...) is asked for. */
static Status check_jacobian_args(Instance *inst, const char *function, const unsigned int unknowns[],
                                  size_t n_unknowns, const unsigned int knowns[], size_t n_knowns,
                                  const double seed[], const double sensitivity[], size_t n_seed, int *with_der)
{
    size_t i;
    const int initial = inst->d.mode == MODE_INITIALIZATION;
    *with_der = 0;
    if (n_unknowns == 0 && n_knowns == 0) {
        return STATUS_OK;
    }
    if (n_unknowns > 0) {
        REQUIRE_POINTER(unknowns)
    }
    if (n_knowns > 0) {
        REQUIRE_POINTER(knowns)
    }
    if (n_seed > 0) {
        REQUIRE_POINTER(seed)
    }
    if ((n_seed == n_knowns ? n_unknowns : n_knowns) > 0) {
        REQUIRE_POINTER(sensitivity)
    }
    for (i = 0; i < n_unknowns; i++) {
        if (!model_is_unknown(unknowns[i])
            || (model_variable_kind(unknowns[i]) == VAR_ACTUATOR_STATE && !initial)) {
            return inst_fail(inst, "%s: unknowns[%lu] = %u (%s) is not an output or a state derivative%s.", function,
                             (unsigned long)i, unknowns[i], model_variable_name(unknowns[i]),
                             model_is_unknown(unknowns[i]) ? " (an actuator state is an unknown in Initialization "
                                                             "Mode only)" : "");
        }
        if (model_variable_kind(unknowns[i]) == VAR_DERIVATIVE) {
            *with_der = 1;
        }
    }
    for (i = 0; i < n_knowns; i++) {
        if (!model_is_known(knowns[i])) {
            return inst_fail(inst, "%s: knowns[%lu] = %u (%s) is not a state, an input or a parameter.", function,
                             (unsigned long)i, knowns[i], model_variable_name(knowns[i]));
        }
        if (initial && model_variable_kind(knowns[i]) == VAR_ACTUATOR_STATE) {
            return inst_fail(inst, "%s: knowns[%lu] = %u (%s) is calculated in Initialization Mode (from its "
                             "command), not a known.", function, (unsigned long)i, knowns[i],
                             model_variable_name(knowns[i]));
        }
    }
    for (i = 0; i < n_seed; i++) {
        if (!isfinite(seed[i])) {
            return inst_fail(inst, "%s: seed[%lu] = %g refused: not a finite number.", function, (unsigned long)i,
                             seed[i]);
        }
    }
    if (*with_der && model_is_singular(&inst->d.model)) {
        return inst_fail_singular(inst, function);
    }
    return STATUS_OK;
}

Status op_directional(Instance *inst, const char *function, const unsigned int unknowns[], size_t n_unknowns,
                      const unsigned int knowns[], size_t n_knowns, const double seed[], double sensitivity[])
{
    double dv[VR_COUNT], dy[VR_COUNT];
    size_t i;
    int with_der;
    if (check_jacobian_args(inst, function, unknowns, n_unknowns, knowns, n_knowns, seed, sensitivity, n_knowns,
                            &with_der) != STATUS_OK) {
        return STATUS_ERROR;
    }
    memset(dv, 0, sizeof(dv));
    memset(dy, 0, sizeof(dy));
    for (i = 0; i < n_knowns; i++) {
        dv[knowns[i]] += seed[i];
    }
    if (inst->d.mode == MODE_INITIALIZATION) {
        model_initial_seed(&inst->d.model, dv); /* the actuator states follow their commands */
    }
    model_directional(&inst->d.model, dv, dy, with_der);
    for (i = 0; i < n_unknowns; i++) {
        sensitivity[i] = dy[unknowns[i]];
    }
    return STATUS_OK;
}

Status op_adjoint(Instance *inst, const char *function, const unsigned int unknowns[], size_t n_unknowns,
                  const unsigned int knowns[], size_t n_knowns, const double seed[], double sensitivity[])
{
    double dv[VR_COUNT], dy[VR_COUNT];
    size_t i, j;
    int with_der;
    if (check_jacobian_args(inst, function, unknowns, n_unknowns, knowns, n_knowns, seed, sensitivity, n_unknowns,
                            &with_der) != STATUS_OK) {
        return STATUS_ERROR;
    }
    /* one Jacobian column per known: J[:, j] = J e_j, then seed^T J[:, j] */
    for (j = 0; j < n_knowns; j++) {
        double sum = 0.0;
        memset(dv, 0, sizeof(dv));
        memset(dy, 0, sizeof(dy));
        dv[knowns[j]] = 1.0;
        if (inst->d.mode == MODE_INITIALIZATION) {
            model_initial_seed(&inst->d.model, dv);
        }
        model_directional(&inst->d.model, dv, dy, with_der);
        for (i = 0; i < n_unknowns; i++) {
            sum += seed[i] * dy[unknowns[i]];
        }
        sensitivity[j] = sum;
    }
    return STATUS_OK;
}

/* ---- Co-Simulation ------------------------------------------------------------------------------- */

Status op_set_input_derivatives(Instance *inst, const char *function, const unsigned int vr[], size_t nvr,
                                const int order[], const double value[])
{
    size_t i;
    if (nvr == 0) {
        return STATUS_OK;
    }
    REQUIRE_POINTER(vr)
    REQUIRE_POINTER(order)
    REQUIRE_POINTER(value)
    for (i = 0; i < nvr; i++) {
        if (!model_is_valid_vr(vr[i]) || model_variable_kind(vr[i]) != VAR_INPUT) {
            return inst_fail(inst, "%s: vr[%lu] = %u (%s) is not an input.", function, (unsigned long)i, vr[i],
                             model_variable_name(vr[i]));
        }
        if (order[i] != 1) {
            return inst_fail(inst, "%s: order[%lu] = %d for %s: only first derivatives (order 1) are used "
                             "(first-order interpolation of the inputs).", function, (unsigned long)i, order[i],
                             model_variable_name(vr[i]));
        }
        if (!isfinite(value[i])) {
            return inst_fail(inst, "%s: the derivative of %s (vr %u) = %g refused: not a finite number.", function,
                             model_variable_name(vr[i]), vr[i], value[i]);
        }
    }
    for (i = 0; i < nvr; i++) {
        inst->d.input_der[vr[i] - VR_F1] = value[i];
    }
    return STATUS_OK;
}

Status op_do_step(Instance *inst, const char *function, double current_point, double step_size,
                  int commit_early_end, int *ended_early, double *t_end)
{
    const double t = inst->d.time;
    TriRotorModel next;
    double reached = 0.0;
    CosimResult result;

    *ended_early = 0;
    *t_end = t;
    if (!isfinite(current_point) || !isfinite(step_size) || !(step_size > 0.0)) {
        return inst_fail(inst, "%s: currentCommunicationPoint = %g, communicationStepSize = %g: both must be finite "
                         "and the step > 0.", function, current_point, step_size);
    }
    if (fabs(current_point - t) > 1e-9 * (fabs(t) > 1.0 ? fabs(t) : 1.0)) {
        return inst_fail(inst, "%s: currentCommunicationPoint = %.17g s, but the FMU is at t = %.17g s.", function,
                         current_point, t);
    }
    if (inst->d.terminate_requested) {
        return inst_fail(inst, "%s: the previous step ended at the pitch limit (t = %.17g s) and the FMU asked to "
                         "terminate; restore an earlier FMU state or reset.", function, t);
    }
    if (current_point + step_size > inst->d.stop_time * (1.0 + 1e-12) + 1e-12) {
        return inst_fail(inst, "%s: the step to t = %.17g s goes past stopTime = %.17g s.", function,
                         current_point + step_size, inst->d.stop_time);
    }
    if (cosim_substeps(step_size, inst->d.model.cs_max_step) == 0ul) {
        return inst_fail(inst, "%s: communicationStepSize = %g s would need more than %.0f substeps of cs_max_step = "
                         "%g s.", function, step_size, COSIM_MAX_SUBSTEPS, inst->d.model.cs_max_step);
    }
    result = cosim_integrate(&inst->d.model, inst->d.input_der, step_size, &next, &reached);
    if (result == COSIM_NON_FINITE) {
        return inst_fail(inst, "%s: the state became non-finite after t = %.17g s (diverging inputs?).", function,
                         current_point + reached);
    }
    if (result == COSIM_PITCH_LIMIT) {
        *ended_early = 1;
        *t_end = current_point + reached;
        if (commit_early_end) {
            inst->d.model = next;
            inst->d.time = *t_end;
            inst->d.terminate_requested = 1u;
        }
        return STATUS_OK;
    }
    inst->d.model = next;
    inst->d.time = current_point + step_size; /* one addition, as both standards recommend */
    *t_end = inst->d.time;
    return STATUS_OK;
}

/*
 * The FMI layer shared by every model and both FMI versions (see instance.h).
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
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instance.h"

#define SNAPSHOT_MAGIC 0x464d5331u /* "FMS1" */
#define SNAPSHOT_VERSION 4u /* 4: one layer for every model */

static const char *const category_names[CAT_COUNT] = {
    "logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"
};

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
    inst->d.mode = MODE_INSTANTIATED;
    inst->d.terminate_requested = 0u;
    inst->d.time = 0.0;
    inst->d.start_time = 0.0;
    inst->d.stop_time = HUGE_VAL;
    model_reset(&inst->d.model);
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
#if MODEL_RESOURCES
    model_free_resources(&inst->d.model);
#endif
    inst->magic = 0u; /* a second free of the same pointer is then refused by inst_from */
    free(inst->name);
    free(inst);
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

Status inst_mode_refused(Instance *inst, const char *function)
{
    return inst_fail(inst, "%s: Illegal call sequence: not allowed in %s.", function,
                     inst_mode_name(inst, inst->d.mode));
}

Status inst_interface_refused(Instance *inst, const char *function, InterfaceType required)
{
    return inst_fail(inst, "%s: a %s function, but this instance was created for %s.", function,
                     interface_name((unsigned int)required), interface_name(inst->d.interface_type));
}

const Variable *inst_variable(const Instance *inst, unsigned int vr)
{
    const Variable *v = model_variable(vr);
    if (v != NULL && v->kind == VAR_INDEPENDENT && inst->fmi_version == 2 && !MODEL_FMI2_TIME) {
        return NULL; /* FMI 2.0 needs no independent variable; this model declares none there */
    }
    return v;
}

Status inst_not_provided(Instance *inst, const char *function, const char *flag)
{
    return inst_fail(inst, "%s: not provided by this FMU (%s = false).", function, flag);
}

Status inst_check_step(Instance *inst, const char *function, double current_point, double step_size)
{
    const double t = inst->d.time;
    if (!isfinite(current_point) || !isfinite(step_size) || !(step_size > 0.0)) {
        return inst_fail(inst, "%s: currentCommunicationPoint = %g, communicationStepSize = %g: both must be finite "
                         "and the step > 0.", function, current_point, step_size);
    }
    if (fabs(current_point - t) > 1e-9 * (fabs(t) > 1.0 ? fabs(t) : 1.0)) {
        return inst_fail(inst, "%s: currentCommunicationPoint = %.17g s, but the FMU is at t = %.17g s.", function,
                         current_point, t);
    }
    if (current_point + step_size > inst->d.stop_time * (1.0 + 1e-12) + 1e-12) {
        return inst_fail(inst, "%s: the step to t = %.17g s goes past stopTime = %.17g s.", function,
                         current_point + step_size, inst->d.stop_time);
    }
    return STATUS_OK;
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
    inst->d.start_time = start_time;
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
    if (model_exit_initialization(inst, function) != STATUS_OK) {
        return STATUS_ERROR;
    }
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

Status op_reset(Instance *inst, const char *function)
{
    reset_data(inst);
    inst_debug(inst, CAT_EVENTS, "%s: start values restored.", function);
    return STATUS_OK;
}

/* ---- variables ----------------------------------------------------------------------------------- */

static const char *const type_articles[] = {"a Real", "a Integer", "an Enumeration", "a Boolean"};

static double value_in(const void *values, ValueFormat format, size_t i)
{
    switch (format) {
    case FORMAT_INT: return (double)((const int *)values)[i];
    case FORMAT_INT64: return (double)((const int64_t *)values)[i];
    case FORMAT_BOOL: return ((const unsigned char *)values)[i] != 0 ? 1.0 : 0.0;
    default: return ((const double *)values)[i];
    }
}

static void value_out(void *values, ValueFormat format, size_t i, double v)
{
    switch (format) {
    case FORMAT_INT: ((int *)values)[i] = (int)v; break;
    case FORMAT_INT64: ((int64_t *)values)[i] = (int64_t)v; break;
    case FORMAT_BOOL: ((unsigned char *)values)[i] = (unsigned char)(v != 0.0); break;
    default: ((double *)values)[i] = v; break;
    }
}

static int type_accepts(const Instance *inst, VarType asked, VarType type)
{
    return type == asked || (inst->fmi_version == 2 && asked == TYPE_INTEGER && type == TYPE_ENUMERATION);
}

/* 1 when the model has a variable of the type asked for (an error message's case only). */
static int has_type(const Instance *inst, VarType type)
{
    unsigned int r;
    for (r = 0; r < VR_COUNT; r++) {
        const Variable *v = inst_variable(inst, r);
        if (v != NULL && type_accepts(inst, type, v->type)) {
            return 1;
        }
    }
    return 0;
}

/* Pointers, the type and every value reference of a Get or Set. The scan over all variables is
 * made only when a reference is refused (it was a third of a Model Exchange step's time). */
static Status check_access(Instance *inst, const char *function, VarType type, const char *type_name,
                           const unsigned int vr[], size_t nvr, const void *value)
{
    size_t i;
    REQUIRE_POINTER(vr)
    REQUIRE_POINTER(value)
    for (i = 0; i < nvr; i++) {
        const Variable *v = inst_variable(inst, vr[i]);
        if (v != NULL && type_accepts(inst, type, v->type)) {
            continue;
        }
        if (!has_type(inst, type)) {
            return op_no_variables(inst, function, type_name, vr, nvr, value);
        }
        if (v == NULL) {
            return inst_fail(inst, "%s: unknown value reference %u (vr[%lu]).", function, vr[i], (unsigned long)i);
        }
        return inst_fail(inst, "%s: %s (vr %u) is %s variable, not %s.", function, v->name, vr[i],
                         type_articles[v->type], type_name);
    }
    return STATUS_OK;
}

Status op_get(Instance *inst, const char *function, VarType type, const char *type_name, const unsigned int vr[],
              size_t nvr, void *value, ValueFormat format)
{
    size_t i;
    if (nvr == 0) {
        return STATUS_OK;
    }
    if (check_access(inst, function, type, type_name, vr, nvr, value) != STATUS_OK) {
        return STATUS_ERROR;
    }
    if (format == FORMAT_DOUBLE && model_get(inst, function, vr, nvr, (double *)value) != STATUS_OK) {
        return STATUS_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        double v = 0.0;
        if (inst_variable(inst, vr[i])->kind == VAR_INDEPENDENT) {
            value_out(value, format, i, inst->d.time);
        } else if (format != FORMAT_DOUBLE) {
            if (model_get(inst, function, &vr[i], 1, &v) != STATUS_OK) {
                return STATUS_ERROR;
            }
            value_out(value, format, i, v);
        }
    }
    return STATUS_OK;
}

/* Modes in which an input may be set. */
#define SETTABLE_INPUT (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP)

/* STATUS_OK when variable vr may be set now. */
static Status check_settable(Instance *inst, const char *function, unsigned int r, const Variable *v)
{
    unsigned int settable = MODES_BEFORE_INIT;
    const char *why = "a fixed parameter can only be set before ExitInitializationMode";
    switch (v->kind) {
    case VAR_STATE:
        why = inst->d.interface_type == INTERFACE_ME
                  ? "the start value of a state can only be set before ExitInitializationMode "
                    "(use SetContinuousStates in Continuous-Time Mode)"
                  : "the start value of a state can only be set before ExitInitializationMode";
        break;
    case VAR_PARAMETER:
        break;
    case VAR_INPUT:
        settable = SETTABLE_INPUT;
        why = "inputs cannot be set here";
        break;
    case VAR_DERIVATIVE:
        return inst_fail(inst, "%s: %s (vr %u) is calculated by the model and cannot be set.", function, v->name, r);
    case VAR_OUTPUT:
        return inst_fail(inst, "%s: %s (vr %u) is an output, calculated by the model: it cannot be set.", function,
                         v->name, r);
    case VAR_CALCULATED_STATE:
        return inst_fail(inst, "%s: %s (vr %u) is calculated at initialization from its command (the command "
                         "clipped to its range) and cannot be set; in Continuous-Time Mode use "
                         "SetContinuousStates.", function, v->name, r);
    case VAR_INDEPENDENT:
        return inst_fail(inst, "%s: %s (vr %u) is the independent variable: it advances with %s and cannot be set.",
                         function, v->name, r, MODEL_ME ? "SetTime (Model Exchange) or DoStep (Co-Simulation)"
                                                        : "DoStep");
    }
    if (!(inst->d.mode & settable)) {
        return inst_fail(inst, "%s: cannot set %s (vr %u) in %s: %s.", function, v->name, r,
                         inst_mode_name(inst, inst->d.mode), why);
    }
    return STATUS_OK;
}

Status op_set(Instance *inst, const char *function, VarType type, const char *type_name, const unsigned int vr[],
              size_t nvr, const void *value, ValueFormat format)
{
    size_t i;
    if (nvr == 0) {
        return STATUS_OK;
    }
    if (check_access(inst, function, type, type_name, vr, nvr, value) != STATUS_OK) {
        return STATUS_ERROR;
    }
    /* check everything first, so that a refused call changes nothing */
    for (i = 0; i < nvr; i++) {
        const unsigned int r = vr[i];
        const Variable *v = inst_variable(inst, r);
        const double x = value_in(value, format, i);
        const char *why;
        if (check_settable(inst, function, r, v) != STATUS_OK) {
            return STATUS_ERROR;
        }
        if (isnan(x) || (!isfinite(x) && !v->accepts_infinity)) {
            return inst_fail(inst, "%s: %s (vr %u) = %g refused: not a finite number.", function, v->name, r, x);
        }
        why = v->type == TYPE_BOOLEAN && x != 0.0 && x != 1.0 ? "a Boolean is 0 or 1"
                                                               : model_check(&inst->d.model, r, x);
        if (why != NULL) {
            return inst_fail(inst, "%s: %s (vr %u) = %.17g refused: %s.", function, v->name, r, x, why);
        }
    }
    for (i = 0; i < nvr; i++) {
        model_set(inst, vr[i], value_in(value, format, i));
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

#if MODEL_ME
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
                             model_variable(model_state_vr((int)i))->name, x[i]);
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
    return model_get_derivatives(inst, function, derivatives);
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

#else
/* Never reached: without Model Exchange no instance passes the wrappers' interface check. */
#define ME_STUB(call, ...)                                                                      \
    Status call                                                                                 \
    {                                                                                           \
        __VA_ARGS__;                                                                            \
        return inst_check_interface(inst, function, INTERFACE_ME);                              \
    }
ME_STUB(op_set_time(Instance *inst, const char *function, double time), (void)time)
ME_STUB(op_set_states(Instance *inst, const char *function, const double x[], size_t nx), (void)x, (void)nx)
ME_STUB(op_get_states(Instance *inst, const char *function, double x[], size_t nx), (void)x, (void)nx)
ME_STUB(op_get_derivatives(Instance *inst, const char *function, double dx[], size_t nx), (void)dx, (void)nx)
ME_STUB(op_get_nominals(Instance *inst, const char *function, double x[], size_t nx), (void)x, (void)nx)
ME_STUB(op_get_event_indicators(Instance *inst, const char *function, double z[], size_t nz), (void)z, (void)nz)
#endif

#if MODEL_FMU_STATE
/* Serialized byte for byte (valid for the same binary only): 4 x 4 bytes, then the instance data. */
typedef struct {
    unsigned int magic;
    unsigned int version;
    unsigned int size;
    unsigned int reserved;
    InstanceData d;
} Snapshot;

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
        || incoming.d.terminate_requested > 1u || !isfinite(incoming.d.time) || !isfinite(incoming.d.start_time)
        || isnan(incoming.d.stop_time) || !model_is_consistent(&incoming.d.model)) {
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

#else
/* canGetAndSetFMUstate / canSerializeFMUstate are false (FMI 3.0 spells them ...FMUState). */
#define STATE_STUB(call, flag, ...)                                                             \
    Status call                                                                                 \
    {                                                                                           \
        __VA_ARGS__;                                                                            \
        return inst_not_provided(inst, function, inst->fmi_version == 2 ? flag "FMUstate" : flag "FMUState"); \
    }
STATE_STUB(op_get_fmu_state(Instance *inst, const char *function, void **state), "canGetAndSet", (void)state)
STATE_STUB(op_set_fmu_state(Instance *inst, const char *function, void *state), "canGetAndSet", (void)state)
STATE_STUB(op_free_fmu_state(Instance *inst, const char *function, void **state), "canGetAndSet", (void)state)
STATE_STUB(op_serialized_size(Instance *inst, const char *function, void *state, size_t *size), "canSerialize",
           (void)state, (void)size)
STATE_STUB(op_serialize(Instance *inst, const char *function, void *state, unsigned char bytes[], size_t size),
           "canSerialize", (void)state, (void)bytes, (void)size)
STATE_STUB(op_deserialize(Instance *inst, const char *function, const unsigned char bytes[], size_t size,
                          void **state), "canSerialize", (void)bytes, (void)size, (void)state)
#endif

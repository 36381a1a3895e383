/*
 * FMI 2.0 Model Exchange wrapper around the tri-rotor attitude model (model.h).
 *
 * Everything FMI lives here: the instance, the call-sequence state machine, argument checks,
 * logging and FMU-state snapshots. The physics stays in model.c, so an FMI 3.0 or
 * Co-Simulation wrapper can be added next to this file without touching it.
 *
 * Rules kept throughout:
 *  - every function checks its instance and the mode it is called in (a bit mask per function);
 *    a call outside its modes returns fmi2Error and logs "Illegal call sequence";
 *  - every fmi2Error moves the instance to the Error mode (FMI 2.0, section 2.1.3), from which
 *    only getters, fmi2SetFMUstate, fmi2Reset and fmi2FreeInstance lead on;
 *  - messages are formatted here and handed to the logger pre-formatted ('%' doubled, because
 *    the FMI logger treats the message as a format string); errors are always logged.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#include "config.h"
#include "model.h"

/* ------------------------------------------------------------------------------------------ */
/* Modes of an instance (one bit each) and the modes every function may be called in.         */
/* ------------------------------------------------------------------------------------------ */

enum {
    MODE_INSTANTIATED = 1 << 0,
    MODE_INITIALIZATION = 1 << 1,
    MODE_EVENT = 1 << 2,
    MODE_CONTINUOUS_TIME = 1 << 3,
    MODE_TERMINATED = 1 << 4,
    MODE_ERROR = 1 << 5
};

#define MODES_ANY (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME \
                   | MODE_TERMINATED | MODE_ERROR)
#define MODES_READ (MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED \
                    | MODE_ERROR)

#define ALLOWED_SetDebugLogging MODES_ANY
#define ALLOWED_SetupExperiment MODE_INSTANTIATED
#define ALLOWED_EnterInitializationMode MODE_INSTANTIATED
#define ALLOWED_ExitInitializationMode MODE_INITIALIZATION
#define ALLOWED_Terminate (MODE_EVENT | MODE_CONTINUOUS_TIME)
#define ALLOWED_Reset MODES_ANY
#define ALLOWED_GetReal MODES_READ
#define ALLOWED_GetInteger MODES_READ
#define ALLOWED_GetBoolean MODES_READ
#define ALLOWED_GetString MODES_READ
#define ALLOWED_SetReal (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME)
#define ALLOWED_SetInteger (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT)
#define ALLOWED_SetBoolean ALLOWED_SetInteger
#define ALLOWED_SetString ALLOWED_SetInteger
#define ALLOWED_GetFMUstate MODES_ANY
#define ALLOWED_SetFMUstate MODES_ANY
#define ALLOWED_FreeFMUstate MODES_ANY
#define ALLOWED_SerializedFMUstateSize MODES_ANY
#define ALLOWED_SerializeFMUstate MODES_ANY
#define ALLOWED_DeSerializeFMUstate MODES_ANY
#define ALLOWED_GetDirectionalDerivative MODES_READ
#define ALLOWED_EnterEventMode (MODE_EVENT | MODE_CONTINUOUS_TIME)
#define ALLOWED_NewDiscreteStates MODE_EVENT
#define ALLOWED_EnterContinuousTimeMode MODE_EVENT
#define ALLOWED_CompletedIntegratorStep MODE_CONTINUOUS_TIME
#define ALLOWED_SetTime (MODE_EVENT | MODE_CONTINUOUS_TIME)
#define ALLOWED_SetContinuousStates MODE_CONTINUOUS_TIME
#define ALLOWED_GetDerivatives (MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED | MODE_ERROR)
#define ALLOWED_GetEventIndicators MODES_READ
#define ALLOWED_GetContinuousStates MODES_READ
#define ALLOWED_GetNominalsOfContinuousStates (MODE_INSTANTIATED | MODE_EVENT | MODE_CONTINUOUS_TIME \
                                               | MODE_TERMINATED | MODE_ERROR)

/* Modes in which a variable of each kind may be set with fmi2SetReal. */
#define SETTABLE_BEFORE_INIT (MODE_INSTANTIATED | MODE_INITIALIZATION)
#define SETTABLE_INPUT (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME)

/* ------------------------------------------------------------------------------------------ */
/* Log categories, in the order of <LogCategories> in modelDescription.xml.                   */
/* ------------------------------------------------------------------------------------------ */

enum {
    CAT_EVENTS,
    CAT_WARNING,
    CAT_DISCARD,
    CAT_ERROR,
    CAT_FATAL,
    CAT_ALL,
    CAT_COUNT
};

static const char *const category_names[CAT_COUNT] = {
    "logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"
};

/* ------------------------------------------------------------------------------------------ */
/* Instance and FMU-state snapshot                                                            */
/* ------------------------------------------------------------------------------------------ */

#define INSTANCE_MAGIC 0x54524931u /* "TRI1" */
#define SNAPSHOT_MAGIC 0x54525331u /* "TRS1" */
#define SNAPSHOT_VERSION 1u

typedef struct {
    unsigned int magic;
    char *name;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment environment;
    int category_on[CAT_COUNT];
    unsigned int mode;
    double time;
    TriRotorModel model;
} Instance;

/* No padding: 4 x 4 bytes, then doubles only. Serialized byte for byte (same binary only). */
typedef struct {
    unsigned int magic;
    unsigned int version;
    unsigned int mode;
    unsigned int reserved;
    double time;
    TriRotorModel model;
} Snapshot;

static const char *mode_name(unsigned int mode)
{
    switch (mode) {
    case MODE_INSTANTIATED: return "Instantiated";
    case MODE_INITIALIZATION: return "Initialization Mode";
    case MODE_EVENT: return "Event Mode";
    case MODE_CONTINUOUS_TIME: return "Continuous-Time Mode";
    case MODE_TERMINATED: return "Terminated";
    case MODE_ERROR: return "Error";
    default: return "an unknown mode";
    }
}

/* ------------------------------------------------------------------------------------------ */
/* Logging                                                                                    */
/* ------------------------------------------------------------------------------------------ */

/* Format, double every '%' (loggers treat the message as a format) and every '#' (FMI 2.0 section
 * 2.1.5: '#' starts a variable reference such as #r12#), and hand the text to the logger. */
static void emit(fmi2CallbackLogger logger, fmi2ComponentEnvironment environment, const char *name,
                 fmi2Status status, int category, const char *format, va_list args)
{
    char text[1024];
    char escaped[2 * sizeof(text)];
    size_t i, j = 0;

    if (logger == NULL) {
        return;
    }
    vsnprintf(text, sizeof(text), format, args);
    for (i = 0; text[i] != '\0' && j + 2 < sizeof(escaped); i++) {
        if (text[i] == '%' || text[i] == '#') {
            escaped[j++] = text[i];
        }
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    logger(environment, name, status, category_names[category], escaped);
}

/* Log from outside an instance (fmi2Instantiate failures): always, as an error. */
static void log_instantiate_error(const fmi2CallbackFunctions *functions, const char *name,
                                  const char *format, ...)
{
    va_list args;
    va_start(args, format);
    emit(functions->logger, functions->componentEnvironment, name != NULL ? name : "",
         fmi2Error, CAT_ERROR, format, args);
    va_end(args);
}

static int category_enabled(const Instance *inst, int category)
{
    return inst->category_on[category] || inst->category_on[CAT_ALL];
}

/* Debug log in a category, shown only when that category (or logAll) is on. */
static void log_debug(const Instance *inst, fmi2Status status, int category, const char *format, ...)
{
    va_list args;
    if (!category_enabled(inst, category)) {
        return;
    }
    va_start(args, format);
    emit(inst->logger, inst->environment, inst->name, status, category, format, args);
    va_end(args);
}

/* Log a warning (always: fmi2Warning promises a log message) and return fmi2Warning. */
static fmi2Status warn(const Instance *inst, const char *format, ...)
{
    va_list args;
    va_start(args, format);
    emit(inst->logger, inst->environment, inst->name, fmi2Warning, CAT_WARNING, format, args);
    va_end(args);
    return fmi2Warning;
}

/* Log an error (always), put the instance into Error mode and return fmi2Error. */
static fmi2Status fail(Instance *inst, const char *format, ...)
{
    va_list args;
    va_start(args, format);
    emit(inst->logger, inst->environment, inst->name, fmi2Error, CAT_ERROR, format, args);
    va_end(args);
    inst->mode = MODE_ERROR;
    return fmi2Error;
}

/* ------------------------------------------------------------------------------------------ */
/* Entry checks                                                                               */
/* ------------------------------------------------------------------------------------------ */

static Instance *as_instance(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    if (inst == NULL || inst->magic != INSTANCE_MAGIC) {
        return NULL;
    }
    return inst;
}

/* Every instance function starts with this: a NULL or foreign component cannot even be logged
 * to, so it just returns fmi2Error; a call outside the allowed modes is an illegal sequence. */
#define ENTER(function, allowed)                                                               \
    Instance *inst = as_instance(c);                                                           \
    if (inst == NULL) {                                                                        \
        return fmi2Error;                                                                      \
    }                                                                                          \
    if (!(inst->mode & (allowed))) {                                                           \
        return fail(inst, "fmi2" #function ": Illegal call sequence: not allowed in %s.",     \
                    mode_name(inst->mode));                                                    \
    }

#define REQUIRE_POINTER(function, pointer)                                                     \
    if ((pointer) == NULL) {                                                                   \
        return fail(inst, "fmi2" #function ": argument %s must not be NULL.", #pointer);       \
    }

#define REQUIRE_COUNT(function, what, given, expected)                                         \
    if ((given) != (expected)) {                                                               \
        return fail(inst, "fmi2" #function ": %s = %lu, but this model has %lu.", what,        \
                    (unsigned long)(given), (unsigned long)(expected));                         \
    }

static fmi2Status fail_singular(Instance *inst, const char *function)
{
    return fail(inst,
                "%s: |theta| = %.17g rad reached pitch_limit = %.17g rad (t = %.17g s): Euler-angle "
                "singularity, W (det W = cos(theta)) is singular, so the derivatives are not computed.",
                function, fabs(inst->model.x[VR_THETA]), inst->model.pitch_limit, inst->time);
}

/* ------------------------------------------------------------------------------------------ */
/* Inquiry and logging control                                                                */
/* ------------------------------------------------------------------------------------------ */

const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    size_t i;
    int k;
    fmi2Status status = fmi2OK;
    ENTER(SetDebugLogging, ALLOWED_SetDebugLogging)

    if (nCategories == 0) {
        for (k = 0; k < CAT_COUNT; k++) {
            inst->category_on[k] = loggingOn ? 1 : 0;
        }
        return fmi2OK;
    }
    REQUIRE_POINTER(SetDebugLogging, categories)
    for (i = 0; i < nCategories; i++) {
        if (categories[i] == NULL) {
            return fail(inst, "fmi2SetDebugLogging: categories[%lu] must not be NULL.", (unsigned long)i);
        }
    }
    for (i = 0; i < nCategories; i++) {
        int found = 0;
        for (k = 0; k < CAT_COUNT; k++) {
            if (strcmp(categories[i], category_names[k]) == 0) {
                inst->category_on[k] = loggingOn ? 1 : 0;
                found = 1;
            }
        }
        if (!found) {
            status = warn(inst, "fmi2SetDebugLogging: unknown log category \"%s\" ignored.",
                          categories[i]);
        }
    }
    return status;
}

/* ------------------------------------------------------------------------------------------ */
/* Creation, destruction, initialization                                                      */
/* ------------------------------------------------------------------------------------------ */

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Instance *inst;
    size_t length;
    int k;

    (void)fmuResourceLocation; /* no resources */
    (void)visible;             /* no user interface */

    if (functions == NULL) {
        return NULL; /* nowhere to report to */
    }
    if (instanceName == NULL || instanceName[0] == '\0') {
        log_instantiate_error(functions, instanceName,
                              "fmi2Instantiate: instanceName must be a non-empty string.");
        return NULL;
    }
    if (fmuType != fmi2ModelExchange) {
        log_instantiate_error(functions, instanceName,
                              "fmi2Instantiate: fmuType %d is not supported: %s is Model Exchange only.",
                              (int)fmuType, MODEL_IDENTIFIER_STRING);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        log_instantiate_error(functions, instanceName,
                              "fmi2Instantiate: wrong GUID \"%.200s\", expected \"%s\" (modelDescription.xml "
                              "and binary do not belong together).",
                              fmuGUID != NULL ? fmuGUID : "(NULL)", MODEL_GUID);
        return NULL;
    }

    inst = (Instance *)calloc(1, sizeof(Instance));
    length = strlen(instanceName);
    if (inst != NULL) {
        inst->name = (char *)malloc(length + 1);
    }
    if (inst == NULL || inst->name == NULL) {
        free(inst);
        log_instantiate_error(functions, instanceName, "fmi2Instantiate: out of memory.");
        return NULL;
    }
    memcpy(inst->name, instanceName, length + 1);
    inst->magic = INSTANCE_MAGIC;
    inst->logger = functions->logger;
    inst->environment = functions->componentEnvironment;
    for (k = 0; k < CAT_COUNT; k++) {
        inst->category_on[k] = loggingOn ? 1 : 0;
    }
    inst->mode = MODE_INSTANTIATED;
    inst->time = 0.0;
    model_set_start_values(&inst->model);
    log_debug(inst, fmi2OK, CAT_EVENTS, "fmi2Instantiate: instance created.");
    return inst;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *inst = as_instance(c);
    if (inst == NULL) {
        return;
    }
    inst->magic = 0u; /* a second free of the same pointer is then refused by as_instance */
    free(inst->name);
    free(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    ENTER(SetupExperiment, ALLOWED_SetupExperiment)
    (void)toleranceDefined;
    (void)tolerance;
    if (!isfinite(startTime)) {
        return fail(inst, "fmi2SetupExperiment: startTime = %g is not finite.", startTime);
    }
    if (stopTimeDefined && !(stopTime >= startTime)) {
        return fail(inst, "fmi2SetupExperiment: stopTime = %g is before startTime = %g.", stopTime, startTime);
    }
    inst->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ENTER(EnterInitializationMode, ALLOWED_EnterInitializationMode)
    inst->mode = MODE_INITIALIZATION;
    log_debug(inst, fmi2OK, CAT_EVENTS, "fmi2EnterInitializationMode: t = %g s.", inst->time);
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    ENTER(ExitInitializationMode, ALLOWED_ExitInitializationMode)
    /* the initial unknowns include the derivatives: they must be computable */
    if (model_is_singular(&inst->model)) {
        return fail_singular(inst, "fmi2ExitInitializationMode");
    }
    inst->mode = MODE_EVENT;
    log_debug(inst, fmi2OK, CAT_EVENTS, "fmi2ExitInitializationMode: now in Event Mode.");
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    ENTER(Terminate, ALLOWED_Terminate)
    inst->mode = MODE_TERMINATED;
    log_debug(inst, fmi2OK, CAT_EVENTS, "fmi2Terminate: t = %g s.", inst->time);
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    ENTER(Reset, ALLOWED_Reset)
    model_set_start_values(&inst->model);
    inst->time = 0.0;
    inst->mode = MODE_INSTANTIATED;
    log_debug(inst, fmi2OK, CAT_EVENTS, "fmi2Reset: start values restored.");
    return fmi2OK;
}

/* ------------------------------------------------------------------------------------------ */
/* Getting and setting variables                                                              */
/* ------------------------------------------------------------------------------------------ */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    size_t i;
    double dx[MODEL_NX];
    int have_dx = 0;
    ENTER(GetReal, ALLOWED_GetReal)
    if (nvr == 0) {
        return fmi2OK;
    }
    REQUIRE_POINTER(GetReal, vr)
    REQUIRE_POINTER(GetReal, value)
    for (i = 0; i < nvr; i++) {
        if (!model_is_valid_vr(vr[i])) {
            return fail(inst, "fmi2GetReal: unknown value reference %u (vr[%lu]).", vr[i], (unsigned long)i);
        }
        if (model_variable_kind(vr[i]) == VAR_DERIVATIVE) {
            if (!have_dx) {
                if (model_derivatives(&inst->model, dx) != MODEL_OK) {
                    return fail_singular(inst, "fmi2GetReal");
                }
                have_dx = 1;
            }
            value[i] = dx[vr[i] - VR_DER_PHI];
        } else {
            model_get_real(&inst->model, vr[i], &value[i]);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    size_t i;
    ENTER(SetReal, ALLOWED_SetReal)
    if (nvr == 0) {
        return fmi2OK;
    }
    REQUIRE_POINTER(SetReal, vr)
    REQUIRE_POINTER(SetReal, value)

    /* check everything first, so that a refused call changes nothing */
    for (i = 0; i < nvr; i++) {
        const unsigned int r = vr[i];
        const char *name = model_variable_name(r);
        unsigned int settable = 0;
        const char *why = "";

        if (!model_is_valid_vr(r)) {
            return fail(inst, "fmi2SetReal: unknown value reference %u (vr[%lu]).", r, (unsigned long)i);
        }
        switch (model_variable_kind(r)) {
        case VAR_STATE:
            settable = SETTABLE_BEFORE_INIT;
            why = "the start value of a state can only be set before fmi2ExitInitializationMode "
                  "(use fmi2SetContinuousStates in Continuous-Time Mode)";
            break;
        case VAR_PARAMETER:
            settable = SETTABLE_BEFORE_INIT;
            why = "a fixed parameter can only be set before fmi2ExitInitializationMode";
            break;
        case VAR_INPUT:
            settable = SETTABLE_INPUT;
            break;
        case VAR_DERIVATIVE:
        case VAR_OUTPUT:
            return fail(inst, "fmi2SetReal: %s (vr %u) is calculated by the model and cannot be set.", name, r);
        }
        if (!(inst->mode & settable)) {
            return fail(inst, "fmi2SetReal: cannot set %s (vr %u) in %s: %s.", name, r, mode_name(inst->mode), why);
        }
        if (!isfinite(value[i])) {
            return fail(inst, "fmi2SetReal: %s (vr %u) = %g refused: not a finite number.", name, r, value[i]);
        }
        if (model_check_value(r, value[i]) != MODEL_OK) {
            return fail(inst, "fmi2SetReal: %s (vr %u) = %.17g refused: %s.", name, r, value[i],
                        model_variable_constraint(r));
        }
    }
    for (i = 0; i < nvr; i++) {
        model_set_real(&inst->model, vr[i], value[i]);
    }
    return fmi2OK;
}

/* The model has no Integer, Boolean or String variables: any reference is unknown. */
#define NO_VARIABLES_OF_TYPE(function, type)                                                   \
    if (nvr == 0) {                                                                            \
        return fmi2OK;                                                                         \
    }                                                                                          \
    REQUIRE_POINTER(function, vr)                                                              \
    REQUIRE_POINTER(function, value)                                                           \
    return fail(inst, "fmi2" #function ": unknown value reference %u: the model has no " type  \
                " variables.", vr[0]);

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    ENTER(GetInteger, ALLOWED_GetInteger)
    NO_VARIABLES_OF_TYPE(GetInteger, "Integer")
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    ENTER(GetBoolean, ALLOWED_GetBoolean)
    NO_VARIABLES_OF_TYPE(GetBoolean, "Boolean")
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    ENTER(GetString, ALLOWED_GetString)
    NO_VARIABLES_OF_TYPE(GetString, "String")
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    ENTER(SetInteger, ALLOWED_SetInteger)
    NO_VARIABLES_OF_TYPE(SetInteger, "Integer")
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    ENTER(SetBoolean, ALLOWED_SetBoolean)
    NO_VARIABLES_OF_TYPE(SetBoolean, "Boolean")
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    ENTER(SetString, ALLOWED_SetString)
    NO_VARIABLES_OF_TYPE(SetString, "String")
}

/* ------------------------------------------------------------------------------------------ */
/* FMU state: snapshots of mode, time and model data                                          */
/* ------------------------------------------------------------------------------------------ */

static int is_single_mode(unsigned int mode)
{
    return mode != 0u && (mode & (mode - 1u)) == 0u && (mode & (unsigned int)MODES_ANY) == mode;
}

/* A snapshot pointer handed back to us: NULL or ours. Anything else is refused. */
static Snapshot *as_snapshot(fmi2FMUstate state)
{
    Snapshot *s = (Snapshot *)state;
    if (s == NULL || s->magic != SNAPSHOT_MAGIC || s->version != SNAPSHOT_VERSION) {
        return NULL;
    }
    return s;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    Snapshot *s;
    ENTER(GetFMUstate, ALLOWED_GetFMUstate)
    REQUIRE_POINTER(GetFMUstate, FMUstate)
    if (*FMUstate != NULL) {
        s = as_snapshot(*FMUstate);
        if (s == NULL) {
            return fail(inst, "fmi2GetFMUstate: *FMUstate is neither NULL nor a state of this FMU.");
        }
    } else {
        s = (Snapshot *)calloc(1, sizeof(Snapshot));
        if (s == NULL) {
            return fail(inst, "fmi2GetFMUstate: out of memory.");
        }
    }
    s->magic = SNAPSHOT_MAGIC;
    s->version = SNAPSHOT_VERSION;
    s->mode = inst->mode;
    s->reserved = 0u;
    s->time = inst->time;
    s->model = inst->model;
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    const Snapshot *s;
    ENTER(SetFMUstate, ALLOWED_SetFMUstate)
    REQUIRE_POINTER(SetFMUstate, FMUstate)
    s = as_snapshot(FMUstate);
    if (s == NULL) {
        return fail(inst, "fmi2SetFMUstate: FMUstate is not a state of this FMU.");
    }
    inst->mode = s->mode;
    inst->time = s->time;
    inst->model = s->model;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    Snapshot *s;
    ENTER(FreeFMUstate, ALLOWED_FreeFMUstate)
    REQUIRE_POINTER(FreeFMUstate, FMUstate)
    if (*FMUstate == NULL) {
        return fmi2OK;
    }
    s = as_snapshot(*FMUstate);
    if (s == NULL) {
        return fail(inst, "fmi2FreeFMUstate: *FMUstate is not a state of this FMU.");
    }
    s->magic = 0u;
    free(s);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    ENTER(SerializedFMUstateSize, ALLOWED_SerializedFMUstateSize)
    REQUIRE_POINTER(SerializedFMUstateSize, FMUstate)
    REQUIRE_POINTER(SerializedFMUstateSize, size)
    if (as_snapshot(FMUstate) == NULL) {
        return fail(inst, "fmi2SerializedFMUstateSize: FMUstate is not a state of this FMU.");
    }
    *size = sizeof(Snapshot);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    const Snapshot *s;
    ENTER(SerializeFMUstate, ALLOWED_SerializeFMUstate)
    REQUIRE_POINTER(SerializeFMUstate, FMUstate)
    REQUIRE_POINTER(SerializeFMUstate, serializedState)
    s = as_snapshot(FMUstate);
    if (s == NULL) {
        return fail(inst, "fmi2SerializeFMUstate: FMUstate is not a state of this FMU.");
    }
    REQUIRE_COUNT(SerializeFMUstate, "size", size, sizeof(Snapshot))
    memcpy(serializedState, s, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    Snapshot incoming;
    Snapshot *s;
    ENTER(DeSerializeFMUstate, ALLOWED_DeSerializeFMUstate)
    REQUIRE_POINTER(DeSerializeFMUstate, serializedState)
    REQUIRE_POINTER(DeSerializeFMUstate, FMUstate)
    REQUIRE_COUNT(DeSerializeFMUstate, "size", size, sizeof(Snapshot))
    memcpy(&incoming, serializedState, sizeof(Snapshot));
    if (incoming.magic != SNAPSHOT_MAGIC || incoming.version != SNAPSHOT_VERSION) {
        return fail(inst, "fmi2DeSerializeFMUstate: the bytes are not a serialized state of this FMU.");
    }
    if (!is_single_mode(incoming.mode) || !isfinite(incoming.time) || !model_is_consistent(&incoming.model)) {
        return fail(inst, "fmi2DeSerializeFMUstate: the serialized state is corrupt (mode, time or "
                          "a variable out of range).");
    }
    if (*FMUstate != NULL) {
        s = as_snapshot(*FMUstate);
        if (s == NULL) {
            return fail(inst, "fmi2DeSerializeFMUstate: *FMUstate is neither NULL nor a state of this FMU.");
        }
    } else {
        s = (Snapshot *)calloc(1, sizeof(Snapshot));
        if (s == NULL) {
            return fail(inst, "fmi2DeSerializeFMUstate: out of memory.");
        }
    }
    *s = incoming;
    *FMUstate = s;
    return fmi2OK;
}

/* ------------------------------------------------------------------------------------------ */
/* Partial derivatives: not provided                                                          */
/* ------------------------------------------------------------------------------------------ */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    ENTER(GetDirectionalDerivative, ALLOWED_GetDirectionalDerivative)
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return fail(inst, "fmi2GetDirectionalDerivative: not supported (providesDirectionalDerivative=\"false\").");
}

/* ------------------------------------------------------------------------------------------ */
/* Model Exchange                                                                             */
/* ------------------------------------------------------------------------------------------ */

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    ENTER(EnterEventMode, ALLOWED_EnterEventMode)
    inst->mode = MODE_EVENT;
    log_debug(inst, fmi2OK, CAT_EVENTS, "fmi2EnterEventMode: t = %g s.", inst->time);
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo)
{
    ENTER(NewDiscreteStates, ALLOWED_NewDiscreteStates)
    REQUIRE_POINTER(NewDiscreteStates, eventInfo)
    /* no discrete states, no time events, no state events */
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    ENTER(EnterContinuousTimeMode, ALLOWED_EnterContinuousTimeMode)
    inst->mode = MODE_CONTINUOUS_TIME;
    log_debug(inst, fmi2OK, CAT_EVENTS, "fmi2EnterContinuousTimeMode: t = %g s.", inst->time);
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    ENTER(CompletedIntegratorStep, ALLOWED_CompletedIntegratorStep)
    (void)noSetFMUStatePriorToCurrentPoint;
    REQUIRE_POINTER(CompletedIntegratorStep, enterEventMode)
    REQUIRE_POINTER(CompletedIntegratorStep, terminateSimulation)
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    ENTER(SetTime, ALLOWED_SetTime)
    if (!isfinite(time)) {
        return fail(inst, "fmi2SetTime: time = %g refused: not a finite number.", time);
    }
    inst->time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    size_t i;
    ENTER(SetContinuousStates, ALLOWED_SetContinuousStates)
    REQUIRE_COUNT(SetContinuousStates, "nx", nx, MODEL_NX)
    REQUIRE_POINTER(SetContinuousStates, x)
    for (i = 0; i < MODEL_NX; i++) {
        if (!isfinite(x[i])) {
            return fail(inst, "fmi2SetContinuousStates: x[%lu] (%s) = %g refused: not a finite number.",
                        (unsigned long)i, model_variable_name((unsigned int)i), x[i]);
        }
    }
    model_set_states(&inst->model, x);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    ENTER(GetDerivatives, ALLOWED_GetDerivatives)
    REQUIRE_COUNT(GetDerivatives, "nx", nx, MODEL_NX)
    REQUIRE_POINTER(GetDerivatives, derivatives)
    if (model_derivatives(&inst->model, derivatives) != MODEL_OK) {
        return fail_singular(inst, "fmi2GetDerivatives");
    }
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    ENTER(GetEventIndicators, ALLOWED_GetEventIndicators)
    (void)eventIndicators;
    REQUIRE_COUNT(GetEventIndicators, "ni", ni, MODEL_NZ)
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    ENTER(GetContinuousStates, ALLOWED_GetContinuousStates)
    REQUIRE_COUNT(GetContinuousStates, "nx", nx, MODEL_NX)
    REQUIRE_POINTER(GetContinuousStates, x)
    model_get_states(&inst->model, x);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    size_t i;
    ENTER(GetNominalsOfContinuousStates, ALLOWED_GetNominalsOfContinuousStates)
    REQUIRE_COUNT(GetNominalsOfContinuousStates, "nx", nx, MODEL_NX)
    REQUIRE_POINTER(GetNominalsOfContinuousStates, x_nominal)
    for (i = 0; i < MODEL_NX; i++) {
        x_nominal[i] = 1.0;
    }
    return fmi2OK;
}

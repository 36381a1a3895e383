/*
 * FMI 3.0 Co-Simulation wrapper of the SmcTdeController FMU (the SMC+TDE law of
 * controller/c/smc_tde.c as a sampled controller; see ctl_instance.h for the sample semantics).
 *
 * Only what is FMI 3.0 lives here: the exported functions, the modes each may be called in,
 * argument translation (nValues checked against the scalars; Int32, Int64 and bool arrays to the
 * core's int) and the fmi3LogMessageCallback adapter. The machinery is ctl_instance.c, shared with
 * ctl_fmi2.c. No Model Exchange, no Scheduled Execution (their instantiate functions return NULL;
 * their other functions are exported, as importers load every function of fmi3Functions.h, and
 * return fmi3Error), no Event Mode (hasEventMode = false: eventModeUsed = true is refused), no clocks.
 */
#include <limits.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#include "ctl_config.h"
#include "ctl_instance.h"

#define READ_MODES (CMODE_INITIALIZATION | CMODE_STEP | CMODE_TERMINATED | CMODE_ERROR)
#define WRITE_MODES (CMODE_INSTANTIATED | CMODE_INITIALIZATION | CMODE_STEP)

#define ENTER(function, allowed)                                                               \
    CtlInstance *inst = ctl_from(instance);                                                    \
    if (inst == NULL) {                                                                        \
        return fmi3Error; /* NULL or foreign: nothing to log to */                             \
    }                                                                                          \
    if (ctl_check_mode(inst, "fmi3" #function, (allowed)) != CST_OK) {                         \
        return fmi3Error;                                                                      \
    }

#define RETURN(status) return (fmi3Status)(status)

/* Every variable is a scalar: nValues must equal nValueReferences. */
#define REQUIRE_SCALARS(function, given, expected)                                             \
    if ((given) != (expected)) {                                                               \
        RETURN(ctl_fail(inst, "fmi3" #function ": nValues = %lu, but %lu scalar variables were given.", \
                        (unsigned long)(given), (unsigned long)(expected)));                    \
    }

#define REQUIRE_NOT_NULL(function, pointer)                                                    \
    if ((pointer) == NULL) {                                                                   \
        RETURN(ctl_fail(inst, "fmi3" #function ": argument %s must not be NULL.", #pointer));   \
    }

static void emit_fmi3(const CtlInstance *inst, CtlStatus status, const char *category, const char *message)
{
    const fmi3LogMessageCallback logger = (fmi3LogMessageCallback)inst->logger;
    logger((fmi3InstanceEnvironment)inst->environment, (fmi3Status)status, category, message);
}

const char *fmi3GetVersion(void)
{
    return fmi3Version;
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    ENTER(SetDebugLogging, CMODES_ANY)
    RETURN(ctl_set_debug_logging(inst, "fmi3SetDebugLogging", loggingOn, nCategories, categories));
}

/* ---- creation and destruction ------------------------------------------------------------------ */

#define ORPHAN_ERROR(...) \
    ctl_log_orphan(3, instanceName, (CtlGenericFunction)logMessage, instanceEnvironment, emit_fmi3, loggingOn, \
                   __VA_ARGS__)

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    ORPHAN_ERROR("fmi3InstantiateModelExchange: %s provides Co-Simulation only (a sampled controller has no "
                 "continuous states).", CTL_MODEL_IDENTIFIER);
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    CtlInstance *inst;
    (void)resourcePath; /* no resources */
    (void)visible;
    (void)earlyReturnAllowed; /* a step is one sample: never returns early */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate; /* providesIntermediateUpdate = false: never called */
    if (logMessage == NULL) {
        return NULL;
    }
    if (instanceName == NULL || instanceName[0] == '\0') {
        ORPHAN_ERROR("fmi3InstantiateCoSimulation: instanceName must be a non-empty string.");
        return NULL;
    }
    if (instantiationToken == NULL || strcmp(instantiationToken, CTL_GUID) != 0) {
        ORPHAN_ERROR("fmi3InstantiateCoSimulation: wrong instantiationToken \"%.200s\", expected \"%s\" "
                     "(modelDescription.xml and binary do not belong together).",
                     instantiationToken != NULL ? instantiationToken : "(NULL)", CTL_GUID);
        return NULL;
    }
    if (eventModeUsed) {
        ORPHAN_ERROR("fmi3InstantiateCoSimulation: eventModeUsed = fmi3True refused: the controller has no events "
                     "(hasEventMode = false).");
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        ORPHAN_ERROR("fmi3InstantiateCoSimulation: nRequiredIntermediateVariables = %lu, but the FMU provides no "
                     "intermediate update (providesIntermediateUpdate = false).",
                     (unsigned long)nRequiredIntermediateVariables);
        return NULL;
    }
    inst = ctl_create(3, instanceName, (CtlGenericFunction)logMessage, instanceEnvironment, emit_fmi3, loggingOn);
    if (inst == NULL) {
        ORPHAN_ERROR("fmi3InstantiateCoSimulation: out of memory.");
        return NULL;
    }
    ctl_debug(inst, CCAT_EVENTS, "fmi3InstantiateCoSimulation: Co-Simulation instance created.");
    return inst;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    ORPHAN_ERROR("fmi3InstantiateScheduledExecution: %s provides Co-Simulation only.", CTL_MODEL_IDENTIFIER);
    return NULL;
}
#undef ORPHAN_ERROR

void fmi3FreeInstance(fmi3Instance instance)
{
    ctl_destroy(ctl_from(instance));
}

/* ---- initialization, termination, reset ---------------------------------------------------------- */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    ENTER(EnterInitializationMode, CMODE_INSTANTIATED)
    (void)toleranceDefined; /* no integrator */
    (void)tolerance;
    if (ctl_setup_experiment(inst, "fmi3EnterInitializationMode", startTime, stopTimeDefined, stopTime) != CST_OK) {
        return fmi3Error;
    }
    RETURN(ctl_enter_initialization(inst, "fmi3EnterInitializationMode"));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    ENTER(ExitInitializationMode, CMODE_INITIALIZATION)
    RETURN(ctl_exit_initialization(inst, "fmi3ExitInitializationMode")); /* to Step Mode */
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    ENTER(EnterEventMode, CMODES_ANY)
    RETURN(ctl_fail(inst, "fmi3EnterEventMode: not provided (hasEventMode = false)."));
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    ENTER(Terminate, CMODE_STEP)
    RETURN(ctl_set_mode(inst, "fmi3Terminate", CMODE_TERMINATED));
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    ENTER(Reset, CMODES_ANY)
    RETURN(ctl_reset(inst, "fmi3Reset"));
}

/* ---- variables: Float64, Int32, Int64 (the Enumeration), Boolean ---------------------------------- */

/* FMI 3.0 requires an independent variable; the core (shared with FMI 2.0) has none, so `time`
 * lives here, after the core's value references (ctl_config.h must not give 50 to another one). */
#define VR_TIME 50u
typedef char vr_time_is_after_the_core[(VR_TIME >= CVR_COUNT) ? 1 : -1];

static int has_time(const fmi3ValueReference vr[], size_t n)
{
    size_t i;
    for (i = 0; vr != NULL && i < n; i++) {
        if (vr[i] == VR_TIME) {
            return 1;
        }
    }
    return 0;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues)
{
    size_t i;
    ENTER(GetFloat64, READ_MODES)
    REQUIRE_SCALARS(GetFloat64, nValues, nValueReferences)
    if (!has_time(valueReferences, nValueReferences)) {
        RETURN(ctl_get_real(inst, "fmi3GetFloat64", valueReferences, nValueReferences, values));
    }
    REQUIRE_NOT_NULL(GetFloat64, values)
    for (i = 0; i < nValueReferences; i++) { /* getters change nothing: one at a time is the same */
        if (valueReferences[i] == VR_TIME) {
            values[i] = ctl_time(inst);
        } else if (ctl_get_real(inst, "fmi3GetFloat64", &valueReferences[i], 1, &values[i]) != CST_OK) {
            return fmi3Error;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues)
{
    ENTER(SetFloat64, WRITE_MODES)
    REQUIRE_SCALARS(SetFloat64, nValues, nValueReferences)
    if (has_time(valueReferences, nValueReferences)) {
        RETURN(ctl_fail(inst, "fmi3SetFloat64: time (vr %u) is the independent variable: it advances with "
                        "fmi3DoStep and cannot be set.", VR_TIME));
    }
    RETURN(ctl_set_real(inst, "fmi3SetFloat64", valueReferences, nValueReferences, values));
}

/* The core's int values for n scalars: `local` when it is large enough, else allocated (NULL: out of
 * memory, logged). Released with release_ints. */
#define N_LOCAL 64
static int *ints_for(CtlInstance *inst, const char *function, size_t n, int local[N_LOCAL])
{
    int *p;
    if (n <= N_LOCAL) {
        return local;
    }
    p = (int *)malloc(n * sizeof(int));
    if (p == NULL) {
        ctl_fail(inst, "%s: out of memory for %lu values.", function, (unsigned long)n);
    }
    return p;
}

static void release_ints(int *p, const int local[N_LOCAL])
{
    if (p != local) {
        free(p);
    }
}

/* FMI 3.0 gets and sets an Enumeration with the Int64 functions only (the core's Integer access
 * accepts it, as FMI 2.0 does). */
static CtlStatus refuse_enumeration(CtlInstance *inst, const char *function, const fmi3ValueReference vr[], size_t n)
{
    size_t i;
    for (i = 0; vr != NULL && i < n; i++) {
        if (vr[i] == CVR_SWITCHING) {
            return ctl_fail(inst, "%s: switching (vr %u) is an Enumeration variable, not Int32: use fmi3GetInt64 "
                            "and fmi3SetInt64.", function, vr[i]);
        }
    }
    return CST_OK;
}

/* The core's Get of `type` into an int buffer; *buf is NULL when the call failed. */
static CtlStatus get_ints(CtlInstance *inst, const char *function, CtlType type, const fmi3ValueReference vr[],
                          size_t n, int local[N_LOCAL], int **buf)
{
    CtlStatus st;
    *buf = NULL;
    if (n == 0) {
        return CST_OK;
    }
    *buf = ints_for(inst, function, n, local);
    if (*buf == NULL) {
        return CST_ERROR;
    }
    st = ctl_get_int(inst, function, type, vr, n, *buf);
    if (st != CST_OK) {
        release_ints(*buf, local);
        *buf = NULL;
    }
    return st;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int32 values[], size_t nValues)
{
    int local[N_LOCAL], *buf;
    size_t i;
    ENTER(GetInt32, READ_MODES)
    REQUIRE_SCALARS(GetInt32, nValues, nValueReferences)
    if (refuse_enumeration(inst, "fmi3GetInt32", valueReferences, nValueReferences) != CST_OK) {
        return fmi3Error;
    }
    if (nValueReferences > 0 && values == NULL) {
        RETURN(ctl_fail(inst, "fmi3GetInt32: argument values must not be NULL."));
    }
    if (get_ints(inst, "fmi3GetInt32", CTYPE_INTEGER, valueReferences, nValueReferences, local, &buf) != CST_OK) {
        return fmi3Error;
    }
    for (i = 0; i < nValueReferences; i++) {
        values[i] = (fmi3Int32)buf[i];
    }
    release_ints(buf, local);
    return fmi3OK;
}

fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int64 values[], size_t nValues)
{
    int local[N_LOCAL], *buf;
    size_t i;
    ENTER(GetInt64, READ_MODES)
    REQUIRE_SCALARS(GetInt64, nValues, nValueReferences)
    if (nValueReferences > 0 && values == NULL) {
        RETURN(ctl_fail(inst, "fmi3GetInt64: argument values must not be NULL."));
    }
    if (get_ints(inst, "fmi3GetInt64", CTYPE_ENUMERATION, valueReferences, nValueReferences, local, &buf) != CST_OK) {
        return fmi3Error;
    }
    for (i = 0; i < nValueReferences; i++) {
        values[i] = (fmi3Int64)buf[i];
    }
    release_ints(buf, local);
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Boolean values[], size_t nValues)
{
    int local[N_LOCAL], *buf;
    size_t i;
    ENTER(GetBoolean, READ_MODES)
    REQUIRE_SCALARS(GetBoolean, nValues, nValueReferences)
    if (nValueReferences > 0 && values == NULL) {
        RETURN(ctl_fail(inst, "fmi3GetBoolean: argument values must not be NULL."));
    }
    if (get_ints(inst, "fmi3GetBoolean", CTYPE_BOOLEAN, valueReferences, nValueReferences, local, &buf) != CST_OK) {
        return fmi3Error;
    }
    for (i = 0; i < nValueReferences; i++) {
        values[i] = buf[i] != 0 ? fmi3True : fmi3False;
    }
    release_ints(buf, local);
    return fmi3OK;
}

/* The core's Set of `type` from the converted values in buf (released here). */
static fmi3Status set_ints(CtlInstance *inst, const char *function, CtlType type, const fmi3ValueReference vr[],
                           size_t n, int *buf, const int local[N_LOCAL])
{
    const CtlStatus st = ctl_set_int(inst, function, type, vr, n, buf);
    release_ints(buf, local);
    RETURN(st);
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Int32 values[], size_t nValues)
{
    int local[N_LOCAL], *buf;
    size_t i;
    ENTER(SetInt32, WRITE_MODES)
    REQUIRE_SCALARS(SetInt32, nValues, nValueReferences)
    if (nValueReferences == 0) {
        return fmi3OK;
    }
    REQUIRE_NOT_NULL(SetInt32, values)
    if (refuse_enumeration(inst, "fmi3SetInt32", valueReferences, nValueReferences) != CST_OK) {
        return fmi3Error;
    }
    buf = ints_for(inst, "fmi3SetInt32", nValueReferences, local);
    if (buf == NULL) {
        return fmi3Error;
    }
    for (i = 0; i < nValueReferences; i++) {
        buf[i] = (int)values[i];
    }
    return set_ints(inst, "fmi3SetInt32", CTYPE_INTEGER, valueReferences, nValueReferences, buf, local);
}

fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Int64 values[], size_t nValues)
{
    int local[N_LOCAL], *buf;
    size_t i;
    ENTER(SetInt64, WRITE_MODES)
    REQUIRE_SCALARS(SetInt64, nValues, nValueReferences)
    if (nValueReferences == 0) {
        return fmi3OK;
    }
    REQUIRE_NOT_NULL(SetInt64, values)
    for (i = 0; i < nValueReferences; i++) { /* before anything is stored: a refused call changes nothing */
        if (values[i] < INT_MIN || values[i] > INT_MAX) {
            RETURN(ctl_fail(inst, "fmi3SetInt64: values[%lu] = %lld refused: the Enumeration switching takes 1 "
                            "(sign), 2 (sat) or 3 (tanh).", (unsigned long)i, (long long)values[i]));
        }
    }
    buf = ints_for(inst, "fmi3SetInt64", nValueReferences, local);
    if (buf == NULL) {
        return fmi3Error;
    }
    for (i = 0; i < nValueReferences; i++) {
        buf[i] = (int)values[i];
    }
    return set_ints(inst, "fmi3SetInt64", CTYPE_ENUMERATION, valueReferences, nValueReferences, buf, local);
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Boolean values[], size_t nValues)
{
    int local[N_LOCAL], *buf;
    size_t i;
    ENTER(SetBoolean, WRITE_MODES)
    REQUIRE_SCALARS(SetBoolean, nValues, nValueReferences)
    if (nValueReferences == 0) {
        return fmi3OK;
    }
    REQUIRE_NOT_NULL(SetBoolean, values)
    buf = ints_for(inst, "fmi3SetBoolean", nValueReferences, local);
    if (buf == NULL) {
        return fmi3Error;
    }
    for (i = 0; i < nValueReferences; i++) {
        buf[i] = values[i] ? 1 : 0;
    }
    return set_ints(inst, "fmi3SetBoolean", CTYPE_BOOLEAN, valueReferences, nValueReferences, buf, local);
}

/* Getters and setters of the types the controller has no variables of. */
#define NO_VARIABLES(direction, Type, CType, modes, const_)                                   \
    fmi3Status fmi3##direction##Type(fmi3Instance instance, const fmi3ValueReference valueReferences[], \
                                     size_t nValueReferences, const_ CType values[], size_t nValues) \
    {                                                                                          \
        ENTER(direction##Type, modes)                                                          \
        (void)nValues;                                                                         \
        RETURN(ctl_no_variables(inst, "fmi3" #direction #Type, #Type, valueReferences, nValueReferences, values)); \
    }

#define NOTHING
NO_VARIABLES(Get, Float32, fmi3Float32, READ_MODES, NOTHING)
NO_VARIABLES(Get, Int8, fmi3Int8, READ_MODES, NOTHING)
NO_VARIABLES(Get, UInt8, fmi3UInt8, READ_MODES, NOTHING)
NO_VARIABLES(Get, Int16, fmi3Int16, READ_MODES, NOTHING)
NO_VARIABLES(Get, UInt16, fmi3UInt16, READ_MODES, NOTHING)
NO_VARIABLES(Get, UInt32, fmi3UInt32, READ_MODES, NOTHING)
NO_VARIABLES(Get, UInt64, fmi3UInt64, READ_MODES, NOTHING)
NO_VARIABLES(Get, String, fmi3String, READ_MODES, NOTHING)
NO_VARIABLES(Set, Float32, fmi3Float32, WRITE_MODES, const)
NO_VARIABLES(Set, Int8, fmi3Int8, WRITE_MODES, const)
NO_VARIABLES(Set, UInt8, fmi3UInt8, WRITE_MODES, const)
NO_VARIABLES(Set, Int16, fmi3Int16, WRITE_MODES, const)
NO_VARIABLES(Set, UInt16, fmi3UInt16, WRITE_MODES, const)
NO_VARIABLES(Set, UInt32, fmi3UInt32, WRITE_MODES, const)
NO_VARIABLES(Set, UInt64, fmi3UInt64, WRITE_MODES, const)
NO_VARIABLES(Set, String, fmi3String, WRITE_MODES, const)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    ENTER(GetBinary, READ_MODES)
    (void)valueSizes;
    (void)nValues;
    RETURN(ctl_no_variables(inst, "fmi3GetBinary", "Binary", valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    ENTER(SetBinary, WRITE_MODES)
    (void)valueSizes;
    (void)nValues;
    RETURN(ctl_no_variables(inst, "fmi3SetBinary", "Binary", valueReferences, nValueReferences, values));
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[])
{
    ENTER(GetClock, READ_MODES)
    RETURN(ctl_no_variables(inst, "fmi3GetClock", "Clock", valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[])
{
    ENTER(SetClock, WRITE_MODES)
    RETURN(ctl_no_variables(inst, "fmi3SetClock", "Clock", valueReferences, nValueReferences, values));
}

/* ---- not provided (capability flags false in modelDescription-fmi3.xml) --------------------------- */

#define NOT_PROVIDED(function, why)                                                            \
    ENTER(function, CMODES_ANY)                                                                \
    RETURN(ctl_fail(inst, "fmi3" #function ": not provided by this FMU (%s).", why));

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference;
    (void)nDependencies;
    NOT_PROVIDED(GetNumberOfVariableDependencies, "providesPerElementDependencies = false; see <ModelStructure>")
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    NOT_PROVIDED(GetVariableDependencies, "providesPerElementDependencies = false; see <ModelStructure>")
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    (void)FMUState;
    NOT_PROVIDED(GetFMUState, "canGetAndSetFMUState = false")
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    (void)FMUState;
    NOT_PROVIDED(SetFMUState, "canGetAndSetFMUState = false")
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    (void)FMUState;
    NOT_PROVIDED(FreeFMUState, "canGetAndSetFMUState = false")
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    (void)FMUState;
    (void)size;
    NOT_PROVIDED(SerializedFMUStateSize, "canSerializeFMUState = false")
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    (void)FMUState;
    (void)serializedState;
    (void)size;
    NOT_PROVIDED(SerializeFMUState, "canSerializeFMUState = false")
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    (void)serializedState;
    (void)size;
    (void)FMUState;
    NOT_PROVIDED(DeserializeFMUState, "canSerializeFMUState = false")
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    NOT_PROVIDED(GetDirectionalDerivative, "providesDirectionalDerivatives = false")
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    NOT_PROVIDED(GetAdjointDerivative, "providesAdjointDerivatives = false")
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    NOT_PROVIDED(EnterConfigurationMode, "no structural parameters")
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    NOT_PROVIDED(ExitConfigurationMode, "no structural parameters")
}

#define NO_CLOCKS(function)                                                                     \
    ENTER(function, CMODES_ANY)                                                                \
    RETURN(ctl_fail(inst, "fmi3" #function ": unknown value reference %u: the controller has no clocks.", \
                    nValueReferences > 0 && valueReferences != NULL ? valueReferences[0] : 0u));

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)intervals;
    (void)qualifiers;
    NO_CLOCKS(GetIntervalDecimal)
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    NO_CLOCKS(GetIntervalFraction)
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[])
{
    (void)shifts;
    NO_CLOCKS(GetShiftDecimal)
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)counters;
    (void)resolutions;
    NO_CLOCKS(GetShiftFraction)
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[])
{
    (void)intervals;
    NO_CLOCKS(SetIntervalDecimal)
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)counters;
    (void)resolutions;
    NO_CLOCKS(SetIntervalFraction)
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[])
{
    (void)shifts;
    NO_CLOCKS(SetShiftDecimal)
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)counters;
    (void)resolutions;
    NO_CLOCKS(SetShiftFraction)
}

/* Event Mode is never entered (hasEventMode = false): these are always an illegal call sequence. */
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    ENTER(EvaluateDiscreteStates, CMODE_EVENT)
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate;
    (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined;
    (void)nextEventTime;
    ENTER(UpdateDiscreteStates, CMODE_EVENT)
    return fmi3OK;
}

/* ---- Model Exchange: exported as the standard's headers declare them, refused on every instance --- */

#define ME_ONLY(function) NOT_PROVIDED(function, "a Model Exchange function; the FMU is Co-Simulation only")

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    ME_ONLY(EnterContinuousTimeMode)
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    ME_ONLY(CompletedIntegratorStep)
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    ME_ONLY(SetTime)
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates;
    (void)nContinuousStates;
    ME_ONLY(SetContinuousStates)
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    (void)derivatives;
    (void)nContinuousStates;
    ME_ONLY(GetContinuousStateDerivatives)
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    (void)eventIndicators;
    (void)nEventIndicators;
    ME_ONLY(GetEventIndicators)
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates;
    (void)nContinuousStates;
    ME_ONLY(GetContinuousStates)
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates)
{
    (void)nominals;
    (void)nContinuousStates;
    ME_ONLY(GetNominalsOfContinuousStates)
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    ME_ONLY(GetNumberOfEventIndicators)
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    ME_ONLY(GetNumberOfContinuousStates)
}

/* ---- Co-Simulation -------------------------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    ENTER(EnterStepMode, CMODE_EVENT)
    RETURN(ctl_set_mode(inst, "fmi3EnterStepMode", CMODE_STEP));
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    (void)orders;
    (void)values;
    (void)nValues;
    ENTER(GetOutputDerivatives, CMODE_STEP | CMODE_TERMINATED | CMODE_ERROR)
    if (nValueReferences == 0) {
        return fmi3OK;
    }
    RETURN(ctl_fail(inst, "fmi3GetOutputDerivatives: valueReferences[0] = %u: output derivatives are not provided "
                    "(maxOutputDerivativeOrder = 0).", valueReferences != NULL ? valueReferences[0] : 0u));
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    CtlStatus st;
    ENTER(DoStep, CMODE_STEP)
    (void)noSetFMUStatePriorToCurrentPoint;
    REQUIRE_NOT_NULL(DoStep, eventHandlingNeeded)
    REQUIRE_NOT_NULL(DoStep, terminateSimulation)
    REQUIRE_NOT_NULL(DoStep, earlyReturn)
    REQUIRE_NOT_NULL(DoStep, lastSuccessfulTime)
    st = ctl_do_step(inst, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False; /* the controller never asks to end the simulation */
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = ctl_time(inst); /* t_(k+1) after a step, t_k when it was refused */
    RETURN(st);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference;
    (void)activationTime;
    NOT_PROVIDED(ActivateModelPartition, "Scheduled Execution")
}

/*
 * FMI 3.0 wrapper (Model Exchange and Co-Simulation) of every model built here.
 *
 * Only what is FMI 3.0 lives here: the exported functions, the modes each may be called in (a
 * mask per function and interface), the argument translation (nValues, nSeed, nSensitivity are
 * checked against the scalar variables) and the fmi3LogMessageCallback adapter. Everything else
 * is shared with the FMI 2.0 wrapper (instance.c); the model is behind the contract of instance.h.
 *
 * Variables are Float64, Int32, Int64 (Enumerations) and Boolean; no clocks, no structural
 * parameters, no events; Scheduled Execution is not provided (fmi3InstantiateScheduledExecution
 * returns NULL).
 */
#include <stddef.h>
#include <string.h>

#include "fmi3Functions.h"

#include "instance.h"

/* ------------------------------------------------------------------------------------------ */
/* Modes each function may be called in: Model Exchange (ME_) and Co-Simulation (CS_); 0: never */
/* ------------------------------------------------------------------------------------------ */

#define ME_READ (MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED | MODE_ERROR)
#define CS_READ (MODE_INITIALIZATION | MODE_EVENT | MODE_STEP | MODE_TERMINATED | MODE_ERROR)

#define ME_Any MODES_ANY
#define CS_Any MODES_ANY
#define ME_Never 0u
#define CS_Never 0u
#define ME_EnterInitializationMode MODE_INSTANTIATED
#define CS_EnterInitializationMode MODE_INSTANTIATED
#define ME_ExitInitializationMode MODE_INITIALIZATION
#define CS_ExitInitializationMode MODE_INITIALIZATION
#define ME_EnterEventMode MODE_CONTINUOUS_TIME
#define CS_EnterEventMode MODE_STEP
#define ME_Terminate (MODE_EVENT | MODE_CONTINUOUS_TIME)
#define CS_Terminate (MODE_EVENT | MODE_STEP)
#define ME_Get ME_READ
#define CS_Get CS_READ
#define ME_SetFloat64 (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME)
#define CS_SetFloat64 (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_STEP)
#define ME_SetOther (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT)
#define CS_SetOther (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_STEP)
#define ME_Derivative ME_READ
#define CS_Derivative CS_READ
#define ME_Event MODE_EVENT
#define CS_Event MODE_EVENT
/* Model Exchange only */
#define ME_EnterContinuousTimeMode MODE_EVENT
#define CS_EnterContinuousTimeMode 0u
#define ME_CompletedIntegratorStep MODE_CONTINUOUS_TIME
#define CS_CompletedIntegratorStep 0u
#define ME_SetTime (MODE_EVENT | MODE_CONTINUOUS_TIME)
#define CS_SetTime 0u
#define ME_SetContinuousStates MODE_CONTINUOUS_TIME
#define CS_SetContinuousStates 0u
#define ME_Evaluate ME_READ
#define CS_Evaluate 0u
#define ME_GetNominalsOfContinuousStates (MODE_INSTANTIATED | ME_READ)
#define CS_GetNominalsOfContinuousStates 0u
#define ME_Count MODES_ANY
#define CS_Count 0u
/* Co-Simulation only */
#define ME_EnterStepMode 0u
#define CS_EnterStepMode MODE_EVENT
#define ME_GetOutputDerivatives 0u
#define CS_GetOutputDerivatives (MODE_STEP | MODE_TERMINATED | MODE_ERROR)
#define ME_DoStep 0u
#define CS_DoStep MODE_STEP

#define MASK(inst, me, cs) ((inst)->d.interface_type == INTERFACE_ME ? (unsigned int)(me) : (unsigned int)(cs))

/* Start of every instance function: a NULL or foreign instance returns fmi3Error unlogged (there
 * is nobody to log to); `interface_check` (a statement) may refuse the wrong interface; then
 * the mode must be one of the masks named `masks`. */
#define ENTER_CHECKED(function, masks, interface_check)                                       \
    Instance *inst = inst_from(instance);                                                      \
    if (inst == NULL) {                                                                        \
        return fmi3Error;                                                                      \
    }                                                                                          \
    interface_check                                                                            \
    if (inst_check_mode(inst, "fmi3" #function, MASK(inst, ME_##masks, CS_##masks)) != STATUS_OK) { \
        return fmi3Error;                                                                      \
    }

#define ENTER(function, masks) ENTER_CHECKED(function, masks, ;)
#define ENTER_ONLY(function, masks, interface_type)                                            \
    ENTER_CHECKED(function, masks,                                                             \
                  if (inst_check_interface(inst, "fmi3" #function, interface_type) != STATUS_OK) { \
                      return fmi3Error;                                                        \
                  })

#define RETURN(status) return (fmi3Status)(status)

/* nValues etc. must count the scalars: every variable of the model is a scalar. */
#define REQUIRE_SCALARS(function, what, given, expected)                                       \
    if ((given) != (expected)) {                                                               \
        RETURN(inst_fail(inst, "fmi3" #function ": %s = %lu, but %lu scalar variables were given.", what, \
                         (unsigned long)(given), (unsigned long)(expected)));                   \
    }

#define REQUIRE_NOT_NULL(function, pointer)                                                    \
    if ((pointer) == NULL) {                                                                   \
        RETURN(inst_fail(inst, "fmi3" #function ": argument %s must not be NULL.", #pointer));  \
    }

/* ------------------------------------------------------------------------------------------ */
/* Logger adapter, inquiry, creation and destruction                                          */
/* ------------------------------------------------------------------------------------------ */

static void emit_fmi3(const Instance *inst, Status status, const char *category, const char *message)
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
    ENTER(SetDebugLogging, Any)
    RETURN(op_set_debug_logging(inst, "fmi3SetDebugLogging", loggingOn, nCategories, categories));
}

/* Common checks of the instantiate functions; NULL (logged, if logging is on) when refused. */
static Instance *instantiate(const char *function, InterfaceType type, fmi3String instanceName,
                             fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean loggingOn,
                             fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage)
{
    const GenericFunction logger = (GenericFunction)logMessage;
    Instance *inst;
#define ORPHAN_ERROR(...) \
    inst_log_orphan(3, instanceName, logger, instanceEnvironment, emit_fmi3, loggingOn, __VA_ARGS__)
    if (instanceName == NULL || instanceName[0] == '\0') {
        ORPHAN_ERROR("%s: instanceName must be a non-empty string.", function);
        return NULL;
    }
    if (instantiationToken == NULL || strcmp(instantiationToken, MODEL_GUID) != 0) {
        ORPHAN_ERROR("%s: wrong instantiationToken \"%.200s\", expected \"%s\" (modelDescription.xml and "
                     "binary do not belong together).", function,
                     instantiationToken != NULL ? instantiationToken : "(NULL)", MODEL_GUID);
        return NULL;
    }
    if (!MODEL_ME && type == INTERFACE_ME) {
        ORPHAN_ERROR("%s: %s provides Co-Simulation only.", function, MODEL_IDENTIFIER_STRING);
        return NULL;
    }
    inst = inst_create(3, type, instanceName, logger, instanceEnvironment, emit_fmi3, loggingOn);
    if (inst == NULL) {
        ORPHAN_ERROR("%s: out of memory.", function);
        return NULL;
    }
#undef ORPHAN_ERROR
#if MODEL_RESOURCES
    if (model_load_resources(inst, function, resourcePath != NULL ? resourcePath : "") != STATUS_OK) {
        inst_destroy(inst);
        return NULL;
    }
#else
    (void)resourcePath; /* no resources */
#endif
    inst_debug(inst, CAT_EVENTS, "%s: instance created.", function);
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)visible; /* no user interface */
    return instantiate("fmi3InstantiateModelExchange", INTERFACE_ME, instanceName, instantiationToken, resourcePath,
                       loggingOn, instanceEnvironment, logMessage);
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
    Instance *inst;
    (void)visible;
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate; /* providesIntermediateUpdate = false: never called */
    if (eventModeUsed && !MODEL_EVENT_MODE) {
        inst_log_orphan(3, instanceName, (GenericFunction)logMessage, instanceEnvironment, emit_fmi3, loggingOn,
                        "fmi3InstantiateCoSimulation: eventModeUsed = fmi3True refused: %s has no events "
                        "(hasEventMode = false).", MODEL_IDENTIFIER_STRING);
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        inst_log_orphan(3, instanceName, (GenericFunction)logMessage, instanceEnvironment, emit_fmi3, loggingOn,
                        "fmi3InstantiateCoSimulation: nRequiredIntermediateVariables = %lu, but the FMU provides no "
                        "intermediate update (providesIntermediateUpdate = false).",
                        (unsigned long)nRequiredIntermediateVariables);
        return NULL;
    }
    inst = instantiate("fmi3InstantiateCoSimulation", INTERFACE_CS, instanceName, instantiationToken, resourcePath,
                       loggingOn, instanceEnvironment, logMessage);
    if (inst != NULL) {
        inst->event_mode_used = eventModeUsed ? 1 : 0;
        inst->early_return_allowed = earlyReturnAllowed ? 1 : 0;
    }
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
    inst_log_orphan(3, instanceName, (GenericFunction)logMessage, instanceEnvironment, emit_fmi3, loggingOn,
                    "fmi3InstantiateScheduledExecution: %s provides %s only.", MODEL_IDENTIFIER_STRING,
                    MODEL_ME ? "Model Exchange and Co-Simulation" : "Co-Simulation");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    inst_destroy(inst_from(instance));
}

/* ------------------------------------------------------------------------------------------ */
/* Initialization, termination, reset                                                          */
/* ------------------------------------------------------------------------------------------ */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    ENTER(EnterInitializationMode, EnterInitializationMode)
    (void)toleranceDefined; /* fixed-step RK4 in Co-Simulation; no integrator in Model Exchange */
    (void)tolerance;
    if (op_setup_experiment(inst, "fmi3EnterInitializationMode", startTime, stopTimeDefined, stopTime) != STATUS_OK) {
        return fmi3Error;
    }
    RETURN(op_enter_initialization(inst, "fmi3EnterInitializationMode"));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    unsigned int to;
    ENTER(ExitInitializationMode, ExitInitializationMode)
    to = inst->d.interface_type == INTERFACE_ME || inst->event_mode_used ? MODE_EVENT : MODE_STEP;
    RETURN(op_exit_initialization(inst, "fmi3ExitInitializationMode", to));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    ENTER(EnterEventMode, EnterEventMode)
    if (inst->d.interface_type == INTERFACE_CS && !inst->event_mode_used) {
        RETURN(inst_fail(inst, "fmi3EnterEventMode: the instance was created with eventModeUsed = fmi3False."));
    }
    RETURN(op_set_mode(inst, "fmi3EnterEventMode", MODE_EVENT));
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    ENTER(Terminate, Terminate)
    RETURN(op_set_mode(inst, "fmi3Terminate", MODE_TERMINATED));
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    ENTER(Reset, Any)
    RETURN(op_reset(inst, "fmi3Reset"));
}

/* ------------------------------------------------------------------------------------------ */
/* Getting and setting variables: Float64 only                                                */
/* ------------------------------------------------------------------------------------------ */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues)
{
    ENTER(GetFloat64, Get)
    REQUIRE_SCALARS(GetFloat64, "nValues", nValues, nValueReferences)
    RETURN(op_get(inst, "fmi3GetFloat64", TYPE_REAL, "Real", valueReferences, nValueReferences, values,
                  FORMAT_DOUBLE));
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues)
{
    ENTER(SetFloat64, SetFloat64)
    REQUIRE_SCALARS(SetFloat64, "nValues", nValues, nValueReferences)
    RETURN(op_set(inst, "fmi3SetFloat64", TYPE_REAL, "Real", valueReferences, nValueReferences, values,
                  FORMAT_DOUBLE));
}

/* Int32 (Integer), Int64 (Enumeration) and Boolean variables, converted to and from the contract's double. */
#define TYPED(direction, op, Type, CType, masks, const_, type, name, format)                       \
    fmi3Status fmi3##direction##Type(fmi3Instance instance, const fmi3ValueReference valueReferences[], \
                                     size_t nValueReferences, const_ CType values[], size_t nValues) \
    {                                                                                          \
        ENTER(direction##Type, masks)                                                          \
        REQUIRE_SCALARS(direction##Type, "nValues", nValues, nValueReferences)                 \
        RETURN(op(inst, "fmi3" #direction #Type, type, name, valueReferences, nValueReferences, \
                              values, format));                                                 \
    }

#define NOTHING
TYPED(Get, op_get, Int32, fmi3Int32, Get, NOTHING, TYPE_INTEGER, "Int32", FORMAT_INT)
TYPED(Get, op_get, Int64, fmi3Int64, Get, NOTHING, TYPE_ENUMERATION, "Enumeration", FORMAT_INT64)
TYPED(Get, op_get, Boolean, fmi3Boolean, Get, NOTHING, TYPE_BOOLEAN, "Boolean", FORMAT_BOOL)
TYPED(Set, op_set, Int32, fmi3Int32, SetOther, const, TYPE_INTEGER, "Int32", FORMAT_INT)
TYPED(Set, op_set, Int64, fmi3Int64, SetOther, const, TYPE_ENUMERATION, "Enumeration", FORMAT_INT64)
TYPED(Set, op_set, Boolean, fmi3Boolean, SetOther, const, TYPE_BOOLEAN, "Boolean", FORMAT_BOOL)

/* Getters and setters of the types the model has no variables of. */
#define NO_VARIABLES(direction, Type, CType, masks, const_)                                   \
    fmi3Status fmi3##direction##Type(fmi3Instance instance, const fmi3ValueReference valueReferences[], \
                                     size_t nValueReferences, const_ CType values[], size_t nValues) \
    {                                                                                          \
        ENTER(direction##Type, masks)                                                          \
        (void)nValues;                                                                         \
        RETURN(op_no_variables(inst, "fmi3" #direction #Type, #Type, valueReferences, nValueReferences, values)); \
    }

NO_VARIABLES(Get, Float32, fmi3Float32, Get, NOTHING)
NO_VARIABLES(Get, Int8, fmi3Int8, Get, NOTHING)
NO_VARIABLES(Get, UInt8, fmi3UInt8, Get, NOTHING)
NO_VARIABLES(Get, Int16, fmi3Int16, Get, NOTHING)
NO_VARIABLES(Get, UInt16, fmi3UInt16, Get, NOTHING)
NO_VARIABLES(Get, UInt32, fmi3UInt32, Get, NOTHING)
NO_VARIABLES(Get, UInt64, fmi3UInt64, Get, NOTHING)
NO_VARIABLES(Get, String, fmi3String, Get, NOTHING)
NO_VARIABLES(Set, Float32, fmi3Float32, SetFloat64, const)
NO_VARIABLES(Set, Int8, fmi3Int8, SetOther, const)
NO_VARIABLES(Set, UInt8, fmi3UInt8, SetOther, const)
NO_VARIABLES(Set, Int16, fmi3Int16, SetOther, const)
NO_VARIABLES(Set, UInt16, fmi3UInt16, SetOther, const)
NO_VARIABLES(Set, UInt32, fmi3UInt32, SetOther, const)
NO_VARIABLES(Set, UInt64, fmi3UInt64, SetOther, const)
NO_VARIABLES(Set, String, fmi3String, SetOther, const)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    ENTER(GetBinary, Get)
    (void)valueSizes;
    (void)nValues;
    RETURN(op_no_variables(inst, "fmi3GetBinary", "Binary", valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    ENTER(SetBinary, SetOther)
    (void)valueSizes;
    (void)nValues;
    RETURN(op_no_variables(inst, "fmi3SetBinary", "Binary", valueReferences, nValueReferences, values));
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[])
{
    ENTER(GetClock, Get)
    RETURN(op_no_variables(inst, "fmi3GetClock", "Clock", valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[])
{
    ENTER(SetClock, SetOther)
    RETURN(op_no_variables(inst, "fmi3SetClock", "Clock", valueReferences, nValueReferences, values));
}

/* ------------------------------------------------------------------------------------------ */
/* Dependencies, FMU state, partial derivatives                                               */
/* ------------------------------------------------------------------------------------------ */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    ENTER(GetNumberOfVariableDependencies, Any)
    (void)nDependencies;
    RETURN(inst_fail(inst, "fmi3GetNumberOfVariableDependencies(%u): not provided (providesPerElementDependencies "
                     "= false); the dependencies are in <ModelStructure>.", valueReference));
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    ENTER(GetVariableDependencies, Any)
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    RETURN(inst_fail(inst, "fmi3GetVariableDependencies(%u): not provided (providesPerElementDependencies = "
                     "false); the dependencies are in <ModelStructure>.", dependent));
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    ENTER(GetFMUState, Any)
    RETURN(op_get_fmu_state(inst, "fmi3GetFMUState", FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    ENTER(SetFMUState, Any)
    RETURN(op_set_fmu_state(inst, "fmi3SetFMUState", FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    ENTER(FreeFMUState, Any)
    RETURN(op_free_fmu_state(inst, "fmi3FreeFMUState", FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    ENTER(SerializedFMUStateSize, Any)
    RETURN(op_serialized_size(inst, "fmi3SerializedFMUStateSize", FMUState, size));
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    ENTER(SerializeFMUState, Any)
    RETURN(op_serialize(inst, "fmi3SerializeFMUState", FMUState, serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    ENTER(DeserializeFMUState, Any)
    RETURN(op_deserialize(inst, "fmi3DeserializeFMUState", serializedState, size, FMUState));
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    ENTER(GetDirectionalDerivative, Derivative)
    REQUIRE_SCALARS(GetDirectionalDerivative, "nSeed", nSeed, nKnowns)
    REQUIRE_SCALARS(GetDirectionalDerivative, "nSensitivity", nSensitivity, nUnknowns)
#if MODEL_JACOBIANS
    RETURN(op_directional(inst, "fmi3GetDirectionalDerivative", unknowns, nUnknowns, knowns, nKnowns, seed,
                          sensitivity));
#else
    (void)unknowns, (void)knowns, (void)seed, (void)sensitivity;
    RETURN(inst_not_provided(inst, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives"));
#endif
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    ENTER(GetAdjointDerivative, Derivative)
    REQUIRE_SCALARS(GetAdjointDerivative, "nSeed", nSeed, nUnknowns)
    REQUIRE_SCALARS(GetAdjointDerivative, "nSensitivity", nSensitivity, nKnowns)
#if MODEL_JACOBIANS
    RETURN(op_adjoint(inst, "fmi3GetAdjointDerivative", unknowns, nUnknowns, knowns, nKnowns, seed, sensitivity));
#else
    (void)unknowns, (void)knowns, (void)seed, (void)sensitivity;
    RETURN(inst_not_provided(inst, "fmi3GetAdjointDerivative", "providesAdjointDerivatives"));
#endif
}

/* ------------------------------------------------------------------------------------------ */
/* Configuration, clocks, discrete states: the model has none of these                        */
/* ------------------------------------------------------------------------------------------ */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    ENTER(EnterConfigurationMode, Any)
    RETURN(inst_fail(inst, "fmi3EnterConfigurationMode: the model has no structural parameters."));
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    ENTER(ExitConfigurationMode, Any)
    RETURN(inst_fail(inst, "fmi3ExitConfigurationMode: the model has no structural parameters."));
}

#define NO_CLOCKS(function)                                                                     \
    ENTER(function, Any)                                                                       \
    RETURN(inst_fail(inst, "fmi3" #function ": unknown value reference %u: the model has no clocks.", \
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

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    ENTER(EvaluateDiscreteStates, Event)
    return fmi3OK; /* providesEvaluateDiscreteStates = false: ignored, as the standard says */
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    ENTER(UpdateDiscreteStates, Event)
    REQUIRE_NOT_NULL(UpdateDiscreteStates, discreteStatesNeedUpdate)
    REQUIRE_NOT_NULL(UpdateDiscreteStates, terminateSimulation)
    REQUIRE_NOT_NULL(UpdateDiscreteStates, nominalsOfContinuousStatesChanged)
    REQUIRE_NOT_NULL(UpdateDiscreteStates, valuesOfContinuousStatesChanged)
    REQUIRE_NOT_NULL(UpdateDiscreteStates, nextEventTimeDefined)
    REQUIRE_NOT_NULL(UpdateDiscreteStates, nextEventTime)
    /* no discrete states, no time events, no state events */
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

/* ------------------------------------------------------------------------------------------ */
/* Model Exchange                                                                             */
/* ------------------------------------------------------------------------------------------ */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    ENTER_ONLY(EnterContinuousTimeMode, EnterContinuousTimeMode, INTERFACE_ME)
    RETURN(op_set_mode(inst, "fmi3EnterContinuousTimeMode", MODE_CONTINUOUS_TIME));
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    ENTER_ONLY(CompletedIntegratorStep, CompletedIntegratorStep, INTERFACE_ME)
    (void)noSetFMUStatePriorToCurrentPoint;
    REQUIRE_NOT_NULL(CompletedIntegratorStep, enterEventMode)
    REQUIRE_NOT_NULL(CompletedIntegratorStep, terminateSimulation)
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    ENTER_ONLY(SetTime, SetTime, INTERFACE_ME)
    RETURN(op_set_time(inst, "fmi3SetTime", time));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    ENTER_ONLY(SetContinuousStates, SetContinuousStates, INTERFACE_ME)
    RETURN(op_set_states(inst, "fmi3SetContinuousStates", continuousStates, nContinuousStates));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    ENTER_ONLY(GetContinuousStateDerivatives, Evaluate, INTERFACE_ME)
    RETURN(op_get_derivatives(inst, "fmi3GetContinuousStateDerivatives", derivatives, nContinuousStates));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    ENTER_ONLY(GetEventIndicators, Evaluate, INTERFACE_ME)
    RETURN(op_get_event_indicators(inst, "fmi3GetEventIndicators", eventIndicators, nEventIndicators));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    ENTER_ONLY(GetContinuousStates, Evaluate, INTERFACE_ME)
    RETURN(op_get_states(inst, "fmi3GetContinuousStates", continuousStates, nContinuousStates));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates)
{
    ENTER_ONLY(GetNominalsOfContinuousStates, GetNominalsOfContinuousStates, INTERFACE_ME)
    RETURN(op_get_nominals(inst, "fmi3GetNominalsOfContinuousStates", nominals, nContinuousStates));
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    ENTER_ONLY(GetNumberOfEventIndicators, Count, INTERFACE_ME)
    REQUIRE_NOT_NULL(GetNumberOfEventIndicators, nEventIndicators)
    *nEventIndicators = MODEL_NZ;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    ENTER_ONLY(GetNumberOfContinuousStates, Count, INTERFACE_ME)
    REQUIRE_NOT_NULL(GetNumberOfContinuousStates, nContinuousStates)
    *nContinuousStates = MODEL_NX;
    return fmi3OK;
}

/* ------------------------------------------------------------------------------------------ */
/* Co-Simulation                                                                              */
/* ------------------------------------------------------------------------------------------ */

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    ENTER_ONLY(EnterStepMode, EnterStepMode, INTERFACE_CS)
    RETURN(op_set_mode(inst, "fmi3EnterStepMode", MODE_STEP));
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    ENTER_ONLY(GetOutputDerivatives, GetOutputDerivatives, INTERFACE_CS)
    (void)orders;
    (void)values;
    (void)nValues;
    if (nValueReferences == 0) {
        return fmi3OK;
    }
    RETURN(inst_fail(inst, "fmi3GetOutputDerivatives: valueReferences[0] = %u: output derivatives are not provided "
                     "(maxOutputDerivativeOrder = 0).", valueReferences != NULL ? valueReferences[0] : 0u));
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    int early = 0;
    double t_end = 0.0;
    char why[256] = "";
    Status status;
    ENTER_ONLY(DoStep, DoStep, INTERFACE_CS)
    (void)noSetFMUStatePriorToCurrentPoint;
    REQUIRE_NOT_NULL(DoStep, eventHandlingNeeded)
    REQUIRE_NOT_NULL(DoStep, terminateSimulation)
    REQUIRE_NOT_NULL(DoStep, earlyReturn)
    REQUIRE_NOT_NULL(DoStep, lastSuccessfulTime)
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = inst->d.time;
    status = model_do_step(inst, "fmi3DoStep", currentCommunicationPoint, communicationStepSize,
                           inst->early_return_allowed, &early, &t_end, why, sizeof(why));
    if (status != STATUS_OK) {
        RETURN(status);
    }
    if (!early) {
        *lastSuccessfulTime = t_end;
        return fmi3OK;
    }
    if (inst->early_return_allowed) {
        /* the step ends at the crossing and the FMU asks to stop there (FMI 3.0 section 4.2.1) */
        *earlyReturn = fmi3True;
        *terminateSimulation = fmi3True;
        *lastSuccessfulTime = t_end;
        inst_debug(inst, CAT_EVENTS, "fmi3DoStep: %s at t = %.17g s: early return there with terminateSimulation = "
                   "fmi3True.", why, t_end);
        return fmi3OK;
    }
    /* the importer cannot take an early return: nothing changed, the step is discarded */
    RETURN(inst_discard(inst, "fmi3DoStep: the step from %.17g s would end early at t = %.17g s: %s. The FMU is "
                        "unchanged; instantiate with earlyReturnAllowed = fmi3True to end the step there, or take a "
                        "step that ends before it.", currentCommunicationPoint, t_end, why));
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    ENTER(ActivateModelPartition, Any)
    (void)activationTime;
    RETURN(inst_fail(inst, "fmi3ActivateModelPartition(%u): Scheduled Execution is not provided.", clockReference));
}

/*
 * FMI 2.0 wrapper (Model Exchange and Co-Simulation) of every model built here.
 *
 * Only what is FMI 2.0 lives here: the exported functions, the modes each may be called in
 * (a mask per function and interface), the argument translation and the fmi2CallbackLogger
 * adapter. Instances, statuses, logging, variables and FMU states are shared with the FMI 3.0
 * wrapper (instance.c); the model is behind the contract of instance.h (its config.h and model).
 */
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#include "instance.h"

/* ------------------------------------------------------------------------------------------ */
/* Modes each function may be called in (FMI 2.0 sections 3.2.3 and 4.2.4)                    */
/* ------------------------------------------------------------------------------------------ */

#define ME_READ (MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED | MODE_ERROR)
#define CS_READ (MODE_INITIALIZATION | MODE_STEP | MODE_STEP_FAILED | MODE_TERMINATED | MODE_ERROR)

/* Two masks per function: Model Exchange (ME_) and Co-Simulation (CS_); 0: never. */
#define ME_SetDebugLogging MODES_ANY
#define CS_SetDebugLogging MODES_ANY
#define ME_SetupExperiment MODE_INSTANTIATED
#define CS_SetupExperiment MODE_INSTANTIATED
#define ME_EnterInitializationMode MODE_INSTANTIATED
#define CS_EnterInitializationMode MODE_INSTANTIATED
#define ME_ExitInitializationMode MODE_INITIALIZATION
#define CS_ExitInitializationMode MODE_INITIALIZATION
#define ME_Terminate (MODE_EVENT | MODE_CONTINUOUS_TIME)
#define CS_Terminate (MODE_STEP | MODE_STEP_FAILED)
#define ME_Reset MODES_ANY
#define CS_Reset MODES_ANY
#define ME_GetReal ME_READ
#define CS_GetReal CS_READ
#define ME_SetReal (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME)
#define CS_SetReal (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP)
#define ME_SetOther (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT)
#define CS_SetOther (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP)
#define ME_FMUstate MODES_ANY
#define CS_FMUstate MODES_ANY
#define ME_GetDirectionalDerivative ME_READ
#define CS_GetDirectionalDerivative CS_READ
/* Model Exchange only */
#define ME_EnterEventMode (MODE_EVENT | MODE_CONTINUOUS_TIME)
#define CS_EnterEventMode 0u
#define ME_NewDiscreteStates MODE_EVENT
#define CS_NewDiscreteStates 0u
#define ME_EnterContinuousTimeMode MODE_EVENT
#define CS_EnterContinuousTimeMode 0u
#define ME_CompletedIntegratorStep MODE_CONTINUOUS_TIME
#define CS_CompletedIntegratorStep 0u
#define ME_SetTime (MODE_EVENT | MODE_CONTINUOUS_TIME)
#define CS_SetTime 0u
#define ME_SetContinuousStates MODE_CONTINUOUS_TIME
#define CS_SetContinuousStates 0u
#define ME_GetDerivatives (MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED | MODE_ERROR)
#define CS_GetDerivatives 0u
#define ME_GetEventIndicators ME_READ
#define CS_GetEventIndicators 0u
#define ME_GetContinuousStates ME_READ
#define CS_GetContinuousStates 0u
#define ME_GetNominalsOfContinuousStates (MODE_INSTANTIATED | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED | MODE_ERROR)
#define CS_GetNominalsOfContinuousStates 0u
/* Co-Simulation only (stepInProgress never happens: no asynchronous steps, so CancelStep never fits) */
#define ME_SetRealInputDerivatives 0u
#define CS_SetRealInputDerivatives (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP)
#define ME_GetRealOutputDerivatives 0u
#define CS_GetRealOutputDerivatives (MODE_STEP | MODE_STEP_FAILED | MODE_TERMINATED | MODE_ERROR)
#define ME_DoStep 0u
#define CS_DoStep MODE_STEP
#define ME_CancelStep 0u
#define CS_CancelStep 0u
#define ME_GetStatus 0u
#define CS_GetStatus (MODE_STEP | MODE_STEP_FAILED | MODE_TERMINATED)
#define ME_GetRealStatus 0u
#define CS_GetRealStatus CS_GetStatus
#define ME_GetIntegerStatus 0u
#define CS_GetIntegerStatus CS_GetStatus
#define ME_GetBooleanStatus 0u
#define CS_GetBooleanStatus CS_GetStatus
#define ME_GetStringStatus 0u
#define CS_GetStringStatus CS_GetStatus

#define MASK(inst, me, cs) ((inst)->d.interface_type == INTERFACE_ME ? (unsigned int)(me) : (unsigned int)(cs))

/* Every instance function starts with this: a NULL or foreign component cannot even be logged
 * to, so it just returns fmi2Error; a call outside the allowed modes is an illegal sequence. */
#define ENTER(function)                                                                        \
    Instance *inst = inst_from(c);                                                             \
    if (inst == NULL) {                                                                        \
        return fmi2Error;                                                                      \
    }                                                                                          \
    if (inst_check_mode(inst, "fmi2" #function, MASK(inst, ME_##function, CS_##function)) != STATUS_OK) { \
        return fmi2Error;                                                                      \
    }

/* The same, for a function of one interface only: the wrong interface is an error first. */
#define ENTER_ONLY(function, interface_type)                                                   \
    Instance *inst = inst_from(c);                                                             \
    if (inst == NULL) {                                                                        \
        return fmi2Error;                                                                      \
    }                                                                                          \
    if (inst_check_interface(inst, "fmi2" #function, interface_type) != STATUS_OK) {           \
        return fmi2Error;                                                                      \
    }                                                                                          \
    if (inst_check_mode(inst, "fmi2" #function, MASK(inst, ME_##function, CS_##function)) != STATUS_OK) { \
        return fmi2Error;                                                                      \
    }

#define ENTER_WITH(function, masks)                                                            \
    Instance *inst = inst_from(c);                                                             \
    if (inst == NULL) {                                                                        \
        return fmi2Error;                                                                      \
    }                                                                                          \
    if (inst_check_mode(inst, "fmi2" #function, MASK(inst, ME_##masks, CS_##masks)) != STATUS_OK) {         \
        return fmi2Error;                                                                      \
    }

#define RETURN(status) return (fmi2Status)(status)

/* ------------------------------------------------------------------------------------------ */
/* Logger adapter                                                                              */
/* ------------------------------------------------------------------------------------------ */

static void emit_fmi2(const Instance *inst, Status status, const char *category, const char *message)
{
    const fmi2CallbackLogger logger = (fmi2CallbackLogger)inst->logger;
    logger((fmi2ComponentEnvironment)inst->environment, inst->name, (fmi2Status)status, category, message);
}

/* ------------------------------------------------------------------------------------------ */
/* Inquiry, logging control, creation and destruction                                         */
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
    ENTER(SetDebugLogging)
    RETURN(op_set_debug_logging(inst, "fmi2SetDebugLogging", loggingOn, nCategories, categories));
}

#if MODEL_RESOURCES
static int hex_digit(char c)
{
    return c >= '0' && c <= '9' ? c - '0' : (c >= 'a' && c <= 'f' ? c - 'a' + 10 : (c >= 'A' && c <= 'F' ? c - 'A' + 10 : -1));
}

/* fmuResourceLocation is a file URI (RFC 3986: file:///path, file:/path, file://localhost/path);
 * the model reads the folder as a path ending with '/', percent escapes decoded. */
static Status load_resources(Instance *inst, fmi2String location)
{
    const char *p = location != NULL && strncmp(location, "file:", 5) == 0 ? location + 5 : NULL;
    char *path;
    size_t j = 0;
    Status status;
    if (p != NULL && strncmp(p, "//", 2) == 0) {
        p += 2;
        p = strncmp(p, "localhost/", 10) == 0 ? p + 9 : (*p == '/' ? p : NULL);
    }
    if (p == NULL) {
        return inst_fail(inst, "fmi2Instantiate: fmuResourceLocation \"%.200s\" is not a file URI of this machine "
                         "(file:///...).", location != NULL ? location : "(NULL)");
    }
    path = (char *)malloc(strlen(p) + 2);
    if (path == NULL) {
        return inst_fail(inst, "fmi2Instantiate: out of memory.");
    }
    for (; *p != '\0'; p++) {
        if (*p == '%' && hex_digit(p[1]) >= 0 && hex_digit(p[2]) >= 0) {
            path[j++] = (char)(hex_digit(p[1]) * 16 + hex_digit(p[2]));
            p += 2;
        } else {
            path[j++] = *p;
        }
    }
    if (j == 0 || path[j - 1] != '/') {
        path[j++] = '/';
    }
    path[j] = '\0';
    status = model_load_resources(inst, "fmi2Instantiate", path);
    free(path);
    return status;
}
#endif

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Instance *inst;
    GenericFunction logger;

    (void)visible; /* no user interface */

    if (functions == NULL) {
        return NULL; /* nowhere to report to */
    }
    logger = (GenericFunction)functions->logger;
#define ORPHAN_ERROR(...) \
    inst_log_orphan(2, instanceName, logger, functions->componentEnvironment, emit_fmi2, 1, __VA_ARGS__)
    if (instanceName == NULL || instanceName[0] == '\0') {
        ORPHAN_ERROR("fmi2Instantiate: instanceName must be a non-empty string.");
        return NULL;
    }
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        ORPHAN_ERROR("fmi2Instantiate: fmuType %d is neither fmi2ModelExchange (0) nor fmi2CoSimulation (1).",
                     (int)fmuType);
        return NULL;
    }
    if (!MODEL_ME && fmuType != fmi2CoSimulation) {
        ORPHAN_ERROR("fmi2Instantiate: fmuType %d refused: %s provides Co-Simulation (fmi2CoSimulation = 1) only.",
                     (int)fmuType, MODEL_IDENTIFIER_STRING);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        ORPHAN_ERROR("fmi2Instantiate: wrong GUID \"%.200s\", expected \"%s\" (modelDescription.xml "
                     "and binary do not belong together).", fmuGUID != NULL ? fmuGUID : "(NULL)", MODEL_GUID);
        return NULL;
    }
    inst = inst_create(2, fmuType == fmi2CoSimulation ? INTERFACE_CS : INTERFACE_ME, instanceName, logger,
                       functions->componentEnvironment, emit_fmi2, loggingOn);
    if (inst == NULL) {
        ORPHAN_ERROR("fmi2Instantiate: out of memory.");
        return NULL;
    }
#undef ORPHAN_ERROR
#if MODEL_RESOURCES
    if (load_resources(inst, fmuResourceLocation) != STATUS_OK) {
        inst_destroy(inst);
        return NULL;
    }
#else
    (void)fmuResourceLocation; /* no resources */
#endif
    inst_debug(inst, CAT_EVENTS, "fmi2Instantiate: %s instance created.",
               fmuType == fmi2CoSimulation ? "Co-Simulation" : "Model Exchange");
    return inst;
}

void fmi2FreeInstance(fmi2Component c)
{
    inst_destroy(inst_from(c));
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    ENTER(SetupExperiment)
    (void)toleranceDefined; /* fixed-step RK4 in Co-Simulation; no integrator in Model Exchange */
    (void)tolerance;
    RETURN(op_setup_experiment(inst, "fmi2SetupExperiment", startTime, stopTimeDefined, stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ENTER(EnterInitializationMode)
    RETURN(op_enter_initialization(inst, "fmi2EnterInitializationMode"));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    ENTER(ExitInitializationMode)
    RETURN(op_exit_initialization(inst, "fmi2ExitInitializationMode",
                                  inst->d.interface_type == INTERFACE_ME ? MODE_EVENT : MODE_STEP));
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    ENTER(Terminate)
    RETURN(op_set_mode(inst, "fmi2Terminate", MODE_TERMINATED));
}

fmi2Status fmi2Reset(fmi2Component c)
{
    ENTER(Reset)
    RETURN(op_reset(inst, "fmi2Reset"));
}

/* ------------------------------------------------------------------------------------------ */
/* Getting and setting variables                                                              */
/* ------------------------------------------------------------------------------------------ */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    ENTER(GetReal)
    RETURN(op_get(inst, "fmi2GetReal", TYPE_REAL, "Real", vr, nvr, value, FORMAT_DOUBLE));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    ENTER(SetReal)
    RETURN(op_set(inst, "fmi2SetReal", TYPE_REAL, "Real", vr, nvr, value, FORMAT_DOUBLE));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    ENTER_WITH(GetInteger, GetReal)
    RETURN(op_get(inst, "fmi2GetInteger", TYPE_INTEGER, "Integer", vr, nvr, value, FORMAT_INT));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    ENTER_WITH(GetBoolean, GetReal)
    RETURN(op_get(inst, "fmi2GetBoolean", TYPE_BOOLEAN, "Boolean", vr, nvr, value, FORMAT_INT));
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    ENTER_WITH(GetString, GetReal)
    RETURN(op_no_variables(inst, "fmi2GetString", "String", vr, nvr, value));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    ENTER_WITH(SetInteger, SetOther)
    RETURN(op_set(inst, "fmi2SetInteger", TYPE_INTEGER, "Integer", vr, nvr, value, FORMAT_INT));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    ENTER_WITH(SetBoolean, SetOther)
    RETURN(op_set(inst, "fmi2SetBoolean", TYPE_BOOLEAN, "Boolean", vr, nvr, value, FORMAT_INT));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    ENTER_WITH(SetString, SetOther)
    RETURN(op_no_variables(inst, "fmi2SetString", "String", vr, nvr, value));
}

/* ------------------------------------------------------------------------------------------ */
/* FMU state                                                                                   */
/* ------------------------------------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    ENTER_WITH(GetFMUstate, FMUstate)
    RETURN(op_get_fmu_state(inst, "fmi2GetFMUstate", FMUstate));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    ENTER_WITH(SetFMUstate, FMUstate)
    RETURN(op_set_fmu_state(inst, "fmi2SetFMUstate", FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    ENTER_WITH(FreeFMUstate, FMUstate)
    RETURN(op_free_fmu_state(inst, "fmi2FreeFMUstate", FMUstate));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    ENTER_WITH(SerializedFMUstateSize, FMUstate)
    RETURN(op_serialized_size(inst, "fmi2SerializedFMUstateSize", FMUstate, size));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    ENTER_WITH(SerializeFMUstate, FMUstate)
    RETURN(op_serialize(inst, "fmi2SerializeFMUstate", FMUstate, (unsigned char *)serializedState, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    ENTER_WITH(DeSerializeFMUstate, FMUstate)
    RETURN(op_deserialize(inst, "fmi2DeSerializeFMUstate", (const unsigned char *)serializedState, size, FMUstate));
}

/* ------------------------------------------------------------------------------------------ */
/* Partial derivatives (exact, model_directional)                                              */
/* ------------------------------------------------------------------------------------------ */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    ENTER(GetDirectionalDerivative)
#if MODEL_JACOBIANS
    RETURN(op_directional(inst, "fmi2GetDirectionalDerivative", vUnknown_ref, nUnknown, vKnown_ref, nKnown,
                          dvKnown, dvUnknown));
#else
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    RETURN(inst_not_provided(inst, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative"));
#endif
}

/* ------------------------------------------------------------------------------------------ */
/* Model Exchange                                                                             */
/* ------------------------------------------------------------------------------------------ */

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    ENTER_ONLY(EnterEventMode, INTERFACE_ME)
    RETURN(op_set_mode(inst, "fmi2EnterEventMode", MODE_EVENT));
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo)
{
    ENTER_ONLY(NewDiscreteStates, INTERFACE_ME)
    if (eventInfo == NULL) {
        RETURN(inst_fail(inst, "fmi2NewDiscreteStates: argument eventInfo must not be NULL."));
    }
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
    ENTER_ONLY(EnterContinuousTimeMode, INTERFACE_ME)
    RETURN(op_set_mode(inst, "fmi2EnterContinuousTimeMode", MODE_CONTINUOUS_TIME));
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    ENTER_ONLY(CompletedIntegratorStep, INTERFACE_ME)
    (void)noSetFMUStatePriorToCurrentPoint;
    if (enterEventMode == NULL || terminateSimulation == NULL) {
        RETURN(inst_fail(inst, "fmi2CompletedIntegratorStep: argument %s must not be NULL.",
                         enterEventMode == NULL ? "enterEventMode" : "terminateSimulation"));
    }
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    ENTER_ONLY(SetTime, INTERFACE_ME)
    RETURN(op_set_time(inst, "fmi2SetTime", time));
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    ENTER_ONLY(SetContinuousStates, INTERFACE_ME)
    RETURN(op_set_states(inst, "fmi2SetContinuousStates", x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    ENTER_ONLY(GetDerivatives, INTERFACE_ME)
    RETURN(op_get_derivatives(inst, "fmi2GetDerivatives", derivatives, nx));
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    ENTER_ONLY(GetEventIndicators, INTERFACE_ME)
    RETURN(op_get_event_indicators(inst, "fmi2GetEventIndicators", eventIndicators, ni));
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    ENTER_ONLY(GetContinuousStates, INTERFACE_ME)
    RETURN(op_get_states(inst, "fmi2GetContinuousStates", x, nx));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    ENTER_ONLY(GetNominalsOfContinuousStates, INTERFACE_ME)
    RETURN(op_get_nominals(inst, "fmi2GetNominalsOfContinuousStates", x_nominal, nx));
}

/* ------------------------------------------------------------------------------------------ */
/* Co-Simulation                                                                              */
/* ------------------------------------------------------------------------------------------ */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    ENTER_ONLY(SetRealInputDerivatives, INTERFACE_CS)
#if MODEL_INTERPOLATE_INPUTS
    RETURN(op_set_input_derivatives(inst, "fmi2SetRealInputDerivatives", vr, nvr, order, value));
#else
    (void)vr, (void)nvr, (void)order, (void)value;
    RETURN(inst_not_provided(inst, "fmi2SetRealInputDerivatives", "canInterpolateInputs"));
#endif
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    ENTER_ONLY(GetRealOutputDerivatives, INTERFACE_CS)
    (void)order;
    (void)value;
    if (nvr == 0) {
        return fmi2OK;
    }
    RETURN(inst_fail(inst, "fmi2GetRealOutputDerivatives: vr[0] = %u: output derivatives are not provided "
                     "(maxOutputDerivativeOrder = 0).", vr != NULL ? vr[0] : 0u));
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    int early = 0;
    double t_end = 0.0;
    char why[256] = "";
    Status status;
    ENTER_ONLY(DoStep, INTERFACE_CS)
    (void)noSetFMUStatePriorToCurrentPoint;
    status = model_do_step(inst, "fmi2DoStep", currentCommunicationPoint, communicationStepSize, 1, &early, &t_end,
                           why, sizeof(why));
    if (status != STATUS_OK || !early) {
        RETURN(status);
    }
    /* the step ended early: fmi2Discard, stepFailed, the slave asks to terminate */
    inst->d.mode = MODE_STEP_FAILED;
    RETURN(inst_discard(inst, "fmi2DoStep: %s at t = %.17g s: the step from %.17g s ended there. "
                        "fmi2GetRealStatus(fmi2LastSuccessfulTime) gives that time, "
                        "fmi2GetBooleanStatus(fmi2Terminated) is fmi2True.", why, t_end, currentCommunicationPoint));
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    ENTER_ONLY(CancelStep, INTERFACE_CS)
    return fmi2Error; /* not reached: the mask allows no mode */
}

static const char *status_kind_name(fmi2StatusKind s)
{
    switch (s) {
    case fmi2DoStepStatus: return "fmi2DoStepStatus";
    case fmi2PendingStatus: return "fmi2PendingStatus";
    case fmi2LastSuccessfulTime: return "fmi2LastSuccessfulTime";
    case fmi2Terminated: return "fmi2Terminated";
    default: return "an unknown status kind";
    }
}

/* Status kinds this slave cannot deliver: fmi2Discard, as FMI 2.0 section 4.2.3 asks. */
static fmi2Status no_such_status(Instance *inst, const char *function, fmi2StatusKind s)
{
    RETURN(inst_discard(inst, "%s: %s (%d) is not available: steps are never asynchronous (fmi2DoStep never "
                        "returns fmi2Pending); Real status: fmi2LastSuccessfulTime, Boolean status: fmi2Terminated.",
                        function, status_kind_name(s), (int)s));
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    ENTER_ONLY(GetStatus, INTERFACE_CS)
    if (value == NULL) {
        RETURN(inst_fail(inst, "fmi2GetStatus: argument value must not be NULL."));
    }
    return no_such_status(inst, "fmi2GetStatus", s);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    ENTER_ONLY(GetRealStatus, INTERFACE_CS)
    if (value == NULL) {
        RETURN(inst_fail(inst, "fmi2GetRealStatus: argument value must not be NULL."));
    }
    if (s != fmi2LastSuccessfulTime) {
        return no_such_status(inst, "fmi2GetRealStatus", s);
    }
    *value = inst->d.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    ENTER_ONLY(GetIntegerStatus, INTERFACE_CS)
    if (value == NULL) {
        RETURN(inst_fail(inst, "fmi2GetIntegerStatus: argument value must not be NULL."));
    }
    return no_such_status(inst, "fmi2GetIntegerStatus", s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    ENTER_ONLY(GetBooleanStatus, INTERFACE_CS)
    if (value == NULL) {
        RETURN(inst_fail(inst, "fmi2GetBooleanStatus: argument value must not be NULL."));
    }
    if (s != fmi2Terminated) {
        return no_such_status(inst, "fmi2GetBooleanStatus", s);
    }
    *value = inst->d.terminate_requested ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    ENTER_ONLY(GetStringStatus, INTERFACE_CS)
    if (value == NULL) {
        RETURN(inst_fail(inst, "fmi2GetStringStatus: argument value must not be NULL."));
    }
    return no_such_status(inst, "fmi2GetStringStatus", s);
}

/*
 * FMI 2.0 Co-Simulation wrapper of the SmcTdeController FMU (the SMC+TDE law of
 * controller/c/smc_tde.c as a sampled controller; see ctl_instance.h for the sample semantics).
 *
 * Only what is FMI 2.0 lives here: the exported functions, the modes each may be called in,
 * argument translation and the fmi2CallbackLogger adapter. There is no Model Exchange interface:
 * the controller is discrete (a Model Exchange instance is refused at fmi2Instantiate).
 */
#include <stddef.h>
#include <string.h>

#include "fmi2Functions.h"

#include "ctl_config.h"
#include "ctl_instance.h"

#define READ_MODES (CMODE_INITIALIZATION | CMODE_STEP | CMODE_TERMINATED | CMODE_ERROR)
#define WRITE_MODES (CMODE_INSTANTIATED | CMODE_INITIALIZATION | CMODE_STEP)
#define STATUS_MODES (CMODE_STEP | CMODE_TERMINATED)

#define ENTER(function, allowed)                                                               \
    CtlInstance *inst = ctl_from(c);                                                           \
    if (inst == NULL) {                                                                        \
        return fmi2Error; /* NULL or foreign: nothing to log to */                             \
    }                                                                                          \
    if (ctl_check_mode(inst, "fmi2" #function, (allowed)) != CST_OK) {                         \
        return fmi2Error;                                                                      \
    }

#define RETURN(status) return (fmi2Status)(status)

static void emit_fmi2(const CtlInstance *inst, CtlStatus status, const char *category, const char *message)
{
    const fmi2CallbackLogger logger = (fmi2CallbackLogger)inst->logger;
    logger((fmi2ComponentEnvironment)inst->environment, inst->name, (fmi2Status)status, category, message);
}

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
    ENTER(SetDebugLogging, CMODES_ANY)
    RETURN(ctl_set_debug_logging(inst, "fmi2SetDebugLogging", loggingOn, nCategories, categories));
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    CtlInstance *inst;
    CtlGenericFunction logger;
    (void)fmuResourceLocation; /* no resources */
    (void)visible;
    if (functions == NULL) {
        return NULL;
    }
    logger = (CtlGenericFunction)functions->logger;
#define ORPHAN_ERROR(...) \
    ctl_log_orphan(2, instanceName, logger, functions->componentEnvironment, emit_fmi2, 1, __VA_ARGS__)
    if (instanceName == NULL || instanceName[0] == '\0') {
        ORPHAN_ERROR("fmi2Instantiate: instanceName must be a non-empty string.");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        ORPHAN_ERROR("fmi2Instantiate: fmuType %d refused: this controller FMU provides Co-Simulation "
                     "(fmi2CoSimulation = 1) only.", (int)fmuType);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, CTL_GUID) != 0) {
        ORPHAN_ERROR("fmi2Instantiate: wrong GUID \"%.200s\", expected \"%s\" (modelDescription.xml and binary "
                     "do not belong together).", fmuGUID != NULL ? fmuGUID : "(NULL)", CTL_GUID);
        return NULL;
    }
    inst = ctl_create(2, instanceName, logger, functions->componentEnvironment, emit_fmi2, loggingOn);
    if (inst == NULL) {
        ORPHAN_ERROR("fmi2Instantiate: out of memory.");
        return NULL;
    }
#undef ORPHAN_ERROR
    ctl_debug(inst, CCAT_EVENTS, "fmi2Instantiate: Co-Simulation instance created.");
    return inst;
}

void fmi2FreeInstance(fmi2Component c)
{
    ctl_destroy(ctl_from(c));
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    ENTER(SetupExperiment, CMODE_INSTANTIATED)
    (void)toleranceDefined; /* no integrator */
    (void)tolerance;
    RETURN(ctl_setup_experiment(inst, "fmi2SetupExperiment", startTime, stopTimeDefined, stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ENTER(EnterInitializationMode, CMODE_INSTANTIATED)
    RETURN(ctl_enter_initialization(inst, "fmi2EnterInitializationMode"));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    ENTER(ExitInitializationMode, CMODE_INITIALIZATION)
    RETURN(ctl_exit_initialization(inst, "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    ENTER(Terminate, CMODE_STEP)
    RETURN(ctl_set_mode(inst, "fmi2Terminate", CMODE_TERMINATED));
}

fmi2Status fmi2Reset(fmi2Component c)
{
    ENTER(Reset, CMODES_ANY)
    RETURN(ctl_reset(inst, "fmi2Reset"));
}

/* ---- variables -------------------------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    ENTER(GetReal, READ_MODES)
    RETURN(ctl_get_real(inst, "fmi2GetReal", vr, nvr, value));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    ENTER(SetReal, WRITE_MODES)
    RETURN(ctl_set_real(inst, "fmi2SetReal", vr, nvr, value));
}

/* fmi2Integer and fmi2Boolean are both int: passed through as they are. */
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    ENTER(GetInteger, READ_MODES)
    RETURN(ctl_get_int(inst, "fmi2GetInteger", CTYPE_INTEGER, vr, nvr, value));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    ENTER(SetInteger, WRITE_MODES)
    RETURN(ctl_set_int(inst, "fmi2SetInteger", CTYPE_INTEGER, vr, nvr, value));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    ENTER(GetBoolean, READ_MODES)
    RETURN(ctl_get_int(inst, "fmi2GetBoolean", CTYPE_BOOLEAN, vr, nvr, value));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    ENTER(SetBoolean, WRITE_MODES)
    RETURN(ctl_set_int(inst, "fmi2SetBoolean", CTYPE_BOOLEAN, vr, nvr, value));
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    ENTER(GetString, READ_MODES)
    RETURN(ctl_no_variables(inst, "fmi2GetString", "String", vr, nvr, value));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    ENTER(SetString, WRITE_MODES)
    RETURN(ctl_no_variables(inst, "fmi2SetString", "String", vr, nvr, value));
}

/* ---- not provided (capability flags false in modelDescription.xml) ----------------------------- */

static fmi2Status not_provided(fmi2Component c, const char *function, const char *flag)
{
    CtlInstance *inst = ctl_from(c);
    if (inst == NULL) {
        return fmi2Error;
    }
    RETURN(ctl_fail(inst, "%s: not provided by this FMU (%s = false).", function, flag));
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return not_provided(c, "fmi2GetFMUstate", "canGetAndSetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    (void)FMUstate;
    return not_provided(c, "fmi2SetFMUstate", "canGetAndSetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return not_provided(c, "fmi2FreeFMUstate", "canGetAndSetFMUstate");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    (void)size;
    return not_provided(c, "fmi2SerializedFMUstateSize", "canSerializeFMUstate");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    (void)FMUstate;
    (void)serializedState;
    (void)size;
    return not_provided(c, "fmi2SerializeFMUstate", "canSerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    (void)serializedState;
    (void)size;
    (void)FMUstate;
    return not_provided(c, "fmi2DeSerializeFMUstate", "canSerializeFMUstate");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return not_provided(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return not_provided(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return not_provided(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder > 0");
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return not_provided(c, "fmi2CancelStep", "canRunAsynchronuously");
}

/* ---- Co-Simulation -------------------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    ENTER(DoStep, CMODE_STEP)
    (void)noSetFMUStatePriorToCurrentPoint;
    RETURN(ctl_do_step(inst, "fmi2DoStep", currentCommunicationPoint, communicationStepSize));
}

static fmi2Status status_query(CtlInstance *inst, const char *function, const void *value, fmi2StatusKind s,
                               int available)
{
    if (value == NULL) {
        RETURN(ctl_fail(inst, "%s: argument value must not be NULL.", function));
    }
    if (!available) {
        /* FMI 2.0 section 4.2.3: a status the slave cannot deliver is fmi2Discard */
        RETURN(ctl_discard(inst, "%s: status kind %d is not available (steps are never asynchronous); "
                           "Real status: fmi2LastSuccessfulTime, Boolean status: fmi2Terminated.", function, (int)s));
    }
    return fmi2OK;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    ENTER(GetStatus, STATUS_MODES)
    return status_query(inst, "fmi2GetStatus", value, s, 0);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    fmi2Status st;
    ENTER(GetRealStatus, STATUS_MODES)
    st = status_query(inst, "fmi2GetRealStatus", value, s, s == fmi2LastSuccessfulTime);
    if (st == fmi2OK) {
        *value = ctl_time(inst);
    }
    return st;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    ENTER(GetIntegerStatus, STATUS_MODES)
    return status_query(inst, "fmi2GetIntegerStatus", value, s, 0);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    fmi2Status st;
    ENTER(GetBooleanStatus, STATUS_MODES)
    st = status_query(inst, "fmi2GetBooleanStatus", value, s, s == fmi2Terminated);
    if (st == fmi2OK) {
        *value = fmi2False; /* the controller never asks to end the simulation */
    }
    return st;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    ENTER(GetStringStatus, STATUS_MODES)
    return status_query(inst, "fmi2GetStringStatus", value, s, 0);
}

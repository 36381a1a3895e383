/*
 * Leak driver for TriRotorAttitude: N instantiate/use/free cycles through the FMI 2.0 API
 * (a Model Exchange and a Co-Simulation instance per cycle; leak_driver3.c does FMI 3.0).
 *
 *   leak_driver <library.so | -> <guid> [cycles] [--leak-on-purpose]
 *
 * With "-" as library the fmi2 functions are the ones linked into this executable (the
 * LeakSanitizer build compiles the FMU sources in); otherwise the library is dlopen'ed
 * (the valgrind run uses the FMU's own binary). Each cycle walks the normal call sequence,
 * FMU-state get/serialize/deserialize/set/free, an error path, a reset and a wrong-GUID
 * instantiation; then Co-Simulation steps with input derivatives, directional derivatives, a
 * step that ends at the pitch limit (fmi2Discard) and the status queries. Exit code 0: every call returned what it should; 1: one did not; 2: usage.
 * "--leak-on-purpose" drops one allocation so a test can prove the leak checker is awake.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <dlfcn.h>

#include "fmi2Functions.h"

typedef struct {
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2SetRealTYPE *SetReal;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2NewDiscreteStatesTYPE *NewDiscreteStates;
    fmi2EnterContinuousTimeModeTYPE *EnterContinuousTimeMode;
    fmi2SetTimeTYPE *SetTime;
    fmi2SetContinuousStatesTYPE *SetContinuousStates;
    fmi2GetDerivativesTYPE *GetDerivatives;
    fmi2GetDirectionalDerivativeTYPE *GetDirectionalDerivative;
    fmi2DoStepTYPE *DoStep;
    fmi2SetRealInputDerivativesTYPE *SetRealInputDerivatives;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2GetBooleanStatusTYPE *GetBooleanStatus;
} Api;

static unsigned long messages = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    (void)name;
    (void)status;
    (void)category;
    (void)message;
    messages++;
}

static int load(Api *api, const char *library)
{
    void *handle;
    if (strcmp(library, "-") == 0) {
#ifdef LINKED_FMU
        api->Instantiate = fmi2Instantiate;
        api->FreeInstance = fmi2FreeInstance;
        api->SetDebugLogging = fmi2SetDebugLogging;
        api->SetupExperiment = fmi2SetupExperiment;
        api->EnterInitializationMode = fmi2EnterInitializationMode;
        api->ExitInitializationMode = fmi2ExitInitializationMode;
        api->Terminate = fmi2Terminate;
        api->Reset = fmi2Reset;
        api->GetReal = fmi2GetReal;
        api->SetReal = fmi2SetReal;
        api->GetFMUstate = fmi2GetFMUstate;
        api->SetFMUstate = fmi2SetFMUstate;
        api->FreeFMUstate = fmi2FreeFMUstate;
        api->SerializedFMUstateSize = fmi2SerializedFMUstateSize;
        api->SerializeFMUstate = fmi2SerializeFMUstate;
        api->DeSerializeFMUstate = fmi2DeSerializeFMUstate;
        api->NewDiscreteStates = fmi2NewDiscreteStates;
        api->EnterContinuousTimeMode = fmi2EnterContinuousTimeMode;
        api->SetTime = fmi2SetTime;
        api->SetContinuousStates = fmi2SetContinuousStates;
        api->GetDerivatives = fmi2GetDerivatives;
        api->GetDirectionalDerivative = fmi2GetDirectionalDerivative;
        api->DoStep = fmi2DoStep;
        api->SetRealInputDerivatives = fmi2SetRealInputDerivatives;
        api->GetRealStatus = fmi2GetRealStatus;
        api->GetBooleanStatus = fmi2GetBooleanStatus;
        return 0;
#else
        fprintf(stderr, "this driver was built without the FMU linked in\n");
        return -1;
#endif
    }
    handle = dlopen(library, RTLD_NOW | RTLD_LOCAL);
    if (handle == NULL) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return -1;
    }
    /* POSIX: function pointers from dlsym through an object pointer */
#define SYM(field, name)                                                                \
    *(void **)(&api->field) = dlsym(handle, name);                                      \
    if (api->field == NULL) {                                                           \
        fprintf(stderr, "missing symbol %s\n", name);                                   \
        return -1;                                                                      \
    }
    SYM(Instantiate, "fmi2Instantiate")
    SYM(FreeInstance, "fmi2FreeInstance")
    SYM(SetDebugLogging, "fmi2SetDebugLogging")
    SYM(SetupExperiment, "fmi2SetupExperiment")
    SYM(EnterInitializationMode, "fmi2EnterInitializationMode")
    SYM(ExitInitializationMode, "fmi2ExitInitializationMode")
    SYM(Terminate, "fmi2Terminate")
    SYM(Reset, "fmi2Reset")
    SYM(GetReal, "fmi2GetReal")
    SYM(SetReal, "fmi2SetReal")
    SYM(GetFMUstate, "fmi2GetFMUstate")
    SYM(SetFMUstate, "fmi2SetFMUstate")
    SYM(FreeFMUstate, "fmi2FreeFMUstate")
    SYM(SerializedFMUstateSize, "fmi2SerializedFMUstateSize")
    SYM(SerializeFMUstate, "fmi2SerializeFMUstate")
    SYM(DeSerializeFMUstate, "fmi2DeSerializeFMUstate")
    SYM(NewDiscreteStates, "fmi2NewDiscreteStates")
    SYM(EnterContinuousTimeMode, "fmi2EnterContinuousTimeMode")
    SYM(SetTime, "fmi2SetTime")
    SYM(SetContinuousStates, "fmi2SetContinuousStates")
    SYM(GetDerivatives, "fmi2GetDerivatives")
    SYM(GetDirectionalDerivative, "fmi2GetDirectionalDerivative")
    SYM(DoStep, "fmi2DoStep")
    SYM(SetRealInputDerivatives, "fmi2SetRealInputDerivatives")
    SYM(GetRealStatus, "fmi2GetRealStatus")
    SYM(GetBooleanStatus, "fmi2GetBooleanStatus")
#undef SYM
    /* the handle is kept open to the end: valgrind then still knows the library's symbols */
    return 0;
}

static unsigned long failures = 0;

static void expect(int condition, const char *what, unsigned long cycle)
{
    if (!condition) {
        if (failures < 10) {
            fprintf(stderr, "cycle %lu: unexpected result of %s\n", cycle, what);
        }
        failures++;
    }
}

static void one_cycle(const Api *api, const char *guid, unsigned long cycle)
{
    char name[32];
    fmi2CallbackFunctions callbacks;
    fmi2Component c;
    fmi2EventInfo info;
    fmi2FMUstate saved = NULL, restored = NULL;
    fmi2Byte *bytes;
    size_t size = 0;
    const fmi2ValueReference params[4] = { 28u, 34u, 39u, 38u };  /* Ix, pitch_limit, tau_motor, f_max */
    const fmi2Real param_values[4] = { 0.12, 1.2, 0.02, 1.1 };
    const fmi2ValueReference inputs[4] = { 12u, 13u, 14u, 19u }; /* f1, f2, f3, h_phi */
    const fmi2Real input_values[4] = { 1.0, 0.8, 1.2, 0.1 };
    const fmi2ValueReference outputs[4] = { 9u, 22u, 25u, 1u };
    const fmi2ValueReference unknown[1] = { 999u };
    /* 6 attitude states, then the actuator states f1_motor, f2_motor, f3_motor, alpha_servo */
    fmi2Real x[10] = { -0.4, 0.3, 0.35, 0.1, -0.2, 0.3, 0.9, 0.8, 1.0, 0.5 };
    fmi2Real dx[10], y[4];

    memset(&callbacks, 0, sizeof(callbacks));
    callbacks.logger = logger;
    callbacks.componentEnvironment = &callbacks;
    snprintf(name, sizeof(name), "leak%lu", cycle);

    c = api->Instantiate(name, fmi2ModelExchange, guid, NULL, &callbacks, fmi2False, cycle % 2 == 0);
    expect(c != NULL, "fmi2Instantiate", cycle);
    if (c == NULL) {
        return;
    }
    expect(api->SetDebugLogging(c, fmi2True, 0, NULL) == fmi2OK, "fmi2SetDebugLogging", cycle);
    expect(api->SetReal(c, params, 4, param_values) == fmi2OK, "fmi2SetReal(params)", cycle);
    expect(api->SetReal(c, inputs, 4, input_values) == fmi2OK, "fmi2SetReal(inputs)", cycle);
    expect(api->SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK, "fmi2SetupExperiment", cycle);
    expect(api->EnterInitializationMode(c) == fmi2OK, "fmi2EnterInitializationMode", cycle);
    expect(api->ExitInitializationMode(c) == fmi2OK, "fmi2ExitInitializationMode", cycle);
    expect(api->NewDiscreteStates(c, &info) == fmi2OK, "fmi2NewDiscreteStates", cycle);
    expect(api->EnterContinuousTimeMode(c) == fmi2OK, "fmi2EnterContinuousTimeMode", cycle);
    expect(api->SetTime(c, 0.01) == fmi2OK, "fmi2SetTime", cycle);
    expect(api->SetContinuousStates(c, x, 10) == fmi2OK, "fmi2SetContinuousStates", cycle);
    expect(api->GetDerivatives(c, dx, 10) == fmi2OK, "fmi2GetDerivatives", cycle);
    expect(api->GetReal(c, outputs, 4, y) == fmi2OK, "fmi2GetReal", cycle);

    /* FMU state round trip, through the serialized form */
    expect(api->GetFMUstate(c, &saved) == fmi2OK, "fmi2GetFMUstate", cycle);
    expect(api->GetFMUstate(c, &saved) == fmi2OK, "fmi2GetFMUstate (reuse)", cycle);
    expect(api->SerializedFMUstateSize(c, saved, &size) == fmi2OK, "fmi2SerializedFMUstateSize", cycle);
    bytes = (fmi2Byte *)malloc(size);
    expect(bytes != NULL, "malloc", cycle);
    if (bytes != NULL) {
        expect(api->SerializeFMUstate(c, saved, bytes, size) == fmi2OK, "fmi2SerializeFMUstate", cycle);
        expect(api->DeSerializeFMUstate(c, bytes, size, &restored) == fmi2OK, "fmi2DeSerializeFMUstate", cycle);
        expect(api->SetFMUstate(c, restored) == fmi2OK, "fmi2SetFMUstate", cycle);
        free(bytes);
    }
    expect(api->FreeFMUstate(c, &saved) == fmi2OK && saved == NULL, "fmi2FreeFMUstate", cycle);
    expect(api->FreeFMUstate(c, &restored) == fmi2OK && restored == NULL, "fmi2FreeFMUstate", cycle);

    expect(api->Terminate(c) == fmi2OK, "fmi2Terminate", cycle);
    expect(api->Reset(c) == fmi2OK, "fmi2Reset", cycle);

    /* error paths: logged, instance in Error mode, then reset again */
    expect(api->GetReal(c, unknown, 1, y) == fmi2Error, "fmi2GetReal(unknown vr) in Instantiated", cycle);
    expect(api->Reset(c) == fmi2OK, "fmi2Reset after error", cycle);
    expect(api->SetReal(c, unknown, 1, input_values) == fmi2Error, "fmi2SetReal(unknown vr)", cycle);
    expect(api->GetFMUstate(c, &saved) == fmi2OK, "fmi2GetFMUstate in Error", cycle);
    expect(api->FreeFMUstate(c, &saved) == fmi2OK, "fmi2FreeFMUstate in Error", cycle);
    api->FreeInstance(c);

    /* refused instantiations allocate nothing */
    expect(api->Instantiate(name, fmi2ModelExchange, "{not-the-guid}", NULL, &callbacks, fmi2False, fmi2False) == NULL,
           "fmi2Instantiate(wrong GUID)", cycle);
    expect(api->Instantiate(name, (fmi2Type)7, guid, NULL, &callbacks, fmi2False, fmi2False) == NULL,
           "fmi2Instantiate(unknown fmuType)", cycle);
}

/* One Co-Simulation life: steps with input derivatives, Jacobian, a step into the pitch limit. */
static void cs_cycle(const Api *api, const char *guid, unsigned long cycle)
{
    char name[32];
    fmi2CallbackFunctions callbacks;
    fmi2Component c;
    fmi2FMUstate saved = NULL;
    const fmi2ValueReference start_vr[4] = { 4u, 35u, 14u, 34u }; /* theta_dot, cs_max_step, f3, pitch_limit */
    const fmi2Real start_values[4] = { 2.0, 0.05, 0.5, 0.5 };
    const fmi2ValueReference der_vr[2] = { 12u, 19u };      /* f1, h_phi */
    const fmi2Integer order[2] = { 1, 1 };
    const fmi2Real der_values[2] = { 0.5, -0.2 };
    const fmi2ValueReference unknown[2] = { 10u, 25u }, known[2] = { 1u, 14u };
    const fmi2Real seed[2] = { 1.0, 0.5 };
    fmi2Real sens[2], t = 0.0, last = 0.0;
    fmi2Boolean terminated = fmi2False;
    int k;

    memset(&callbacks, 0, sizeof(callbacks));
    callbacks.logger = logger;
    snprintf(name, sizeof(name), "cs%lu", cycle);
    c = api->Instantiate(name, fmi2CoSimulation, guid, NULL, &callbacks, fmi2False, cycle % 2 == 1);
    expect(c != NULL, "fmi2Instantiate(CoSimulation)", cycle);
    if (c == NULL) {
        return;
    }
    expect(api->SetReal(c, start_vr, 4, start_values) == fmi2OK, "fmi2SetReal(CS start)", cycle);
    expect(api->SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK, "fmi2SetupExperiment(CS)", cycle);
    expect(api->EnterInitializationMode(c) == fmi2OK, "fmi2EnterInitializationMode(CS)", cycle);
    expect(api->ExitInitializationMode(c) == fmi2OK, "fmi2ExitInitializationMode(CS)", cycle);
    expect(api->SetRealInputDerivatives(c, der_vr, 2, order, der_values) == fmi2OK,
           "fmi2SetRealInputDerivatives", cycle);
    expect(api->GetFMUstate(c, &saved) == fmi2OK, "fmi2GetFMUstate(CS)", cycle);
    for (k = 0; k < 3; k++) {
        expect(api->DoStep(c, t, 0.003, fmi2True) == fmi2OK, "fmi2DoStep", cycle);
        t += 0.003;
    }
    expect(api->GetDirectionalDerivative(c, unknown, 2, known, 2, seed, sens) == fmi2OK,
           "fmi2GetDirectionalDerivative(CS)", cycle);
    /* theta' = 2 rad/s reaches pitch_limit = 0.5 rad within a second: Discard at the crossing */
    expect(api->DoStep(c, t, 1.0, fmi2True) == fmi2Discard, "fmi2DoStep(into the pitch limit)", cycle);
    expect(api->GetRealStatus(c, fmi2LastSuccessfulTime, &last) == fmi2OK && last > t && last < t + 1.0,
           "fmi2GetRealStatus(fmi2LastSuccessfulTime)", cycle);
    expect(api->GetBooleanStatus(c, fmi2Terminated, &terminated) == fmi2OK && terminated,
           "fmi2GetBooleanStatus(fmi2Terminated)", cycle);
    expect(api->SetFMUstate(c, saved) == fmi2OK, "fmi2SetFMUstate(CS)", cycle);
    expect(api->FreeFMUstate(c, &saved) == fmi2OK, "fmi2FreeFMUstate(CS)", cycle);
    expect(api->DoStep(c, 0.0, 0.003, fmi2True) == fmi2OK, "fmi2DoStep after restore", cycle);
    expect(api->Terminate(c) == fmi2OK, "fmi2Terminate(CS)", cycle);
    api->FreeInstance(c);
}

int main(int argc, char **argv)
{
    Api api;
    unsigned long cycles = 10000, i;
    int leak_on_purpose = 0, k;

    if (argc < 3) {
        fprintf(stderr, "usage: %s <library.so | -> <guid> [cycles] [--leak-on-purpose]\n", argv[0]);
        return 2;
    }
    for (k = 3; k < argc; k++) {
        if (strcmp(argv[k], "--leak-on-purpose") == 0) {
            leak_on_purpose = 1;
        } else {
            cycles = strtoul(argv[k], NULL, 10);
        }
    }
    memset(&api, 0, sizeof(api));
    if (load(&api, argv[1]) != 0) {
        return 2;
    }
    for (i = 0; i < cycles; i++) {
        one_cycle(&api, argv[2], i);
        cs_cycle(&api, argv[2], i);
    }
    if (leak_on_purpose) {
        void *volatile dropped = malloc(4242);
        dropped = NULL;
        (void)dropped;
    }
    printf("cycles=%lu messages=%lu failures=%lu\n", cycles, messages, failures);
    fflush(stdout);
    return failures == 0 ? 0 : 1;
}

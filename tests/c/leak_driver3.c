/*
 * Leak driver for TriRotorAttitude's FMI 3.0 binary: N cycles of a Model Exchange and a
 * Co-Simulation instance through the FMI 3.0 API (same usage as leak_driver.c).
 *
 *   leak_driver3 <library.so | -> <instantiation token> [cycles] [--leak-on-purpose]
 *
 * Each cycle: ME life (initialize, continuous-time mode, derivatives, directional and adjoint
 * derivatives, FMU state through its serialized form, an error and reset, free), a CS life (steps,
 * an early return at the pitch limit, restore, terminate, free) and refused instantiations.
 * Exit code 0: every call returned what it should; 1: one did not; 2: usage.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <dlfcn.h>

#include "fmi3Functions.h"

#define API_FUNCTIONS(X) \
    X(InstantiateModelExchange) X(InstantiateCoSimulation) X(InstantiateScheduledExecution) X(FreeInstance) \
    X(EnterInitializationMode) X(ExitInitializationMode) X(UpdateDiscreteStates) X(EnterContinuousTimeMode) \
    X(SetFloat64) X(GetFloat64) X(SetContinuousStates) X(GetContinuousStateDerivatives) \
    X(GetDirectionalDerivative) X(GetAdjointDerivative) X(GetFMUState) X(SetFMUState) X(FreeFMUState) \
    X(SerializedFMUStateSize) X(SerializeFMUState) X(DeserializeFMUState) X(Terminate) X(Reset) X(DoStep)

typedef struct {
#define FIELD(name) fmi3##name##TYPE *name;
    API_FUNCTIONS(FIELD)
#undef FIELD
} Api;

static unsigned long messages = 0;
static unsigned long failures = 0;

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env;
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
#define LINK(name) api->name = fmi3##name;
        API_FUNCTIONS(LINK)
#undef LINK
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
#define SYM(name)                                                                     \
    *(void **)(&api->name) = dlsym(handle, "fmi3" #name);                             \
    if (api->name == NULL) {                                                          \
        fprintf(stderr, "missing symbol fmi3%s\n", #name);                            \
        return -1;                                                                    \
    }
    API_FUNCTIONS(SYM)
#undef SYM
    return 0; /* the handle is kept open: valgrind then still knows the library's symbols */
}

static void expect(int condition, const char *what, unsigned long cycle)
{
    if (!condition) {
        if (failures < 10) {
            fprintf(stderr, "cycle %lu: unexpected result of %s\n", cycle, what);
        }
        failures++;
    }
}

static void me_cycle(const Api *api, const char *token, unsigned long cycle)
{
    fmi3Instance c;
    fmi3Boolean b[5];
    fmi3Float64 next, dx[10], sens[2], adj[2];
    fmi3FMUState saved = NULL, restored = NULL;
    fmi3Byte *bytes;
    size_t size = 0;
    const fmi3ValueReference inputs[3] = { 12u, 13u, 14u };
    const fmi3Float64 input_values[3] = { 1.0, 0.8, 1.2 };
    const fmi3ValueReference unknown[2] = { 9u, 22u }, known[2] = { 0u, 12u }, bad[1] = { 999u };
    const fmi3Float64 seed[2] = { 1.0, -0.5 };
    /* 6 attitude states, then the actuator states f1_motor, f2_motor, f3_motor, alpha_servo */
    const fmi3Float64 x[10] = { -0.4, 0.3, 0.35, 0.1, -0.2, 0.3, 0.9, 0.8, 1.0, 0.5 };

    c = api->InstantiateModelExchange("me", token, NULL, fmi3False, cycle % 2 == 0, NULL, logger);
    expect(c != NULL, "fmi3InstantiateModelExchange", cycle);
    if (c == NULL) {
        return;
    }
    expect(api->SetFloat64(c, inputs, 3, input_values, 3) == fmi3OK, "fmi3SetFloat64", cycle);
    expect(api->EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK, "EnterInit", cycle);
    expect(api->ExitInitializationMode(c) == fmi3OK, "ExitInit", cycle);
    expect(api->UpdateDiscreteStates(c, &b[0], &b[1], &b[2], &b[3], &b[4], &next) == fmi3OK, "Update", cycle);
    expect(api->EnterContinuousTimeMode(c) == fmi3OK, "EnterContinuousTimeMode", cycle);
    expect(api->SetContinuousStates(c, x, 10) == fmi3OK, "SetContinuousStates", cycle);
    expect(api->GetContinuousStateDerivatives(c, dx, 10) == fmi3OK, "GetContinuousStateDerivatives", cycle);
    expect(api->GetDirectionalDerivative(c, unknown, 2, known, 2, seed, 2, sens, 2) == fmi3OK, "Directional", cycle);
    expect(api->GetAdjointDerivative(c, unknown, 2, known, 2, seed, 2, adj, 2) == fmi3OK, "Adjoint", cycle);
    expect(api->GetFMUState(c, &saved) == fmi3OK, "GetFMUState", cycle);
    expect(api->SerializedFMUStateSize(c, saved, &size) == fmi3OK, "SerializedFMUStateSize", cycle);
    bytes = (fmi3Byte *)malloc(size);
    if (bytes != NULL) {
        expect(api->SerializeFMUState(c, saved, bytes, size) == fmi3OK, "SerializeFMUState", cycle);
        expect(api->DeserializeFMUState(c, bytes, size, &restored) == fmi3OK, "DeserializeFMUState", cycle);
        expect(api->SetFMUState(c, restored) == fmi3OK, "SetFMUState", cycle);
        free(bytes);
    }
    expect(api->FreeFMUState(c, &saved) == fmi3OK && saved == NULL, "FreeFMUState", cycle);
    expect(api->FreeFMUState(c, &restored) == fmi3OK && restored == NULL, "FreeFMUState", cycle);
    expect(api->GetFloat64(c, bad, 1, dx, 1) == fmi3Error, "fmi3GetFloat64(unknown vr)", cycle);
    expect(api->Reset(c) == fmi3OK, "fmi3Reset", cycle);
    api->FreeInstance(c);
}

static void cs_cycle(const Api *api, const char *token, unsigned long cycle)
{
    fmi3Instance c;
    fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
    fmi3Float64 last = 0.0, t = 0.0;
    fmi3FMUState saved = NULL;
    const fmi3ValueReference start_vr[4] = { 4u, 35u, 14u, 34u }; /* theta_dot, cs_max_step, f3, pitch_limit */
    const fmi3Float64 start_values[4] = { 2.0, 0.05, 0.5, 0.5 };
    int k;

    c = api->InstantiateCoSimulation("cs", token, NULL, fmi3False, cycle % 2 == 1, fmi3False, fmi3True, NULL, 0,
                                     NULL, logger, NULL);
    expect(c != NULL, "fmi3InstantiateCoSimulation", cycle);
    if (c == NULL) {
        return;
    }
    expect(api->SetFloat64(c, start_vr, 4, start_values, 4) == fmi3OK, "fmi3SetFloat64(CS)", cycle);
    expect(api->EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK, "EnterInit(CS)", cycle);
    expect(api->ExitInitializationMode(c) == fmi3OK, "ExitInit(CS)", cycle);
    expect(api->GetFMUState(c, &saved) == fmi3OK, "GetFMUState(CS)", cycle);
    for (k = 0; k < 3; k++) {
        expect(api->DoStep(c, t, 0.003, fmi3True, &event, &terminate, &early, &last) == fmi3OK && !early,
               "fmi3DoStep", cycle);
        t = last;
    }
    expect(api->DoStep(c, t, 1.0, fmi3True, &event, &terminate, &early, &last) == fmi3OK && early && terminate
           && last > t && last < t + 1.0, "fmi3DoStep(early return at the pitch limit)", cycle);
    expect(api->SetFMUState(c, saved) == fmi3OK, "SetFMUState(CS)", cycle);
    expect(api->FreeFMUState(c, &saved) == fmi3OK, "FreeFMUState(CS)", cycle);
    expect(api->Terminate(c) == fmi3OK, "fmi3Terminate(CS)", cycle);
    api->FreeInstance(c);

    /* refused instantiations allocate nothing */
    expect(api->InstantiateModelExchange("x", "{not-the-token}", NULL, fmi3False, fmi3True, NULL, logger) == NULL,
           "Instantiate(wrong token)", cycle);
    expect(api->InstantiateScheduledExecution("x", token, NULL, fmi3False, fmi3True, NULL, logger, NULL, NULL,
                                              NULL) == NULL, "InstantiateScheduledExecution", cycle);
}

int main(int argc, char **argv)
{
    Api api;
    unsigned long cycles = 10000, i;
    int leak_on_purpose = 0, k;

    if (argc < 3) {
        fprintf(stderr, "usage: %s <library.so | -> <instantiation token> [cycles] [--leak-on-purpose]\n", argv[0]);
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
        me_cycle(&api, argv[2], i);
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

/*
 * Leak driver for the SmcTdeController FMU: N instantiate/use/free cycles through the FMI 2.0 API,
 * the FMU's binary dlopen'ed (run under valgrind by tests/test_controller_fmu.py).
 *
 *   leak_driver <library.so> <guid> [cycles] [--leak-on-purpose]
 *
 * Each cycle: a wrong-GUID and a Model Exchange instantiation (refused), then one instance that
 * sets parameters, initializes, runs 20 samples (inputs set, outputs read, DoStep, applied-torque
 * feedback every 5th sample), takes an error path (a wrong step size), resets, runs again,
 * terminates and is freed. Exit code 0: every call returned what it should; 1: one did not; 2: usage.
 * "--leak-on-purpose" drops one allocation so that a test can prove valgrind is awake.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <dlfcn.h>

#include "fmi2Functions.h"

typedef struct {
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2DoStepTYPE *DoStep;
} Api;

static unsigned long messages = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    (void)name;
    (void)status;
    (void)category;
    (void)message;
    messages++;
}

static int failures = 0;

static void expect(int ok, const char *what, unsigned long cycle)
{
    if (!ok) {
        if (failures < 10) {
            fprintf(stderr, "cycle %lu: %s\n", cycle, what);
        }
        failures++;
    }
}

static void *load(void *lib, const char *name)
{
    void *f = dlsym(lib, name);
    if (f == NULL) {
        fprintf(stderr, "missing symbol %s\n", name);
        exit(2);
    }
    return f;
}

static void run_samples(const Api *api, fmi2Component c, double t0, int n, unsigned long cycle)
{
    const fmi2ValueReference in_vr[6] = {0, 1, 2, 3, 4, 5};
    const fmi2ValueReference out_vr[12] = {18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29};
    const fmi2ValueReference app_vr[3] = {15, 16, 17};
    const fmi2ValueReference valid_vr[1] = {49};
    double x[6], out[12], applied[3] = {0.01, -0.02, 0.03};
    int k, i;
    for (k = 0; k < n; k++) {
        fmi2Boolean on = (k % 5 == 4) ? fmi2True : fmi2False;
        for (i = 0; i < 6; i++) {
            x[i] = 0.1 * (double)(i + 1) / (double)(k + 1);
        }
        expect(api->SetReal(c, in_vr, 6, x) == fmi2OK, "SetReal(inputs)", cycle);
        expect(api->GetReal(c, out_vr, 12, out) == fmi2OK, "GetReal(outputs)", cycle);
        expect(api->SetBoolean(c, valid_vr, 1, &on) == fmi2OK, "SetBoolean(valid)", cycle);
        if (on) {
            expect(api->SetReal(c, app_vr, 3, applied) == fmi2OK, "SetReal(applied)", cycle);
        }
        expect(api->DoStep(c, t0 + 0.003 * k, 0.003, fmi2True) == fmi2OK, "DoStep", cycle);
    }
}

int main(int argc, char **argv)
{
    const fmi2ValueReference lam_vr[3] = {30, 31, 32};
    const fmi2ValueReference delay_vr[1] = {46};
    const double lam[3] = {8.0, 9.0, 10.0};
    const fmi2Integer delay[1] = {2};
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    unsigned long cycles = 100, cycle;
    int leak_on_purpose = 0;
    void *lib;
    Api api;

    if (argc < 3) {
        fprintf(stderr, "usage: %s <library.so> <guid> [cycles] [--leak-on-purpose]\n", argv[0]);
        return 2;
    }
    if (argc > 3) {
        cycles = strtoul(argv[3], NULL, 10);
    }
    leak_on_purpose = argc > 4 && strcmp(argv[4], "--leak-on-purpose") == 0;
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 2;
    }
    /* ISO C forbids object-to-function pointer casts; POSIX guarantees them for dlsym */
#define LOAD(field, name) *(void **)(&api.field) = load(lib, name)
    LOAD(Instantiate, "fmi2Instantiate");
    LOAD(FreeInstance, "fmi2FreeInstance");
    LOAD(SetupExperiment, "fmi2SetupExperiment");
    LOAD(EnterInitializationMode, "fmi2EnterInitializationMode");
    LOAD(ExitInitializationMode, "fmi2ExitInitializationMode");
    LOAD(Terminate, "fmi2Terminate");
    LOAD(Reset, "fmi2Reset");
    LOAD(GetReal, "fmi2GetReal");
    LOAD(SetReal, "fmi2SetReal");
    LOAD(SetInteger, "fmi2SetInteger");
    LOAD(SetBoolean, "fmi2SetBoolean");
    LOAD(DoStep, "fmi2DoStep");
#undef LOAD

    for (cycle = 0; cycle < cycles; cycle++) {
        fmi2Component c;
        expect(api.Instantiate("bad", fmi2CoSimulation, "{not-the-guid}", NULL, &callbacks, fmi2False, fmi2False)
                   == NULL, "wrong GUID accepted", cycle);
        expect(api.Instantiate("me", fmi2ModelExchange, argv[2], NULL, &callbacks, fmi2False, fmi2False) == NULL,
               "Model Exchange accepted", cycle);
        c = api.Instantiate("controller", fmi2CoSimulation, argv[2], NULL, &callbacks, fmi2False, fmi2False);
        if (c == NULL) {
            expect(0, "Instantiate", cycle);
            continue;
        }
        expect(api.SetReal(c, lam_vr, 3, lam) == fmi2OK, "SetReal(lam)", cycle);
        expect(api.SetInteger(c, delay_vr, 1, delay) == fmi2OK, "SetInteger(delay)", cycle);
        expect(api.SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK, "SetupExperiment", cycle);
        expect(api.EnterInitializationMode(c) == fmi2OK, "EnterInitializationMode", cycle);
        expect(api.ExitInitializationMode(c) == fmi2OK, "ExitInitializationMode", cycle);
        run_samples(&api, c, 0.0, 20, cycle);
        expect(api.DoStep(c, 0.06, 0.001, fmi2True) == fmi2Error, "a wrong step size accepted", cycle);
        expect(api.Reset(c) == fmi2OK, "Reset", cycle);
        expect(api.SetupExperiment(c, fmi2False, 0.0, 1.0, fmi2True, 2.0) == fmi2OK, "SetupExperiment 2", cycle);
        expect(api.EnterInitializationMode(c) == fmi2OK, "EnterInitializationMode 2", cycle);
        expect(api.ExitInitializationMode(c) == fmi2OK, "ExitInitializationMode 2", cycle);
        run_samples(&api, c, 1.0, 10, cycle);
        expect(api.Terminate(c) == fmi2OK, "Terminate", cycle);
        api.FreeInstance(c);
    }
    if (leak_on_purpose) {
        void *volatile dropped = malloc(4242); /* volatile: the compiler keeps the allocation */
        dropped = NULL;
        (void)dropped;
    }
    printf("cycles=%lu messages=%lu failures=%d\n", cycles, messages, failures);
    dlclose(lib);
    return failures == 0 ? 0 : 1;
}

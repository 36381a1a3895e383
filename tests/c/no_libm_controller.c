/*
 * Runs a controller FMU binary (FMI 2.0 Co-Simulation) in a process without libm: this program is
 * linked without -lm and checks that libm is not loaded before it opens the FMU. It feeds 300
 * samples of a fixed input sequence and prints the commands (tau_phi..psi, f1..f3) of every sample.
 *
 *   no_libm_controller BINARY GUID     -> "libm_before=0 libm_after=<0|1>", then one line a sample
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...)
{
    (void)e;
    (void)n;
    (void)c;
    fprintf(stderr, "[%d] %s\n", (int)s, m);
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name)

int main(int argc, char **argv)
{
    const int before = dlopen("libm.so.6", RTLD_NOW | RTLD_NOLOAD) != NULL;
    void *lib;
    fmi2CallbackFunctions cb = {logger, NULL, NULL, NULL, NULL};
    fmi2ValueReference in[15], out[6] = {18, 19, 20, 21, 22, 23};
    fmi2Real u[15], y[6];
    fmi2Component c;
    int k, i;
    if (argc < 3 || (lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL)) == NULL) {
        fprintf(stderr, "cannot load %s: %s\n", argc > 1 ? argv[1] : "(none)", dlerror());
        return 2;
    }
    {
        LOAD(fmi2Instantiate);
        LOAD(fmi2SetupExperiment);
        LOAD(fmi2EnterInitializationMode);
        LOAD(fmi2ExitInitializationMode);
        LOAD(fmi2SetReal);
        LOAD(fmi2GetReal);
        LOAD(fmi2DoStep);
        LOAD(fmi2FreeInstance);
        printf("libm_before=%d libm_after=%d\n", before, dlopen("libm.so.6", RTLD_NOW | RTLD_NOLOAD) != NULL);
        c = fmi2Instantiate("c", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
        if (c == NULL || fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK
            || fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) {
            return 3;
        }
        for (i = 0; i < 15; i++) {
            in[i] = (fmi2ValueReference)i;
        }
        for (k = 0; k < 300; k++) {
            /* a slow attitude wobble and a reference step: every branch of the law is exercised */
            for (i = 0; i < 15; i++) {
                u[i] = 0.0;
            }
            u[0] = 0.2 * (k % 50) / 50.0 - 0.1;
            u[1] = -0.05 + 0.001 * (k % 37);
            u[2] = 0.3 - 0.002 * k;
            u[3] = 0.01 * (k % 7) - 0.03;
            u[4] = 0.02;
            u[5] = -0.01 * (k % 5);
            u[6] = k < 100 ? 0.0 : 0.1;
            u[8] = 0.2;
            if (fmi2SetReal(c, in, 15, u) != fmi2OK || fmi2GetReal(c, out, 6, y) != fmi2OK
                || fmi2DoStep(c, k * 0.003, 0.003, fmi2True) != fmi2OK) {
                return 4;
            }
            printf("%.17g %.17g %.17g %.17g %.17g %.17g\n", y[0], y[1], y[2], y[3], y[4], y[5]);
        }
        fmi2FreeInstance(c);
    }
    return 0;
}

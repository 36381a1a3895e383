/*
 * A minimal C importer that never loads libm: it dlopens an FMU binary (RTLD_NOW, so every
 * undefined symbol must resolve at load time), instantiates it as Model Exchange, sets a state and
 * inputs, and prints the state derivatives and the rotor torques with 17 digits.
 *
 *   no_libm_importer <library.so> <2|3> <guid>
 *
 * Built without -lm (the test checks that libm is not among its dependencies), it reproduces the
 * importer of issue 10 in which a binary rebuilt by fmpy's CMake failed with "undefined symbol:
 * sincos". Exit code 0: loaded and computed; 1: load or call failed; 2: usage.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <dlfcn.h>

#include "fmi2Functions.h"
#include "fmi3FunctionTypes.h"

static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                    fmi2String message, ...)
{
    (void)env;
    (void)name;
    (void)category;
    fprintf(stderr, "[%d] %s\n", (int)status, message);
}

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env;
    (void)category;
    fprintf(stderr, "[%d] %s\n", (int)status, message);
}

#define SYM(type, var, name)                                                   \
    type *var;                                                                 \
    *(void **)(&var) = dlsym(handle, name);                                    \
    if (var == NULL) {                                                         \
        fprintf(stderr, "missing symbol %s\n", name);                          \
        return 1;                                                              \
    }

static const unsigned int input_vr[4] = { 12u, 13u, 14u, 15u }; /* f1, f2, f3, alpha */
static const double input_value[4] = { 1.2, 0.7, 1.6, 0.4 };
/* 6 attitude states, then the actuator states f1_motor, f2_motor, f3_motor, alpha_servo */
static const double x[10] = { -0.4363, 0.3142, 0.3491, 0.3, -0.2, 0.5, 1.2, 0.7, 1.6, 0.4 };
static const unsigned int tau_vr[3] = { 22u, 23u, 24u };

static void print(const double *dx, const double *tau)
{
    int i;
    for (i = 0; i < 10; i++) {
        printf("%.17g ", dx[i]);
    }
    for (i = 0; i < 3; i++) {
        printf("%.17g%s", tau[i], i < 2 ? " " : "\n");
    }
}

static int run2(void *handle, const char *guid)
{
    fmi2CallbackFunctions cb;
    fmi2Component c;
    fmi2EventInfo info;
    double dx[10], tau[3];
    SYM(fmi2InstantiateTYPE, instantiate, "fmi2Instantiate")
    SYM(fmi2SetRealTYPE, set_real, "fmi2SetReal")
    SYM(fmi2GetRealTYPE, get_real, "fmi2GetReal")
    SYM(fmi2SetupExperimentTYPE, setup, "fmi2SetupExperiment")
    SYM(fmi2EnterInitializationModeTYPE, enter_init, "fmi2EnterInitializationMode")
    SYM(fmi2ExitInitializationModeTYPE, exit_init, "fmi2ExitInitializationMode")
    SYM(fmi2NewDiscreteStatesTYPE, new_discrete, "fmi2NewDiscreteStates")
    SYM(fmi2EnterContinuousTimeModeTYPE, enter_ct, "fmi2EnterContinuousTimeMode")
    SYM(fmi2SetContinuousStatesTYPE, set_states, "fmi2SetContinuousStates")
    SYM(fmi2GetDerivativesTYPE, get_derivatives, "fmi2GetDerivatives")
    SYM(fmi2FreeInstanceTYPE, free_instance, "fmi2FreeInstance")

    memset(&cb, 0, sizeof(cb));
    cb.logger = logger2;
    c = instantiate("nolibm", fmi2ModelExchange, guid, NULL, &cb, fmi2False, fmi2False);
    if (c == NULL || set_real(c, input_vr, 4, input_value) != fmi2OK || setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0)
        || enter_init(c) || exit_init(c) || new_discrete(c, &info) || enter_ct(c) || set_states(c, x, 10)
        || get_derivatives(c, dx, 10) || get_real(c, tau_vr, 3, tau)) {
        fprintf(stderr, "an FMI 2.0 call failed\n");
        return 1;
    }
    print(dx, tau);
    free_instance(c);
    return 0;
}

static int run3(void *handle, const char *guid)
{
    fmi3Instance c;
    fmi3Boolean b[5];
    double next, dx[10], tau[3];
    SYM(fmi3InstantiateModelExchangeTYPE, instantiate, "fmi3InstantiateModelExchange")
    SYM(fmi3SetFloat64TYPE, set_real, "fmi3SetFloat64")
    SYM(fmi3GetFloat64TYPE, get_real, "fmi3GetFloat64")
    SYM(fmi3EnterInitializationModeTYPE, enter_init, "fmi3EnterInitializationMode")
    SYM(fmi3ExitInitializationModeTYPE, exit_init, "fmi3ExitInitializationMode")
    SYM(fmi3UpdateDiscreteStatesTYPE, update, "fmi3UpdateDiscreteStates")
    SYM(fmi3EnterContinuousTimeModeTYPE, enter_ct, "fmi3EnterContinuousTimeMode")
    SYM(fmi3SetContinuousStatesTYPE, set_states, "fmi3SetContinuousStates")
    SYM(fmi3GetContinuousStateDerivativesTYPE, get_derivatives, "fmi3GetContinuousStateDerivatives")
    SYM(fmi3FreeInstanceTYPE, free_instance, "fmi3FreeInstance")

    c = instantiate("nolibm", guid, NULL, fmi3False, fmi3True, NULL, logger3);
    if (c == NULL || set_real(c, input_vr, 4, input_value, 4) != fmi3OK
        || enter_init(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) || exit_init(c)
        || update(c, &b[0], &b[1], &b[2], &b[3], &b[4], &next) || enter_ct(c) || set_states(c, x, 10)
        || get_derivatives(c, dx, 10) || get_real(c, tau_vr, 3, tau, 3)) {
        fprintf(stderr, "an FMI 3.0 call failed\n");
        return 1;
    }
    print(dx, tau);
    free_instance(c);
    return 0;
}

int main(int argc, char **argv)
{
    void *handle;
    if (argc != 4 || (strcmp(argv[2], "2") != 0 && strcmp(argv[2], "3") != 0)) {
        fprintf(stderr, "usage: %s <library.so> <2|3> <guid>\n", argv[0]);
        return 2;
    }
    handle = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (handle == NULL) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 1;
    }
    /* the handle stays open: the process ends right after */
    return strcmp(argv[2], "2") == 0 ? run2(handle, argv[3]) : run3(handle, argv[3]);
}

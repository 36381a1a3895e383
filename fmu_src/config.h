/*
 * Per-model configuration of the TriRotorAttitude FMU (the plant), for the FMI layer in fmi/.
 *
 * The value references below are part of the FMU's public interface: the harness and
 * modelDescription.xml (FMI 2.0) and modelDescription-fmi3.xml (FMI 3.0) hard-code them.
 * Never renumber; only append.
 */
#ifndef TRIROTOR_CONFIG_H
#define TRIROTOR_CONFIG_H

#define MODEL_IDENTIFIER_STRING "TriRotorAttitude"

/* Must equal the guid attribute of modelDescription.xml and the instantiationToken of
 * modelDescription-fmi3.xml (the build checks both). */
#define MODEL_GUID "{d522ec3b-47d6-48dc-b413-c16f01d79cd1}"

/* Number of continuous states and of event indicators. The state vector is the 6 attitude states
 * (phi .. psi_dot) followed by the 4 actuator states (f1_motor, f2_motor, f3_motor, alpha_servo),
 * always declared: with a zero lag an actuator state is inert (derivative 0, enters nothing). */
#define MODEL_NX 10
#define MODEL_NX_ATTITUDE 6
#define MODEL_NZ 0

typedef enum {
    /* continuous states (causality output, initial exact) */
    VR_PHI = 0,
    VR_THETA = 1,
    VR_PSI = 2,
    VR_PHI_DOT = 3,
    VR_THETA_DOT = 4,
    VR_PSI_DOT = 5,
    /* state derivatives (causality local) */
    VR_DER_PHI = 6,
    VR_DER_THETA = 7,
    VR_DER_PSI = 8,
    VR_DER_PHI_DOT = 9,
    VR_DER_THETA_DOT = 10,
    VR_DER_PSI_DOT = 11,
    /* inputs */
    VR_F1 = 12,
    VR_F2 = 13,
    VR_F3 = 14,
    VR_ALPHA = 15,
    VR_TAU_D_PHI = 16,
    VR_TAU_D_THETA = 17,
    VR_TAU_D_PSI = 18,
    VR_H_PHI = 19,
    VR_H_THETA = 20,
    VR_H_PSI = 21,
    /* calculated outputs */
    VR_TAU_PHI = 22,
    VR_TAU_THETA = 23,
    VR_TAU_PSI = 24,
    VR_P = 25,
    VR_Q = 26,
    VR_R = 27,
    /* fixed parameters */
    VR_IX = 28,
    VR_IY = 29,
    VR_IZ = 30,
    VR_L1 = 31,
    VR_L2 = 32,
    VR_L3 = 33,
    VR_PITCH_LIMIT = 34,
    /* numerical parameter of the Co-Simulation interfaces (appended in version 2 of the FMU) */
    VR_CS_MAX_STEP = 35,
    /* the independent variable (FMI 3.0 requires one; declared in both versions) */
    VR_TIME = 36,
    /* actuator limits and lags (appended in version 3 of the FMU; ideal defaults) */
    VR_F_MIN = 37,
    VR_F_MAX = 38,
    VR_TAU_MOTOR = 39,
    VR_ALPHA_MIN = 40,
    VR_ALPHA_MAX = 41,
    VR_ALPHA_RATE_MAX = 42,
    VR_TAU_SERVO = 43,
    /* applied thrusts and tilt (calculated outputs) */
    VR_F1_APPLIED = 44,
    VR_F2_APPLIED = 45,
    VR_F3_APPLIED = 46,
    VR_ALPHA_APPLIED = 47,
    /* actuator states (causality local, initial calculated: the saturated commands) */
    VR_F1_MOTOR = 48,
    VR_F2_MOTOR = 49,
    VR_F3_MOTOR = 50,
    VR_ALPHA_SERVO = 51,
    /* their derivatives */
    VR_DER_F1_MOTOR = 52,
    VR_DER_F2_MOTOR = 53,
    VR_DER_F3_MOTOR = 54,
    VR_DER_ALPHA_SERVO = 55,
    /* initial-state parameters phi_0 .. psi_dot_0 (appended in version 4 of the FMU): the start values
     * of the states phi .. psi_dot under a parameter's name, for importers that set parameters and
     * inputs only (libcosim); a state's start value and its parameter are one number (model.h) */
    VR_PHI_0 = 56,
    VR_THETA_0 = 57,
    VR_PSI_0 = 58,
    VR_PHI_DOT_0 = 59,
    VR_THETA_DOT_0 = 60,
    VR_PSI_DOT_0 = 61,
    VR_COUNT = 62
} ValueReference;

/* Inputs in value-reference order (f1 .. h_psi): the ones fmi2SetRealInputDerivatives accepts. */
#define MODEL_NU 10

/* Capabilities (fmi/instance.h): Model Exchange and Co-Simulation, FMU states, exact Jacobians,
 * first-order input interpolation, Event Mode in FMI 3.0 Co-Simulation, time in FMI 2.0 too. */
#define MODEL_ME 1
#define MODEL_FMU_STATE 1
#define MODEL_JACOBIANS 1
#define MODEL_INTERPOLATE_INPUTS 1
#define MODEL_EVENT_MODE 1
#define MODEL_FMI2_TIME 1

/* Everything an instance of the model holds (model.h). */
typedef struct TriRotorModel ModelData;
#include "model.h"

#endif /* TRIROTOR_CONFIG_H */

/*
 * Configuration of the SmcTdeController FMU for the FMI layer (../fmi/instance.h): identifiers,
 * capabilities, value references and the instance data.
 *
 * The value references are the FMU's public interface (modelDescription.xml, the harness's
 * default variable mapping and tests use the names; tools store the numbers): never renumber,
 * only append. They are unique across all types.
 */
#ifndef CTL_CONFIG_H
#define CTL_CONFIG_H

#include "smc_tde.h"

#define MODEL_IDENTIFIER_STRING "SmcTdeController"

/* Must equal the guid attribute of modelDescription.xml and the instantiationToken of
 * modelDescription-fmi3.xml (the build checks both). */
#define MODEL_GUID "{06b6c02e-3eed-4ede-b56c-b2ed7b8f698e}"

/* Capabilities (../fmi/instance.h): none of them. Co-Simulation only, one sample a step; no FMU
 * states, no Jacobians, no input interpolation, no events; time only in FMI 3.0 (which requires it). */

typedef enum {
    /* inputs: the plant's outputs (measured state) */
    CVR_PHI = 0,
    CVR_THETA = 1,
    CVR_PSI = 2,
    CVR_PHI_DOT = 3,
    CVR_THETA_DOT = 4,
    CVR_PSI_DOT = 5,
    /* inputs: the reference x1d, x2d, x2d_dot */
    CVR_PHI_REF = 6,
    CVR_THETA_REF = 7,
    CVR_PSI_REF = 8,
    CVR_PHI_DOT_REF = 9,
    CVR_THETA_DOT_REF = 10,
    CVR_PSI_DOT_REF = 11,
    CVR_PHI_DDOT_REF = 12,
    CVR_THETA_DDOT_REF = 13,
    CVR_PSI_DDOT_REF = 14,
    /* inputs: applied-torque feedback (used when tau_applied_valid is true at DoStep) */
    CVR_TAU_PHI_APPLIED = 15,
    CVR_TAU_THETA_APPLIED = 16,
    CVR_TAU_PSI_APPLIED = 17,
    /* outputs */
    CVR_TAU_PHI = 18,
    CVR_TAU_THETA = 19,
    CVR_TAU_PSI = 20,
    CVR_F1 = 21,
    CVR_F2 = 22,
    CVR_F3 = 23,
    CVR_S_PHI = 24,
    CVR_S_THETA = 25,
    CVR_S_PSI = 26,
    CVR_H_HAT_PHI = 27,
    CVR_H_HAT_THETA = 28,
    CVR_H_HAT_PSI = 29,
    /* fixed Real parameters */
    CVR_LAM_PHI = 30,
    CVR_LAM_THETA = 31,
    CVR_LAM_PSI = 32,
    CVR_K_PHI = 33,
    CVR_K_THETA = 34,
    CVR_K_PSI = 35,
    CVR_TS = 36,
    CVR_IX = 37,
    CVR_IY = 38,
    CVR_IZ = 39,
    CVR_L1 = 40,
    CVR_L2 = 41,
    CVR_L3 = 42,
    CVR_ALPHA = 43,
    CVR_PHI_B = 44,
    CVR_COS_THETA_MIN = 45,
    CTL_N_REAL = 46,
    /* fixed Integer parameter: the TDE delay n = L / Ts in samples */
    CVR_DELAY_SAMPLES = 46,
    /* fixed Enumeration parameter: 1 sign, 2 sat, 3 tanh (SMC_TDE_SIGN + 1, ...) */
    CVR_SWITCHING = 47,
    /* fixed Boolean parameter */
    CVR_USE_TDE = 48,
    /* Boolean input: tau_*_applied are valid for the current sample */
    CVR_TAU_APPLIED_VALID = 49,
    /* FMI 3.0's independent variable (FMI 2.0 declares none) */
    CVR_TIME = 50,
    /* fixed Integer parameter: the switching function as an Integer (1 sign, 2 sat, 3 tanh), for
     * importers that set no Enumeration (libcosim, ecos); one number with `switching` (the later
     * Set wins) */
    CVR_SWITCHING_CODE = 51,
    VR_COUNT = 52
} CtlValueReference;

#define CTL_N_INPUTS 15  /* the inputs the torque depends on: CVR_PHI .. CVR_PSI_DDOT_REF */
#define CTL_N_OUTPUTS 12 /* CVR_TAU_PHI .. CVR_H_HAT_PSI */

/*
 * Everything an instance holds; Reset restores all of it. Sample semantics (docs/controller_fmu.md):
 *   - the instance is at sample k, time t_k = startTime + k Ts;
 *   - the outputs are the controller's command u_k for the inputs set at t_k: the first getter of
 *     an output after an input was set runs the control law on a scratch copy of the controller
 *     (direct feedthrough); until an input is set again the outputs hold their values, so after
 *     DoStep they still show u_k (zero-order hold) until the inputs of t_(k+1) arrive;
 *   - DoStep(t_k, Ts) commits sample k (with the inputs held at their last values when none was set
 *     since), reports tau_*_applied to the TDE when tau_applied_valid is true, and moves to k+1.
 */
typedef struct {
    unsigned long long k;         /* sample index: time t_k = start_time + k Ts */
    double real[CTL_N_REAL];      /* Real inputs and parameters by value reference (outputs unused) */
    double out[CTL_N_OUTPUTS];    /* the outputs shown: tau, f, S, h_hat of the last evaluation */
    int delay_samples;            /* n = L / Ts */
    int switching;                /* 1 sign, 2 sat, 3 tanh (the variables switching and switching_code) */
    int use_tde;                  /* 0 / 1 */
    int tau_applied_valid;        /* 0 / 1 */
    int params_dirty;             /* a parameter was set since the controller was initialised */
    int inputs_changed;           /* an input was set since the last evaluation */
    int pending_ok;               /* `pending` holds sample k for the current inputs */
    int ready;                    /* `committed` was initialised with the current parameters */
    smc_tde_controller committed; /* the controller after sample k-1 */
    smc_tde_controller pending;   /* scratch: the controller after sample k (not yet committed) */
} ModelData;

#endif /* CTL_CONFIG_H */

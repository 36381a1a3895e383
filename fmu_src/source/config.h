/*
 * Configuration of the SignalSource FMU for the FMI layer (../fmi/instance.h): identifiers,
 * capabilities, value references and the instance data.
 *
 * The FMU plays a table of sampled values: resources/signals.csv, read at instantiation (format in
 * source.c and docs/fmu.md). Its outputs carry the names of the inputs they drive: the references
 * and their derivatives of the controller FMU, the disturbances of the plant FMU. The value
 * references are the FMU's public interface: never renumber, only append.
 */
#ifndef SOURCE_CONFIG_H
#define SOURCE_CONFIG_H

#include <stddef.h>

#define MODEL_IDENTIFIER_STRING "SignalSource"

/* Must equal the guid attribute of modelDescription.xml and the instantiationToken of
 * modelDescription-fmi3.xml (the build checks both). */
#define MODEL_GUID "{5b1f2b3e-8d0c-4c67-9a43-2f6e1d7c9a10}"

/* The table in the FMU's resources/ folder. */
#define SOURCE_TABLE_FILE "signals.csv"

/* Capabilities (../fmi/instance.h): resources only. Co-Simulation, no states, no FMU states, no
 * Jacobians, no events; time only in FMI 3.0. */
#define MODEL_RESOURCES 1

typedef enum {
    /* outputs: the controller FMU's reference inputs */
    SVR_PHI_REF = 0,
    SVR_THETA_REF = 1,
    SVR_PSI_REF = 2,
    SVR_PHI_DOT_REF = 3,
    SVR_THETA_DOT_REF = 4,
    SVR_PSI_DOT_REF = 5,
    SVR_PHI_DDOT_REF = 6,
    SVR_THETA_DDOT_REF = 7,
    SVR_PSI_DDOT_REF = 8,
    /* outputs: the plant FMU's disturbance inputs */
    SVR_TAU_D_PHI = 9,
    SVR_TAU_D_THETA = 10,
    SVR_TAU_D_PSI = 11,
    SVR_H_PHI = 12,
    SVR_H_THETA = 13,
    SVR_H_PSI = 14,
    SOURCE_NY = 15,
    /* Integer parameter: 0 sample-and-hold, 1 linear interpolation between rows */
    SVR_INTERPOLATION = 15,
    /* FMI 3.0's independent variable (FMI 2.0 declares none) */
    SVR_TIME = 16,
    VR_COUNT = 17
} SourceValueReference;

typedef struct {
    int interpolation;  /* 0 hold, 1 linear */
    size_t n_rows;      /* >= 1 */
    double *rows;       /* n_rows x (1 + SOURCE_NY), row-major: time [s], then the outputs */
} ModelData;

#endif /* SOURCE_CONFIG_H */

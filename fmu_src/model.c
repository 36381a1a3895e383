/*
 * Tri-rotor UAV attitude model: physics core (see model.h).
 *
 *   J W Theta'' + J W' Theta' + (W Theta') x (J W Theta') = tau + tau_d          eq. (1)
 *   => Theta'' = (J W)^-1 (tau + tau_d - J W' Theta' - w x J w) + h,  w = W Theta'  eq. (8)
 *
 * with W(phi, theta) from eq. (2) (det W = cos theta) and the rotor torques of eqs. (3)-(5).
 * The paper's printed f(x) has J W Theta' where eq. (1) has J W' Theta'; eq. (1) is used.
 */
#include <math.h>

#include "model.h"

#define HALF_PI 1.5707963267948966

static const char *const variable_names[VR_COUNT] = {
    "phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot",
    "der(phi)", "der(theta)", "der(psi)", "der(phi_dot)", "der(theta_dot)", "der(psi_dot)",
    "f1", "f2", "f3", "alpha",
    "tau_d_phi", "tau_d_theta", "tau_d_psi",
    "h_phi", "h_theta", "h_psi",
    "tau_phi", "tau_theta", "tau_psi",
    "p", "q", "r",
    "Ix", "Iy", "Iz", "l1", "l2", "l3", "pitch_limit"
};

void model_set_start_values(TriRotorModel *m)
{
    int i;
    for (i = 0; i < MODEL_NX; i++) {
        m->x[i] = 0.0;
    }
    for (i = 0; i < 3; i++) {
        m->f[i] = 0.0;
        m->tau_d[i] = 0.0;
        m->h[i] = 0.0;
    }
    m->alpha = MODEL_DEFAULT_ALPHA;
    m->Ix = MODEL_DEFAULT_IX;
    m->Iy = MODEL_DEFAULT_IY;
    m->Iz = MODEL_DEFAULT_IZ;
    m->l1 = MODEL_DEFAULT_L1;
    m->l2 = MODEL_DEFAULT_L2;
    m->l3 = MODEL_DEFAULT_L3;
    m->pitch_limit = MODEL_DEFAULT_PITCH_LIMIT;
}

int model_is_valid_vr(unsigned int vr)
{
    return vr < (unsigned int)VR_COUNT;
}

VariableKind model_variable_kind(unsigned int vr)
{
    if (vr <= VR_PSI_DOT) {
        return VAR_STATE;
    }
    if (vr <= VR_DER_PSI_DOT) {
        return VAR_DERIVATIVE;
    }
    if (vr <= VR_H_PSI) {
        return VAR_INPUT;
    }
    if (vr <= VR_R) {
        return VAR_OUTPUT;
    }
    return VAR_PARAMETER;
}

const char *model_variable_name(unsigned int vr)
{
    return model_is_valid_vr(vr) ? variable_names[vr] : "?";
}

const char *model_variable_constraint(unsigned int vr)
{
    switch (vr) {
    case VR_IX:
    case VR_IY:
    case VR_IZ:
        return "a moment of inertia must be finite and > 0";
    case VR_L1:
    case VR_L2:
    case VR_L3:
        return "an arm length must be finite and > 0";
    case VR_PITCH_LIMIT:
        return "pitch_limit must satisfy 0 < pitch_limit < pi/2";
    default:
        return "the value must be finite";
    }
}

ModelStatus model_check_value(unsigned int vr, double value)
{
    if (!model_is_valid_vr(vr)) {
        return MODEL_UNKNOWN_VR;
    }
    if (!isfinite(value)) {
        return MODEL_INVALID_VALUE;
    }
    switch (vr) {
    case VR_IX:
    case VR_IY:
    case VR_IZ:
    case VR_L1:
    case VR_L2:
    case VR_L3:
        return value > 0.0 ? MODEL_OK : MODEL_INVALID_VALUE;
    case VR_PITCH_LIMIT:
        return (value > 0.0 && value < HALF_PI) ? MODEL_OK : MODEL_INVALID_VALUE;
    default:
        return MODEL_OK;
    }
}

/* Where each stored variable lives inside TriRotorModel; NOT_STORED for calculated ones. */
#define NOT_STORED ((size_t)-1)
#define STATE_AT(i) (offsetof(TriRotorModel, x) + (i) * sizeof(double))
#define F_AT(i) (offsetof(TriRotorModel, f) + (i) * sizeof(double))
#define TAU_D_AT(i) (offsetof(TriRotorModel, tau_d) + (i) * sizeof(double))
#define H_AT(i) (offsetof(TriRotorModel, h) + (i) * sizeof(double))

static const size_t stored_offsets[VR_COUNT] = {
    STATE_AT(0), STATE_AT(1), STATE_AT(2), STATE_AT(3), STATE_AT(4), STATE_AT(5),
    NOT_STORED, NOT_STORED, NOT_STORED, NOT_STORED, NOT_STORED, NOT_STORED,
    F_AT(0), F_AT(1), F_AT(2), offsetof(TriRotorModel, alpha),
    TAU_D_AT(0), TAU_D_AT(1), TAU_D_AT(2),
    H_AT(0), H_AT(1), H_AT(2),
    NOT_STORED, NOT_STORED, NOT_STORED,
    NOT_STORED, NOT_STORED, NOT_STORED,
    offsetof(TriRotorModel, Ix), offsetof(TriRotorModel, Iy), offsetof(TriRotorModel, Iz),
    offsetof(TriRotorModel, l1), offsetof(TriRotorModel, l2), offsetof(TriRotorModel, l3),
    offsetof(TriRotorModel, pitch_limit)
};

static int is_stored(unsigned int vr)
{
    return model_is_valid_vr(vr) && stored_offsets[vr] != NOT_STORED;
}

static double stored_value(const TriRotorModel *m, unsigned int vr)
{
    const double *slot = (const double *)(const void *)((const char *)m + stored_offsets[vr]);
    return *slot;
}

ModelStatus model_set_real(TriRotorModel *m, unsigned int vr, double value)
{
    double *slot;
    ModelStatus status = model_check_value(vr, value);
    if (status != MODEL_OK) {
        return status;
    }
    if (!is_stored(vr)) {
        return MODEL_INVALID_VALUE; /* calculated variables cannot be stored */
    }
    slot = (double *)(void *)((char *)m + stored_offsets[vr]);
    *slot = value;
    return MODEL_OK;
}

ModelStatus model_get_real(const TriRotorModel *m, unsigned int vr, double *value)
{
    double v3[3];
    double dx[MODEL_NX];
    ModelStatus status;

    if (!model_is_valid_vr(vr)) {
        return MODEL_UNKNOWN_VR;
    }
    switch (model_variable_kind(vr)) {
    case VAR_DERIVATIVE:
        status = model_derivatives(m, dx);
        if (status != MODEL_OK) {
            return status;
        }
        *value = dx[vr - VR_DER_PHI];
        return MODEL_OK;
    case VAR_OUTPUT:
        if (vr <= VR_TAU_PSI) {
            model_torques(m, v3);
            *value = v3[vr - VR_TAU_PHI];
        } else {
            model_body_rates(m, v3);
            *value = v3[vr - VR_P];
        }
        return MODEL_OK;
    default:
        *value = stored_value(m, vr);
        return MODEL_OK;
    }
}

int model_is_consistent(const TriRotorModel *m)
{
    unsigned int vr;
    for (vr = 0; vr < (unsigned int)VR_COUNT; vr++) {
        if (is_stored(vr) && model_check_value(vr, stored_value(m, vr)) != MODEL_OK) {
            return 0;
        }
    }
    return 1;
}

void model_get_states(const TriRotorModel *m, double x[MODEL_NX])
{
    int i;
    for (i = 0; i < MODEL_NX; i++) {
        x[i] = m->x[i];
    }
}

void model_set_states(TriRotorModel *m, const double x[MODEL_NX])
{
    int i;
    for (i = 0; i < MODEL_NX; i++) {
        m->x[i] = x[i];
    }
}

int model_is_singular(const TriRotorModel *m)
{
    /* written so that a NaN theta also counts as singular */
    return !(fabs(m->x[1]) < m->pitch_limit);
}

void model_torques(const TriRotorModel *m, double tau[3])
{
    const double f1 = m->f[0], f2 = m->f[1], f3 = m->f[2];
    tau[0] = m->l2 * (f1 - f2);                                    /* eq. (3) */
    tau[1] = -m->l1 * (f1 + f2) + m->l3 * f3 * cos(m->alpha);      /* eq. (4) */
    tau[2] = -m->l3 * f3 * sin(m->alpha);                          /* eq. (5) */
}

void model_body_rates(const TriRotorModel *m, double w[3])
{
    const double sphi = sin(m->x[0]), cphi = cos(m->x[0]);
    const double sth = sin(m->x[1]), cth = cos(m->x[1]);
    const double dphi = m->x[3], dth = m->x[4], dpsi = m->x[5];
    w[0] = dphi - sth * dpsi;
    w[1] = cphi * dth + cth * sphi * dpsi;
    w[2] = -sphi * dth + cth * cphi * dpsi;
}

ModelStatus model_derivatives(const TriRotorModel *m, double dx[MODEL_NX])
{
    double sphi, cphi, sth, cth, dphi, dth, dpsi;
    double w[3], tau[3], wdot_theta[3], b[3], s;

    if (model_is_singular(m)) {
        return MODEL_SINGULAR;
    }
    sphi = sin(m->x[0]);
    cphi = cos(m->x[0]);
    sth = sin(m->x[1]);
    cth = cos(m->x[1]);
    dphi = m->x[3];
    dth = m->x[4];
    dpsi = m->x[5];

    model_body_rates(m, w);
    model_torques(m, tau);

    /* W' Theta', W' the time derivative of eq. (2) */
    wdot_theta[0] = -cth * dth * dpsi;
    wdot_theta[1] = -sphi * dphi * dth + (cth * cphi * dphi - sth * sphi * dth) * dpsi;
    wdot_theta[2] = -cphi * dphi * dth - (cth * sphi * dphi + sth * cphi * dth) * dpsi;

    /* b = J^-1 (tau + tau_d - w x J w) - W' Theta', so that W Theta'' = b (before h) */
    b[0] = (tau[0] + m->tau_d[0] - (m->Iz - m->Iy) * w[1] * w[2]) / m->Ix - wdot_theta[0];
    b[1] = (tau[1] + m->tau_d[1] - (m->Ix - m->Iz) * w[2] * w[0]) / m->Iy - wdot_theta[1];
    b[2] = (tau[2] + m->tau_d[2] - (m->Iy - m->Ix) * w[0] * w[1]) / m->Iz - wdot_theta[2];

    /* Theta'' = W^-1 b + h, closed-form inverse of eq. (2) */
    s = sphi * b[1] + cphi * b[2];
    dx[0] = dphi;
    dx[1] = dth;
    dx[2] = dpsi;
    dx[3] = b[0] + s * sth / cth + m->h[0];
    dx[4] = cphi * b[1] - sphi * b[2] + m->h[1];
    dx[5] = s / cth + m->h[2];
    return MODEL_OK;
}

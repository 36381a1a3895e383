/*
 * The tri-rotor plant behind the FMI layer's contract (fmi/instance.h): its variable table, start
 * values, the checks, Get and Set by value reference, leaving Initialization Mode, the Co-Simulation
 * step (cosim.c), the Model Exchange states and derivatives, the exact Jacobians (model_directional)
 * and the input derivatives of FMI 2.0 Co-Simulation. The physics is model.c.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cosim.h"
#include "instance.h"

#define HALF_PI 1.5707963267948966

#define STATE(name) {name, TYPE_REAL, VAR_STATE, 0}
#define ACTUATOR_STATE(name) {name, TYPE_REAL, VAR_CALCULATED_STATE, 0}
#define DERIVATIVE(name) {name, TYPE_REAL, VAR_DERIVATIVE, 0}
#define INPUT(name) {name, TYPE_REAL, VAR_INPUT, 0}
#define OUTPUT(name) {name, TYPE_REAL, VAR_OUTPUT, 0}
#define PARAMETER(name) {name, TYPE_REAL, VAR_PARAMETER, 0}
#define LIMIT(name) {name, TYPE_REAL, VAR_PARAMETER, 1}

/* By value reference (config.h); both model descriptions list the same. */
static const Variable variables[VR_COUNT] = {
    STATE("phi"), STATE("theta"), STATE("psi"), STATE("phi_dot"), STATE("theta_dot"), STATE("psi_dot"),
    DERIVATIVE("der(phi)"), DERIVATIVE("der(theta)"), DERIVATIVE("der(psi)"),
    DERIVATIVE("der(phi_dot)"), DERIVATIVE("der(theta_dot)"), DERIVATIVE("der(psi_dot)"),
    INPUT("f1"), INPUT("f2"), INPUT("f3"), INPUT("alpha"),
    INPUT("tau_d_phi"), INPUT("tau_d_theta"), INPUT("tau_d_psi"), INPUT("h_phi"), INPUT("h_theta"), INPUT("h_psi"),
    OUTPUT("tau_phi"), OUTPUT("tau_theta"), OUTPUT("tau_psi"), OUTPUT("p"), OUTPUT("q"), OUTPUT("r"),
    PARAMETER("Ix"), PARAMETER("Iy"), PARAMETER("Iz"), PARAMETER("l1"), PARAMETER("l2"), PARAMETER("l3"),
    PARAMETER("pitch_limit"), PARAMETER("cs_max_step"), {"time", TYPE_REAL, VAR_INDEPENDENT, 0},
    LIMIT("f_min"), LIMIT("f_max"), PARAMETER("tau_motor"), LIMIT("alpha_min"), LIMIT("alpha_max"),
    LIMIT("alpha_rate_max"), PARAMETER("tau_servo"),
    OUTPUT("f1_applied"), OUTPUT("f2_applied"), OUTPUT("f3_applied"), OUTPUT("alpha_applied"),
    ACTUATOR_STATE("f1_motor"), ACTUATOR_STATE("f2_motor"), ACTUATOR_STATE("f3_motor"),
    ACTUATOR_STATE("alpha_servo"),
    DERIVATIVE("der(f1_motor)"), DERIVATIVE("der(f2_motor)"), DERIVATIVE("der(f3_motor)"),
    DERIVATIVE("der(alpha_servo)"),
    PARAMETER("phi_0"), PARAMETER("theta_0"), PARAMETER("psi_0"), PARAMETER("phi_dot_0"),
    PARAMETER("theta_dot_0"), PARAMETER("psi_dot_0")
};

const Variable *model_variable(unsigned int vr)
{
    return vr < (unsigned int)VR_COUNT ? &variables[vr] : NULL;
}

static const char *name_of(unsigned int vr)
{
    return vr < (unsigned int)VR_COUNT ? variables[vr].name : "?";
}

void model_reset(ModelData *m)
{
    model_set_start_values(m);
}

/* The message of a singular derivative evaluation, as an error. */
static Status fail_singular(Instance *inst, const char *function)
{
    return inst_fail(inst,
                     "%s: |theta| = %.17g rad reached pitch_limit = %.17g rad (t = %.17g s): Euler-angle "
                     "singularity, W (det W = cos(theta)) is singular, so the derivatives are not computed.",
                     function, fabs(inst->d.model.x[VR_THETA]), inst->d.model.pitch_limit, inst->d.time);
}

/* ---- values ---------------------------------------------------------------------------------------- */

static const char *constraint(unsigned int vr)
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
    case VR_CS_MAX_STEP:
        return "cs_max_step must be finite and > 0";
    case VR_F_MIN:
        return "f_min must not be NaN or +inf (-inf: no lower limit)";
    case VR_F_MAX:
        return "f_max must not be NaN or -inf (+inf: no upper limit)";
    case VR_ALPHA_MIN:
        return "alpha_min must not be NaN or +inf (-inf: no lower limit)";
    case VR_ALPHA_MAX:
        return "alpha_max must not be NaN or -inf (+inf: no upper limit)";
    case VR_ALPHA_RATE_MAX:
        return "alpha_rate_max must be > 0 (+inf: no rate limit)";
    case VR_TAU_MOTOR:
    case VR_TAU_SERVO:
        return "a lag must be finite and >= 0 (0: none)";
    default:
        return "the value must be finite";
    }
}

/* 1 when value is admissible for vr; the layer has refused NaN and the infinities a variable does not accept. */
static int admissible(unsigned int vr, double value)
{
    if (isnan(value) || (!isfinite(value) && !variables[vr].accepts_infinity)) {
        return 0;
    }
    switch (vr) {
    case VR_F_MIN:
    case VR_ALPHA_MIN:
        return value < HUGE_VAL ;
    case VR_F_MAX:
    case VR_ALPHA_MAX:
        return value > -HUGE_VAL ;
    case VR_ALPHA_RATE_MAX:
        return value > 0.0 ;
    case VR_TAU_MOTOR:
    case VR_TAU_SERVO:
        return value >= 0.0 ;
    case VR_IX:
    case VR_IY:
    case VR_IZ:
    case VR_L1:
    case VR_L2:
    case VR_L3:
    case VR_CS_MAX_STEP:
        return value > 0.0 ;
    case VR_PITCH_LIMIT:
        return (value > 0.0 && value < HALF_PI) ;
    default:
        return 1;
    }
}

const char *model_check(const ModelData *m, unsigned int vr, double value)
{
    (void)m;
    return admissible(vr, value) ? NULL : constraint(vr);
}

/* Where each stored variable lives inside TriRotorModel; NOT_STORED for calculated ones. */
#define NOT_STORED ((size_t)-1)
#define STATE_AT(i) (offsetof(TriRotorModel, x) + (i) * sizeof(double))
#define F_AT(i) (offsetof(TriRotorModel, f) + (i) * sizeof(double))
#define TAU_D_AT(i) (offsetof(TriRotorModel, tau_d) + (i) * sizeof(double))
#define H_AT(i) (offsetof(TriRotorModel, h) + (i) * sizeof(double))
#define X0_AT(i) (offsetof(TriRotorModel, x0) + (i) * sizeof(double))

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
    offsetof(TriRotorModel, pitch_limit), offsetof(TriRotorModel, cs_max_step),
    NOT_STORED,
    offsetof(TriRotorModel, f_min), offsetof(TriRotorModel, f_max), offsetof(TriRotorModel, tau_motor),
    offsetof(TriRotorModel, alpha_min), offsetof(TriRotorModel, alpha_max),
    offsetof(TriRotorModel, alpha_rate_max), offsetof(TriRotorModel, tau_servo),
    NOT_STORED, NOT_STORED, NOT_STORED, NOT_STORED,
    STATE_AT(6), STATE_AT(7), STATE_AT(8), STATE_AT(9),
    NOT_STORED, NOT_STORED, NOT_STORED, NOT_STORED,
    X0_AT(0), X0_AT(1), X0_AT(2), X0_AT(3), X0_AT(4), X0_AT(5)
};

static double *slot(TriRotorModel *m, unsigned int vr)
{
    return (double *)(void *)((char *)m + stored_offsets[vr]);
}

static double stored(const TriRotorModel *m, unsigned int vr)
{
    return *(const double *)(const void *)((const char *)m + stored_offsets[vr]);
}

void model_set(Instance *inst, unsigned int vr, double value)
{
    *slot(&inst->d.model, vr) = value;
    /* a state's start value and its parameter phi_0 .. psi_dot_0 are one number (model.h); both are
     * settable before ExitInitializationMode only (the layer checks) */
    if (vr <= VR_PSI_DOT) {
        inst->d.model.x0[vr] = value;
    } else if (vr >= VR_PHI_0 && vr <= VR_PSI_DOT_0) {
        inst->d.model.x[vr - VR_PHI_0] = value;
    }
    if (inst->d.mode & MODES_BEFORE_INIT) {
        model_init_actuators(&inst->d.model); /* initial = "calculated": they follow the commands */
    }
}

Status model_get(Instance *inst, const char *function, const unsigned int vr[], size_t n, double value[])
{
    const TriRotorModel *m = &inst->d.model;
    double dx[MODEL_NX], applied[3], a, tau[3], w[3];
    int have_dx = 0, have_applied = 0, have_tau = 0, have_w = 0; /* each computed once a call */
    size_t i;
    for (i = 0; i < n; i++) {
        const unsigned int r = vr[i];
        switch (variables[r].kind) {
        case VAR_DERIVATIVE:
            if (!have_dx && model_derivatives(m, dx) != MODEL_OK) {
                return fail_singular(inst, function);
            }
            have_dx = 1;
            value[i] = dx[model_derivative_index(r)];
            break;
        case VAR_OUTPUT:
            if (r >= VR_F1_APPLIED) {
                if (!have_applied) {
                    model_applied(m, applied, &a);
                    have_applied = 1;
                }
                value[i] = r == VR_ALPHA_APPLIED ? a : applied[r - VR_F1_APPLIED];
            } else if (r <= VR_TAU_PSI) {
                if (!have_tau) {
                    model_torques(m, tau);
                    have_tau = 1;
                }
                value[i] = tau[r - VR_TAU_PHI];
            } else {
                if (!have_w) {
                    model_body_rates(m, w);
                    have_w = 1;
                }
                value[i] = w[r - VR_P];
            }
            break;
        case VAR_INDEPENDENT:
            break; /* the layer's */
        default:
            value[i] = stored(m, r);
            break;
        }
    }
    return STATUS_OK;
}

int model_is_consistent(const ModelData *m)
{
    unsigned int vr;
    char buf[256];
    for (vr = 0; vr < (unsigned int)VR_COUNT; vr++) {
        if (stored_offsets[vr] != NOT_STORED && !admissible(vr, stored(m, vr))) {
            return 0;
        }
    }
    for (vr = 0; vr < MODEL_NU; vr++) {
        if (!isfinite(m->du[vr])) {
            return 0;
        }
    }
    return model_check_combination(m, buf, sizeof(buf)) == NULL;
}

/* ---- life cycle, Model Exchange -------------------------------------------------------------------- */

Status model_exit_initialization(Instance *inst, const char *function)
{
    char why[256];
    /* parameters that are each admissible but not together (they are fixed from here on) */
    if (model_check_combination(&inst->d.model, why, sizeof(why)) != NULL) {
        return inst_fail(inst, "%s: %s.", function, why);
    }
    /* the initial unknowns include the derivatives: they must be computable */
    if (model_is_singular(&inst->d.model)) {
        return fail_singular(inst, function);
    }
    model_init_actuators(&inst->d.model);
    return STATUS_OK;
}

Status model_get_derivatives(Instance *inst, const char *function, double dx[MODEL_NX])
{
    if (model_derivatives(&inst->d.model, dx) != MODEL_OK) {
        return fail_singular(inst, function);
    }
    return STATUS_OK;
}

/* ---- partial derivatives ----------------------------------------------------------------------- */

/* Checks shared by the directional and the adjoint derivative; *with_der: a der(...) is asked for. */
static Status check_jacobian_args(Instance *inst, const char *function, const unsigned int unknowns[],
                                  size_t n_unknowns, const unsigned int knowns[], size_t n_knowns,
                                  const double seed[], const double sensitivity[], size_t n_seed, int *with_der)
{
    size_t i;
    const int initial = inst->d.mode == MODE_INITIALIZATION;
    *with_der = 0;
    if (n_unknowns == 0 && n_knowns == 0) {
        return STATUS_OK;
    }
    if (n_unknowns > 0) {
        REQUIRE_POINTER(unknowns)
    }
    if (n_knowns > 0) {
        REQUIRE_POINTER(knowns)
    }
    if (n_seed > 0) {
        REQUIRE_POINTER(seed)
    }
    if ((n_seed == n_knowns ? n_unknowns : n_knowns) > 0) {
        REQUIRE_POINTER(sensitivity)
    }
    for (i = 0; i < n_unknowns; i++) {
        if (!model_is_unknown(unknowns[i])
            || (variables[unknowns[i]].kind == VAR_CALCULATED_STATE && !initial)) {
            return inst_fail(inst, "%s: unknowns[%lu] = %u (%s) is not an output or a state derivative%s.", function,
                             (unsigned long)i, unknowns[i], name_of(unknowns[i]),
                             model_is_unknown(unknowns[i]) ? " (an actuator state is an unknown in Initialization "
                                                             "Mode only)" : "");
        }
        if (variables[unknowns[i]].kind == VAR_DERIVATIVE) {
            *with_der = 1;
        }
    }
    for (i = 0; i < n_knowns; i++) {
        if (!model_is_known(knowns[i])) {
            return inst_fail(inst, "%s: knowns[%lu] = %u (%s) is not a state, an input or a parameter.", function,
                             (unsigned long)i, knowns[i], name_of(knowns[i]));
        }
        if (initial && variables[knowns[i]].kind == VAR_CALCULATED_STATE) {
            return inst_fail(inst, "%s: knowns[%lu] = %u (%s) is calculated in Initialization Mode (from its "
                             "command), not a known.", function, (unsigned long)i, knowns[i],
                             name_of(knowns[i]));
        }
    }
    for (i = 0; i < n_seed; i++) {
        if (!isfinite(seed[i])) {
            return inst_fail(inst, "%s: seed[%lu] = %g refused: not a finite number.", function, (unsigned long)i,
                             seed[i]);
        }
    }
    if (*with_der && model_is_singular(&inst->d.model)) {
        return fail_singular(inst, function);
    }
    return STATUS_OK;
}

Status op_directional(Instance *inst, const char *function, const unsigned int unknowns[], size_t n_unknowns,
                      const unsigned int knowns[], size_t n_knowns, const double seed[], double sensitivity[])
{
    double dv[VR_COUNT], dy[VR_COUNT];
    size_t i;
    int with_der;
    if (check_jacobian_args(inst, function, unknowns, n_unknowns, knowns, n_knowns, seed, sensitivity, n_knowns,
                            &with_der) != STATUS_OK) {
        return STATUS_ERROR;
    }
    memset(dv, 0, sizeof(dv));
    memset(dy, 0, sizeof(dy));
    for (i = 0; i < n_knowns; i++) {
        dv[knowns[i]] += seed[i];
    }
    if (inst->d.mode == MODE_INITIALIZATION) {
        model_initial_seed(&inst->d.model, dv); /* the actuator states follow their commands */
    }
    model_directional(&inst->d.model, dv, dy, with_der);
    for (i = 0; i < n_unknowns; i++) {
        sensitivity[i] = dy[unknowns[i]];
    }
    return STATUS_OK;
}

Status op_adjoint(Instance *inst, const char *function, const unsigned int unknowns[], size_t n_unknowns,
                  const unsigned int knowns[], size_t n_knowns, const double seed[], double sensitivity[])
{
    double dv[VR_COUNT], dy[VR_COUNT];
    size_t i, j;
    int with_der;
    if (check_jacobian_args(inst, function, unknowns, n_unknowns, knowns, n_knowns, seed, sensitivity, n_unknowns,
                            &with_der) != STATUS_OK) {
        return STATUS_ERROR;
    }
    /* one Jacobian column per known: J[:, j] = J e_j, then seed^T J[:, j] */
    for (j = 0; j < n_knowns; j++) {
        double sum = 0.0;
        memset(dv, 0, sizeof(dv));
        memset(dy, 0, sizeof(dy));
        dv[knowns[j]] = 1.0;
        if (inst->d.mode == MODE_INITIALIZATION) {
            model_initial_seed(&inst->d.model, dv);
        }
        model_directional(&inst->d.model, dv, dy, with_der);
        for (i = 0; i < n_unknowns; i++) {
            sum += seed[i] * dy[unknowns[i]];
        }
        sensitivity[j] = sum;
    }
    return STATUS_OK;
}

/* ---- Co-Simulation ------------------------------------------------------------------------------- */

Status op_set_input_derivatives(Instance *inst, const char *function, const unsigned int vr[], size_t nvr,
                                const int order[], const double value[])
{
    size_t i;
    if (nvr == 0) {
        return STATUS_OK;
    }
    REQUIRE_POINTER(vr)
    REQUIRE_POINTER(order)
    REQUIRE_POINTER(value)
    for (i = 0; i < nvr; i++) {
        if (vr[i] < VR_F1 || vr[i] > VR_H_PSI) {
            return inst_fail(inst, "%s: vr[%lu] = %u (%s) is not an input.", function, (unsigned long)i, vr[i],
                             name_of(vr[i]));
        }
        if (order[i] != 1) {
            return inst_fail(inst, "%s: order[%lu] = %d for %s: only first derivatives (order 1) are used "
                             "(first-order interpolation of the inputs).", function, (unsigned long)i, order[i],
                             name_of(vr[i]));
        }
        if (!isfinite(value[i])) {
            return inst_fail(inst, "%s: the derivative of %s (vr %u) = %g refused: not a finite number.", function,
                             name_of(vr[i]), vr[i], value[i]);
        }
    }
    for (i = 0; i < nvr; i++) {
        inst->d.model.du[vr[i] - VR_F1] = value[i];
    }
    return STATUS_OK;
}

Status model_do_step(Instance *inst, const char *function, double current_point, double step_size,
                     int commit_early_end, int *ended_early, double *t_end, char *early_reason, size_t reason_size)
{
    const double t = inst->d.time;
    TriRotorModel next;
    double reached = 0.0;
    CosimResult result;

    *ended_early = 0;
    *t_end = t;
    if (inst->d.terminate_requested) {
        return inst_fail(inst, "%s: the previous step ended at the pitch limit (t = %.17g s) and the FMU asked to "
                         "terminate; restore an earlier FMU state or reset.", function, t);
    }
    if (inst_check_step(inst, function, current_point, step_size) != STATUS_OK) {
        return STATUS_ERROR;
    }
    if (cosim_substeps(step_size, inst->d.model.cs_max_step) == 0ul) {
        return inst_fail(inst, "%s: communicationStepSize = %g s would need more than %.0f substeps of cs_max_step = "
                         "%g s.", function, step_size, COSIM_MAX_SUBSTEPS, inst->d.model.cs_max_step);
    }
    result = cosim_integrate(&inst->d.model, inst->d.model.du, step_size, &next, &reached);
    if (result == COSIM_NON_FINITE) {
        return inst_fail(inst, "%s: the state became non-finite after t = %.17g s (diverging inputs?).", function,
                         current_point + reached);
    }
    if (result == COSIM_PITCH_LIMIT) {
        *ended_early = 1;
        snprintf(early_reason, reason_size, "|theta| reached pitch_limit = %.17g rad", inst->d.model.pitch_limit);
        *t_end = current_point + reached;
        if (commit_early_end) {
            inst->d.model = next;
            inst->d.time = *t_end;
            inst->d.terminate_requested = 1u;
        }
        return STATUS_OK;
    }
    inst->d.model = next;
    inst->d.time = current_point + step_size; /* one addition, as both standards recommend */
    *t_end = inst->d.time;
    return STATUS_OK;
}

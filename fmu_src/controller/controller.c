/*
 * The SmcTdeController FMU behind the FMI layer's contract (../fmi/instance.h): the SMC+TDE law of
 * controller/c/smc_tde.c (one smc_tde_controller per instance) as a sampled controller, its
 * variable table, start values, checks, Get and Set by value reference and the step of one sample.
 * The sample semantics are in config.h.
 */
#include <math.h>
#include <string.h>

#include "instance.h"

#define CTL_PI 3.14159265358979323846
/* A communication point may differ from t_k by this fraction of Ts (a master's t += h drifts). */
#define TIME_RTOL 1e-6
/* The step size must equal Ts to this relative tolerance. */
#define STEP_RTOL 1e-9
#define STRINGIFY(x) #x
#define TEXT(x) STRINGIFY(x)

#define IN(name) {name, TYPE_REAL, VAR_INPUT, 0}
#define OUT(name) {name, TYPE_REAL, VAR_OUTPUT, 0}
#define PAR(name) {name, TYPE_REAL, VAR_PARAMETER, 0}

/* By value reference (config.h); the model descriptions list the same. */
static const Variable variables[VR_COUNT] = {
    IN("phi"), IN("theta"), IN("psi"), IN("phi_dot"), IN("theta_dot"), IN("psi_dot"),
    IN("phi_ref"), IN("theta_ref"), IN("psi_ref"), IN("phi_dot_ref"), IN("theta_dot_ref"), IN("psi_dot_ref"),
    IN("phi_ddot_ref"), IN("theta_ddot_ref"), IN("psi_ddot_ref"),
    IN("tau_phi_applied"), IN("tau_theta_applied"), IN("tau_psi_applied"),
    OUT("tau_phi"), OUT("tau_theta"), OUT("tau_psi"), OUT("f1"), OUT("f2"), OUT("f3"),
    OUT("S_phi"), OUT("S_theta"), OUT("S_psi"), OUT("h_hat_phi"), OUT("h_hat_theta"), OUT("h_hat_psi"),
    PAR("lam_phi"), PAR("lam_theta"), PAR("lam_psi"), PAR("K_phi"), PAR("K_theta"), PAR("K_psi"), PAR("Ts"),
    PAR("Ix"), PAR("Iy"), PAR("Iz"), PAR("l1"), PAR("l2"), PAR("l3"), PAR("alpha"), PAR("phi_b"),
    PAR("cos_theta_min"),
    {"delay_samples", TYPE_INTEGER, VAR_PARAMETER, 0},
    {"switching", TYPE_ENUMERATION, VAR_PARAMETER, 0},
    {"use_tde", TYPE_BOOLEAN, VAR_PARAMETER, 0},
    {"tau_applied_valid", TYPE_BOOLEAN, VAR_INPUT, 0},
    {"time", TYPE_REAL, VAR_INDEPENDENT, 0},
    {"switching_code", TYPE_INTEGER, VAR_PARAMETER, 0},
};

const Variable *model_variable(unsigned int vr)
{
    return vr < (unsigned int)VR_COUNT ? &variables[vr] : NULL;
}

void model_reset(ModelData *d)
{
    smc_tde_params p;
    int i;
    memset(d, 0, sizeof(*d));
    smc_tde_params_default(&p);
    for (i = 0; i < 3; i++) {
        d->real[CVR_LAM_PHI + i] = p.lam[i];
        d->real[CVR_K_PHI + i] = p.K[i];
    }
    d->real[CVR_TS] = p.Ts;
    d->real[CVR_IX] = p.Ix;
    d->real[CVR_IY] = p.Iy;
    d->real[CVR_IZ] = p.Iz;
    d->real[CVR_L1] = p.l1;
    d->real[CVR_L2] = p.l2;
    d->real[CVR_L3] = p.l3;
    d->real[CVR_ALPHA] = p.alpha;
    d->real[CVR_PHI_B] = p.phi_b;
    d->real[CVR_COS_THETA_MIN] = p.cos_theta_min;
    d->delay_samples = 1;
    d->switching = p.switching + 1;
    d->use_tde = p.use_tde;
    d->params_dirty = 1;
    d->inputs_changed = 1;
}

/* ---- the control law --------------------------------------------------------------------------- */

/* The smc_tde parameters from the FMU's variables. */
static void gather_params(const ModelData *d, smc_tde_params *p)
{
    int i;
    smc_tde_params_default(p);
    for (i = 0; i < 3; i++) {
        p->lam[i] = d->real[CVR_LAM_PHI + i];
        p->K[i] = d->real[CVR_K_PHI + i];
    }
    p->Ts = d->real[CVR_TS];
    p->L = (double)d->delay_samples * d->real[CVR_TS];
    p->Ix = d->real[CVR_IX];
    p->Iy = d->real[CVR_IY];
    p->Iz = d->real[CVR_IZ];
    p->l1 = d->real[CVR_L1];
    p->l2 = d->real[CVR_L2];
    p->l3 = d->real[CVR_L3];
    p->alpha = d->real[CVR_ALPHA];
    p->phi_b = d->real[CVR_PHI_B];
    p->cos_theta_min = d->real[CVR_COS_THETA_MIN];
    p->switching = d->switching - 1;
    p->use_tde = d->use_tde;
}

/* The FMU variable(s) an smc_tde_init failure is about. */
static const char *param_names(int code, const smc_tde_params *p)
{
    int i;
    switch (code) {
    case SMC_TDE_ERR_LAM:
        for (i = 0; i < 3 && isfinite(p->lam[i]) && p->lam[i] > 0.0; i++) {
        }
        return i == 0 ? "lam_phi" : (i == 1 ? "lam_theta" : "lam_psi");
    case SMC_TDE_ERR_K:
        for (i = 0; i < 3 && isfinite(p->K[i]) && p->K[i] > 0.0; i++) {
        }
        return i == 0 ? "K_phi" : (i == 1 ? "K_theta" : "K_psi");
    case SMC_TDE_ERR_TS: return "Ts";
    case SMC_TDE_ERR_L:
    case SMC_TDE_ERR_L_NOT_MULTIPLE:
    case SMC_TDE_ERR_DELAY_TOO_LONG: return "delay_samples";
    case SMC_TDE_ERR_IX: return "Ix";
    case SMC_TDE_ERR_IY: return "Iy";
    case SMC_TDE_ERR_IZ: return "Iz";
    case SMC_TDE_ERR_L1: return "l1";
    case SMC_TDE_ERR_L2: return "l2";
    case SMC_TDE_ERR_L3: return "l3";
    case SMC_TDE_ERR_ALPHA: return "alpha";
    case SMC_TDE_ERR_SWITCHING: return "switching";
    case SMC_TDE_ERR_PHI_B: return "phi_b (with switching)";
    case SMC_TDE_ERR_USE_TDE: return "use_tde";
    case SMC_TDE_ERR_COS_THETA_MIN: return "cos_theta_min";
    default: return "a parameter";
    }
}

/* Initialise `committed` from the parameters when they changed; an error names the parameter. */
static Status ensure_ready(Instance *inst, const char *function)
{
    smc_tde_params p;
    int st;
    if (inst->d.model.ready && !inst->d.model.params_dirty) {
        return STATUS_OK;
    }
    gather_params(&inst->d.model, &p);
    st = smc_tde_init(&inst->d.model.committed, &p, 1e-3);
    if (st != SMC_TDE_OK) {
        inst->d.model.ready = 0;
        return inst_fail(inst, "%s: parameter %s refused: %s.", function, param_names(st, &p),
                        smc_tde_status_string(st));
    }
    inst->d.model.ready = 1;
    inst->d.model.params_dirty = 0;
    inst->d.model.pending_ok = 0;
    return STATUS_OK;
}

Status model_exit_initialization(Instance *inst, const char *function)
{
    return ensure_ready(inst, function);
}

/* Run the law for sample k with the current inputs on the scratch copy; show its outputs. */
static Status evaluate(Instance *inst, const char *function)
{
    ModelData *d = &inst->d.model;
    double in[SMC_TDE_N_INPUTS], f[3];
    const smc_tde_result *r;
    int st, i;
    if (ensure_ready(inst, function) != STATUS_OK) {
        return STATUS_ERROR;
    }
    in[0] = inst->d.time;
    for (i = 0; i < CTL_N_INPUTS; i++) {
        in[1 + i] = d->real[i];
    }
    d->pending = d->committed;
    st = smc_tde_step_packed(&d->pending, in, NULL);
    if (st == SMC_TDE_ERR_EULER_SINGULARITY) {
        return inst_fail(inst, "%s: theta = %.17g rad at t = %.17g s: |cos(theta)| < cos_theta_min = %g, the Euler "
                        "matrix W of eq. (2) is not safely invertible; no command computed.", function,
                        d->real[CVR_THETA], in[0], d->real[CVR_COS_THETA_MIN]);
    }
    if (st != SMC_TDE_OK) {
        return inst_fail(inst, "%s: the control law failed at t = %.17g s: %s.", function, in[0],
                        smc_tde_status_string(st));
    }
    r = smc_tde_last(&d->pending);
    st = smc_tde_thrusts(&d->pending, f);
    if (st != SMC_TDE_OK) {
        return inst_fail(inst, "%s: allocation failed: %s.", function, smc_tde_status_string(st));
    }
    for (i = 0; i < 3; i++) {
        d->out[i] = r->u[i];
        d->out[3 + i] = f[i];
        d->out[6 + i] = r->S[i];
        d->out[9 + i] = r->h_hat[i];
    }
    d->pending_ok = 1;
    d->inputs_changed = 0;
    return STATUS_OK;
}

Status model_do_step(Instance *inst, const char *function, double current_point, double step_size,
                     int commit_early_end, int *ended_early, double *t_end, char *early_reason, size_t reason_size)
{
    ModelData *d = &inst->d.model;
    const double Ts = d->real[CVR_TS];
    const double t = inst->d.time;
    (void)commit_early_end; /* a step is one sample: it never ends early */
    (void)early_reason;
    (void)reason_size;
    *ended_early = 0;
    *t_end = t;
    if (!isfinite(current_point) || fabs(current_point - t) > TIME_RTOL * Ts) {
        return inst_fail(inst, "%s: currentCommunicationPoint = %.17g s, but the controller is at sample k = %llu, "
                        "t_k = %.17g s (steps must follow each other without gaps).", function, current_point,
                        d->k, t);
    }
    if (!isfinite(step_size) || fabs(step_size - Ts) > STEP_RTOL * Ts) {
        return inst_fail(inst, "%s: communicationStepSize = %.17g s refused: a sampled controller advances by "
                        "exactly one sample, Ts = %.17g s, per step (set the parameter Ts to the master's step).",
                        function, step_size, Ts);
    }
    if (t + Ts > inst->d.stop_time * (1.0 + 1e-12) + TIME_RTOL * Ts) {
        return inst_fail(inst, "%s: the step to %.17g s goes past stopTime = %.17g s.", function, t + Ts,
                        inst->d.stop_time);
    }
    if ((!d->pending_ok || d->inputs_changed) && evaluate(inst, function) != STATUS_OK) {
        return STATUS_ERROR;
    }
    d->committed = d->pending;
    d->pending_ok = 0;
    if (d->tau_applied_valid) {
        int st = smc_tde_report_applied(&d->committed, &d->real[CVR_TAU_PHI_APPLIED]);
        if (st != SMC_TDE_OK) {
            return inst_fail(inst, "%s: applied-torque feedback refused: %s.", function, smc_tde_status_string(st));
        }
    }
    d->k += 1;
    inst->d.time = inst->d.start_time + (double)d->k * Ts; /* t_k, not a sum of steps */
    *t_end = inst->d.time;
    return STATUS_OK;
}

/* ---- values ----------------------------------------------------------------------------------- */

/* Why a Real parameter value is refused, or NULL when it is accepted. */
static const char *real_constraint(unsigned int r, double v)
{
    switch (r) {
    case CVR_ALPHA: return v > 0.0 && v < CTL_PI ? NULL : "must be in (0, pi)";
    case CVR_PHI_B: return v >= 0.0 ? NULL : "must be >= 0 (0: no boundary layer, sign switching only)";
    case CVR_COS_THETA_MIN: return v > 0.0 && v < 1.0 ? NULL : "must be in (0, 1)";
    default: return v > 0.0 ? NULL : "must be > 0";
    }
}

const char *model_check(const ModelData *m, unsigned int vr, double value)
{
    (void)m;
    switch (vr) {
    case CVR_DELAY_SAMPLES:
        return value >= 1.0 && value <= SMC_TDE_MAX_DELAY ? NULL
                                                          : "the TDE delay L = n Ts needs n in [1, " TEXT(SMC_TDE_MAX_DELAY) "]";
    case CVR_SWITCHING:
    case CVR_SWITCHING_CODE: return value >= 1.0 && value <= 3.0 ? NULL : "1 (sign), 2 (sat) or 3 (tanh)";
    default: return vr < CTL_N_REAL && variables[vr].kind == VAR_PARAMETER ? real_constraint(vr, value) : NULL;
    }
}

static int *int_slot(ModelData *d, unsigned int r)
{
    switch (r) {
    case CVR_DELAY_SAMPLES: return &d->delay_samples;
    case CVR_SWITCHING:
    case CVR_SWITCHING_CODE: return &d->switching; /* one number under two names */
    case CVR_USE_TDE: return &d->use_tde;
    default: return &d->tau_applied_valid;
    }
}

static void mark_set(ModelData *d, unsigned int r)
{
    if (variables[r].kind == VAR_PARAMETER) {
        d->params_dirty = 1;
        d->inputs_changed = 1;
    } else if (r < CTL_N_INPUTS) {
        d->inputs_changed = 1; /* tau_*_applied and tau_applied_valid do not enter the outputs */
    }
}

void model_set(Instance *inst, unsigned int vr, double value)
{
    if (vr < CTL_N_REAL) {
        inst->d.model.real[vr] = value;
    } else {
        *int_slot(&inst->d.model, vr) = (int)value;
    }
    mark_set(&inst->d.model, vr);
}

Status model_get(Instance *inst, const char *function, const unsigned int vr[], size_t n, double value[])
{
    const ModelData *d = &inst->d.model;
    size_t i;
    int needs_output = 0;
    for (i = 0; i < n; i++) {
        needs_output |= variables[vr[i]].kind == VAR_OUTPUT;
    }
    /* outputs follow the inputs (direct feedthrough); in the Error mode they are shown as they are */
    if (needs_output && d->inputs_changed && inst->d.mode != MODE_ERROR && inst->d.mode != MODE_TERMINATED
        && evaluate(inst, function) != STATUS_OK) {
        return STATUS_ERROR;
    }
    for (i = 0; i < n; i++) {
        const unsigned int r = vr[i];
        if (variables[r].kind == VAR_OUTPUT) {
            value[i] = d->out[r - CVR_TAU_PHI];
        } else if (r < CTL_N_REAL) {
            value[i] = d->real[r];
        } else if (r != CVR_TIME) {
            value[i] = (double)*int_slot(&inst->d.model, r);
        }
    }
    return STATUS_OK;
}

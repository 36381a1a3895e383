/*
 * Shared machinery of the SmcTdeController FMU (see ctl_instance.h).
 *
 * Rules kept throughout (as in the plant's fmu_src/instance.c):
 *  - a call outside the modes of its function returns an error and logs "Illegal call sequence";
 *  - every error moves the instance to the Error mode, from which only getters, Reset and
 *    FreeInstance lead on;
 *  - a refused call changes nothing (all arguments are checked before anything is stored);
 *  - messages are escaped for the logger: '#' doubled always, '%' doubled for FMI 2.0 (its logger
 *    reads the message as a printf format); FMI 2.0 logs every non-OK status, FMI 3.0 only in
 *    enabled categories.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ctl_instance.h"

#define CTL_MAGIC 0x534d4346u /* "SMCF" */
#define CTL_PI 3.14159265358979323846
/* A communication point may differ from t_k by this fraction of Ts (a master's t += h drifts). */
#define TIME_RTOL 1e-6
/* The step size must equal Ts to this relative tolerance. */
#define STEP_RTOL 1e-9

static const char *const category_names[CCAT_COUNT] = {
    "logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"
};

enum { K_INPUT, K_OUTPUT, K_PARAMETER };

typedef struct {
    const char *name;
    CtlType type;
    int kind;
} VarInfo;

/* By value reference (ctl_config.h); the model description lists the same. */
static const VarInfo vars[CVR_COUNT] = {
    {"phi", CTYPE_REAL, K_INPUT}, {"theta", CTYPE_REAL, K_INPUT}, {"psi", CTYPE_REAL, K_INPUT},
    {"phi_dot", CTYPE_REAL, K_INPUT}, {"theta_dot", CTYPE_REAL, K_INPUT}, {"psi_dot", CTYPE_REAL, K_INPUT},
    {"phi_ref", CTYPE_REAL, K_INPUT}, {"theta_ref", CTYPE_REAL, K_INPUT}, {"psi_ref", CTYPE_REAL, K_INPUT},
    {"phi_dot_ref", CTYPE_REAL, K_INPUT}, {"theta_dot_ref", CTYPE_REAL, K_INPUT},
    {"psi_dot_ref", CTYPE_REAL, K_INPUT},
    {"phi_ddot_ref", CTYPE_REAL, K_INPUT}, {"theta_ddot_ref", CTYPE_REAL, K_INPUT},
    {"psi_ddot_ref", CTYPE_REAL, K_INPUT},
    {"tau_phi_applied", CTYPE_REAL, K_INPUT}, {"tau_theta_applied", CTYPE_REAL, K_INPUT},
    {"tau_psi_applied", CTYPE_REAL, K_INPUT},
    {"tau_phi", CTYPE_REAL, K_OUTPUT}, {"tau_theta", CTYPE_REAL, K_OUTPUT}, {"tau_psi", CTYPE_REAL, K_OUTPUT},
    {"f1", CTYPE_REAL, K_OUTPUT}, {"f2", CTYPE_REAL, K_OUTPUT}, {"f3", CTYPE_REAL, K_OUTPUT},
    {"S_phi", CTYPE_REAL, K_OUTPUT}, {"S_theta", CTYPE_REAL, K_OUTPUT}, {"S_psi", CTYPE_REAL, K_OUTPUT},
    {"h_hat_phi", CTYPE_REAL, K_OUTPUT}, {"h_hat_theta", CTYPE_REAL, K_OUTPUT},
    {"h_hat_psi", CTYPE_REAL, K_OUTPUT},
    {"lam_phi", CTYPE_REAL, K_PARAMETER}, {"lam_theta", CTYPE_REAL, K_PARAMETER},
    {"lam_psi", CTYPE_REAL, K_PARAMETER},
    {"K_phi", CTYPE_REAL, K_PARAMETER}, {"K_theta", CTYPE_REAL, K_PARAMETER}, {"K_psi", CTYPE_REAL, K_PARAMETER},
    {"Ts", CTYPE_REAL, K_PARAMETER},
    {"Ix", CTYPE_REAL, K_PARAMETER}, {"Iy", CTYPE_REAL, K_PARAMETER}, {"Iz", CTYPE_REAL, K_PARAMETER},
    {"l1", CTYPE_REAL, K_PARAMETER}, {"l2", CTYPE_REAL, K_PARAMETER}, {"l3", CTYPE_REAL, K_PARAMETER},
    {"alpha", CTYPE_REAL, K_PARAMETER}, {"phi_b", CTYPE_REAL, K_PARAMETER},
    {"cos_theta_min", CTYPE_REAL, K_PARAMETER},
    {"delay_samples", CTYPE_INTEGER, K_PARAMETER},
    {"switching", CTYPE_ENUMERATION, K_PARAMETER},
    {"use_tde", CTYPE_BOOLEAN, K_PARAMETER},
    {"tau_applied_valid", CTYPE_BOOLEAN, K_INPUT},
};

static const char *const type_names[] = {"Real", "Integer", "Enumeration", "Boolean"};

/* ---- logging --------------------------------------------------------------------------------- */

static void emit(const CtlInstance *inst, CtlStatus status, int category, const char *format, va_list args)
{
    char text[1024];
    char escaped[2 * sizeof(text)];
    size_t i, j = 0;

    if (inst->emit == NULL || inst->logger == NULL) {
        return;
    }
    vsnprintf(text, sizeof(text), format, args);
    for (i = 0; text[i] != '\0' && j + 2 < sizeof(escaped); i++) {
        if (text[i] == '#' || (text[i] == '%' && inst->fmi_version == 2)) {
            escaped[j++] = text[i];
        }
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    inst->emit(inst, status, category_names[category], escaped);
}

static int category_enabled(const CtlInstance *inst, int category)
{
    return inst->category_on[category] || inst->category_on[CCAT_ALL];
}

static int status_logged(const CtlInstance *inst, int category)
{
    return inst->fmi_version == 2 || category_enabled(inst, category);
}

void ctl_log_orphan(int fmi_version, const char *name, CtlGenericFunction logger, void *environment,
                    CtlLogAdapter *emit_fn, int logging_on, const char *format, ...)
{
    CtlInstance tmp;
    va_list args;
    if (fmi_version != 2 && !logging_on) {
        return;
    }
    memset(&tmp, 0, sizeof(tmp));
    tmp.fmi_version = fmi_version;
    tmp.name = (char *)(name != NULL ? name : "");
    tmp.logger = logger;
    tmp.environment = environment;
    tmp.emit = emit_fn;
    va_start(args, format);
    emit(&tmp, CST_ERROR, CCAT_ERROR, format, args);
    va_end(args);
}

void ctl_debug(const CtlInstance *inst, int category, const char *format, ...)
{
    va_list args;
    if (!category_enabled(inst, category)) {
        return;
    }
    va_start(args, format);
    emit(inst, CST_OK, category, format, args);
    va_end(args);
}

CtlStatus ctl_fail(CtlInstance *inst, const char *format, ...)
{
    va_list args;
    if (status_logged(inst, CCAT_ERROR)) {
        va_start(args, format);
        emit(inst, CST_ERROR, CCAT_ERROR, format, args);
        va_end(args);
    }
    inst->d.mode = CMODE_ERROR;
    return CST_ERROR;
}

CtlStatus ctl_warn(CtlInstance *inst, const char *format, ...)
{
    va_list args;
    if (status_logged(inst, CCAT_WARNING)) {
        va_start(args, format);
        emit(inst, CST_WARNING, CCAT_WARNING, format, args);
        va_end(args);
    }
    return CST_WARNING;
}

CtlStatus ctl_discard(CtlInstance *inst, const char *format, ...)
{
    va_list args;
    if (status_logged(inst, CCAT_DISCARD)) {
        va_start(args, format);
        emit(inst, CST_DISCARD, CCAT_DISCARD, format, args);
        va_end(args);
    }
    return CST_DISCARD;
}

/* ---- instances and checks ------------------------------------------------------------------- */

static void reset_data(CtlData *d)
{
    smc_tde_params p;
    int i;
    memset(d, 0, sizeof(*d));
    smc_tde_params_default(&p);
    d->mode = CMODE_INSTANTIATED;
    d->stop_time = HUGE_VAL;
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

CtlInstance *ctl_create(int fmi_version, const char *name, CtlGenericFunction logger, void *environment,
                        CtlLogAdapter *emit_fn, int logging_on)
{
    const size_t length = strlen(name);
    CtlInstance *inst = (CtlInstance *)calloc(1, sizeof(CtlInstance));
    int k;
    if (inst == NULL) {
        return NULL;
    }
    inst->name = (char *)malloc(length + 1);
    if (inst->name == NULL) {
        free(inst);
        return NULL;
    }
    memcpy(inst->name, name, length + 1);
    inst->magic = CTL_MAGIC;
    inst->fmi_version = fmi_version;
    inst->logger = logger;
    inst->environment = environment;
    inst->emit = emit_fn;
    for (k = 0; k < CCAT_COUNT; k++) {
        inst->category_on[k] = logging_on ? 1 : 0;
    }
    reset_data(&inst->d);
    return inst;
}

void ctl_destroy(CtlInstance *inst)
{
    if (inst == NULL) {
        return;
    }
    inst->magic = 0u; /* a second free of the same pointer is refused by ctl_from */
    free(inst->name);
    free(inst);
}

CtlInstance *ctl_from(void *handle)
{
    CtlInstance *inst = (CtlInstance *)handle;
    if (inst == NULL || inst->magic != CTL_MAGIC) {
        return NULL;
    }
    return inst;
}

const char *ctl_mode_name(const CtlInstance *inst, unsigned int mode)
{
    switch (mode) {
    case CMODE_INSTANTIATED: return "Instantiated";
    case CMODE_INITIALIZATION: return "Initialization Mode";
    case CMODE_STEP: return inst->fmi_version == 2 ? "stepComplete" : "Step Mode";
    case CMODE_EVENT: return "Event Mode";
    case CMODE_TERMINATED: return "Terminated";
    case CMODE_ERROR: return "Error";
    default: return "an unknown mode";
    }
}

CtlStatus ctl_check_mode(CtlInstance *inst, const char *function, unsigned int allowed)
{
    if (inst->d.mode & allowed) {
        return CST_OK;
    }
    return ctl_fail(inst, "%s: Illegal call sequence: not allowed in %s.", function,
                    ctl_mode_name(inst, inst->d.mode));
}

double ctl_time(const CtlInstance *inst)
{
    return inst->d.start_time + (double)inst->d.k * inst->d.real[CVR_TS];
}

#define REQUIRE_POINTER(pointer)                                                                \
    if ((pointer) == NULL) {                                                                    \
        return ctl_fail(inst, "%s: argument %s must not be NULL.", function, #pointer);          \
    }

/* ---- logging control, life cycle -------------------------------------------------------------- */

CtlStatus ctl_set_debug_logging(CtlInstance *inst, const char *function, int logging_on, size_t n,
                                const char *const categories[])
{
    size_t i;
    int k;
    CtlStatus status = CST_OK;
    if (n == 0) {
        for (k = 0; k < CCAT_COUNT; k++) {
            inst->category_on[k] = logging_on ? 1 : 0;
        }
        return CST_OK;
    }
    REQUIRE_POINTER(categories)
    for (i = 0; i < n; i++) {
        if (categories[i] == NULL) {
            return ctl_fail(inst, "%s: categories[%lu] must not be NULL.", function, (unsigned long)i);
        }
    }
    for (i = 0; i < n; i++) {
        int found = 0;
        for (k = 0; k < CCAT_COUNT; k++) {
            if (strcmp(categories[i], category_names[k]) == 0) {
                inst->category_on[k] = logging_on ? 1 : 0;
                found = 1;
            }
        }
        if (!found) {
            CtlStatus w = ctl_warn(inst, "%s: unknown log category \"%s\" ignored.", function, categories[i]);
            status = w > status ? w : status;
        }
    }
    return status;
}

CtlStatus ctl_setup_experiment(CtlInstance *inst, const char *function, double start_time, int stop_time_defined,
                               double stop_time)
{
    if (!isfinite(start_time)) {
        return ctl_fail(inst, "%s: startTime = %g is not finite.", function, start_time);
    }
    if (stop_time_defined && !(stop_time >= start_time)) {
        return ctl_fail(inst, "%s: stopTime = %g is before startTime = %g.", function, stop_time, start_time);
    }
    inst->d.start_time = start_time;
    inst->d.stop_time = stop_time_defined ? stop_time : HUGE_VAL;
    return CST_OK;
}

CtlStatus ctl_enter_initialization(CtlInstance *inst, const char *function)
{
    inst->d.mode = CMODE_INITIALIZATION;
    ctl_debug(inst, CCAT_EVENTS, "%s: t = %g s.", function, inst->d.start_time);
    return CST_OK;
}

/* The smc_tde parameters from the FMU's variables. */
static void gather_params(const CtlData *d, smc_tde_params *p)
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
static CtlStatus ensure_ready(CtlInstance *inst, const char *function)
{
    smc_tde_params p;
    int st;
    if (inst->d.ready && !inst->d.params_dirty) {
        return CST_OK;
    }
    gather_params(&inst->d, &p);
    st = smc_tde_init(&inst->d.committed, &p, 1e-3);
    if (st != SMC_TDE_OK) {
        inst->d.ready = 0;
        return ctl_fail(inst, "%s: parameter %s refused: %s.", function, param_names(st, &p),
                        smc_tde_status_string(st));
    }
    inst->d.ready = 1;
    inst->d.params_dirty = 0;
    inst->d.pending_ok = 0;
    return CST_OK;
}

CtlStatus ctl_exit_initialization(CtlInstance *inst, const char *function)
{
    if (ensure_ready(inst, function) != CST_OK) {
        return CST_ERROR;
    }
    inst->d.mode = CMODE_STEP;
    ctl_debug(inst, CCAT_EVENTS, "%s: now in %s.", function, ctl_mode_name(inst, CMODE_STEP));
    return CST_OK;
}

CtlStatus ctl_set_mode(CtlInstance *inst, const char *function, unsigned int mode)
{
    inst->d.mode = mode;
    ctl_debug(inst, CCAT_EVENTS, "%s: t = %g s, now in %s.", function, ctl_time(inst), ctl_mode_name(inst, mode));
    return CST_OK;
}

CtlStatus ctl_reset(CtlInstance *inst, const char *function)
{
    reset_data(&inst->d);
    ctl_debug(inst, CCAT_EVENTS, "%s: start values restored.", function);
    return CST_OK;
}

/* ---- the control law ----------------------------------------------------------------------------- */

/* Run the law for sample k with the current inputs on the scratch copy; show its outputs. */
static CtlStatus evaluate(CtlInstance *inst, const char *function)
{
    CtlData *d = &inst->d;
    double in[SMC_TDE_N_INPUTS], f[3];
    const smc_tde_result *r;
    int st, i;
    if (ensure_ready(inst, function) != CST_OK) {
        return CST_ERROR;
    }
    in[0] = ctl_time(inst);
    for (i = 0; i < CTL_N_INPUTS; i++) {
        in[1 + i] = d->real[i];
    }
    d->pending = d->committed;
    st = smc_tde_step_packed(&d->pending, in, NULL);
    if (st == SMC_TDE_ERR_EULER_SINGULARITY) {
        return ctl_fail(inst, "%s: theta = %.17g rad at t = %.17g s: |cos(theta)| < cos_theta_min = %g, the Euler "
                        "matrix W of eq. (2) is not safely invertible; no command computed.", function,
                        d->real[CVR_THETA], in[0], d->real[CVR_COS_THETA_MIN]);
    }
    if (st != SMC_TDE_OK) {
        return ctl_fail(inst, "%s: the control law failed at t = %.17g s: %s.", function, in[0],
                        smc_tde_status_string(st));
    }
    r = smc_tde_last(&d->pending);
    st = smc_tde_thrusts(&d->pending, f);
    if (st != SMC_TDE_OK) {
        return ctl_fail(inst, "%s: allocation failed: %s.", function, smc_tde_status_string(st));
    }
    for (i = 0; i < 3; i++) {
        d->out[i] = r->u[i];
        d->out[3 + i] = f[i];
        d->out[6 + i] = r->S[i];
        d->out[9 + i] = r->h_hat[i];
    }
    d->pending_ok = 1;
    d->inputs_changed = 0;
    return CST_OK;
}

CtlStatus ctl_do_step(CtlInstance *inst, const char *function, double current_point, double step_size)
{
    CtlData *d = &inst->d;
    const double Ts = d->real[CVR_TS];
    const double t = ctl_time(inst);
    if (!isfinite(current_point) || fabs(current_point - t) > TIME_RTOL * Ts) {
        return ctl_fail(inst, "%s: currentCommunicationPoint = %.17g s, but the controller is at sample k = %llu, "
                        "t_k = %.17g s (steps must follow each other without gaps).", function, current_point,
                        d->k, t);
    }
    if (!isfinite(step_size) || fabs(step_size - Ts) > STEP_RTOL * Ts) {
        return ctl_fail(inst, "%s: communicationStepSize = %.17g s refused: a sampled controller advances by "
                        "exactly one sample, Ts = %.17g s, per step (set the parameter Ts to the master's step).",
                        function, step_size, Ts);
    }
    if (t + Ts > d->stop_time * (1.0 + 1e-12) + TIME_RTOL * Ts) {
        return ctl_fail(inst, "%s: the step to %.17g s goes past stopTime = %.17g s.", function, t + Ts,
                        d->stop_time);
    }
    if ((!d->pending_ok || d->inputs_changed) && evaluate(inst, function) != CST_OK) {
        return CST_ERROR;
    }
    d->committed = d->pending;
    d->pending_ok = 0;
    if (d->tau_applied_valid) {
        int st = smc_tde_report_applied(&d->committed, &d->real[CVR_TAU_PHI_APPLIED]);
        if (st != SMC_TDE_OK) {
            return ctl_fail(inst, "%s: applied-torque feedback refused: %s.", function, smc_tde_status_string(st));
        }
    }
    d->k += 1;
    return CST_OK;
}

/* ---- variables ------------------------------------------------------------------------------------ */

static CtlStatus check_vrs(CtlInstance *inst, const char *function, CtlType type, const unsigned int vr[], size_t nvr)
{
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= CVR_COUNT) {
            return ctl_fail(inst, "%s: unknown value reference %u (vr[%lu]).", function, vr[i], (unsigned long)i);
        }
        if (vars[vr[i]].type != type && !(type == CTYPE_INTEGER && vars[vr[i]].type == CTYPE_ENUMERATION)) {
            return ctl_fail(inst, "%s: %s (vr %u) is a %s variable, not %s.", function, vars[vr[i]].name, vr[i],
                            type_names[vars[vr[i]].type], type_names[type]);
        }
    }
    return CST_OK;
}

CtlStatus ctl_get_real(CtlInstance *inst, const char *function, const unsigned int vr[], size_t nvr, double value[])
{
    size_t i;
    int needs_output = 0;
    if (nvr == 0) {
        return CST_OK;
    }
    REQUIRE_POINTER(vr)
    REQUIRE_POINTER(value)
    if (check_vrs(inst, function, CTYPE_REAL, vr, nvr) != CST_OK) {
        return CST_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        needs_output |= vars[vr[i]].kind == K_OUTPUT;
    }
    /* outputs follow the inputs (direct feedthrough); in the Error mode they are shown as they are */
    if (needs_output && inst->d.inputs_changed && inst->d.mode != CMODE_ERROR && inst->d.mode != CMODE_TERMINATED
        && evaluate(inst, function) != CST_OK) {
        return CST_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        value[i] = vars[vr[i]].kind == K_OUTPUT ? inst->d.out[vr[i] - CVR_TAU_PHI] : inst->d.real[vr[i]];
    }
    return CST_OK;
}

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

/* Modes in which a variable of each kind may be set. */
#define SETTABLE_PARAMETER (CMODE_INSTANTIATED | CMODE_INITIALIZATION)
#define SETTABLE_INPUT (CMODE_INSTANTIATED | CMODE_INITIALIZATION | CMODE_STEP | CMODE_EVENT)

static CtlStatus check_settable(CtlInstance *inst, const char *function, unsigned int r)
{
    const VarInfo *v = &vars[r];
    if (v->kind == K_OUTPUT) {
        return ctl_fail(inst, "%s: %s (vr %u) is an output, calculated by the controller; it cannot be set.",
                        function, v->name, r);
    }
    if (!(inst->d.mode & (v->kind == K_PARAMETER ? SETTABLE_PARAMETER : SETTABLE_INPUT))) {
        return ctl_fail(inst, "%s: cannot set %s (vr %u) in %s: %s.", function, v->name, r,
                        ctl_mode_name(inst, inst->d.mode),
                        v->kind == K_PARAMETER ? "a fixed parameter can only be set before ExitInitializationMode"
                                               : "inputs cannot be set here");
    }
    return CST_OK;
}

static void mark_set(CtlData *d, unsigned int r)
{
    if (vars[r].kind == K_PARAMETER) {
        d->params_dirty = 1;
        d->inputs_changed = 1;
    } else if (r < CTL_N_INPUTS) {
        d->inputs_changed = 1; /* tau_*_applied and tau_applied_valid do not enter the outputs */
    }
}

CtlStatus ctl_set_real(CtlInstance *inst, const char *function, const unsigned int vr[], size_t nvr,
                       const double value[])
{
    size_t i;
    if (nvr == 0) {
        return CST_OK;
    }
    REQUIRE_POINTER(vr)
    REQUIRE_POINTER(value)
    if (check_vrs(inst, function, CTYPE_REAL, vr, nvr) != CST_OK) {
        return CST_ERROR;
    }
    for (i = 0; i < nvr; i++) { /* everything first: a refused call changes nothing */
        const unsigned int r = vr[i];
        const char *why;
        if (check_settable(inst, function, r) != CST_OK) {
            return CST_ERROR;
        }
        if (!isfinite(value[i])) {
            return ctl_fail(inst, "%s: %s (vr %u) = %g refused: not a finite number.", function, vars[r].name, r,
                            value[i]);
        }
        why = vars[r].kind == K_PARAMETER ? real_constraint(r, value[i]) : NULL;
        if (why != NULL) {
            return ctl_fail(inst, "%s: %s (vr %u) = %.17g refused: %s.", function, vars[r].name, r, value[i], why);
        }
    }
    for (i = 0; i < nvr; i++) {
        inst->d.real[vr[i]] = value[i];
        mark_set(&inst->d, vr[i]);
    }
    return CST_OK;
}

static int *int_slot(CtlData *d, unsigned int r)
{
    switch (r) {
    case CVR_DELAY_SAMPLES: return &d->delay_samples;
    case CVR_SWITCHING: return &d->switching;
    case CVR_USE_TDE: return &d->use_tde;
    default: return &d->tau_applied_valid;
    }
}

CtlStatus ctl_get_int(CtlInstance *inst, const char *function, CtlType type, const unsigned int vr[], size_t nvr,
                      int value[])
{
    size_t i;
    if (nvr == 0) {
        return CST_OK;
    }
    REQUIRE_POINTER(vr)
    REQUIRE_POINTER(value)
    if (check_vrs(inst, function, type, vr, nvr) != CST_OK) {
        return CST_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        value[i] = *int_slot(&inst->d, vr[i]);
    }
    return CST_OK;
}

CtlStatus ctl_set_int(CtlInstance *inst, const char *function, CtlType type, const unsigned int vr[], size_t nvr,
                      const int value[])
{
    size_t i;
    if (nvr == 0) {
        return CST_OK;
    }
    REQUIRE_POINTER(vr)
    REQUIRE_POINTER(value)
    if (check_vrs(inst, function, type, vr, nvr) != CST_OK) {
        return CST_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        const unsigned int r = vr[i];
        const int v = value[i];
        if (check_settable(inst, function, r) != CST_OK) {
            return CST_ERROR;
        }
        if (r == CVR_DELAY_SAMPLES && (v < 1 || v > SMC_TDE_MAX_DELAY)) {
            return ctl_fail(inst, "%s: delay_samples (vr %u) = %d refused: the TDE delay L = n Ts needs n in [1, %d].",
                            function, r, v, SMC_TDE_MAX_DELAY);
        }
        if (r == CVR_SWITCHING && (v < 1 || v > 3)) {
            return ctl_fail(inst, "%s: switching (vr %u) = %d refused: 1 (sign), 2 (sat) or 3 (tanh).", function, r, v);
        }
        if (type == CTYPE_BOOLEAN && v != 0 && v != 1) {
            return ctl_fail(inst, "%s: %s (vr %u) = %d refused: a Boolean is 0 or 1.", function, vars[r].name, r, v);
        }
    }
    for (i = 0; i < nvr; i++) {
        *int_slot(&inst->d, vr[i]) = value[i];
        mark_set(&inst->d, vr[i]);
    }
    return CST_OK;
}

CtlStatus ctl_no_variables(CtlInstance *inst, const char *function, const char *type_name, const unsigned int vr[],
                           size_t nvr, const void *value)
{
    if (nvr == 0) {
        return CST_OK;
    }
    REQUIRE_POINTER(vr)
    REQUIRE_POINTER(value)
    return ctl_fail(inst, "%s: unknown value reference %u: the controller has no %s variables.", function, vr[0],
                    type_name);
}

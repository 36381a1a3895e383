/*
 * loop.c - the compiled closed loop of the native engine; see loop.h. Every expression is written
 * as in harness/trirotor/sim/master.py, harness/trirotor/sim/integrators.py (Rk4), harness/trirotor/sim/sensors.py, trirotor_control.model
 * and trirotor_control.allocation, in the same order, so that the results equal the Python
 * master's bit for bit (with -ffp-contract=off).
 */
#include "loop.h"

#include <math.h>

/* Python's max(a, b) and min(a, b): the first argument unless the second compares greater
 * (smaller); a NaN first argument propagates, as in make_actuation's clipping. */
static double py_max(double a, double b) { return b > a ? b : a; }
static double py_min(double a, double b) { return b < a ? b : a; }

static int all_finite(const double *v, int n)
{
    int i;
    for (i = 0; i < n; i++) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

static int fail_call(trn_run *r, int result, int call, int status, double t)
{
    r->error_call = call;
    r->fmi_status = status;
    r->error_t = t;
    return result;
}

/* PlantFMU.derivative_function's derivs(t, state, values, same_time): dx at (t, state) with the
 * varying disturbances `values` (n_varying doubles), time and inputs set unless same_time. */
static int derivs(trn_run *r, double t, const double *state, const double *values, int same_time,
                  double *dx)
{
    const trn_plant *p = &r->plant;
    int st;
    if (!same_time) {
        st = p->set_time(p->component, t);
        if (st > 1) {
            return fail_call(r, TRN_FMU_ERROR, TRN_CALL_SET_TIME, st, t);
        }
        if (r->n_varying) {
            st = p->set_real(p->component, r->vr_varying, (size_t)r->n_varying, values);
            if (st > 1) {
                return fail_call(r, TRN_FMU_ERROR, TRN_CALL_SET_DISTURBANCE, st, t);
            }
        }
    }
    st = p->set_states(p->component, state, (size_t)r->nx);
    if (st > 1) {
        return fail_call(r, all_finite(state, r->nx) ? TRN_FMU_ERROR : TRN_NONFINITE_STATE,
                         TRN_CALL_SET_STATES, st, t);
    }
    st = p->get_derivatives(p->component, dx, (size_t)r->nx);
    if (st > 1) {
        return fail_call(r, TRN_FMU_ERROR, TRN_CALL_GET_DERIVATIVES, st, t);
    }
    return TRN_OK;
}

/* integrators.Rk4's advance(k, t, x): `substeps` classic RK4 steps of h = Ts / substeps over all
 * nx components, each as there (x0 + h2 * a0, ..., x0 + h6 * (a0 + 2 (b0 + c0) + d0)). */
static int advance(trn_run *r, long long k, double t)
{
    const int m = r->substeps, nd = r->n_varying, nx = r->nx;
    const double h = r->Ts / (double)m;
    const double h2 = 0.5 * h, h6 = h / 6.0;
    double *x = r->x;
    double a[TRN_MAX_NX], b[TRN_MAX_NX], c[TRN_MAX_NX], d[TRN_MAX_NX], y[TRN_MAX_NX];
    int j, i, st;
    for (j = 0; j < m; j++) {
        const double t0 = t + (double)j * h;
        const double *s0 = 0, *s1 = 0, *s2 = 0;
        if (nd) {
            const long long i0 = 2 * ((long long)m * k + j);
            s0 = r->stage_values + i0 * nd;
            s1 = s0 + nd;
            s2 = s1 + nd;
        }
        st = derivs(r, t0, x, s0, r->fresh, a);
        if (st) return st;
        r->fresh = 1;
        for (i = 0; i < nx; i++) y[i] = x[i] + h2 * a[i];
        st = derivs(r, t0 + h2, y, s1, 0, b);
        if (st) return st;
        for (i = 0; i < nx; i++) y[i] = x[i] + h2 * b[i];
        st = derivs(r, t0 + h2, y, s1, 1, c);
        if (st) return st;
        for (i = 0; i < nx; i++) y[i] = x[i] + h * c[i];
        st = derivs(r, t0 + h, y, s2, 0, d);
        if (st) return st;
        for (i = 0; i < nx; i++) x[i] = x[i] + h6 * (a[i] + 2.0 * (b[i] + c[i]) + d[i]);
    }
    return TRN_OK;
}

/* sensors._quantizer's q(i, v): step * round(v / step), or v for a step of 0. Python's round()
 * is half-to-even (nearbyint in the default rounding mode) and gives an int, so a zero is +0 and
 * an infinite or NaN quotient raises (*err). */
static double quantize(double step, double v, int *err)
{
    double q, n;
    if (!(step > 0.0)) {
        return v;
    }
    q = v / step;
    if (isinf(q)) {
        *err = TRN_SENSOR_ROUND_INFINITY;
        return v;
    }
    if (isnan(q)) {
        *err = TRN_SENSOR_ROUND_NAN;
        return v;
    }
    n = nearbyint(q);
    return step * (n == 0.0 ? 0.0 : n);
}

/* trirotor_control.model.body_to_euler_rates(phi, theta, pqr), as written there (tan theta, not
 * smc_tde_body_to_euler_rates' sin/cos quotient: the Python master's rounding). The other way,
 * euler_to_body_rates, is smc_tde_euler_to_body_rates, the same expressions. */
static void body_to_euler(double phi, double theta, const double w[3], double e[3])
{
    const double sf = sin(phi), cf = cos(phi), ct = cos(theta), tt = tan(theta);
    e[0] = w[0] + (sf * w[1] + cf * w[2]) * tt;
    e[1] = cf * w[1] - sf * w[2];
    e[2] = (sf * w[1] + cf * w[2]) / ct;
}

/* make_sensors' measure(k, x): y = (y1, y2) from the state s of sample k - delay (the first
 * state before that; earlier states are the recorded rows), in the Python expression order. */
static int measure(trn_run *r, long long k, double y[6])
{
    const trn_sensors *m = &r->sensors;
    const long long j = k >= m->delay ? k - m->delay : 0;
    const double *s = j == k ? r->x : r->rows + (long long)r->row_width * j + 1;
    const double *n_a = m->angle_noise + 3 * k, *n_r = m->rate_noise + 3 * k;
    int err = 0, i;
    for (i = 0; i < 3 && !err; i++) {
        y[i] = quantize(m->angle_step[i], s[i] + m->angle_bias[i] + n_a[i], &err);
    }
    if (m->gyro) {
        double w[3], w_m[3];
        smc_tde_euler_to_body_rates(s[0], s[1], s + 3, w);
        for (i = 0; i < 3 && !err; i++) {
            w_m[i] = quantize(m->rate_step[i], w[i] + m->rate_bias[i] + n_r[i], &err);
        }
        if (!err && (isinf(y[0]) || isinf(y[1]))) {
            err = TRN_SENSOR_DOMAIN; /* math.sin/cos/tan raise for an infinite argument */
        }
        if (!err) {
            body_to_euler(y[0], y[1], w_m, y + 3);
        }
    } else {
        for (i = 0; i < 3 && !err; i++) {
            y[3 + i] = quantize(m->rate_step[i], s[3 + i] + m->rate_bias[i] + n_r[i], &err);
        }
    }
    return err;
}

/* The n actuator inputs set on the FMU (thrusts, and the tail tilt for the servo), then the applied
 * torques read back, as make_actuation's set_f and get_tau. */
static int set_actuators_get_torques(trn_run *r, double t, const double *f, size_t n, double tau[3])
{
    const trn_plant *p = &r->plant;
    int st = p->set_real(p->component, r->vr_actuators, n, f);
    if (st > 1) {
        return fail_call(r, TRN_FMU_ERROR, TRN_CALL_SET_ACTUATORS, st, t);
    }
    st = p->get_real(p->component, r->vr_torques, 3, tau);
    if (st > 1) {
        return fail_call(r, TRN_FMU_ERROR, TRN_CALL_GET_TORQUES, st, t);
    }
    return TRN_OK;
}

/* master._tail_servo's apply_servo(t, u): ThrustAllocator.allocate(u, T), the achieved torque
 * reported when any demand was not met, (f1, f2, f3, alpha) set on the FMU, the torques read back;
 * f and the commanded tilt (f[3]) as recorded. */
static int actuate_servo(trn_run *r, double t, const double u[3], double tau[3], double f[4])
{
    thrust_alloc_result out;
    int st, i;
    st = thrust_alloc_allocate(r->servo, u, r->servo_thrust, &out);
    if (st) { /* u is finite (checked) and T positive: not reached unless the allocator is bad */
        r->controller_status = st;
        r->error_t = t;
        return TRN_ALLOCATION_ERROR;
    }
    if (out.limited && r->controller_kind == TRN_CONTROLLER_SMC_TDE) {
        st = smc_tde_report_applied(r->controller, out.tau);
        if (st) {
            r->controller_status = st;
            r->error_t = t;
            return TRN_REPORT_ERROR;
        }
    }
    for (i = 0; i < 3; i++) {
        f[i] = out.f[i];
    }
    f[3] = out.alpha;
    return set_actuators_get_torques(r, t, f, 4, tau);
}

/* make_actuation's actuate(t, u): the command on the FMU's inputs; tau and f as recorded
 * (f[3]: the tail servo's commanded tilt). */
static int actuate(trn_run *r, double t, const double u[3], double tau[3], double f[4])
{
    const trn_plant *p = &r->plant;
    const double lo = r->f_min, hi = r->f_max;
    int st, i;
    if (r->actuation == TRN_ACTUATION_TORQUE) {
        st = p->set_real(p->component, r->vr_actuators, 3, u);
        if (st > 1) {
            return fail_call(r, TRN_FMU_ERROR, TRN_CALL_SET_ACTUATORS, st, t);
        }
        for (i = 0; i < 3; i++) {
            tau[i] = u[i];
            f[i] = NAN;
        }
        return TRN_OK;
    }
    if (r->actuation == TRN_ACTUATION_TAIL_SERVO) {
        return actuate_servo(r, t, u, tau, f);
    }
    if (r->controller_kind == TRN_CONTROLLER_ZERO) {
        f[0] = f[1] = f[2] = 0.0; /* zero torque is zero thrust (no limits with controller 'none') */
    } else {
        const double *g = r->geometry;
        st = smc_tde_torques_to_thrusts(u, g[0], g[1], g[2], g[3], f);
        if (st) {
            r->controller_status = st;
            r->error_t = t;
            return TRN_ALLOCATION_ERROR;
        }
        if ((isfinite(lo) || isfinite(hi))
            && !(lo <= f[0] && f[0] <= hi && lo <= f[1] && f[1] <= hi && lo <= f[2] && f[2] <= hi)) {
            double achieved[3];
            for (i = 0; i < 3; i++) {
                f[i] = py_min(py_max(f[i], lo), hi);
            }
            smc_tde_thrusts_to_torques(f, g[0], g[1], g[2], g[3], achieved);
            st = smc_tde_report_applied(r->controller, achieved);
            if (st) {
                r->controller_status = st;
                r->error_t = t;
                return TRN_REPORT_ERROR;
            }
        }
    }
    return set_actuators_get_torques(r, t, f, 3, tau);
}

static int config_ok(const trn_run *r, long long k_end)
{
    const trn_plant *p = &r->plant;
    if (p->set_real == 0 || p->get_real == 0 || p->set_time == 0 || p->set_states == 0
        || p->get_derivatives == 0 || r->x1d == 0 || r->x2d == 0 || r->x2d_dot == 0
        || r->at_samples == 0 || r->rows == 0) {
        return 0;
    }
    if (r->n_samples < 0 || r->k < 0 || k_end < r->k || k_end > r->n_samples + 1 || r->substeps < 1
        || r->n_varying < 0 || r->n_varying > TRN_MAX_VARYING || (r->n_varying && r->stage_values == 0)
        || r->nx < TRN_N_ATTITUDE || r->nx > TRN_MAX_NX) {
        return 0;
    }
    if (r->row_width != TRN_N_COLUMNS + (r->use_sensors ? 6 : 0) + (r->record_applied ? 4 : 0)
                            + (r->actuation == TRN_ACTUATION_TAIL_SERVO ? 1 : 0)) {
        return 0;
    }
    if (r->use_sensors && (r->sensors.angle_noise == 0 || r->sensors.rate_noise == 0 || r->sensors.delay < 0)) {
        return 0;
    }
    if (r->actuation == TRN_ACTUATION_TAIL_SERVO && r->servo == 0) {
        return 0;
    }
    if (r->actuation < TRN_ACTUATION_THRUST || r->actuation > TRN_ACTUATION_TAIL_SERVO) {
        return 0;
    }
    if (r->controller_kind == TRN_CONTROLLER_SMC_TDE) {
        return r->controller != 0;
    }
    return r->controller_kind == TRN_CONTROLLER_ZERO;
}

/* The sample loop of Simulator._loop; one function so that it reads next to master.py. */
int trn_run_samples(trn_run *r, long long k_end)
{
    static const double zero3[3] = {0.0, 0.0, 0.0};
    const double nan3[3] = {NAN, NAN, NAN};
    double u[3], tau[3], f[4];
    long long k;
    int st, i;

    if (r == 0 || !config_ok(r, k_end)) {
        return TRN_BAD_RUN;
    }
    r->error_call = TRN_CALL_NONE;
    for (k = r->k; k < k_end; k++) {
        const double t = (double)k * r->Ts;
        const double *x = r->x, *x1d = r->x1d + 3 * k, *x2d = r->x2d + 3 * k;
        const double *h_hat = nan3, *S = nan3;
        const double *y1 = x, *y2 = x + 3; /* what the controller sees */
        double *row, chk;
        int col;
        r->k = k;
        if (!(fabs(x[0]) <= r->max_abs_angle && fabs(x[1]) <= r->max_abs_angle
              && fabs(x[2]) <= r->max_abs_angle && fabs(x[3]) <= r->max_abs_rate
              && fabs(x[4]) <= r->max_abs_rate && fabs(x[5]) <= r->max_abs_rate)) {
            r->error_t = t;
            return TRN_DIVERGED;
        }
        if (r->use_sensors) {
            st = measure(r, k, r->y);
            if (st) {
                r->controller_status = st;
                r->error_t = t;
                return TRN_SENSOR_ERROR;
            }
            y1 = r->y;
            y2 = r->y + 3;
        } else {
            for (i = 0; i < 6; i++) r->y[i] = x[i];
        }
        if (r->controller_kind == TRN_CONTROLLER_SMC_TDE) {
            const smc_tde_result *last;
            st = smc_tde_step(r->controller, t, y1, y2, x1d, x2d, r->x2d_dot + 3 * k, u);
            if (st) {
                r->controller_status = st;
                r->error_t = t;
                return TRN_CONTROLLER_ERROR;
            }
            last = smc_tde_last(r->controller);
            h_hat = last->h_hat;
            S = last->S;
        } else {
            u[0] = zero3[0];
            u[1] = zero3[1];
            u[2] = zero3[2];
        }
        chk = u[0] + u[1] + u[2];
        if (chk - chk != 0.0) {
            r->error_t = t;
            return TRN_NONFINITE_COMMAND;
        }
        st = actuate(r, t, u, tau, f);
        if (st) {
            return st;
        }
        /* The row of COLUMNS: time, x, x1d, tau, f, disturbances, h_hat, S, x2d; then the measured
         * y, the applied actuator values and the commanded tilt, where the run records them. */
        row = r->rows + (long long)r->row_width * k;
        row[0] = t;
        for (i = 0; i < TRN_N_ATTITUDE; i++) row[1 + i] = x[i];
        for (i = 0; i < 3; i++) {
            row[7 + i] = x1d[i];
            row[10 + i] = tau[i];
            row[13 + i] = f[i];
            row[22 + i] = h_hat[i];
            row[25 + i] = S[i];
            row[28 + i] = x2d[i];
        }
        for (i = 0; i < 6; i++) row[16 + i] = r->at_samples[6 * k + i];
        col = TRN_N_COLUMNS;
        if (r->use_sensors) {
            for (i = 0; i < 6; i++) row[col + i] = r->y[i];
            col += 6;
        }
        if (r->record_applied) {
            const trn_plant *p = &r->plant;
            st = p->get_real(p->component, r->vr_applied, 4, row + col);
            if (st > 1) {
                return fail_call(r, TRN_FMU_ERROR, TRN_CALL_GET_APPLIED, st, t); /* row k not recorded */
            }
            col += 4;
        }
        if (r->actuation == TRN_ACTUATION_TAIL_SERVO) {
            row[col] = f[3];
        }
        if (k == r->n_samples) {
            continue; /* the last sample: recorded, not integrated past */
        }
        st = advance(r, k, t);
        if (st) {
            r->k = k + 1; /* row k is recorded; the failure is in the interval after it */
            return st;
        }
    }
    r->k = k_end;
    return TRN_OK;
}

/* PlantFMU.configure (Model Exchange, FMI 2.0) after the first run: reset, the start values,
 * initialization, event iteration, continuous-time mode; then the first state and the controller. */
static int restart(trn_batch_run *b, const trn_restart *fmu)
{
    trn_run *r = b->run;
    void *c = r->plant.component;
    trn_event_info info;
    int st;
    if (b->restart) {
        if ((st = fmu->reset(c)) > 1) return st;
        if (b->n_start && (st = r->plant.set_real(c, b->start_vr, (size_t)b->n_start, b->start_values)) > 1) return st;
        if ((st = fmu->setup_experiment(c, 0, 0.0, b->start_time, 0, 0.0)) > 1) return st;
        if ((st = fmu->enter_initialization_mode(c)) > 1) return st;
        if ((st = fmu->exit_initialization_mode(c)) > 1) return st;
        info.new_discrete_states_needed = 1;
        info.terminate_simulation = 0;
        while (info.new_discrete_states_needed) {
            if ((st = fmu->new_discrete_states(c, &info)) > 1) return st;
            if (info.terminate_simulation) return 3;
        }
        if ((st = fmu->enter_continuous_time_mode(c)) > 1) return st;
    }
    if ((st = fmu->get_continuous_states(c, r->x, (size_t)r->nx)) > 1) return st;
    if (r->controller_kind == TRN_CONTROLLER_SMC_TDE) {
        if (b->controller_params == 0) return 3;
        st = smc_tde_init(r->controller, b->controller_params, b->time_tolerance);
        if (st) return 100 + (st < 0 ? -st : st);
    }
    r->k = 0;
    r->fresh = 0;
    return 0;
}

long long trn_run_batch(trn_batch_run *runs, long long n, const trn_restart *fmu)
{
    long long i;
    if (runs == 0 || fmu == 0 || fmu->reset == 0 || fmu->setup_experiment == 0 || fmu->enter_initialization_mode == 0
        || fmu->exit_initialization_mode == 0 || fmu->new_discrete_states == 0
        || fmu->enter_continuous_time_mode == 0 || fmu->get_continuous_states == 0) {
        return 0;
    }
    for (i = 0; i < n; i++) {
        trn_batch_run *b = runs + i;
        int st;
        if (b->run == 0 || b->run->controller_kind < 0) {
            b->result = TRN_BAD_RUN;
            return i;
        }
        st = restart(b, fmu);
        if (st) {
            b->result = TRN_RESTART_ERROR;
            b->restart_status = st;
            continue;
        }
        b->restart_status = 0;
        b->result = trn_run_samples(b->run, b->run->n_samples + 1);
        if (b->result == TRN_BAD_RUN) {
            return i;
        }
    }
    return n;
}

unsigned long trn_sizeof_run(void) { return (unsigned long)sizeof(trn_run); }

int trn_max_delay(void) { return SMC_TDE_MAX_DELAY; }

int trn_max_nx(void) { return TRN_MAX_NX; }

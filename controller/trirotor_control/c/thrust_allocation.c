/*
 * thrust_allocation.c - thrust-aware allocation with the tail tilt; see thrust_allocation.h.
 *
 * A statement-by-statement transcription of controller/trirotor_control/thrust_allocation.py (ThrustAllocator and
 * its helpers, same names): the same operations on the same operands in the same order. Python's
 * max()/min() keep the first argument unless a later one is strictly larger/smaller; py_max and
 * py_min do the same (fmax/fmin may pick either of -0.0 and 0.0). Keep the two in step.
 */
#include "thrust_allocation.h"

#include <math.h>

#define THRUST_ALLOC_MAGIC 0x54414c43 /* "TALC" */
#define PI_ 3.14159265358979323846    /* the double nearest pi, Python's math.pi */
#define HALF_PI (0.5 * PI_)           /* thrust_allocation.py: _HALF_PI */
#define EPS 1e-12                     /* thrust_allocation.py: _EPS */

typedef char thrust_alloc_result_has_no_padding[(sizeof(thrust_alloc_result) == 8 * sizeof(double) + 2 * sizeof(int)) ? 1 : -1];

/* norm2(x, y): sqrt(x*x + y*y), the length of the tail rotor's thrust vector, computed as
 * thrust_allocation.py's norm2 computes it: the same IEEE operations in the same order (two
 * products, a sum, a correctly rounded sqrt; no fused multiply-add: compile with
 * -ffp-contract=off), so the two agree bit for bit with no library's hypot involved. Where a
 * square would overflow or lose its digits to underflow, both scale x and y by the same power of
 * two first (exact) and undo it after. Error: below 2 ulp of the exact length. */
#define NORM2_BIG 0x1p500
#define NORM2_SMALL 0x1p-500
#define NORM2_DOWN 0x1p-600
#define NORM2_UP 0x1p600

static double norm2(double x, double y)
{
    double a = fabs(x), b = fabs(y);
    double m = a >= b ? a : b;
    if (m > NORM2_BIG) {
        x *= NORM2_DOWN;
        y *= NORM2_DOWN;
        return sqrt(x * x + y * y) * NORM2_UP;
    }
    if (m < NORM2_SMALL) {
        x *= NORM2_UP;
        y *= NORM2_UP;
        return sqrt(x * x + y * y) * NORM2_DOWN;
    }
    return sqrt(x * x + y * y);
}

double thrust_alloc_norm2(double x, double y) { return norm2(x, y); }

static double py_max(double a, double b) { return b > a ? b : a; }
static double py_min(double a, double b) { return b < a ? b : a; }
static double clip(double x, double lo, double hi) { return py_min(py_max(x, lo), hi); }
static int is_positive(double x) { return isfinite(x) && x > 0.0; }

void thrust_alloc_params_default(thrust_alloc_params *p)
{
    if (p == 0) {
        return;
    }
    p->l1 = 0.275;
    p->l2 = 0.42;
    p->l3 = 0.52;
    p->mass = 1.5;
    p->g = 9.80665;
    p->f_min = -INFINITY;
    p->f_max = INFINITY;
    p->alpha_min = -INFINITY;
    p->alpha_max = INFINITY;
    p->alpha_rest = 0.0;
}

/* ThrustAllocator.__init__, same rules and order. */
static int validate(const thrust_alloc_params *p)
{
    int given_min, given_max;
    double lo, hi;
    if (!is_positive(p->l1)) return THRUST_ALLOC_ERR_L1;
    if (!is_positive(p->l2)) return THRUST_ALLOC_ERR_L2;
    if (!is_positive(p->l3)) return THRUST_ALLOC_ERR_L3;
    if (!is_positive(p->mass)) return THRUST_ALLOC_ERR_MASS;
    if (!is_positive(p->g)) return THRUST_ALLOC_ERR_G;
    if (isnan(p->f_min) || p->f_min == INFINITY) return THRUST_ALLOC_ERR_F_MIN;
    if (isnan(p->f_max) || p->f_max == -INFINITY) return THRUST_ALLOC_ERR_F_MAX;
    if (isfinite(p->f_max) && !(p->f_max > py_max(isfinite(p->f_min) ? p->f_min : 0.0, 0.0))) {
        return THRUST_ALLOC_ERR_F_MAX;
    }
    if (isnan(p->alpha_min) || p->alpha_min == INFINITY) return THRUST_ALLOC_ERR_ALPHA_MIN;
    if (isnan(p->alpha_max) || p->alpha_max == -INFINITY) return THRUST_ALLOC_ERR_ALPHA_MAX;
    given_min = isfinite(p->alpha_min);
    given_max = isfinite(p->alpha_max);
    lo = given_min ? p->alpha_min : -HALF_PI;
    hi = given_max ? p->alpha_max : HALF_PI;
    if (isfinite(p->f_min) || isfinite(p->f_max) || given_min || given_max) {
        if (!(-HALF_PI <= lo && lo <= HALF_PI)) return THRUST_ALLOC_ERR_ALPHA_MIN;
        if (!(-HALF_PI <= hi && hi <= HALF_PI)) return THRUST_ALLOC_ERR_ALPHA_MAX;
        if (!(lo < hi)) return THRUST_ALLOC_ERR_ALPHA_MAX;
    }
    if (!isfinite(p->alpha_rest)) return THRUST_ALLOC_ERR_ALPHA_REST;
    return THRUST_ALLOC_OK;
}

int thrust_alloc_init(thrust_alloc *a, const thrust_alloc_params *p)
{
    int st;
    if (a == 0) {
        return THRUST_ALLOC_ERR_NULL;
    }
    a->magic = 0;
    if (p == 0) {
        return THRUST_ALLOC_ERR_NULL;
    }
    st = validate(p);
    if (st != THRUST_ALLOC_OK) {
        return st;
    }
    a->p = *p;
    a->limited = isfinite(p->f_min) || isfinite(p->f_max) || isfinite(p->alpha_min) || isfinite(p->alpha_max);
    a->p.alpha_min = isfinite(p->alpha_min) ? p->alpha_min : -HALF_PI;
    a->p.alpha_max = isfinite(p->alpha_max) ? p->alpha_max : HALF_PI;
    if (a->limited) {
        a->p.alpha_rest = clip(p->alpha_rest, a->p.alpha_min, a->p.alpha_max);
    }
    a->magic = THRUST_ALLOC_MAGIC;
    return THRUST_ALLOC_OK;
}

static int is_ready(const thrust_alloc *a) { return a != 0 && a->magic == THRUST_ALLOC_MAGIC; }

double thrust_alloc_hover_thrust(const thrust_alloc *a)
{
    return is_ready(a) ? a->p.mass * a->p.g : NAN;
}

/* allocate(): the unlimited closed form (inputs already checked). */
static void closed_form(double tp, double tt, double ty, double T, double l1, double l2, double l3,
                        double alpha_rest, double f[3], double *alpha)
{
    double z = (tt + l1 * T) / (l1 + l3);
    double s = T - z;
    double d = tp / l2;
    double y = 0.0 - ty / l3; /* 0.0 - : no -0.0 tilt at zero yaw */
    double f3 = norm2(z, y);
    *alpha = f3 > 0.0 ? atan2(y, z) : alpha_rest;
    f[0] = 0.5 * (s + d);
    f[1] = 0.5 * (s - d);
    f[2] = f3;
}

int thrust_alloc_closed_form(const double tau[3], double T, double l1, double l2, double l3,
                             double alpha_rest, double f[3], double *alpha)
{
    if (tau == 0 || f == 0 || alpha == 0) {
        return THRUST_ALLOC_ERR_NULL;
    }
    closed_form(tau[0], tau[1], tau[2], T, l1, l2, l3, alpha_rest, f, alpha);
    return THRUST_ALLOC_OK;
}

static void forward(const double f[3], double alpha, double l1, double l2, double l3, double tau[3], double *T)
{
    double f1 = f[0], f2 = f[1], f3 = f[2];
    double z = f3 * cos(alpha);
    tau[0] = l2 * (f1 - f2);
    tau[1] = -l1 * (f1 + f2) + l3 * z;
    tau[2] = -l3 * f3 * sin(alpha);
    *T = f1 + f2 + z;
}

int thrust_alloc_forward(const double f[3], double alpha, double l1, double l2, double l3, double tau[3],
                         double *T)
{
    double t_ach;
    if (f == 0 || tau == 0) {
        return THRUST_ALLOC_ERR_NULL;
    }
    forward(f, alpha, l1, l2, l3, tau, &t_ach);
    if (T != 0) {
        *T = t_ach;
    }
    return THRUST_ALLOC_OK;
}

/* ---------------------------------------------------------------------------------- saturation */

/* _bounds: front min, front max, tail min, tail max [N]. */
static void bounds(const thrust_alloc *a, double *lo, double *hi, double *r0, double *r1)
{
    *lo = a->p.f_min; /* -INFINITY when not given, as in Python */
    *hi = a->p.f_max;
    *r0 = py_max(*lo, 0.0);
    *r1 = *hi;
}

static int inside(const thrust_alloc *a, const double f[3], double alpha)
{
    double lo, hi, r0, r1, tol;
    bounds(a, &lo, &hi, &r0, &r1);
    tol = EPS * py_max(py_max(py_max(1.0, fabs(f[0])), fabs(f[1])), fabs(f[2]));
    return lo - tol <= f[0] && f[0] <= hi + tol && lo - tol <= f[1] && f[1] <= hi + tol
           && r0 - tol <= f[2] && f[2] <= r1 + tol
           && a->p.alpha_min - EPS <= alpha && alpha <= a->p.alpha_max + EPS;
}

/* _largest_scale: largest s in [0, 1] for which s (D, P) is realisable (constraints g0 + s g1 <= 0,
 * taken in the Python list's order). */
static double largest_scale(double D, double P, double a, double b, double zmin, double zmax, double l1,
                            double l3)
{
    double g0[3], g1[3], s = 1.0;
    double ad = fabs(D);
    int n = 0, i;
    if (a > -INFINITY && b < INFINITY) {
        g0[n] = 2.0 * (a - b);
        g1[n++] = 2.0 * ad;
    }
    if (a > -INFINITY && zmax < INFINITY) {
        g0[n] = 2.0 * l1 * a / l3 - zmax;
        g1[n++] = (P + l1 * ad) / l3;
    }
    if (b < INFINITY) {
        g0[n] = zmin - 2.0 * l1 * b / l3;
        g1[n++] = (-P + l1 * ad) / l3;
    }
    for (i = 0; i < n; i++) {
        if (g0[i] > 0.0) {
            return 0.0; /* even zero roll and pitch are infeasible: limits inconsistent; best effort */
        }
        if (g1[i] > 0.0) {
            s = py_min(s, -g0[i] / g1[i]);
        }
    }
    return py_max(s, 0.0);
}

/* _half_y_interval: feasible Y >= 0 as [*lo, *hi]; returns 0 when there is none. */
static int half_y_interval(double za, double zb, double r0, double r1, double amin, double amax, double *lo_out,
                           double *hi_out)
{
    double lo, hi;
    if (amax <= 0.0) {
        double z_lo = amax == 0.0 ? py_max(py_max(za, 0.0), r0) : py_max(za, 0.0);
        double z_hi = amax == 0.0 ? py_min(zb, r1) : (r0 == 0.0 ? 0.0 : -1.0);
        *lo_out = *hi_out = 0.0;
        return z_lo <= z_hi;
    }
    lo = 0.0;
    hi = r1;
    if (amin > 0.0) {
        lo = py_max(py_max(lo, za * tan(amin)), r0 * sin(amin));
    }
    if (zb < INFINITY) {
        lo = py_max(lo, sqrt(py_max(r0 * r0 - zb * zb, 0.0)));
    }
    if (za > 0.0 && r1 < INFINITY) {
        hi = py_min(hi, sqrt(py_max(r1 * r1 - za * za, 0.0)));
    }
    if (amax < HALF_PI) {
        if (zb < INFINITY) {
            hi = py_min(hi, zb * tan(amax));
        }
        if (r1 < INFINITY) {
            hi = py_min(hi, r1 * sin(amax));
        }
    }
    if (py_max(za, 0.0) > zb) {
        return 0;
    }
    *lo_out = lo;
    *hi_out = hi;
    return lo <= hi * (1.0 + 1e-12) + 1e-15;
}

/* _closest_feasible_y: the candidates (positive side, then negative side), the closest to y_des,
 * ties to the one of y_des's sign, then to the first. */
static double closest_feasible_y(double y_des, double za, double zb, double r0, double r1, double amin,
                                 double amax)
{
    double cand[2], lo, hi, best, best_d;
    int n = 0, i, best_w;
    if (half_y_interval(za, zb, r0, r1, amin, amax, &lo, &hi)) {
        double c = py_min(py_max(y_des, lo), hi);
        if (isfinite(c)) cand[n++] = c;
    }
    if (half_y_interval(za, zb, r0, r1, -amax, -amin, &lo, &hi)) {
        double c = -py_min(py_max(-y_des, lo), hi);
        if (isfinite(c)) cand[n++] = c;
    }
    if (n == 0) {
        return 0.0; /* round-off fallback (stage 1 guarantees a feasible point) */
    }
    best = cand[0];
    best_d = fabs(cand[0] - y_des);
    best_w = cand[0] * y_des < 0.0;
    for (i = 1; i < n; i++) {
        double d = fabs(cand[i] - y_des);
        int w = cand[i] * y_des < 0.0;
        if (d < best_d || (d == best_d && w < best_w)) {
            best = cand[i];
            best_d = d;
            best_w = w;
        }
    }
    return best;
}

/* _z_interval: vertical components Z that, with lateral Y, satisfy every limit (lo > hi: none). */
static void z_interval(double y, double za, double zb, double r0, double r1, double amin, double amax,
                       double *lo_out, double *hi_out)
{
    double lo = py_max(py_max(za, 0.0), sqrt(py_max(r0 * r0 - y * y, 0.0)));
    double hi = py_min(zb, r1 < INFINITY ? sqrt(py_max(r1 * r1 - y * y, 0.0)) : INFINITY);
    if (y > 0.0) {
        if (amax < HALF_PI) {
            lo = amax > 0.0 ? py_max(lo, y / tan(amax)) : INFINITY;
        }
        if (amin > 0.0) {
            hi = py_min(hi, y / tan(amin));
        }
    } else if (y < 0.0) {
        if (amin > -HALF_PI) {
            lo = amin < 0.0 ? py_max(lo, y / tan(amin)) : INFINITY;
        }
        if (amax < 0.0) {
            hi = py_min(hi, y / tan(amax));
        }
    } else if (!(amin <= 0.0 && 0.0 <= amax)) {
        hi = py_min(hi, 0.0); /* Y = 0 off the tilt range: only f3 = 0 */
    }
    *lo_out = lo;
    *hi_out = hi;
}

static void saturate(const thrust_alloc *al, double tp, double tt, double ty, double T, double f[3], double *alpha)
{
    double l1 = al->p.l1, l2 = al->p.l2, l3 = al->p.l3;
    double amin = al->p.alpha_min, amax = al->p.alpha_max;
    double a, b, r0, r1, D, P, cmin, cmax, zmin, zmax, s, za, zb, y, lo, hi, z_T, z, sigma, f1, f2, f3, al_;
    bounds(al, &a, &b, &r0, &r1);
    D = tp / l2;
    P = tt;
    /* Stage 1: roll and pitch, scaled by s. */
    cmin = py_min(cos(amin), cos(amax));
    cmax = (amin <= 0.0 && 0.0 <= amax) ? 1.0 : py_max(cos(amin), cos(amax));
    zmin = r0 * cmin;
    zmax = r1 == INFINITY ? INFINITY : r1 * cmax;
    s = largest_scale(D, P, a, b, zmin, zmax, l1, l3);
    D = s * D;
    P = s * P;
    za = a > -INFINITY ? (P + l1 * (2.0 * a + fabs(D))) / l3 : -INFINITY;
    zb = b < INFINITY ? (P + l1 * (2.0 * b - fabs(D))) / l3 : INFINITY;
    za = py_max(za, zmin);
    zb = py_min(zb, zmax);
    /* Stage 2: yaw. */
    y = closest_feasible_y(0.0 - ty / l3, za, zb, r0, r1, amin, amax);
    /* Stage 3: thrust. */
    z_interval(y, za, zb, r0, r1, amin, amax, &lo, &hi);
    z_T = (P + l1 * T) / (l1 + l3);
    z = lo <= hi ? py_min(py_max(z_T, lo), hi) : lo;
    sigma = (l3 * z - P) / l1;
    f1 = 0.5 * (sigma + D);
    f2 = 0.5 * (sigma - D);
    f3 = norm2(z, y);
    al_ = f3 > 0.0 ? atan2(y, z) : al->p.alpha_rest;
    /* Round-off only: the stages keep every value inside the limits. */
    f[0] = py_min(py_max(f1, a), b);
    f[1] = py_min(py_max(f2, a), b);
    f[2] = py_min(py_max(f3, r0), r1);
    *alpha = py_min(py_max(al_, amin), amax);
}

/* _unmet as bits. */
static int unmet(const double tau[3], double T, const double ach[3], double t_ach)
{
    static const int bit[3] = {THRUST_ALLOC_ROLL, THRUST_ALLOC_PITCH, THRUST_ALLOC_YAW};
    int out = 0, i;
    for (i = 0; i < 3; i++) {
        if (fabs(tau[i] - ach[i]) > 1e-9 * py_max(1.0, fabs(tau[i]))) {
            out |= bit[i];
        }
    }
    if (fabs(T - t_ach) > 1e-9 * py_max(1.0, fabs(T))) {
        out |= THRUST_ALLOC_THRUST;
    }
    return out;
}

int thrust_alloc_allocate(const thrust_alloc *a, const double tau[3], double T, thrust_alloc_result *out)
{
    double f[3], alpha, ach[3], t_ach;
    int limited = 0, i;
    if (a == 0 || tau == 0 || out == 0) {
        return THRUST_ALLOC_ERR_NULL;
    }
    if (!is_ready(a)) {
        return THRUST_ALLOC_ERR_NOT_INITIALISED;
    }
    if (!isfinite(tau[0]) || !isfinite(tau[1]) || !isfinite(tau[2])) {
        return THRUST_ALLOC_ERR_NONFINITE_TAU;
    }
    if (!isfinite(T)) {
        return THRUST_ALLOC_ERR_NONFINITE_T;
    }
    closed_form(tau[0], tau[1], tau[2], T, a->p.l1, a->p.l2, a->p.l3, a->p.alpha_rest, f, &alpha);
    if (!a->limited || inside(a, f, alpha)) {
        forward(f, alpha, a->p.l1, a->p.l2, a->p.l3, ach, &t_ach);
    } else {
        saturate(a, tau[0], tau[1], tau[2], T, f, &alpha);
        forward(f, alpha, a->p.l1, a->p.l2, a->p.l3, ach, &t_ach);
        limited = unmet(tau, T, ach, t_ach);
    }
    for (i = 0; i < 3; i++) {
        out->f[i] = f[i];
        out->tau[i] = ach[i];
    }
    out->alpha = alpha;
    out->T = t_ach;
    out->limited = limited;
    out->reserved = 0;
    return THRUST_ALLOC_OK;
}

const char *thrust_alloc_status_string(int status)
{
    switch (status) {
    case THRUST_ALLOC_OK: return "ok";
    case THRUST_ALLOC_ERR_NULL: return "a required pointer is NULL";
    case THRUST_ALLOC_ERR_NOT_INITIALISED: return "allocator not initialised (thrust_alloc_init failed or was not called)";
    case THRUST_ALLOC_ERR_L1: return "l1 must be finite and > 0";
    case THRUST_ALLOC_ERR_L2: return "l2 must be finite and > 0";
    case THRUST_ALLOC_ERR_L3: return "l3 must be finite and > 0";
    case THRUST_ALLOC_ERR_MASS: return "mass must be finite and > 0";
    case THRUST_ALLOC_ERR_G: return "g must be finite and > 0";
    case THRUST_ALLOC_ERR_F_MIN: return "f_min must be finite (-INFINITY: no lower limit)";
    case THRUST_ALLOC_ERR_F_MAX: return "f_max must be finite and > max(f_min, 0) (INFINITY: no upper limit)";
    case THRUST_ALLOC_ERR_ALPHA_MIN: return "alpha_min must be in [-pi/2, pi/2] (-INFINITY: not given)";
    case THRUST_ALLOC_ERR_ALPHA_MAX: return "alpha_max must be in [-pi/2, pi/2] and > alpha_min (INFINITY: not given)";
    case THRUST_ALLOC_ERR_ALPHA_REST: return "alpha_rest must be finite";
    case THRUST_ALLOC_ERR_NONFINITE_TAU: return "non-finite input tau";
    case THRUST_ALLOC_ERR_NONFINITE_T: return "non-finite input T";
    default: return "unknown status";
    }
}

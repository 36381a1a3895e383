"""Baseline attitude controllers to compare with SMC+TDE (issue 13), all on one protocol.

Protocol (the harness's plug-in interface; every class here follows it)::

    output = "torque"                      # step returns (tau_phi, tau_theta, tau_psi) [N m]
    telemetry = ("S", ...)                 # attributes that are 3-tuples, recorded as <name>_phi, ...
    __init__(self, *, Ts, **params)        # Ts [s] plus keyword parameters; ParameterError names a bad one
    step(t, x1, x2, x1d, x2d, x2d_dot)     # t [s]; Euler angles [rad], their rates [rad/s], reference
                                           # angle [rad], rate [rad/s], acceleration [rad/s^2]
    report_applied(tau)                    # torque that really acted after the last step [N m]
    reset()

Classes:

- :class:`SmcTde`: the paper's SMC+TDE (:class:`~trirotor_control.SmcTdeController`) under the
  protocol; defaults are the paper's gains (lam = 10, K = 2, L = Ts, sign switching).
- :class:`SmcTdeBoundaryLayer`: the same law with a saturation boundary layer (tuned defaults).
- :class:`ClassicalSmc`: the same surface and law with h_hat = 0; K must dominate |h|.
- :class:`CascadedPid`: angle P loop -> body-rate PID loop, as PX4 / ArduPilot fly it.
- :class:`SuperTwistingTde`: continuous second-order (super-twisting) SMC with TDE.

Common rules: parameters are validated at construction (:class:`ParameterError` naming the
parameter, also for an unknown name); a non-finite input raises :class:`NonFiniteInputError` and
leaves the state exactly as it was; a sample time that does not advance by Ts raises
:class:`SampleTimeError` (state untouched; ``reset`` after a gap); |cos(theta)| below
``cos_theta_min`` raises :class:`EulerSingularityError`. Default gains were tuned by the procedure
in the source repository's docs/baselines.md: a grid search on the paper's tracking case (section
IV.B) for the smallest largest-axis RMS error from t = 2 s on, under constraints on chattering (control
total variation at most the paper's law's) and on +-30 % inertia errors (``python tests/test_baselines.py --tune``).

Pure Python (``math`` only), like the rest of the package. The nominal model (W, W', W^-1 and the
nonlinear torque N(x) of eq. (1)) comes from :mod:`trirotor_control.model`; the SMC+TDE law itself
stays in :mod:`trirotor_control.smc_tde` and is wrapped, not copied.
"""

from __future__ import annotations

import math
from numbers import Real

from .errors import (
    EulerSingularityError,
    NonFiniteInputError,
    NonFiniteOutputError,
    ParameterError,
    SampleTimeError,
)
from .model import euler_matrix, euler_matrix_dot, f_and_g, nonlinear_torque
from .params import SmcTdeParams, _positive, _real, _vec3_positive
from .smc_tde import SmcTdeController, _check_finite

__all__ = ["SmcTde", "SmcTdeBoundaryLayer", "ClassicalSmc", "CascadedPid", "SuperTwistingTde"]

Vec3 = tuple[float, float, float]
_Z3: Vec3 = (0.0, 0.0, 0.0)
# Table I inertias, the nominal model every baseline starts from.
_IX, _IY, _IZ = 0.111132, 0.13282, 0.249039


# ------------------------------------------------------------------ shared helpers
def _reject_unknown(cls_name: str, unknown: dict) -> None:
    if unknown:
        name = sorted(unknown)[0]
        raise ParameterError(f"{name}: unknown parameter of {cls_name}")


def _vec3_nonneg(name: str, v) -> Vec3:
    """A scalar (broadcast) or 3 finite reals >= 0."""
    if isinstance(v, Real) and not isinstance(v, bool):
        x = _real(name, v)
        if x < 0.0:
            raise ParameterError(f"{name} must be >= 0, got {x!r}")
        return (x, x, x)
    if isinstance(v, (str, bytes)):
        raise ParameterError(f"{name} must be a scalar or 3 real numbers, got {v!r}")
    try:
        items = list(v)
    except TypeError:
        raise ParameterError(f"{name} must be a scalar or 3 real numbers, got {v!r}") from None
    if len(items) != 3:
        raise ParameterError(f"{name} must be a scalar or have 3 components, got {len(items)}")
    out = tuple(_real(f"{name}[{i}]", c) for i, c in enumerate(items))
    for i, x in enumerate(out):
        if x < 0.0:
            raise ParameterError(f"{name}[{i}] must be >= 0, got {x!r}")
    return out  # type: ignore[return-value]


def _vec3_limit(name: str, v) -> Vec3 | None:
    """None (no limit) or a scalar / 3 values > 0."""
    return None if v is None else _vec3_positive(name, v)


def _cos_theta_min(v) -> float:
    c = _real("cos_theta_min", v)
    if not 0.0 < c < 1.0:
        raise ParameterError(f"cos_theta_min must be in (0, 1), got {c!r}")
    return c


def _sample_time(Ts) -> float:
    return _positive("Ts", Ts)


def _check_step_inputs(t, x1, x2, x1d, x2d, x2d_dot) -> None:
    """Raise NonFiniteInputError naming the first non-finite input (one sum on the fast path)."""
    s = t + sum(x1) + sum(x2) + sum(x1d) + sum(x2d) + sum(x2d_dot)
    if s - s != 0.0:
        _check_finite(t, x1, x2, x1d, x2d, x2d_dot)


def _check_clock(k: int, t: float, t_prev: float, Ts: float, tol: float) -> None:
    if k and abs(t - t_prev - Ts) > tol:
        raise SampleTimeError(
            f"t must advance by Ts = {Ts!r} per step: t = {t!r} after {t_prev!r}"
            " (state untouched; call reset() after a gap)"
        )


def _check_attitude(theta: float, ctmin: float) -> None:
    ct = math.cos(theta)
    if -ctmin < ct < ctmin:
        raise EulerSingularityError(
            f"|cos(theta)| = {abs(ct):.3g} < cos_theta_min = {ctmin!r} at theta = {theta!r} rad:"
            " Euler matrix W (2) not safely invertible (state untouched)"
        )


def _applied3(tau) -> Vec3:
    a = tuple(tau)
    if len(a) != 3:
        raise ValueError(f"tau_applied must have 3 components, got {len(a)}")
    for i, v in enumerate(a):
        if not math.isfinite(v):
            raise NonFiniteInputError("tau_applied", i, v)
    return (float(a[0]), float(a[1]), float(a[2]))


def _matvec(M, v) -> Vec3:
    return (
        M[0][0] * v[0] + M[0][1] * v[1] + M[0][2] * v[2],
        M[1][0] * v[0] + M[1][1] * v[1] + M[1][2] * v[2],
        M[2][0] * v[0] + M[2][1] * v[1] + M[2][2] * v[2],
    )


def _torque_from_accel(x1, x2, w, J: Vec3) -> Vec3:
    """u = g^-1 (w - f) = J W w + N(x): the torque giving Theta'' = w on the nominal model (1)."""
    Ww = _matvec(euler_matrix(x1[0], x1[1]), w)
    N = nonlinear_torque(x1, x2, J[0], J[1], J[2])
    return (J[0] * Ww[0] + N[0], J[1] * Ww[1] + N[1], J[2] * Ww[2] + N[2])


def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


# -------------------------------------------------------------- SMC(+TDE) family
class SmcTde:
    """Kali et al.'s SMC+TDE, eqs. (9), (11)-(15), under the controller protocol.

    Per sample (all per axis i, see :mod:`trirotor_control.smc_tde` for the implementation)::

        e = x1 - x1d [rad],  S = e' + lam e [rad/s]                                         (9)
        u = g^-1 (x2d' - lam e' - f(x) - h_hat - K sw(S)) [N m]                        (11)-(13)
        h_hat = (x2_{k-n+1} - x2_{k-n}) / Ts - f(x_{k-n}) - g(x_{k-n}) u_{k-n} [rad/s^2]     (15)

    with f, g from the nominal inertias (Ix, Iy, Iz), L = n Ts, sw = sign (14), sat(S/phi_b) or
    tanh(S/phi_b). Parameters (keywords): ``lam`` [1/s], ``K`` [rad/s^2] (scalar or 3 values),
    ``L`` [s] (default Ts), ``switching``, ``phi_b`` [rad/s], ``use_tde``, nominal ``Ix``, ``Iy``,
    ``Iz`` [kg m^2], ``l1``, ``l2``, ``l3`` [m], ``alpha`` [rad] (allocation only),
    ``cos_theta_min``, ``time_tolerance`` (fraction of Ts, see SmcTdeController). Validation is
    SmcTdeParams' own. ``report_applied`` feeds the applied torque to the TDE.
    """

    output = "torque"
    telemetry: tuple[str, ...] = ("S", "h_hat")
    _DEFAULTS: dict = dict(lam=10.0, K=2.0, switching="sign", phi_b=None, use_tde=True)

    def __init__(self, *, Ts: float, time_tolerance: float | None = 1e-3, **params) -> None:
        kw = dict(self._DEFAULTS)
        kw.update(params)
        allowed = {f for f in SmcTdeParams.__dataclass_fields__ if f not in ("Ts", "n")}
        _reject_unknown(type(self).__name__, {k: v for k, v in kw.items() if k not in allowed})
        self._check_fixed(kw)
        if kw.get("L") is None:
            kw["L"] = Ts
        p = SmcTdeParams(Ts=_sample_time(Ts), **kw)
        try:
            self._ctl = SmcTdeController(p, time_tolerance=time_tolerance)
        except ValueError as exc:
            raise ParameterError(f"time_tolerance: {exc}") from None

    def _check_fixed(self, kw: dict) -> None:
        """Hook for subclasses that pin a parameter."""

    @property
    def controller(self) -> SmcTdeController:
        """The wrapped :class:`SmcTdeController`."""
        return self._ctl

    @property
    def params(self) -> SmcTdeParams:
        return self._ctl.params

    @property
    def S(self) -> Vec3:
        """Sliding variable S of the last step [rad/s]."""
        return self._ctl.S

    @property
    def h_hat(self) -> Vec3:
        """TDE estimate of the last step [rad/s^2] (zeros without TDE)."""
        return self._ctl.h_hat

    @property
    def e(self) -> Vec3:
        """Angle error x1 - x1d of the last step [rad]."""
        return self._ctl.e

    @property
    def u(self) -> Vec3:
        """Torque commanded by the last step [N m]."""
        return self._ctl.u

    @property
    def sliding_law(self) -> dict:
        """What the harness's bound (17) needs of the law (the contract: the source repository's
        docs/controllers.md): gains K [rad/s^2],
        lam [1/s], the TDE delay L [s], the switching function, whether the TDE is on and the
        model inertias [kg m^2]."""
        p = self.params
        three = lambda v: tuple(v) if isinstance(v, (tuple, list)) else (v, v, v)  # noqa: E731
        return {"K": three(p.K), "lam": three(p.lam), "L": p.L, "switching": p.switching,
                "use_tde": p.use_tde, "Ixyz": (p.Ix, p.Iy, p.Iz)}

    def step(self, t, x1, x2, x1d, x2d, x2d_dot) -> Vec3:
        """One sample; returns (tau_phi, tau_theta, tau_psi) [N m]."""
        return self._ctl.step(t, x1, x2, x1d, x2d, x2d_dot)

    def report_applied(self, tau) -> None:
        """The torque that acted after the last step [N m] (the TDE uses it)."""
        self._ctl.report_applied(tau)

    def reset(self) -> None:
        self._ctl.reset()


class SmcTdeBoundaryLayer(SmcTde):
    """SMC+TDE with a boundary layer: :class:`SmcTde` with sw(S) = sat(S / phi_b) by default.

    Inside |S| < phi_b the switching term is the linear K S / phi_b, so S' = -(K / phi_b) S + eps:
    no chattering, but only convergence to |S| <~ phi_b |eps| / K instead of finite-time reaching
    (the paper's introduction). ``switching`` may be "sat" or "tanh". Defaults (tuned on the paper's tracking
    case, the source repository's docs/baselines.md): lam = 10, K = 2 (the paper's), phi_b = 0.02 rad/s.
    """

    telemetry = ("S", "h_hat")
    _DEFAULTS = dict(lam=10.0, K=2.0, switching="sat", phi_b=0.02, use_tde=True)

    def _check_fixed(self, kw: dict) -> None:
        if kw["switching"] not in ("sat", "tanh"):
            raise ParameterError(f"switching must be 'sat' or 'tanh' here, got {kw['switching']!r}")


class ClassicalSmc(SmcTde):
    """Classical SMC: surface (9) and law (11)-(13) with the nominal f, g and no estimate (h_hat = 0).

        S = e' + lam e,   u = g^-1 (x2d' - lam e' - f(x) - K sw(S))   [N m]

    so that S' = -K sw(S) + h: reaching and sliding need K_i > sup |h_i| (the switching gain must
    dominate the whole uncertainty). ``switching`` "sign" (14), "sat" or "tanh" with ``phi_b``
    (boundary layer); with a layer, |S| settles at about phi_b |h| / K. Parameters as
    :class:`SmcTde` except ``use_tde`` (always False) and ``L`` (unused). Defaults (tuned for the
    paper's tracking case, whose |h| <= 3 rad/s^2, tuning in the source repository's docs/baselines.md): lam = 100, K = 6,
    switching "sat", phi_b = 0.06 rad/s.
    """

    telemetry = ("S",)
    _DEFAULTS = dict(lam=100.0, K=6.0, switching="sat", phi_b=0.06, use_tde=False)

    def _check_fixed(self, kw: dict) -> None:
        if kw["use_tde"] is not False:
            raise ParameterError("use_tde must be false for ClassicalSmc (use SmcTde for the TDE)")
        if kw.get("L") is not None:
            raise ParameterError("L: not a parameter of ClassicalSmc (it has no time-delay estimate)")


# --------------------------------------------------------------------- cascaded PID
class CascadedPid:
    """Cascaded attitude controller as autopilots fly it (PX4 attitude P + rate PID; ArduPilot
    AC_AttitudeControl): an angle P loop producing a rate setpoint, a body-rate PID loop, torque
    through the nominal inertia.

    Frames: the angle loop works on the ZYX Euler angles of eq. (2); the rate loop on body rates
    omega = W(x1) x2 [rad/s] (what a gyro measures), the torque is in the body frame, which is the
    frame of tau in eq. (1). Per sample k (all products per axis)::

        e      = x1 - x1d  (psi error wrapped to [-pi, pi))                          [rad]
        x2_sp  = x2d - Kp_angle e                       (reference-rate feedforward) [rad/s]
        w_sp   = clamp(W(x1) x2_sp, +-rate_max)                                      [rad/s]
        w      = W(x1) x2,   e_w = w_sp - w                                          [rad/s]
        d_k    = d_{k-1} + a ((w_k - w_{k-1}) / Ts - d_{k-1}),  a = Ts / (Ts + 1/(2 pi d_cutoff))
                                                    (filtered derivative of the measurement)
        a_ff   = W(x1) x2d' + W'(x1, x2) x2d        (reference acceleration, body frame) [rad/s^2]
        a_cmd  = Kp_rate e_w + I_k - Kd_rate d_k + a_ff                             [rad/s^2]
        tau_c  = J a_cmd,   tau = clamp(tau_c, +-tau_max)                            [N m]
        I_k+1  = clamp(I_k + Ts Ki_rate e_w + Ts k_aw J^-1 (tau_a - tau_c), +-i_limit)

    tau_a is the applied torque: ``tau`` itself, or what :meth:`report_applied` reports (then
    the integrator update is redone with it): back-calculation anti-windup with tracking gain
    k_aw [1/s], plus the clamp i_limit [rad/s^2]. The derivative acts on the measurement (no
    kick from setpoint steps); d = 0 on the first sample. Gains are per unit inertia, so that
    Kp_rate [1/s] is the rate-loop bandwidth, Ki_rate [1/s^2], Kd_rate [-], Kp_angle [1/s] the
    angle-loop bandwidth. Like the autopilots, the law has no gyroscopic term omega x J omega and
    no estimate of h: the integrator takes up slow disturbances.

    Parameters (keywords, scalar or 3 values unless noted): ``Kp_angle``, ``Kp_rate``,
    ``Ki_rate``, ``Kd_rate``, ``d_cutoff`` [Hz] (None: unfiltered), ``i_limit`` [rad/s^2]
    (None: no clamp), ``k_aw`` [1/s] (0: no back-calculation), ``rate_max`` [rad/s] (None: no
    limit; PX4's MC_*RATE_MAX default is 220 deg/s), ``tau_max`` [N m] (None: no limit),
    ``feedforward`` (bool: a_ff on/off), ``Ix``, ``Iy``, ``Iz`` [kg m^2], ``cos_theta_min``,
    ``time_tolerance``. Defaults (tuned on the paper's tracking case, the source repository's
    docs/baselines.md): Kp_angle = 50, Kp_rate = 100, Ki_rate = 8000, Kd_rate = 0.05, d_cutoff = 30 Hz, i_limit = 20,
    k_aw = 20, rate_max = 3.84 (220 deg/s), tau_max = (0.8, 1.0, 4.5) N m (just under the paper
    controller's peak torques on its tracking case; set the vehicle's own), feedforward on. Telemetry: ``e`` (Euler, [rad]) and ``i_term`` (body x, y, z recorded as _phi, _theta, _psi,
    [rad/s^2]).
    """

    output = "torque"
    telemetry = ("e", "i_term")

    def __init__(
        self,
        *,
        Ts: float,
        Kp_angle=50.0,
        Kp_rate=100.0,
        Ki_rate=8000.0,
        Kd_rate=0.05,
        d_cutoff: float | None = 30.0,
        i_limit=20.0,
        k_aw=20.0,
        rate_max=3.84,
        tau_max=(0.8, 1.0, 4.5),
        feedforward: bool = True,
        Ix: float = _IX,
        Iy: float = _IY,
        Iz: float = _IZ,
        cos_theta_min: float = 0.05,
        time_tolerance: float | None = 1e-3,
        **unknown,
    ) -> None:
        _reject_unknown(type(self).__name__, unknown)
        Ts = _sample_time(Ts)
        self.Ts = Ts
        self.Kp_angle = _vec3_nonneg("Kp_angle", Kp_angle)
        self.Kp_rate = _vec3_nonneg("Kp_rate", Kp_rate)
        self.Ki_rate = _vec3_nonneg("Ki_rate", Ki_rate)
        self.Kd_rate = _vec3_nonneg("Kd_rate", Kd_rate)
        if d_cutoff is None:
            self._a_d = 1.0
        else:
            fc = _positive("d_cutoff", d_cutoff)
            self._a_d = Ts / (Ts + 1.0 / (2.0 * math.pi * fc))
        self.d_cutoff = None if d_cutoff is None else float(d_cutoff)
        self.i_limit = _vec3_limit("i_limit", i_limit)
        self.k_aw = _real("k_aw", k_aw)
        if self.k_aw < 0.0:
            raise ParameterError(f"k_aw must be >= 0, got {self.k_aw!r}")
        self.rate_max = _vec3_limit("rate_max", rate_max)
        self.tau_max = _vec3_limit("tau_max", tau_max)
        if not isinstance(feedforward, bool):
            raise ParameterError(f"feedforward must be a bool, got {feedforward!r}")
        self.feedforward = feedforward
        self.J = (_positive("Ix", Ix), _positive("Iy", Iy), _positive("Iz", Iz))
        self.cos_theta_min = _cos_theta_min(cos_theta_min)
        self._tol = _time_tolerance(time_tolerance, Ts)
        self.reset()

    def reset(self) -> None:
        """Integrator, derivative filter, sample clock and last values back to zero."""
        self._I = _Z3
        self._d = _Z3
        self._w_prev: Vec3 | None = None
        self._k = 0
        self._t_prev = 0.0
        self._pending: tuple[Vec3, Vec3, Vec3] | None = None  # (I + Ts Ki e_w, tau_c, tau)
        self.e = _Z3
        self.i_term = _Z3
        self.u = _Z3

    def step(self, t, x1, x2, x1d, x2d, x2d_dot) -> Vec3:
        """One sample; returns the body torque (tau_phi, tau_theta, tau_psi) [N m]."""
        _check_step_inputs(t, x1, x2, x1d, x2d, x2d_dot)
        _check_clock(self._k, t, self._t_prev, self.Ts, self._tol)
        _check_attitude(x1[1], self.cos_theta_min)
        Ts, J = self.Ts, self.J
        e = [x1[i] - x1d[i] for i in range(3)]
        e[2] = (e[2] + math.pi) % (2.0 * math.pi) - math.pi
        W = euler_matrix(x1[0], x1[1])
        x2_sp = [x2d[i] - self.Kp_angle[i] * e[i] for i in range(3)]
        w_sp = list(_matvec(W, x2_sp))
        if self.rate_max is not None:
            w_sp = [min(max(w_sp[i], -self.rate_max[i]), self.rate_max[i]) for i in range(3)]
        w = _matvec(W, x2)
        if self._w_prev is None:
            d = _Z3
        else:
            a = self._a_d
            d = tuple(self._d[i] + a * ((w[i] - self._w_prev[i]) / Ts - self._d[i]) for i in range(3))
        if self.feedforward:
            Wd = euler_matrix_dot(x1[0], x1[1], x2[0], x2[1])
            a1, a2 = _matvec(W, x2d_dot), _matvec(Wd, x2d)
            a_ff = (a1[0] + a2[0], a1[1] + a2[1], a1[2] + a2[2])
        else:
            a_ff = _Z3
        I = self._I
        e_w = [w_sp[i] - w[i] for i in range(3)]
        a_cmd = [self.Kp_rate[i] * e_w[i] + I[i] - self.Kd_rate[i] * d[i] + a_ff[i] for i in range(3)]
        tau_c = tuple(J[i] * a_cmd[i] for i in range(3))
        if self.tau_max is not None:
            tau = tuple(min(max(tau_c[i], -self.tau_max[i]), self.tau_max[i]) for i in range(3))
        else:
            tau = tau_c
        if not all(math.isfinite(v) for v in tau):
            raise _overflow(tau)
        i_base = tuple(I[i] + Ts * self.Ki_rate[i] * e_w[i] for i in range(3))
        # Commit (nothing above touched the state).
        self._pending = (i_base, tau_c, tau)  # type: ignore[assignment]
        self._I = self._integrate(i_base, tau_c, tau)  # type: ignore[arg-type]
        self._d = d  # type: ignore[assignment]
        self._w_prev = w
        self._k += 1
        self._t_prev = t
        self.e = (e[0], e[1], e[2])
        self.i_term = I
        self.u = tau  # type: ignore[assignment]
        return tau  # type: ignore[return-value]

    def _integrate(self, i_base: Vec3, tau_c: Vec3, tau_a: Vec3) -> Vec3:
        g = self.Ts * self.k_aw
        out = [i_base[i] + g * (tau_a[i] - tau_c[i]) / self.J[i] for i in range(3)]
        if self.i_limit is not None:
            out = [min(max(out[i], -self.i_limit[i]), self.i_limit[i]) for i in range(3)]
        return (out[0], out[1], out[2])

    def report_applied(self, tau) -> None:
        """Redo the last integrator update with the torque that really acted [N m]."""
        if self._pending is None:
            raise RuntimeError("report_applied() called before the first step() (or after reset())")
        tau_a = _applied3(tau)
        i_base, tau_c, _ = self._pending
        self._I = self._integrate(i_base, tau_c, tau_a)


# ------------------------------------------------------------- super-twisting + TDE
class SuperTwistingTde:
    """Super-twisting (continuous second-order) sliding mode with time-delay estimation.

    Same surface and estimate as the paper (9), (15); the discontinuous K sign(S) of (13) is
    replaced by the super-twisting term, whose integral part makes the control continuous::

        S = e' + lam e                                                              [rad/s]
        u = g^-1 (x2d' - lam e' - f(x) - h_hat - k1 |S|^(1/2) sign(S) - v)            [N m]
        v' = k2 sign(S)   (forward Euler at Ts: v_{k+1} = v_k + Ts k2 sign(S_k))    [rad/s^2]

    With eps = h - h_hat the closed loop is S' = -k1 |S|^(1/2) sign(S) - v + eps; with z = v - eps,
    z' = k2 sign(S) - eps', the standard super-twisting form. If |eps'| <= C, a classical
    sufficient condition for finite-time convergence of S and S' to 0 (Levant 1993; Moreno and
    Osorio 2012 give a Lyapunov proof of a similar one) is

        k2 > C,   k1^2 >= 4 C (k2 + C) / (k2 - C).

    For TDE with L = Ts, eps(t) ~ h(t) - h(t - L), so C ~ L sup |h''| (about 0.02 rad/s^3 for the
    paper's disturbance); in discrete time the accuracy is |S| = O(Ts^2), |S'| = O(Ts). (Form as
    in the authors' follow-up, Kali et al., "Super-twisting algorithm with time delay estimation
    for uncertain robot manipulators", Nonlinear Dyn. 2018.)

    Parameters (keywords): ``lam`` [1/s], ``k1`` [rad^(1/2) s^(-3/2)], ``k2`` [rad/s^3] (scalar or
    3 values > 0), ``L`` [s] (integer multiple of Ts, default Ts), ``use_tde`` (False: h_hat = 0,
    super-twisting alone), ``Ix``, ``Iy``, ``Iz`` [kg m^2], ``cos_theta_min``, ``time_tolerance``.
    h_hat uses the applied torque (:meth:`report_applied`) like SmcTdeController, with the same
    timing. Defaults (tuned on the paper's tracking case, the source repository's docs/baselines.md):
    lam = 10, k1 = 2, k2 = 5.
    """

    output = "torque"
    telemetry = ("S", "h_hat", "v")

    def __init__(
        self,
        *,
        Ts: float,
        lam=10.0,
        k1=2.0,
        k2=5.0,
        L: float | None = None,
        use_tde: bool = True,
        Ix: float = _IX,
        Iy: float = _IY,
        Iz: float = _IZ,
        cos_theta_min: float = 0.05,
        time_tolerance: float | None = 1e-3,
        **unknown,
    ) -> None:
        _reject_unknown(type(self).__name__, unknown)
        Ts = _sample_time(Ts)
        self.Ts = Ts
        self.lam = _vec3_positive("lam", lam)
        self.k1 = _vec3_positive("k1", k1)
        self.k2 = _vec3_positive("k2", k2)
        L = Ts if L is None else _positive("L", L)
        ratio = L / Ts
        n = round(ratio)
        if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
            raise ParameterError(f"L must be a positive integer multiple of Ts (L/Ts = {ratio:.6g})")
        self.L, self.n = L, int(n)
        if not isinstance(use_tde, bool):
            raise ParameterError(f"use_tde must be a bool, got {use_tde!r}")
        self.use_tde = use_tde
        self.J = (_positive("Ix", Ix), _positive("Iy", Iy), _positive("Iz", Iz))
        self.cos_theta_min = _cos_theta_min(cos_theta_min)
        self._tol = _time_tolerance(time_tolerance, Ts)
        self._buf: list = [None] * self.n
        self.reset()

    def reset(self) -> None:
        """Forget the TDE history, the integral v, the sample clock and the last values."""
        self._buf = [None] * self.n
        self._k = 0
        self._t_prev = 0.0
        self._v = _Z3
        self.S = self.e = self.h_hat = self.v = self.u = _Z3

    def _estimate(self, x2) -> Vec3:
        """h_hat of eq. (15) over [t_k-n, t_k-n+1) (the interval where u_{k-n} acted)."""
        k, n = self._k, self.n
        if not self.use_tde or k < n:
            return _Z3
        x1o, x2o, uo = self._buf[k % n]
        x2n = x2 if n == 1 else self._buf[(k + 1) % n][1]
        f, g = f_and_g(x1o, x2o, *self.J)
        gu = _matvec(g, uo)
        return tuple((x2n[i] - x2o[i]) / self.Ts - f[i] - gu[i] for i in range(3))  # type: ignore[return-value]

    def step(self, t, x1, x2, x1d, x2d, x2d_dot) -> Vec3:
        """One sample; returns (tau_phi, tau_theta, tau_psi) [N m]."""
        _check_step_inputs(t, x1, x2, x1d, x2d, x2d_dot)
        _check_clock(self._k, t, self._t_prev, self.Ts, self._tol)
        _check_attitude(x1[1], self.cos_theta_min)
        x1 = (float(x1[0]), float(x1[1]), float(x1[2]))
        x2 = (float(x2[0]), float(x2[1]), float(x2[2]))
        e = tuple(x1[i] - x1d[i] for i in range(3))
        ed = tuple(x2[i] - x2d[i] for i in range(3))
        S = tuple(ed[i] + self.lam[i] * e[i] for i in range(3))
        hh = self._estimate(x2)
        v = self._v
        w = tuple(
            x2d_dot[i] - self.lam[i] * ed[i] - hh[i] - self.k1[i] * math.sqrt(abs(S[i])) * _sign(S[i]) - v[i]
            for i in range(3)
        )
        u = _torque_from_accel(x1, x2, w, self.J)
        if not all(math.isfinite(c) for c in u):
            raise _overflow(u)
        # Commit.
        if self.use_tde:
            self._buf[self._k % self.n] = (x1, x2, u)
        self._v = tuple(v[i] + self.Ts * self.k2[i] * _sign(S[i]) for i in range(3))  # type: ignore[assignment]
        self._k += 1
        self._t_prev = t
        self.S, self.e, self.h_hat, self.v, self.u = S, e, hh, v, u  # type: ignore[assignment]
        return u

    def report_applied(self, tau) -> None:
        """Replace, for the TDE, the torque of the last step by the one that acted [N m]."""
        if self._k == 0:
            raise RuntimeError("report_applied() called before the first step() (or after reset())")
        a = _applied3(tau)
        if self.use_tde:
            i = (self._k - 1) % self.n
            x1o, x2o, _ = self._buf[i]
            self._buf[i] = (x1o, x2o, a)


def _time_tolerance(v, Ts: float) -> float:
    if v is None:
        return math.inf
    tol = _real("time_tolerance", v)
    if not tol > 0.0:
        raise ParameterError(f"time_tolerance must be > 0 or None, got {tol!r}")
    return tol * Ts


def _overflow(u) -> NonFiniteOutputError:
    return NonFiniteOutputError(f"torque overflowed to {tuple(u)!r} from finite inputs (state untouched)")

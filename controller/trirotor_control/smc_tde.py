"""Sliding-mode attitude controller with time-delay estimation (Kali et al., section III).

Per sample k (t_k = t_0 + k Ts) :meth:`SmcTdeController.step` computes

    e   = x1 - x1d,  e' = x2 - x2d,  S = e' + lam e                         (9)
    u   = g^-1 [x2d' - lam e' - f - h_hat] - g^-1 K sw(S)             (11)-(13)
    h_hat = (x2_{k-n+1} - x2_{k-n}) / Ts - f(x_{k-n}) - g(x_{k-n}) u_{k-n}  (15)

(L = n Ts; for n = 1 the difference is the backward difference (x2_k - x2_{k-1}) / L.
For n > 1 the rate difference is taken over the one sample interval on which
u_{k-n} acted, so h_hat is exactly h(t - L); the difference over the whole
window, (x2_k - x2_{k-n}) / L, mixes n different torques with only u_{k-n}
subtracted and makes the closed loop diverge (a run showing it: the source repository's docs/controller.md).)

Optionally (``tde_filter_tau`` = tau > 0) h_hat is low-passed before it enters (11):

    h_hat_k = a h_hat_{k-1} + (1 - a) h_raw_k,   a = exp(-Ts / tau),   1 - a = -expm1(-Ts / tau)

with h_raw the estimate (15) and h_hat_n = h_raw_n at the first estimate (k = n; reset restarts
it there). It is the exact response at t_k of 1 / (tau s + 1) to h_raw_k held over the sample
interval before t_k; see the source repository's docs/controller.md for why the whole estimate, not only the rate
difference, is filtered.

with g^-1 = J W and -g^-1 f = N(x) = J W' x2 + (W x2) x (J W x2) (see
:mod:`trirotor_control.model`), i.e. the torque is evaluated as

    u = J W w + N(x),   w = x2d' - lam e' - h_hat - K sw(S),

which needs no matrix inverse; W^-1 (closed form) only appears in the TDE
term f + g u = W^-1 J^-1 (u - N). Everything is scalar float arithmetic on
the ``math`` module: no numpy, one small tuple per step for the ring buffer.
"""

from __future__ import annotations

import math
from math import cos, sin, tanh

from .allocation import torques_to_thrusts
from .errors import (
    EulerSingularityError,
    NonFiniteInputError,
    NonFiniteOutputError,
    SampleTimeError,
)
from .params import SmcTdeParams

__all__ = ["SmcTdeController"]

_MODE = {"sign": 0, "sat": 1, "tanh": 2}
_ARGS = ("x1", "x2", "x1d", "x2d", "x2d_dot")


class SmcTdeController:
    """Discrete SMC+TDE attitude controller; one :meth:`step` per sample period Ts.

    Parameters
    ----------
    params:
        A validated :class:`SmcTdeParams`.
    time_tolerance:
        Allowed deviation of ``t_k - t_{k-1}`` from ``Ts``, as a fraction of Ts
        (default 1e-3). A larger deviation raises :class:`SampleTimeError`
        (state untouched; call :meth:`reset` to restart after a gap).
        ``None`` disables the check (the law still assumes a period of Ts).
    """

    __slots__ = ("_p", "_c", "_buf", "_k", "_t_prev", "_S", "_e", "_hh", "_u", "_ua")

    def __init__(self, params: SmcTdeParams | None = None, *, time_tolerance: float | None = 1e-3) -> None:
        p = SmcTdeParams() if params is None else params
        if not isinstance(p, SmcTdeParams):
            raise TypeError(f"params must be SmcTdeParams, got {type(p).__name__}")
        if time_tolerance is None:
            tol = math.inf
        else:
            tol = float(time_tolerance)
            if not (math.isfinite(tol) and tol > 0.0):
                raise ValueError(f"time_tolerance must be finite and > 0 or None, got {time_tolerance!r}")
            tol *= p.Ts
        lam1, lam2, lam3 = p.lam
        K1, K2, K3 = p.K
        Ix, Iy, Iz = p.Ix, p.Iy, p.Iz
        inv_phib = 1.0 / p.phi_b if p.phi_b is not None else 0.0
        tau_f = p.tde_filter_tau
        # Filter pole a and gain 1 - a (expm1: no cancellation when tau >> Ts); off: a = b = 0.
        fa, fb = (math.exp(-p.Ts / tau_f), -math.expm1(-p.Ts / tau_f)) if tau_f is not None else (0.0, 0.0)
        self._p = p
        # Hot-path constants, unpacked in one go by step().
        self._c = (
            lam1, lam2, lam3, K1, K2, K3, Ix, Iy, Iz, 1.0 / Ix, 1.0 / Iy, 1.0 / Iz,
            Iz - Iy, Ix - Iz, Iy - Ix, p.Ts, tol, 1.0 / p.Ts, p.n, _MODE[p.switching],
            inv_phib, p.use_tde, p.cos_theta_min, tau_f is not None, fa, fb,
        )
        self._buf: list = [None] * p.n
        self.reset()

    # ------------------------------------------------------------------ API
    @property
    def params(self) -> SmcTdeParams:
        return self._p

    def reset(self) -> None:
        """Forget the TDE history, the sample clock and the last values."""
        buf = self._buf
        for i in range(len(buf)):
            buf[i] = None
        self._k = 0
        self._t_prev = 0.0
        z = (0.0, 0.0, 0.0)
        self._S = self._e = self._hh = self._u = z
        self._ua = None

    @property
    def S(self) -> tuple[float, float, float]:
        """Sliding variable S of the last step [rad/s]."""
        return self._S

    @property
    def e(self) -> tuple[float, float, float]:
        """Angle error x1 - x1d of the last step [rad]."""
        return self._e

    @property
    def h_hat(self) -> tuple[float, float, float]:
        """TDE estimate h_hat used in the last step [rad/s^2] (0 before n samples exist; low-passed
        when ``tde_filter_tau`` is set)."""
        return self._hh

    def telemetry_values(self) -> tuple[float, float, float, float, float, float]:
        """:attr:`h_hat` [rad/s^2] then :attr:`S` [rad/s] of the last step, six floats in one call
        (a recorder that writes both every sample saves the two property calls)."""
        return self._hh + self._S

    @property
    def u(self) -> tuple[float, float, float]:
        """Torque commanded by the last step (tau_phi, tau_theta, tau_psi) [N m]."""
        return self._u

    @property
    def u_applied(self) -> tuple[float, float, float]:
        """Torque the TDE will use for the last step: the reported one, else the command."""
        return self._u if self._ua is None else self._ua

    @property
    def steps(self) -> int:
        """Number of successful steps since construction / :meth:`reset`."""
        return self._k

    @property
    def thrusts(self) -> tuple[float, float, float]:
        """(f1, f2, f3) [N] of the last command via the exact inverse of eq. (6)."""
        p = self._p
        return torques_to_thrusts(self._u, p.l1, p.l2, p.l3, p.alpha)

    def report_applied(self, tau_applied) -> None:
        """Tell the TDE which torque was actually applied after the LAST step.

        Replaces u_k (for the TDE only; :attr:`u` keeps the command) e.g. after
        actuator saturation. Call it between ``step`` k and ``step`` k+1; a second
        call overrides the first. Raises NonFiniteInputError (state untouched)
        on a non-finite component and RuntimeError before the first step.
        """
        if self._k == 0:
            raise RuntimeError("report_applied() called before the first step() (or after reset())")
        a1, a2, a3 = tau_applied
        for i, v in enumerate((a1, a2, a3)):
            if not math.isfinite(v):
                raise NonFiniteInputError("tau_applied", i, v)
        a1, a2, a3 = float(a1), float(a2), float(a3)
        self._ua = (a1, a2, a3)
        if self._p.use_tde:
            buf = self._buf
            i = (self._k - 1) % len(buf)
            buf[i] = buf[i][:10] + (a1, a2, a3)

    # ------------------------------------------------------------ hot path
    def step(self, t, x1, x2, x1d, x2d, x2d_dot) -> tuple[float, float, float]:
        """One control sample; returns the torque (tau_phi, tau_theta, tau_psi) [N m].

        t [s] is the sample time (must advance by Ts per call); x1 = (phi, theta,
        psi) [rad] and x2 = their rates [rad/s] are the measurement; x1d [rad],
        x2d [rad/s], x2d_dot [rad/s^2] the reference. Each is a length-3
        sequence of floats. On any error the controller state is unchanged.
        """
        (lam1, lam2, lam3, K1, K2, K3, Ix, Iy, Iz, iIx, iIy, iIz, dIzy, dIxz, dIyx,
         Ts, tol, invTs, n, mode, inv_phib, use_tde, ctmin, filt, fa, fb) = self._c
        phi, th, _psi = x1
        dphi, dth, dpsi = x2
        phid, thd, psid = x1d
        dphid, dthd, dpsid = x2d
        a1d, a2d, a3d = x2d_dot
        chk = (t + phi + th + _psi + dphi + dth + dpsi + phid + thd + psid
               + dphid + dthd + dpsid + a1d + a2d + a3d)
        if chk - chk != 0.0:  # some input is NaN/inf (or the sum overflowed)
            _check_finite(t, x1, x2, x1d, x2d, x2d_dot)
        k = self._k
        if k and abs(t - self._t_prev - Ts) > tol:
            raise SampleTimeError(
                f"t must advance by Ts = {Ts!r} per step: t = {t!r} after {self._t_prev!r}"
                " (state untouched; call reset() after a gap)"
            )
        sf = sin(phi)
        cf = cos(phi)
        st = sin(th)
        ct = cos(th)
        if -ctmin < ct < ctmin:
            raise EulerSingularityError(
                f"|cos(theta)| = {abs(ct):.3g} < cos_theta_min = {ctmin!r} at theta = {th!r} rad:"
                " Euler matrix W (2) not safely invertible (state untouched)"
            )
        # Surface (9).
        e1 = phi - phid
        e2 = th - thd
        e3 = _psi - psid
        ed1 = dphi - dphid
        ed2 = dth - dthd
        ed3 = dpsi - dpsid
        S1 = ed1 + lam1 * e1
        S2 = ed2 + lam2 * e2
        S3 = ed3 + lam3 * e3
        # TDE (15): once k >= n, slot k % n holds sample k-n and slot (k+1) % n
        # sample k-n+1 (for n = 1: the current measurement). h_hat = h(t - L)
        # measured over [t_{k-n}, t_{k-n+1}), the interval where u_{k-n} acted.
        if use_tde and k >= n:
            buf = self._buf
            (p0, q0, r0, N1o, N2o, N3o, sfo, cfo, tto, seco, u1o, u2o, u3o) = buf[k % n]
            if n == 1:
                p1 = dphi
                q1 = dth
                r1 = dpsi
            else:
                nxt = buf[(k + 1) % n]
                p1 = nxt[0]
                q1 = nxt[1]
                r1 = nxt[2]
            v1 = (u1o - N1o) * iIx
            v2 = (u2o - N2o) * iIy
            v3 = (u3o - N3o) * iIz
            m = sfo * v2 + cfo * v3
            hh1 = (p1 - p0) * invTs - (v1 + tto * m)
            hh2 = (q1 - q0) * invTs - (cfo * v2 - sfo * v3)
            hh3 = (r1 - r0) * invTs - seco * m
            if filt and k > n:  # low-pass; the first estimate (k = n) starts the filter
                f1, f2, f3 = self._hh
                hh1 = fa * f1 + fb * hh1
                hh2 = fa * f2 + fb * hh2
                hh3 = fa * f3 + fb * hh3
        else:
            hh1 = hh2 = hh3 = 0.0
        # Switching term K sw(S), eqs. (13)-(14).
        if mode == 0:
            sw1 = K1 if S1 > 0.0 else (-K1 if S1 < 0.0 else 0.0)
            sw2 = K2 if S2 > 0.0 else (-K2 if S2 < 0.0 else 0.0)
            sw3 = K3 if S3 > 0.0 else (-K3 if S3 < 0.0 else 0.0)
        elif mode == 2:
            sw1 = K1 * tanh(S1 * inv_phib)
            sw2 = K2 * tanh(S2 * inv_phib)
            sw3 = K3 * tanh(S3 * inv_phib)
        else:
            y = S1 * inv_phib
            sw1 = K1 if y >= 1.0 else (-K1 if y <= -1.0 else K1 * y)
            y = S2 * inv_phib
            sw2 = K2 if y >= 1.0 else (-K2 if y <= -1.0 else K2 * y)
            y = S3 * inv_phib
            sw3 = K3 if y >= 1.0 else (-K3 if y <= -1.0 else K3 * y)
        w1 = a1d - lam1 * ed1 - hh1 - sw1
        w2 = a2d - lam2 * ed2 - hh2 - sw2
        w3 = a3d - lam3 * ed3 - hh3 - sw3
        # Nonlinear torque N = J W' x2 + omega x J omega, omega = W x2.
        cs = ct * sf
        cc = ct * cf
        p = dphi - st * dpsi
        q = cf * dth + cs * dpsi
        r = cc * dpsi - sf * dth
        N1 = dIzy * q * r - Ix * ct * dth * dpsi
        N2 = dIxz * r * p + Iy * ((cc * dphi - st * sf * dth) * dpsi - sf * dphi * dth)
        N3 = dIyx * p * q - Iz * (cf * dphi * dth + (st * cf * dth + cs * dphi) * dpsi)
        # u = J W w + N  (= g^-1 (w - f)).
        u1 = Ix * (w1 - st * w3) + N1
        u2 = Iy * (cf * w2 + cs * w3) + N2
        u3 = Iz * (cc * w3 - sf * w2) + N3
        chk = u1 + u2 + u3
        if chk - chk != 0.0:
            raise NonFiniteOutputError(
                f"torque overflowed to ({u1!r}, {u2!r}, {u3!r}) from finite inputs (state untouched)"
            )
        if use_tde:
            sec = 1.0 / ct
            self._buf[k % n] = (dphi, dth, dpsi, N1, N2, N3, sf, cf, st * sec, sec, u1, u2, u3)
        self._k = k + 1
        self._t_prev = t
        self._S = (S1, S2, S3)
        self._e = (e1, e2, e3)
        self._hh = (hh1, hh2, hh3)
        self._ua = None
        u = (u1, u2, u3)
        self._u = u
        return u


def _check_finite(t, *vecs) -> None:
    """Slow path: name the first non-finite input (returns if all are finite)."""
    if not math.isfinite(t):
        raise NonFiniteInputError("t", None, t)
    for name, v in zip(_ARGS, vecs):
        for i, c in enumerate(v):
            if not math.isfinite(c):
                raise NonFiniteInputError(name, i, c)

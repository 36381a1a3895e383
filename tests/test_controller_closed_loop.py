"""Closed-loop tests of the SMC+TDE controller on a small pure-Python plant.

Plant: eq. (1) plus an unknown acceleration h,
    J_p W Theta'' + J_p W' Theta' + (W Theta') x (J_p W Theta') = tau  ->  Theta'' = (...) + h,
with its own inertia J_p (may differ from the controller's nominal J), integrated
with classical RK4 (4 substeps per Ts) under a zero-order-hold torque.

"S_i has reached zero" at the first sample k >= 1 where S_i(t_k) == 0, or S_i
changed sign since t_{k-1}, or |S_i(t_k)| <= K_i Ts (one sample of sliding at the
commanded rate K_i). The reaching time is that t_k; it must not exceed the bound
(17), |S_i(t_0)| / (K_i - L DeltaH_i), plus one sample. A constant h has
DeltaH = 0.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest

from trirotor_control import SmcTdeController, SmcTdeParams, reaching_time_bound

TS = 0.003
X0 = (-0.4363, 0.3142, 0.3491)  # section IV initial angles [rad]
H_CONST = (1.0, -0.8, 0.5)  # constant unknown disturbance [rad/s^2]
J_NOM = (0.111132, 0.13282, 0.249039)
AMP = (0.17, -0.17, 0.52)  # tracking amplitudes [rad]


# ----------------------------------------------------------------- the plant
def _solve3(A, b):
    """Cramer's rule for a 3x3 system (pure Python)."""
    (a11, a12, a13), (a21, a22, a23), (a31, a32, a33) = A
    b1, b2, b3 = b
    det = a11 * (a22 * a33 - a23 * a32) - a12 * (a21 * a33 - a23 * a31) + a13 * (a21 * a32 - a22 * a31)
    x1 = b1 * (a22 * a33 - a23 * a32) - a12 * (b2 * a33 - a23 * b3) + a13 * (b2 * a32 - a22 * b3)
    x2 = a11 * (b2 * a33 - a23 * b3) - b1 * (a21 * a33 - a23 * a31) + a13 * (a21 * b3 - b2 * a31)
    x3 = a11 * (a22 * b3 - b2 * a32) - a12 * (a21 * b3 - b2 * a31) + b1 * (a21 * a32 - a22 * a31)
    return (x1 / det, x2 / det, x3 / det)


def plant_accel(ang, rate, tau, J, h):
    """Theta'' of eq. (1) + h for inertia J (independent of trirotor_control.model)."""
    phi, the = ang[0], ang[1]
    dphi, dthe, _ = rate
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(the), math.cos(the)
    W = ((1.0, 0.0, -st), (0.0, cf, ct * sf), (0.0, -sf, ct * cf))
    # dW/dt, entry by entry from (2).
    Wd = (
        (0.0, 0.0, -ct * dthe),
        (0.0, -sf * dphi, -st * dthe * sf + ct * cf * dphi),
        (0.0, -cf * dphi, -st * dthe * cf - ct * sf * dphi),
    )
    om = [sum(W[i][j] * rate[j] for j in range(3)) for i in range(3)]
    Jom = [J[i] * om[i] for i in range(3)]
    cross = (om[1] * Jom[2] - om[2] * Jom[1], om[2] * Jom[0] - om[0] * Jom[2], om[0] * Jom[1] - om[1] * Jom[0])
    JWd = [J[i] * sum(Wd[i][j] * rate[j] for j in range(3)) for i in range(3)]
    JW = tuple(tuple(J[i] * W[i][j] for j in range(3)) for i in range(3))
    acc = _solve3(JW, [tau[i] - JWd[i] - cross[i] for i in range(3)])
    return [acc[i] + h[i] for i in range(3)]


def rk4_hold(ang, rate, tau, J, hfun, t0, Ts, sub=4):
    """Integrate the plant over one sample with the torque held constant."""
    s = list(ang) + list(rate)
    dt = Ts / sub

    def F(t, y):
        return y[3:] + plant_accel(y[:3], y[3:], tau, J, hfun(t))

    t = t0
    for _ in range(sub):
        k1 = F(t, s)
        k2 = F(t + dt / 2, [s[i] + dt / 2 * k1[i] for i in range(6)])
        k3 = F(t + dt / 2, [s[i] + dt / 2 * k2[i] for i in range(6)])
        k4 = F(t + dt, [s[i] + dt * k3[i] for i in range(6)])
        s = [s[i] + dt / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(6)]
        t += dt
    return s[:3], s[3:]


def tracking_ref(t):
    s, c = math.sin(math.pi * t), math.cos(math.pi * t)
    return (
        tuple(a * s for a in AMP),
        tuple(a * math.pi * c for a in AMP),
        tuple(-a * math.pi**2 * s for a in AMP),
    )


def _zero_ref(t):
    z = (0.0, 0.0, 0.0)
    return z, z, z


def simulate(params, T=5.0, J=J_NOM, h=(0.0, 0.0, 0.0), ref=_zero_ref, x0=X0, controller=None):
    """Run the loop; return dict of numpy arrays (t, ang, rate, S, hhat, u, h, e)."""
    ctl = SmcTdeController(params) if controller is None else controller
    hfun = h if callable(h) else (lambda t: h)
    ang, rate = list(x0), [0.0, 0.0, 0.0]
    N = int(round(T / params.Ts))
    rec = {key: np.empty((N, 3)) for key in ("ang", "rate", "S", "hhat", "u", "h", "e")}
    tt = np.empty(N)
    for k in range(N):
        t = k * params.Ts
        x1d, x2d, x2dd = ref(t)
        u = ctl.step(t, ang, rate, x1d, x2d, x2dd)
        tt[k] = t
        rec["ang"][k], rec["rate"][k], rec["u"][k] = ang, rate, u
        rec["S"][k], rec["hhat"][k], rec["e"][k] = ctl.S, ctl.h_hat, ctl.e
        rec["h"][k] = hfun(t)
        ang, rate = rk4_hold(ang, rate, u, J, hfun, t, params.Ts)
    rec["t"] = tt
    return rec


def reaching_index(S, K, Ts):
    """First sample index per axis at which S_i 'has reached zero' (module docstring)."""
    out = []
    for i in range(3):
        s = S[:, i]
        idx = None
        for k in range(1, len(s)):
            if s[k] == 0.0 or s[k] * s[k - 1] < 0.0 or abs(s[k]) <= K[i] * Ts:
                idx = k
                break
        out.append(idx)
    return out


# ------------------------------------------------ naive numpy reference law
def _W(phi, th):
    return np.array(
        [[1, 0, -np.sin(th)], [0, np.cos(phi), np.cos(th) * np.sin(phi)], [0, -np.sin(phi), np.cos(th) * np.cos(phi)]]
    )


def _Wdot(phi, th, dphi, dth):
    sf, cf, st, ct = np.sin(phi), np.cos(phi), np.sin(th), np.cos(th)
    return np.array(
        [
            [0, 0, -ct * dth],
            [0, -sf * dphi, -st * dth * sf + ct * cf * dphi],
            [0, -cf * dphi, -st * dth * cf - ct * sf * dphi],
        ]
    )


class NumpyReference:
    """Textbook matrix form of (9)-(15), used to cross-check the fast controller.

    tde="interval": h_hat = (x2_{k-n+1} - x2_{k-n})/Ts - f(x_{k-n}) - g(x_{k-n}) u_{k-n}
    (the controller's form); tde="window": the literal (x2_k - x2_{k-n})/L variant.
    """

    def __init__(self, p: SmcTdeParams, tde="interval"):
        self.p, self.tde = p, tde
        self.J = np.diag([p.Ix, p.Iy, p.Iz])
        self.lam, self.K = np.array(p.lam), np.array(p.K)
        self.hist = deque(maxlen=p.n + 1)  # (x1, x2, u)

    def fg(self, x1, x2):
        W = _W(x1[0], x1[1])
        JW = self.J @ W
        om = W @ x2
        g = np.linalg.inv(JW)
        f = -g @ (self.J @ _Wdot(x1[0], x1[1], x2[0], x2[1]) @ x2 + np.cross(om, self.J @ om))
        return f, g

    def step(self, x1, x2, x1d, x2d, x2dd):
        p = self.p
        x1, x2 = np.asarray(x1, float), np.asarray(x2, float)
        e, ed = x1 - np.asarray(x1d), x2 - np.asarray(x2d)
        S = ed + self.lam * e
        n = p.n
        hh = np.zeros(3)
        if p.use_tde and len(self.hist) >= n:
            x1o, x2o, uo = self.hist[-n]
            fo, go = self.fg(x1o, x2o)
            if self.tde == "interval":
                x2next = self.hist[-n + 1][1] if n > 1 else x2
                hh = (x2next - x2o) / p.Ts - fo - go @ uo
            else:
                hh = (x2 - x2o) / p.L - fo - go @ uo
        if p.switching == "sign":
            sw = np.sign(S)
        elif p.switching == "sat":
            sw = np.clip(S / p.phi_b, -1, 1)
        else:
            sw = np.tanh(S / p.phi_b)
        f, g = self.fg(x1, x2)
        ginv = np.linalg.inv(g)
        u = ginv @ (np.asarray(x2dd) - self.lam * ed - f - hh) - ginv @ (self.K * sw)
        self.hist.append((x1, x2, u))
        self.S, self.h_hat = S, hh
        return u


# ------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def stab():
    return simulate(SmcTdeParams())


@pytest.fixture(scope="module")
def stab_dist():
    return {n: simulate(SmcTdeParams(L=n * TS), h=H_CONST) for n in (1, 2)}


def _check_reaching(rec, p, delta=(0.0, 0.0, 0.0)):
    idx = reaching_index(rec["S"], p.K, p.Ts)
    bound = reaching_time_bound(rec["S"][0], p.K, delta)
    for i in range(3):
        assert idx[i] is not None, f"S[{i}] never reached zero"
        t_reach = rec["t"][idx[i]]
        assert t_reach <= bound[i] + p.Ts + 1e-12, (i, t_reach, bound[i])
    return idx, bound


# ---------------------------------------------------------------------- tests
def test_stabilization_reaches_within_bound_and_settles(stab):
    p = SmcTdeParams()
    idx, bound = _check_reaching(stab, p)
    # Sliding: S stays within a few K Ts after reaching.
    for i in range(3):
        assert np.max(np.abs(stab["S"][idx[i]:, i])) <= 3 * p.K[i] * p.Ts
    late = stab["t"] >= 4.0
    assert np.max(np.abs(stab["ang"][late])) < 1e-3
    assert np.all(np.isfinite(stab["u"]))


@pytest.mark.parametrize("n", [1, 2])
def test_constant_disturbance_tde_error_below_one_percent_of_K(stab_dist, n):
    rec = stab_dist[n]
    p = SmcTdeParams(L=n * TS)
    idx, _ = _check_reaching(rec, p)
    for i in range(3):
        err = np.max(np.abs(rec["h"][idx[i]:, i] - rec["hhat"][idx[i]:, i]))
        assert err < 0.01 * p.K[i], (i, err)
    late = rec["t"] >= 4.0
    assert np.max(np.abs(rec["ang"][late])) < 1e-3


@pytest.mark.parametrize("scale", [1.3, 0.7])
def test_inertia_mismatch_still_converges(scale):
    p = SmcTdeParams()
    rec = simulate(p, J=tuple(scale * j for j in J_NOM), h=H_CONST)
    idx = reaching_index(rec["S"], p.K, p.Ts)
    assert all(i is not None for i in idx)
    late = rec["t"] >= 4.0
    assert np.max(np.abs(rec["ang"][late])) < 1e-3
    assert np.max(np.abs(rec["S"][late])) < 0.05


def test_plain_smc_fails_under_disturbance_larger_than_K_while_tde_holds():
    big = (3.0, -3.0, 3.0)  # |h_i| > K_i = 2
    p_smc = SmcTdeParams(use_tde=False)
    smc = simulate(p_smc, T=4.0, h=big)
    tde = simulate(SmcTdeParams(), T=4.0, h=big)
    late = smc["t"] >= 3.0
    # Without the estimator S' = h - K sign(S) never changes sign: S drifts away.
    assert np.min(np.max(np.abs(smc["S"][late]), axis=0)) > 1.0
    assert np.max(np.abs(smc["ang"][late])) > 0.05
    assert np.max(np.abs(tde["S"][late])) < 3 * 2.0 * TS
    assert np.max(np.abs(tde["ang"][late])) < 1e-3


def test_tracking_converges():
    p = SmcTdeParams()
    rec = simulate(p, T=5.0, h=H_CONST, ref=tracking_ref, x0=(0.0, 0.0, 0.0))
    _check_reaching(rec, p)
    late = rec["t"] >= 3.0
    assert np.max(np.abs(rec["e"][late])) < 1e-3
    idx = reaching_index(rec["S"], p.K, p.Ts)
    for i in range(3):
        assert np.max(np.abs(rec["h"][idx[i]:, i] - rec["hhat"][idx[i]:, i])) < 0.01 * p.K[i]


@pytest.mark.parametrize("mode", ["sat", "tanh"])
def test_boundary_layer_modes_converge(mode):
    p = SmcTdeParams(switching=mode, phi_b=0.05)
    rec = simulate(p, T=5.0, h=H_CONST)
    late = rec["t"] >= 4.0
    assert np.max(np.abs(rec["ang"][late])) < 1e-4
    assert np.max(np.abs(rec["S"][late])) < 1e-4


def test_time_varying_disturbance_error_within_L_DeltaH():
    """h_i = A sin(w t): DeltaH = A w; the TDE error after reaching stays O(L DeltaH)."""
    A, w = 1.0, 2.0
    hfun = lambda t: (A * math.sin(w * t), -A * math.cos(w * t), 0.5 * A * math.sin(w * t + 1.0))  # noqa: E731
    p = SmcTdeParams()
    rec = simulate(p, T=4.0, h=hfun)
    delta = p.L * A * w
    idx, _ = _check_reaching(rec, p, delta=(delta, delta, delta))
    for i in range(3):
        err = np.max(np.abs(rec["h"][idx[i]:, i] - rec["hhat"][idx[i]:, i]))
        assert err < 1.5 * delta + 0.002, (i, err, delta)


@pytest.mark.parametrize(
    "kw",
    [
        dict(),
        dict(L=2 * TS),
        dict(L=3 * TS, switching="tanh", phi_b=0.05),
        dict(switching="sat", phi_b=0.1, K=(1.0, 2.0, 3.0), lam=(5.0, 10.0, 15.0)),
        dict(use_tde=False),
    ],
)
def test_fast_controller_matches_numpy_reference_along_trajectory(kw):
    p = SmcTdeParams(**kw)
    ref = NumpyReference(p)
    rec = simulate(p, T=0.6, J=tuple(1.2 * j for j in J_NOM), h=H_CONST, ref=tracking_ref, x0=X0)
    ctl = SmcTdeController(p)
    for k in range(len(rec["t"])):
        t = rec["t"][k]
        x1d, x2d, x2dd = tracking_ref(t)
        x1, x2 = rec["ang"][k].tolist(), rec["rate"][k].tolist()
        u_fast = ctl.step(t, x1, x2, x1d, x2d, x2dd)
        u_ref = ref.step(x1, x2, x1d, x2d, x2dd)
        np.testing.assert_allclose(u_fast, u_ref, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(ctl.h_hat, ref.h_hat, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(ctl.S, ref.S, rtol=1e-12, atol=1e-12)


def test_literal_window_difference_diverges_for_L_2Ts():
    """Evidence for the documented deviation: with L = 2 Ts the literal
    (x2_k - x2_{k-2})/L - f(x_{k-2}) - g(x_{k-2}) u_{k-2} estimator destabilises the loop,
    while the controller's interval form (same x_{k-n}, u_{k-n}) does not."""
    p = SmcTdeParams(L=2 * TS)
    ref = NumpyReference(p, tde="window")
    ang, rate = list(X0), [0.0, 0.0, 0.0]
    z = (0.0, 0.0, 0.0)
    worst = 0.0
    with np.errstate(all="ignore"):
        for k in range(int(2.0 / TS)):
            u = ref.step(ang, rate, z, z, z)
            if not np.all(np.isfinite(u)) or np.max(np.abs(u)) > 1e3:
                worst = math.inf
                break
            worst = max(worst, float(np.max(np.abs(ref.h_hat - np.array(H_CONST)))))
            ang, rate = rk4_hold(ang, rate, u.tolist(), J_NOM, lambda t: H_CONST, k * TS, TS)
    assert worst > 10.0  # the estimate blows up (our form: < 0.02, see above)

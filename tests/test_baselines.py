"""Baseline controllers (trirotor_control.baselines): closed loop on an independent plant, protocol, errors.

The plant here is written independently of trirotor_control.model: the body-frame route of eq. (1),

    omega = W Theta',   omega' = J^-1 (tau - omega x J omega),   Theta'' = W^-1 (omega' - W' Theta') + h,

with the plant's TRUE inertias (Table I unless stated), classical RK4 with 4 substeps per Ts = 0.003 s,
torque held over the sample, h evaluated at every stage (as the harness does). The case is the paper's
tracking case IV.B as shipped in scenarios/paper_tracking.toml: x1d = (0.17, -0.17, 0.52) sin(pi t) rad
from rest at zero attitude, 10 s, and its disturbance h = (3 sin(2 pi 0.25 t), 1 + 2 sin(2 pi 0.15 t),
2.5 cos(2 pi 0.2 t)) rad/s^2, whose peaks exceed the paper's K = 2.

Metrics as in the harness (trirotor.analysis.metrics), per axis: e = angle - reference; RMS and max |e| for
t >= 2 s; settling time into the 5 mrad band; control total variation TV = sum |u_k+1 - u_k| [N m].

Tuning (docs/baselines.md): ``python tests/test_baselines.py --tune`` runs the grid search of each
baseline and prints the tables quoted there.
"""

from __future__ import annotations

import itertools
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from trirotor_control import (
    EulerSingularityError,
    NonFiniteInputError,
    ParameterError,
    SampleTimeError,
    SmcTdeController,
    SmcTdeParams,
)
from trirotor_control.baselines import (
    CascadedPid,
    ClassicalSmc,
    SmcTde,
    SmcTdeBoundaryLayer,
    SuperTwistingTde,
)

TS = 0.003
J_TABLE1 = (0.111132, 0.13282, 0.249039)
AMP = (0.17, -0.17, 0.52)
BASELINES = (SmcTde, SmcTdeBoundaryLayer, ClassicalSmc, CascadedPid, SuperTwistingTde)
INERTIA_SCALES = (0.7, 1.3)  # plant / nominal inertia in the robustness constraint C2


# ------------------------------------------------------------------- the plant
def plant_accel(ang, rate, tau, J, h):
    """Theta'' of eq. (1) + h via the body-frame Euler equations (independent of the controller)."""
    phi, th = ang[0], ang[1]
    dphi, dth, dpsi = rate
    sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
    p = dphi - st * dpsi
    q = cf * dth + ct * sf * dpsi
    r = -sf * dth + ct * cf * dpsi
    Ix, Iy, Iz = J
    wd1 = (tau[0] - (Iz - Iy) * q * r) / Ix
    wd2 = (tau[1] - (Ix - Iz) * r * p) / Iy
    wd3 = (tau[2] - (Iy - Ix) * p * q) / Iz
    # W' Theta' (rows of dW/dt times the rates).
    c1 = -ct * dth * dpsi
    c2 = -sf * dphi * dth + (-st * sf * dth + ct * cf * dphi) * dpsi
    c3 = -cf * dphi * dth + (-st * cf * dth - ct * sf * dphi) * dpsi
    b1, b2, b3 = wd1 - c1, wd2 - c2, wd3 - c3
    # W^-1 in closed form.
    tt = st / ct
    return (
        b1 + sf * tt * b2 + cf * tt * b3 + h[0],
        cf * b2 - sf * b3 + h[1],
        (sf * b2 + cf * b3) / ct + h[2],
    )


def rk4_hold(y, tau, J, hfun, t0, Ts=TS, sub=4):
    """One sample of the plant (state y = angles + rates) with the torque held."""
    dt = Ts / sub

    def F(t, s):
        a = plant_accel(s[:3], s[3:], tau, J, hfun(t))
        return (s[3], s[4], s[5], a[0], a[1], a[2])

    t = t0
    s = tuple(y)
    for _ in range(sub):
        k1 = F(t, s)
        k2 = F(t + dt / 2, tuple(s[i] + dt / 2 * k1[i] for i in range(6)))
        k3 = F(t + dt / 2, tuple(s[i] + dt / 2 * k2[i] for i in range(6)))
        k4 = F(t + dt, tuple(s[i] + dt * k3[i] for i in range(6)))
        s = tuple(s[i] + dt / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(6))
        t += dt
    return s


def h_paper(t):
    """The paper_tracking scenario's h [rad/s^2]."""
    return (
        3.0 * math.sin(2 * math.pi * 0.25 * t),
        1.0 + 2.0 * math.sin(2 * math.pi * 0.15 * t),
        2.5 * math.sin(2 * math.pi * 0.2 * t + math.pi / 2),
    )


def h_paper_dot(t):
    return (
        3.0 * 2 * math.pi * 0.25 * math.cos(2 * math.pi * 0.25 * t),
        2.0 * 2 * math.pi * 0.15 * math.cos(2 * math.pi * 0.15 * t),
        2.5 * 2 * math.pi * 0.2 * math.cos(2 * math.pi * 0.2 * t + math.pi / 2),
    )


def tracking_ref(t):
    w = math.pi
    s, c = math.sin(w * t), math.cos(w * t)
    return tuple(a * s for a in AMP), tuple(a * w * c for a in AMP), tuple(-a * w * w * s for a in AMP)


@dataclass
class Run:
    t: np.ndarray
    e: np.ndarray  # angle - reference [rad]
    u: np.ndarray  # torque [N m]
    h: np.ndarray
    tele: dict
    diverged: bool = False

    def after(self, t0=2.0):
        return self.e[self.t >= t0 - 1e-12]

    def rms(self, t0=2.0):
        return np.sqrt(np.mean(self.after(t0) ** 2, axis=0))

    def max_err(self, t0=2.0):
        return np.max(np.abs(self.after(t0)), axis=0)

    def tv(self):
        return np.sum(np.abs(np.diff(self.u, axis=0)), axis=0)

    def settling(self, band=0.005):
        out = []
        for i in range(3):
            outside = np.nonzero(np.abs(self.e[:, i]) > band)[0]
            if len(outside) == 0:
                out.append(float(self.t[0]))
            elif outside[-1] == len(self.t) - 1:
                out.append(math.inf)
            else:
                out.append(float(self.t[outside[-1] + 1]))
        return np.array(out)


def simulate(ctl, T=10.0, J=J_TABLE1, h=h_paper, ref=tracking_ref, x0=(0.0, 0.0, 0.0), saturate=None):
    """Closed loop of a protocol controller; ``saturate(tau) -> tau_applied`` optional."""
    y = tuple(x0) + (0.0, 0.0, 0.0)
    N = int(round(T / TS))
    t_arr, e_arr, u_arr, h_arr = np.empty(N), np.empty((N, 3)), np.empty((N, 3)), np.empty((N, 3))
    tele = {name: np.empty((N, 3)) for name in ctl.telemetry}
    for k in range(N):
        t = k * TS
        x1d, x2d, x2dd = ref(t)
        u = ctl.step(t, y[:3], y[3:], x1d, x2d, x2dd)
        if saturate is not None:
            u = saturate(u)
            ctl.report_applied(u)
        t_arr[k] = t
        e_arr[k] = [y[i] - x1d[i] for i in range(3)]
        u_arr[k] = u
        h_arr[k] = h(t)
        for name in ctl.telemetry:
            tele[name][k] = getattr(ctl, name)
        y = rk4_hold(y, u, J, h, t)
        if not all(math.isfinite(v) and abs(v) < 1e3 for v in y) or abs(y[1]) > 1.4:
            sl = slice(0, k + 1)
            return Run(t_arr[sl], e_arr[sl], u_arr[sl], h_arr[sl], {n: a[sl] for n, a in tele.items()}, True)
    return Run(t_arr, e_arr, u_arr, h_arr, tele)


# ------------------------------------------------------------- plant self-check
def _W(phi, th):
    return np.array([[1, 0, -np.sin(th)], [0, np.cos(phi), np.cos(th) * np.sin(phi)],
                     [0, -np.sin(phi), np.cos(th) * np.cos(phi)]])


def test_plant_matches_eq1_in_matrix_form():
    """The body-frame plant equals eq. (1) solved with numpy (W' by finite differences of W)."""
    rng = np.random.default_rng(1)
    J = np.diag(J_TABLE1)
    for _ in range(50):
        ang = rng.uniform(-1.0, 1.0, 3)
        rate = rng.uniform(-2.0, 2.0, 3)
        tau = rng.uniform(-1.0, 1.0, 3)
        h = rng.uniform(-3.0, 3.0, 3)
        d = 1e-6
        Wdot = (_W(*(ang[:2] + d * rate[:2])) - _W(*(ang[:2] - d * rate[:2]))) / (2 * d)
        W = _W(ang[0], ang[1])
        om = W @ rate
        acc = np.linalg.solve(J @ W, tau - J @ Wdot @ rate - np.cross(om, J @ om)) + h
        got = plant_accel(tuple(ang), tuple(rate), tuple(tau), J_TABLE1, tuple(h))
        np.testing.assert_allclose(got, acc, rtol=1e-7, atol=1e-7)



# ---------------------------------------------------------------- protocol conformance
X1 = (-0.4363, 0.3142, 0.3491)
X2 = (0.2, -0.1, 0.3)
Z3 = (0.0, 0.0, 0.0)


def _drive(ctl, n=40, t0=0.0):
    """A fixed input sequence (the protocol only; no plant)."""
    out = []
    for k in range(n):
        t = t0 + k * TS
        x1 = tuple(X1[i] * math.cos(3 * t + i) for i in range(3))
        x2 = tuple(X2[i] * math.sin(5 * t + i) for i in range(3))
        x1d, x2d, x2dd = tracking_ref(t)
        out.append(ctl.step(t, x1, x2, x1d, x2d, x2dd))
        out.append(tuple(tuple(getattr(ctl, name)) for name in ctl.telemetry))
    return out


@pytest.mark.parametrize("cls", BASELINES)
def test_protocol_attributes_and_types(cls):
    assert cls.output == "torque"
    assert isinstance(cls.telemetry, tuple) and all(isinstance(n, str) for n in cls.telemetry)
    ctl = cls(Ts=TS)
    tau = ctl.step(0.0, X1, X2, Z3, Z3, Z3)
    assert isinstance(tau, tuple) and len(tau) == 3 and all(type(v) is float for v in tau)
    for name in cls.telemetry:
        v = getattr(ctl, name)
        assert isinstance(v, tuple) and len(v) == 3 and all(isinstance(c, float) for c in v), name
    ctl.report_applied(tau)
    with pytest.raises(TypeError):
        cls(TS)  # Ts is keyword-only


@pytest.mark.parametrize("cls", BASELINES)
def test_reset_replays_exactly(cls):
    ctl = cls(Ts=TS)
    first = _drive(ctl)
    ctl.reset()
    assert _drive(ctl, t0=5.0) == _drive(cls(Ts=TS), t0=5.0)
    ctl.reset()
    assert _drive(ctl) == first


@pytest.mark.parametrize("cls", BASELINES)
def test_unknown_parameter_is_named(cls):
    with pytest.raises(ParameterError, match="Kx"):
        cls(Ts=TS, Kx=1.0)


@pytest.mark.parametrize("cls,kw,name", [
    (SmcTde, dict(K=-1.0), r"K must be > 0"),
    (SmcTde, dict(L=0.0045), r"L must be a positive integer multiple"),
    (SmcTde, dict(switching="sat"), r"phi_b"),
    (SmcTde, dict(time_tolerance=-1.0), r"time_tolerance"),
    (SmcTdeBoundaryLayer, dict(switching="sign"), r"switching"),
    (SmcTdeBoundaryLayer, dict(phi_b=0.0), r"phi_b must be > 0"),
    (ClassicalSmc, dict(use_tde=True), r"use_tde"),
    (ClassicalSmc, dict(L=0.003), r"L: not a parameter"),
    (ClassicalSmc, dict(lam=(1.0, 2.0)), r"lam must be a scalar or have 3"),
    (CascadedPid, dict(Kp_rate=-1.0), r"Kp_rate must be >= 0"),
    (CascadedPid, dict(Ki_rate=(1.0, math.nan, 1.0)), r"Ki_rate\[1\] must be finite"),
    (CascadedPid, dict(d_cutoff=0.0), r"d_cutoff must be > 0"),
    (CascadedPid, dict(i_limit=0.0), r"i_limit must be > 0"),
    (CascadedPid, dict(k_aw=-2.0), r"k_aw must be >= 0"),
    (CascadedPid, dict(tau_max="1"), r"tau_max must be a scalar"),
    (CascadedPid, dict(feedforward=1), r"feedforward must be a bool"),
    (CascadedPid, dict(Iy=0.0), r"Iy must be > 0"),
    (CascadedPid, dict(cos_theta_min=1.0), r"cos_theta_min must be in"),
    (SuperTwistingTde, dict(k1=0.0), r"k1 must be > 0"),
    (SuperTwistingTde, dict(k2=(1.0, 1.0, -1.0)), r"k2\[2\] must be > 0"),
    (SuperTwistingTde, dict(L=0.004), r"L must be a positive integer multiple"),
    (SuperTwistingTde, dict(use_tde="yes"), r"use_tde must be a bool"),
    (SuperTwistingTde, dict(time_tolerance=0.0), r"time_tolerance must be > 0"),
])
def test_bad_parameters(cls, kw, name):
    with pytest.raises(ParameterError, match=name):
        cls(Ts=TS, **kw)


@pytest.mark.parametrize("cls", BASELINES)
@pytest.mark.parametrize("Ts", [0.0, -0.003, math.nan, True])
def test_bad_sample_time(cls, Ts):
    with pytest.raises(ParameterError, match="Ts"):
        cls(Ts=Ts)


# --------------------------------------------------------------------- error paths
@pytest.mark.parametrize("cls", BASELINES)
@pytest.mark.parametrize("arg,i", [("t", None), ("x1", 2), ("x2", 0), ("x1d", 1), ("x2d", 2), ("x2d_dot", 0)])
def test_non_finite_input_leaves_state_untouched(cls, arg, i):
    ref, ctl = cls(Ts=TS), cls(Ts=TS)
    _drive(ref, 20)
    _drive(ctl, 20)
    t = 20 * TS
    args = dict(t=t, x1=list(X1), x2=list(X2), x1d=[0.1, 0.0, 0.0], x2d=[0.0, 0.2, 0.0], x2d_dot=[0.0, 0.0, 1.0])
    bad = dict(args, **{k: list(v) if isinstance(v, list) else v for k, v in args.items()})
    if i is None:
        bad[arg] = math.nan
    else:
        bad[arg][i] = math.inf
    with pytest.raises(NonFiniteInputError) as ei:
        ctl.step(**bad)
    assert ei.value.argument == arg and ei.value.component == i
    assert ctl.step(**args) == ref.step(**args)
    assert all(getattr(ctl, n) == getattr(ref, n) for n in cls.telemetry)


@pytest.mark.parametrize("cls", BASELINES)
def test_sample_time_and_singularity_errors_leave_state_untouched(cls):
    ref, ctl = cls(Ts=TS), cls(Ts=TS)
    _drive(ref, 10)
    _drive(ctl, 10)
    with pytest.raises(SampleTimeError):
        ctl.step(10 * TS + 0.5 * TS, X1, X2, Z3, Z3, Z3)
    with pytest.raises(EulerSingularityError):
        ctl.step(10 * TS, (0.0, math.pi / 2 - 1e-3, 0.0), X2, Z3, Z3, Z3)
    assert ctl.step(10 * TS, X1, X2, Z3, Z3, Z3) == ref.step(10 * TS, X1, X2, Z3, Z3, Z3)


@pytest.mark.parametrize("cls", BASELINES)
def test_report_applied_errors(cls):
    ctl = cls(Ts=TS)
    with pytest.raises(RuntimeError):
        ctl.report_applied((0.0, 0.0, 0.0))
    ctl.step(0.0, X1, X2, Z3, Z3, Z3)
    with pytest.raises(NonFiniteInputError) as ei:
        ctl.report_applied((0.0, math.nan, 0.0))
    assert ei.value.argument == "tau_applied" and ei.value.component == 1


# --------------------------------------------------------- closed loop: the paper's case
# The scenario's own criteria (scenarios/paper_tracking.toml): settling into the 5 mrad band by
# 1.5 s, max |e| <= 0.5 mrad and RMS <= 0.3 mrad for t >= 2 s. Each baseline at its defaults must
# meet them, plus what its design promises (stated per test).
@pytest.fixture(scope="module")
def runs():
    return {cls.__name__: simulate(cls(Ts=TS)) for cls in BASELINES}


def _meets_tracking_criteria(r: Run):
    assert not r.diverged
    assert np.all(r.settling() <= 1.5), r.settling()
    assert np.all(r.max_err() <= 5e-4), r.max_err()
    assert np.all(r.rms() <= 3e-4), r.rms()


def _h_error_rms(r: Run, t0=2.0):
    sel = r.t >= t0 - 1e-12
    return np.sqrt(np.mean((r.h[sel] - r.tele["h_hat"][sel]) ** 2, axis=0))


def test_paper_controller_through_the_adapter(runs):
    """SmcTde at the paper's gains: the scenario's criteria and a TDE error below 1 % of K."""
    r = runs["SmcTde"]
    _meets_tracking_criteria(r)
    assert np.all(_h_error_rms(r) <= 0.02)


def test_adapter_is_the_reference_controller():
    ctl = SmcTde(Ts=TS, lam=(8.0, 9.0, 10.0), K=1.5, L=0.006, switching="tanh", phi_b=0.1)
    ref = SmcTdeController(SmcTdeParams(lam=(8.0, 9.0, 10.0), K=1.5, L=0.006, switching="tanh", phi_b=0.1))
    for k in range(30):
        x1d, x2d, x2dd = tracking_ref(k * TS)
        assert ctl.step(k * TS, X1, X2, x1d, x2d, x2dd) == ref.step(k * TS, X1, X2, x1d, x2d, x2dd)
        assert ctl.h_hat == ref.h_hat and ctl.S == ref.S


def test_boundary_layer_tracks_without_chattering(runs):
    """A boundary layer keeps the accuracy (TDE makes eps small) and removes the switching: its
    control TV is below 5 % of the paper's sign law's on every axis."""
    r = runs["SmcTdeBoundaryLayer"]
    _meets_tracking_criteria(r)
    assert np.all(_h_error_rms(r) <= 0.02)
    assert np.all(r.tv() <= 0.05 * runs["SmcTde"].tv()), (r.tv(), runs["SmcTde"].tv())


def test_classical_smc_needs_k_above_the_disturbance(runs):
    """Classical SMC: with K = 6 > sup |h| = 3 it meets the criteria; with the paper's K = 2 <
    sup |h| it cannot (the paper's claim: the TDE lets K stay small), sign or boundary layer."""
    _meets_tracking_criteria(runs["ClassicalSmc"])
    for kw in (dict(K=2.0, switching="sign"), dict(K=2.0, phi_b=0.02)):
        r = simulate(ClassicalSmc(Ts=TS, **kw))
        assert np.max(r.max_err()) > 0.01, (kw, r.max_err())
    # The same small K with the TDE meets them (the paper's controller, above).
    assert np.all(simulate(SmcTde(Ts=TS, K=2.0)).max_err() <= 5e-4)


def test_cascaded_pid_tracks(runs):
    """The tuned cascade meets the criteria; its integrator takes up the slow disturbance, and
    without the reference-acceleration feedforward it is visibly worse."""
    r = runs["CascadedPid"]
    _meets_tracking_criteria(r)
    no_ff = simulate(CascadedPid(Ts=TS, feedforward=False))
    assert np.max(no_ff.rms()) > 3 * np.max(r.rms())


def test_cascaded_pid_anti_windup():
    """Stabilisation from the paper's initial angles with the torque clipped to 0.15 N m: with
    back-calculation and the clamp the overshoot is smaller than with neither."""
    clip = 0.15

    def sat(u):
        return tuple(min(max(v, -clip), clip) for v in u)

    def overshoot(ctl):
        x0 = (-0.4363, 0.3142, 0.3491)
        r = simulate(ctl, T=4.0, h=lambda t: (0.0, 0.0, 0.0), ref=lambda t: (Z3, Z3, Z3), x0=x0, saturate=sat)
        assert not r.diverged
        ang = r.e  # the reference is 0
        return max(float(np.max(ang[:, i] * -math.copysign(1.0, x0[i]))) for i in range(3))

    gains = dict(Kp_angle=5.0, Kp_rate=25.0, Ki_rate=60.0, rate_max=None)
    with_aw = overshoot(CascadedPid(Ts=TS, k_aw=50.0, i_limit=5.0, **gains))
    without = overshoot(CascadedPid(Ts=TS, k_aw=0.0, i_limit=None, **gains))
    assert with_aw < 0.5 * without, (with_aw, without)


def test_cascaded_pid_report_applied_redoes_the_integrator():
    """Back-calculation: reporting tau_a shifts the next integrator by Ts k_aw J^-1 (tau_a - tau_c)."""
    a, b = CascadedPid(Ts=TS, k_aw=10.0, i_limit=None), CascadedPid(Ts=TS, k_aw=10.0, i_limit=None)
    ua = a.step(0.0, X1, X2, Z3, Z3, Z3)
    b.step(0.0, X1, X2, Z3, Z3, Z3)
    b.report_applied(ua)  # the command itself: no change
    assert a.step(TS, X1, X2, Z3, Z3, Z3) == b.step(TS, X1, X2, Z3, Z3, Z3)
    uc = a.u
    a.report_applied((0.0, 0.0, 0.0))
    a.step(2 * TS, X1, X2, Z3, Z3, Z3)
    b.step(2 * TS, X1, X2, Z3, Z3, Z3)
    want = [b.i_term[i] + TS * 10.0 * (0.0 - uc[i]) / J_TABLE1[i] for i in range(3)]
    np.testing.assert_allclose(a.i_term, want, rtol=1e-12)


def test_cascaded_pid_body_frame_torque():
    """Only the feedforward on (all gains 0): tau = J (W x2d' + W' x2d), the body-frame torque of
    the reference acceleration at the current attitude (numpy, W' by finite differences)."""
    ctl = CascadedPid(Ts=TS, Kp_angle=0.0, Kp_rate=0.0, Ki_rate=0.0, Kd_rate=0.0, rate_max=None)
    ang, rate = np.array([0.3, -0.4, 1.0]), np.array([0.5, -0.2, 0.7])
    x2d, x2dd = np.array([0.1, 0.2, -0.3]), np.array([1.0, -2.0, 0.5])
    tau = ctl.step(0.0, tuple(ang), tuple(rate), tuple(ang), tuple(x2d), tuple(x2dd))
    d = 1e-6
    Wdot = (_W(*(ang[:2] + d * rate[:2])) - _W(*(ang[:2] - d * rate[:2]))) / (2 * d)
    want = np.diag(J_TABLE1) @ (_W(ang[0], ang[1]) @ x2dd + Wdot @ x2d)
    np.testing.assert_allclose(tau, want, rtol=1e-7, atol=1e-9)


def test_super_twisting_tracks_continuously(runs):
    """Super-twisting + TDE: the criteria, a TDE error below 1 % of the paper's K, no switching
    chatter (TV below 5 % of the sign law's), and the |eps'| condition met with margin."""
    r = runs["SuperTwistingTde"]
    _meets_tracking_criteria(r)
    assert np.all(_h_error_rms(r) <= 0.02)
    assert np.all(r.tv() <= 0.05 * runs["SmcTde"].tv())
    ctl = SuperTwistingTde(Ts=TS)
    eps = r.h - r.tele["h_hat"]
    C = np.max(np.abs(np.diff(eps[int(2.0 / TS):], axis=0)), axis=0) / TS  # |eps'| after reaching
    k1, k2 = np.array(ctl.k1), np.array(ctl.k2)
    assert np.all(k2 > C) and np.all(k1**2 >= 4 * C * (k2 + C) / (k2 - C)), (C, k1, k2)


def test_super_twisting_estimate_is_eq15_of_the_reference_controller():
    """Fed the same samples and the same applied torques, ST's h_hat equals SmcTdeController's."""
    for L in (TS, 3 * TS):
        st = SuperTwistingTde(Ts=TS, L=L)
        ref = SmcTdeController(SmcTdeParams(L=L))
        y = (0.1, -0.2, 0.3, 0.0, 0.0, 0.0)
        for k in range(60):
            t = k * TS
            x1d, x2d, x2dd = tracking_ref(t)
            u = st.step(t, y[:3], y[3:], x1d, x2d, x2dd)
            ref.step(t, y[:3], y[3:], x1d, x2d, x2dd)
            ref.report_applied(u)
            np.testing.assert_allclose(st.h_hat, ref.h_hat, rtol=1e-9, atol=1e-9)
            y = rk4_hold(y, u, J_TABLE1, h_paper, t)


@pytest.mark.parametrize("cls", BASELINES)
@pytest.mark.parametrize("scale", INERTIA_SCALES)
def test_defaults_tolerate_inertia_mismatch(cls, scale):
    """Constraint C2 of the tuning at the defaults: plant inertias x0.7 / x1.3, max |e| <= 5 mrad."""
    r = simulate(cls(Ts=TS), J=tuple(scale * j for j in J_TABLE1))
    assert not r.diverged and np.all(r.max_err() <= 0.005), r.max_err()


# ------------------------------------------------------------------ tuning procedure
# Objective: the largest per-axis RMS tracking error for t >= 2 s on the paper's tracking case.
# Constraints (docs/baselines.md):
#   C1 chattering: every axis's control TV <= that of the paper's SMC+TDE at its gains on this case;
#   C2 model error: with the plant's inertias x0.7 and x1.3 the loop stays bounded and max |e| <= 5 mrad
#      for t >= 2 s (the scenario's settling band);
#   C4 actuator authority: every axis's peak |torque| <= 1.1 x that of the paper's SMC+TDE on this case
#      (0.82, 1.08, 4.57 N m; the start, where the reference moves and the vehicle is at rest, sets
#      it). The cascade may use its own output limit for this, as autopilots do (tau_max in its grid);
#   C3 sample rate: every linear loop gain the grid offers (lam, Kp_rate, Kp_angle, K/phi_b, and the
#      PI zero Ki_rate/Kp_rate) is at most
#      omega_s / 20 = 2 pi / (20 Ts) = 104.7 rad/s (sample at >= 20x the loop bandwidth); the grids stay
#      inside it, so C3 is their bounds.
OMEGA_MAX = 2 * math.pi / (20 * TS)
PEAK_SLACK = 1.1
PID_TAU_MAX = (0.8, 1.0, 4.5)  # [N m], just under the paper controller's peaks (C4)

GRIDS: dict[str, tuple[type, list[dict]]] = {
    # The paper's law with sign switching, lam and K re-tuned: a reference row only; SmcTde's
    # defaults stay the paper's gains (that is the controller under test).
    "SmcTde": (SmcTde, [
        dict(lam=lam, K=K) for lam in (10.0, 25.0, 50.0, 100.0) for K in (2.0, 1.0, 0.5)
    ]),
    "ClassicalSmc": (ClassicalSmc, [
        dict(lam=lam, K=K, switching=sw, phi_b=(K / kb if sw == "sat" else None))
        for lam in (10.0, 25.0, 50.0, 100.0) for K in (3.5, 4.0, 6.0, 8.0, 12.0)
        for sw, kb in [("sign", None), ("sat", 25.0), ("sat", 50.0), ("sat", 100.0)]
    ]),
    "SmcTdeBoundaryLayer": (SmcTdeBoundaryLayer, [
        dict(lam=lam, K=K, switching="sat", phi_b=K / kb)
        for lam in (10.0, 25.0, 50.0, 100.0) for K in (2.0, 1.0, 0.5) for kb in (25.0, 50.0, 100.0)
    ]),
    "CascadedPid": (CascadedPid, [
        dict(Kp_rate=kr, Kp_angle=kr * fa, Ki_rate=kr * kr * fi, Kd_rate=kd, tau_max=PID_TAU_MAX)
        for kr in (25.0, 50.0, 100.0) for fa in (0.25, 0.5, 1.0) for fi in (0.1, 0.2, 0.4, 0.8)
        for kd in (0.0, 0.05)
    ]),
    "SuperTwistingTde": (SuperTwistingTde, [
        dict(lam=lam, k1=k1, k2=k2)
        for lam in (10.0, 25.0, 50.0, 100.0) for k1 in (1.0, 2.0, 3.0, 5.0) for k2 in (0.5, 1.0, 2.0, 5.0)
    ]),
}


def evaluate(cls, params: dict, tv_budget=None, peak_budget=None) -> dict:
    """Cost and constraints of one gain set (see the comment above)."""
    r = simulate(cls(Ts=TS, **params))
    out = dict(params=params, diverged=r.diverged)
    if r.diverged:
        return dict(out, cost=math.inf, ok=False, violated=("run",))
    out.update(cost=float(np.max(r.rms())), rms=r.rms(), max_err=r.max_err(), tv=r.tv(),
               settling=r.settling(), peak=np.max(np.abs(r.u), axis=0))
    worst = 0.0
    for s in INERTIA_SCALES:
        rr = simulate(cls(Ts=TS, **params), J=tuple(s * j for j in J_TABLE1))
        worst = max(worst, math.inf if rr.diverged else float(np.max(rr.max_err())))
    out["mismatch_max_err"] = worst
    c1 = tv_budget is None or bool(np.all(out["tv"] <= tv_budget))
    c4 = peak_budget is None or bool(np.all(out["peak"] <= PEAK_SLACK * peak_budget))
    out["violated"] = tuple(n for n, good in (("C1", c1), ("C2", worst <= 0.005), ("C4", c4)) if not good)
    out["ok"] = not out["violated"]
    return out


def paper_budgets() -> tuple[np.ndarray, np.ndarray]:
    """(TV, peak |torque|) per axis of the paper's SMC+TDE on the case: the C1 and C4 budgets."""
    r = simulate(SmcTde(Ts=TS))
    return r.tv(), np.max(np.abs(r.u), axis=0)


def _evaluate_packed(args):
    name, params, budgets = args
    return evaluate(GRIDS[name][0], params, *budgets)


def tune(name: str, budget=None, workers: int = 2) -> list[dict]:
    """All grid points of one baseline, best (feasible, lowest cost) first."""
    from concurrent.futures import ProcessPoolExecutor

    budget = paper_budgets() if budget is None else budget
    jobs = [(name, p, budget) for p in GRIDS[name][1]]
    with ProcessPoolExecutor(workers) as ex:
        rows = list(ex.map(_evaluate_packed, jobs))
    return sorted(rows, key=_rank)


def _rank(r: dict):
    """Fewest violated constraints first (0: feasible), then cost to 3 significant digits, then the
    smaller mismatch error (grid order breaks what is left: the grids list the paper's values first)."""
    cost = float(f"{r['cost']:.3g}") if math.isfinite(r["cost"]) else math.inf
    return (len(r["violated"]), cost, r.get("mismatch_max_err", math.inf))


def _fmt_params(p: dict) -> str:
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in p.items()
                     if v is not None and k != "tau_max")


def _print_tuning(names) -> None:
    budget = paper_budgets()
    print(f"Budgets (paper SMC+TDE, lam=10, K=2, sign): TV {np.round(budget[0], 1).tolist()} N m, "
          f"peak {np.round(budget[1], 3).tolist()} N m")
    for name in names:
        rows = tune(name, budget)
        feasible = sum(r["ok"] for r in rows)
        print(f"\n### {name}: {len(rows)} grid points, {feasible} meet C1, C2, C4; best 5 and worst feasible\n")
        print("| params | max RMS e [rad] | max abs e [rad] | TV [N m] | peak [N m] | mismatch max e [rad] | violated |")
        print("|---|---|---|---|---|---|---|")
        shown = rows[:5] + ([r for r in rows if r["ok"]][-1:] if feasible > 5 else [])
        for r in shown:
            if r["diverged"]:
                print(f"| {_fmt_params(r['params'])} | diverged | | | | | run |")
                continue
            print(f"| {_fmt_params(r['params'])} | {r['cost']:.3g} | {np.max(r['max_err']):.3g} | "
                  f"{', '.join(f'{v:.0f}' for v in r['tv'])} | {', '.join(f'{v:.2f}' for v in r['peak'])} | "
                  f"{r['mismatch_max_err']:.3g} | "
                  f"{', '.join(r['violated']) or 'none'} |")


def test_grids_respect_the_sample_rate_rule():
    """C3: no grid offers a linear loop gain above omega_s / 20."""
    for name, (_, grid) in GRIDS.items():
        for p in grid:
            gains = [p.get("lam"), p.get("Kp_rate"), p.get("Kp_angle")]
            if p.get("phi_b"):
                gains.append(p["K"] / p["phi_b"])
            if p.get("Kp_rate"):
                gains.append(p["Ki_rate"] / p["Kp_rate"])
            assert all(g <= OMEGA_MAX for g in gains if g is not None), (name, p)


TUNED_DEFAULTS = ("ClassicalSmc", "SmcTdeBoundaryLayer", "CascadedPid", "SuperTwistingTde")
#: The winner of each grid search (its grid point and its cost/constraints), recorded from the full search
#: (``python tests/test_baselines.py --pin``); the default tier re-runs only the winning point.
WINNERS = Path(__file__).resolve().parent / "reference" / "tuning_winners.json"


def _matches_defaults(name: str, params: dict) -> bool:
    """Whether the class's defaults are exactly this grid point."""
    cls, _ = GRIDS[name]
    ctl = cls(Ts=TS)
    for k, v in params.items():
        got = getattr(ctl.params if isinstance(ctl, SmcTde) else ctl, k)
        want = v
        if isinstance(got, tuple) and not isinstance(want, tuple):
            want = (want,) * 3
        if got != want:
            return False
    return True


def _summary(row: dict) -> dict:
    """What is pinned of a grid point's evaluation: bit-exact floats as their repr."""
    return {"params": row["params"], "cost": repr(row["cost"]), "violated": list(row["violated"]),
            "mismatch_max_err": repr(row.get("mismatch_max_err", math.inf))}


def _pinned() -> dict:
    return json.loads(WINNERS.read_text(encoding="utf-8"))


def _pin() -> None:
    """Record the winners of the full grid searches (minutes: every grid point of four baselines)."""
    WINNERS.write_text(json.dumps({n: _summary(tune(n)[0]) for n in TUNED_DEFAULTS}, indent=1) + "\n")


@pytest.mark.parametrize("name", TUNED_DEFAULTS)
def test_defaults_are_the_pinned_winner_and_its_point_reproduces(name):
    """Fast sibling of the grid search: the shipped defaults are the recorded winner, and re-running that
    one grid point gives the recorded cost and constraints bit for bit."""
    pin = _pinned()[name]
    params = {k: tuple(v) if isinstance(v, list) else v for k, v in pin["params"].items()}
    assert params in GRIDS[name][1], (name, params)
    assert _matches_defaults(name, params), (name, params)
    row = evaluate(GRIDS[name][0], params, *paper_budgets())
    assert _summary(row) == {**pin, "params": row["params"]}


@pytest.mark.slow
@pytest.mark.parametrize("name", TUNED_DEFAULTS)
def test_defaults_are_the_tuning_winner(name):
    """Reproducibility of docs/baselines.md: the grid search picks exactly the shipped defaults, the winner
    recorded in tests/reference/tuning_winners.json."""
    best = tune(name)[0]
    assert _matches_defaults(name, best["params"]), (name, best["params"])
    assert json.loads(json.dumps(_summary(best))) == _pinned()[name]


if __name__ == "__main__":
    if "--pin" in sys.argv:
        _pin()
    if "--tune" in sys.argv:
        rest = [a for a in sys.argv[1:] if a != "--tune"]
        _print_tuning(rest or list(GRIDS))

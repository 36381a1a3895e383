"""Baseline controllers (trirotor_control.baselines): closed loop on an independent plant, protocol, errors.

The plant here is written independently of trirotor_control.model: the body-frame route of eq. (1),

    omega = W Theta',   omega' = J^-1 (tau - omega x J omega),   Theta'' = W^-1 (omega' - W' Theta') + h,

with the plant's TRUE inertias (Table I unless stated), classical RK4 with 4 substeps per Ts = 0.003 s,
torque held over the sample, h evaluated at every stage (as the harness does). The case is the paper's
tracking case IV.B as shipped in scenarios/paper_tracking.toml: x1d = (0.17, -0.17, 0.52) sin(pi t) rad
from rest at zero attitude, 10 s, and its disturbance h = (3 sin(2 pi 0.25 t), 1 + 2 sin(2 pi 0.15 t),
2.5 cos(2 pi 0.2 t)) rad/s^2, whose peaks exceed the paper's K = 2.

Metrics as in the harness (trirotor.metrics), per axis: e = angle - reference; RMS and max |e| for
t >= 2 s; settling time into the 5 mrad band; control total variation TV = sum |u_k+1 - u_k| [N m].

Tuning (docs/baselines.md): ``python tests/test_baselines.py --tune`` runs the grid search of each
baseline and prints the tables quoted there.
"""

from __future__ import annotations

import itertools
import math
import sys
from dataclasses import dataclass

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


# ------------------------------------------------------------------ tuning procedure
# Objective: the largest per-axis RMS tracking error for t >= 2 s on the paper's tracking case.
# Constraints (docs/baselines.md):
#   C1 chattering: every axis's control TV <= that of the paper's SMC+TDE at its gains on this case;
#   C2 model error: with the plant's inertias x0.7 and x1.3 the loop stays bounded and max |e| <= 5 mrad
#      for t >= 2 s (the scenario's settling band);
#   C3 sample rate: every linear loop gain the grid offers (lam, Kp_rate, Kp_angle, K/phi_b) is at most
#      omega_s / 20 = 2 pi / (20 Ts) = 104.7 rad/s (sample at >= 20x the loop bandwidth); the grids stay
#      inside it, so C3 is their bounds.
OMEGA_MAX = 2 * math.pi / (20 * TS)
INERTIA_SCALES = (0.7, 1.3)

GRIDS: dict[str, tuple[type, list[dict]]] = {
    # The paper's law with sign switching, lam and K re-tuned: a reference row only; SmcTde's
    # defaults stay the paper's gains (that is the controller under test).
    "SmcTde": (SmcTde, [
        dict(lam=lam, K=K) for lam in (10.0, 25.0, 50.0, 100.0) for K in (2.0, 1.0, 0.5)
    ]),
    "ClassicalSmc": (ClassicalSmc, [
        dict(lam=lam, K=K, switching=sw, phi_b=(K / kb if sw == "sat" else None))
        for lam in (10.0, 25.0, 50.0, 100.0) for K in (3.5, 4.0, 6.0)
        for sw, kb in [("sign", None), ("sat", 25.0), ("sat", 50.0), ("sat", 100.0)]
    ]),
    "SmcTdeBoundaryLayer": (SmcTdeBoundaryLayer, [
        dict(lam=lam, K=K, switching="sat", phi_b=K / kb)
        for lam in (10.0, 25.0, 50.0, 100.0) for K in (2.0, 1.0, 0.5) for kb in (25.0, 50.0, 100.0)
    ]),
    "CascadedPid": (CascadedPid, [
        dict(Kp_rate=kr, Kp_angle=kr * fa, Ki_rate=kr * kr * fi, Kd_rate=kd)
        for kr in (25.0, 50.0, 100.0) for fa in (0.25, 0.5, 1.0) for fi in (0.05, 0.1, 0.2, 0.4)
        for kd in (0.0, 0.05)
    ]),
    "SuperTwistingTde": (SuperTwistingTde, [
        dict(lam=lam, k1=k1, k2=k2)
        for lam in (10.0, 25.0, 50.0, 100.0) for k1 in (1.0, 2.0, 5.0, 10.0) for k2 in (1.0, 2.0, 5.0, 20.0)
    ]),
}


def evaluate(cls, params: dict, tv_budget=None) -> dict:
    """Cost and constraints of one gain set (see the comment above)."""
    r = simulate(cls(Ts=TS, **params))
    out = dict(params=params, diverged=r.diverged)
    if r.diverged:
        return dict(out, cost=math.inf, ok=False)
    out.update(cost=float(np.max(r.rms())), rms=r.rms(), max_err=r.max_err(), tv=r.tv(),
               settling=r.settling(), peak=np.max(np.abs(r.u), axis=0))
    worst = 0.0
    for s in INERTIA_SCALES:
        rr = simulate(cls(Ts=TS, **params), J=tuple(s * j for j in J_TABLE1))
        worst = max(worst, math.inf if rr.diverged else float(np.max(rr.max_err())))
    out["mismatch_max_err"] = worst
    c1 = tv_budget is None or bool(np.all(out["tv"] <= tv_budget))
    out["ok"] = c1 and worst <= 0.005
    return out


def paper_tv_budget() -> np.ndarray:
    return simulate(SmcTde(Ts=TS)).tv()


def _evaluate_packed(args):
    name, params, budget = args
    return evaluate(GRIDS[name][0], params, budget)


def tune(name: str, budget=None, workers: int = 2) -> list[dict]:
    """All grid points of one baseline, best (feasible, lowest cost) first."""
    from concurrent.futures import ProcessPoolExecutor

    budget = paper_tv_budget() if budget is None else budget
    jobs = [(name, p, budget) for p in GRIDS[name][1]]
    with ProcessPoolExecutor(workers) as ex:
        rows = list(ex.map(_evaluate_packed, jobs))
    return sorted(rows, key=_rank)


def _rank(r: dict):
    """Feasible first, then cost to 3 significant digits, then the smaller mismatch error (grid order
    breaks what is left: the grids list the paper's values first)."""
    cost = float(f"{r['cost']:.3g}") if math.isfinite(r["cost"]) else math.inf
    return (not r["ok"], cost, r.get("mismatch_max_err", math.inf))


def _fmt_params(p: dict) -> str:
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in p.items() if v is not None)


def _print_tuning(names) -> None:
    budget = paper_tv_budget()
    print(f"TV budget (paper SMC+TDE, lam=10, K=2, sign): {np.round(budget, 1).tolist()} N m")
    for name in names:
        rows = tune(name, budget)
        feasible = sum(r["ok"] for r in rows)
        print(f"\n### {name}: {len(rows)} grid points, {feasible} meet C1-C2; best 5 and worst feasible\n")
        print("| params | max RMS e [rad] | max abs e [rad] | TV [N m] | mismatch max e [rad] | ok |")
        print("|---|---|---|---|---|---|")
        shown = rows[:5] + ([r for r in rows if r["ok"]][-1:] if feasible > 5 else [])
        for r in shown:
            if r["diverged"]:
                print(f"| {_fmt_params(r['params'])} | diverged | | | | no |")
                continue
            print(f"| {_fmt_params(r['params'])} | {r['cost']:.3g} | {np.max(r['max_err']):.3g} | "
                  f"{', '.join(f'{v:.0f}' for v in r['tv'])} | {r['mismatch_max_err']:.3g} | "
                  f"{'yes' if r['ok'] else 'no'} |")


if __name__ == "__main__":
    if "--tune" in sys.argv:
        rest = [a for a in sys.argv[1:] if a != "--tune"]
        _print_tuning(rest or list(GRIDS))

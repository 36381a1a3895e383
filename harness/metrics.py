"""Metrics of a run and the verdicts of a scenario's acceptance criteria.

Per axis (phi, theta, psi), with e = angle - reference [rad] taken from ``metrics.start_time`` on:
- ``rms_error`` [rad], ``iae`` [rad s] = integral |e| dt, ``itae`` [rad s^2] = integral t |e| dt,
  ``max_error`` [rad] = max |e|, ``final_error`` [rad] = |e| at the last sample;
- ``settling_time`` [s]: the earliest sample time after which |e| stays inside ``settling_band`` to the
  end of the run (over the whole run; None when the last sample is outside the band);
- ``reaching_time`` [s]: the first sample where S_i has changed sign from S_i(0) or |S_i| <= K_i Ts
  (in discrete time S only reaches a band of width ~K Ts around 0); ``reaching_bound`` [s]: eq (17),
  |S_i(0)| / (K_i - delta_i) with delta_i = L max |dh_i/dt| from the recorded h input (the TDE error
  bound of Theorem 3.1); ``reaching_margin`` [s] = reaching_bound + Ts - reaching_time (>= 0 means the
  bound plus one sample was respected). The bound is only defined where the theorem's premise can be
  checked from the scenario (see :func:`bound_17_applicability`): the paper's sign switching with
  TDE, a nominal model equal to the plant, and h as the only uncertainty; elsewhere it is None;
- ``control_tv`` [N m] = sum |u_k+1 - u_k| (total variation: the chattering measure), ``peak_torque``
  [N m] = max |u|, both of the torque applied to the plant;
- ``h_error_rms`` [rad/s^2]: RMS of h - h_hat.
Integrals use the trapezoidal rule on the sample grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from trirotor_control import reaching_time_bound
from trirotor.master import Trajectory
from trirotor.scenario import AXES, METRIC_UNITS, Scenario, SmcTdeSpec, tde_delay

__all__ = ["METRIC_UNITS", "Verdict", "compute_metrics", "evaluate_criteria", "verdict_table",
           "bound_17_applicability", "reaching_time", "settling_time"]


def _finite_or_none(v: float | None) -> float | None:
    if v is None or not math.isfinite(v):
        return None
    return float(v)


def _trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    if len(t) < 2:
        return 0.0
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def settling_time(t: np.ndarray, e: np.ndarray, band: float) -> float | None:
    """Earliest t_k after which |e| <= band until the end; None if the last sample is outside."""
    outside = np.nonzero(np.abs(e) > band)[0]
    if len(e) == 0:
        return None
    if len(outside) == 0:
        return float(t[0])
    last = outside[-1]
    if last == len(e) - 1:
        return None
    return float(t[last + 1])


def reaching_time(t: np.ndarray, S: np.ndarray, K: float, Ts: float) -> float | None:
    """First t_k where S has changed sign from S(0) or |S| <= K Ts; None when it never does."""
    if len(S) == 0 or not np.isfinite(S[0]):
        return None
    s0 = S[0]
    reached = (np.abs(S) <= K * Ts) | (np.sign(S) != np.sign(s0))
    idx = np.nonzero(reached & np.isfinite(S))[0]
    return float(t[idx[0]]) if len(idx) else None


def bound_17_applicability(sc: Scenario) -> str | None:
    """None when bound (17) applies to the scenario as computed here, else the reason it does not.

    delta_i is taken from the injected h alone, so the bound holds only where h is the whole
    uncertainty: any model mismatch, external torque or thrust saturation adds TDE error terms whose
    Lipschitz constants the scenario does not state."""
    ctrl = sc.controller
    if not isinstance(ctrl, SmcTdeSpec):
        return "no SMC+TDE controller"
    if not ctrl.use_tde:
        return "use_tde = false: the TDE error is h itself, not L dh/dt"
    if ctrl.switching != "sign":
        return f"switching = '{ctrl.switching}': a boundary layer gives up finite-time reaching"
    p, n = sc.plant, ctrl.nominal
    names = ("Ix", "Iy", "Iz") + (("l1", "l2", "l3", "alpha") if sc.actuation.mode == "thrust" else ())
    differ = [k for k in names if getattr(p, k) != getattr(n, k)]
    if differ:
        return f"the nominal model differs from the plant ({', '.join(differ)}): delta_i is unknown"
    if any(k.startswith("tau_d_") for k in sc.disturbance):
        return "an external torque tau_d adds to the uncertainty: delta_i is unknown"
    if sc.actuation.f_min is not None or sc.actuation.f_max is not None:
        return "thrust limits can saturate the control: the theorem assumes none"
    return None


def _bound_17(S0: float, K: float, delta: float) -> float | None:
    """Eq. (17) on one axis, None where the gain condition (16) fails (no finite-time guarantee)."""
    try:
        return reaching_time_bound(S0, K, delta)[0]
    except ValueError:
        return None


def compute_metrics(result: Trajectory) -> dict[str, Any]:
    """All metrics of a run, per axis: ``{"phi": {"rms_error": ..., ...}, ...}`` (None = undefined)."""
    sc: Scenario = result.scenario
    data = result.data
    out: dict[str, Any] = {}
    if data.shape[0] == 0:
        return {axis: {name: None for name in METRIC_UNITS} for axis in AXES}
    col = result.column
    t = col("time")
    sel = t >= sc.metrics.start_time - 1e-12
    ctrl = sc.controller if isinstance(sc.controller, SmcTdeSpec) else None
    bound_ok = bound_17_applicability(sc) is None
    K = list(ctrl.K) if ctrl else [math.nan] * 3
    L = tde_delay(sc) if ctrl else math.nan
    for i, axis in enumerate(AXES):
        e = col(axis) - col(f"{axis}_ref")
        es, ts = e[sel], t[sel]
        ae = np.abs(es)
        m: dict[str, Any] = {}
        m["rms_error"] = float(np.sqrt(np.mean(es**2))) if len(es) else None
        m["iae"] = _trapezoid(ae, ts)
        m["itae"] = _trapezoid(ts * ae, ts)
        m["max_error"] = float(np.max(ae)) if len(ae) else None
        m["final_error"] = float(abs(e[-1]))
        m["settling_time"] = settling_time(t, e, sc.metrics.settling_band)
        S = col(f"S_{axis}")
        if ctrl is not None:
            h = col(f"h_{axis}")
            dh = np.gradient(h, t) if len(t) > 1 else np.zeros_like(h)
            delta = L * float(np.max(np.abs(dh))) if len(dh) else 0.0
            m["reaching_time"] = reaching_time(t, S, K[i], sc.Ts)
            m["reaching_bound"] = _bound_17(float(S[0]), K[i], delta) if bound_ok else None
            if m["reaching_time"] is not None and m["reaching_bound"] is not None:
                m["reaching_margin"] = m["reaching_bound"] + sc.Ts - m["reaching_time"]
            else:
                m["reaching_margin"] = None
        else:
            m["reaching_time"] = m["reaching_bound"] = m["reaching_margin"] = None
        u = col(f"tau_{axis}")
        m["control_tv"] = float(np.sum(np.abs(np.diff(u)))) if len(u) > 1 else 0.0
        m["peak_torque"] = float(np.max(np.abs(u)))
        herr = (col(f"h_{axis}") - col(f"h_hat_{axis}"))[sel]
        m["h_error_rms"] = float(np.sqrt(np.mean(herr**2))) if len(herr) else None
        out[axis] = {k: _finite_or_none(v) for k, v in m.items()}
    return out


@dataclass(frozen=True)
class Verdict:
    """The outcome of one criterion: the measured value against [min, max]."""

    metric: str
    axis: str
    value: float | None
    min: float | None
    max: float | None
    passed: bool
    description: str = ""

    def bound_text(self) -> str:
        if self.min is not None and self.max is not None:
            return f"in [{self.min:g}, {self.max:g}]"
        return f"<= {self.max:g}" if self.max is not None else f">= {self.min:g}"


def evaluate_criteria(scenario: Scenario, metrics: dict[str, Any], status: str) -> list[Verdict]:
    """Each criterion passes when the run finished (status ok) and its metric lies in its bounds;
    an undefined metric (None) fails."""
    verdicts = []
    for c in scenario.criteria:
        value = metrics.get(c.axis, {}).get(c.metric)
        ok = status == "ok" and value is not None
        if ok and c.max is not None:
            ok = value <= c.max
        if ok and c.min is not None:
            ok = value >= c.min
        verdicts.append(Verdict(c.metric, c.axis, value, c.min, c.max, bool(ok), c.description))
    return verdicts


def verdict_table(verdicts: list[Verdict], status: str = "ok", message: str = "") -> str:
    """A plain-text table of criteria verdicts, for the terminal and for pytest failures."""
    lines = [f"{'metric':<16} {'axis':<6} {'value':>12} {'unit':<8} {'bound':<22} verdict"]
    for v in verdicts:
        val = "undefined" if v.value is None else f"{v.value:.6g}"
        unit = METRIC_UNITS.get(v.metric, "")
        lines.append(f"{v.metric:<16} {v.axis:<6} {val:>12} {unit:<8} {v.bound_text():<22} "
                     f"{'pass' if v.passed else 'FAIL'}")
    if status != "ok":
        lines.append(f"run status: {status}: {message}")
    return "\n".join(lines)

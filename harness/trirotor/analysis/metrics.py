"""Metrics of a run and the verdicts of a scenario's acceptance criteria.

Per axis (phi, theta, psi), with e = angle - reference [rad] taken from ``metrics.start_time`` on:
- ``rms_error`` [rad], ``iae`` [rad s] = integral |e| dt, ``itae`` [rad s^2] = integral t |e| dt,
  ``max_error`` [rad] = max |e|, ``final_error`` [rad] = |e| at the last sample;
- ``settling_time`` [s]: the time from the axis's settling instant t0 (see :func:`settling_start`: the
  last reference jump, else t = 0) to the earliest sample from which |e| stays inside
  ``settling_band`` to the end of the run; None when the last sample is outside the band. A step at
  t = 1 s that settles at t = 1.4 s reports 0.4 s;
- ``reaching_time`` [s]: the first sample where S_i has changed sign from S_i(0) or |S_i| <= K_i Ts
  (in discrete time S only reaches a band of width ~K Ts around 0); ``reaching_bound`` [s]: eq (17),
  |S_i(0)| / (K_i - delta_i) with delta_i = L max |dh_i/dt| from the recorded h input (the TDE error
  bound of Theorem 3.1); ``reaching_margin`` [s] = reaching_bound + Ts - reaching_time (>= 0 means the
  bound plus one sample was respected). The bound is only defined where the theorem's premise can be
  checked from the scenario (see :func:`bound_17_applicability`): the paper's sign switching with
  TDE, a nominal model equal to the plant, and h as the only uncertainty; elsewhere it is None;
- ``control_tv`` [N m] = sum |u_k+1 - u_k| (total variation: the chattering measure), ``peak_torque``
  [N m] = max |u|, both of the torque applied to the plant;
- ``h_error_rms`` [rad/s^2]: RMS of h_total - h_hat from ``start_time`` on, where h_total is the whole
  lumped disturbance the TDE estimates (:func:`lumped_disturbance`): h plus the effect of tau_d plus
  the model mismatch, all as the estimator sees them in eq. (8).
Integrals use the trapezoidal rule on the sample grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from trirotor_control import reaching_time_bound
from trirotor.sim.master import Trajectory
from trirotor.spec.plugins import SlidingLaw
from trirotor.spec.scenario import AXES, METRIC_UNITS, Scenario, SmcTdeSpec, tde_delay

__all__ = ["METRIC_UNITS", "Verdict", "compute_metrics", "evaluate_criteria", "verdict_table",
           "bound_17_applicability", "reaching_time", "settling_time", "settling_start", "reference_jumps",
           "lumped_disturbance", "model_acceleration", "worst_verdict", "scenario_law", "undefined_reasons"]


def _finite_or_none(v: float | None) -> float | None:
    if v is None or not math.isfinite(v):
        return None
    return float(v)


def settling_time(t: np.ndarray, e: np.ndarray, band: float, t0: float = 0.0) -> float | None:
    """Time [s] from ``t0`` to the earliest t_k >= t0 from which |e| <= band until the end; None if
    the last sample is outside the band (or no sample lies at or after t0)."""
    keep = t >= t0 - 1e-12
    t, e = t[keep], e[keep]
    if len(e) == 0:
        return None
    outside = np.nonzero(np.abs(e) > band)[0]
    if len(outside) == 0:
        return float(t[0] - t0)
    last = outside[-1]
    if last == len(e) - 1:
        return None
    return float(t[last + 1] - t0)


def reference_jumps(t: np.ndarray, ref: np.ndarray, ref_dot: np.ndarray, threshold: float) -> np.ndarray:
    """The sample times t_k at which the reference jumps: ref_k - ref_k-1 differs from what its rate
    explains (the trapezoid Ts (ref_dot_k-1 + ref_dot_k) / 2) by more than ``threshold`` [rad]. A
    step, a square edge or a piecewise-constant table jumps; a smooth or piecewise-linear reference
    does not (its trapezoid error is O(Ts^2) or a kink's O(Ts)). t_k is the first sample that
    carries the new value, the first instant the controller sees it."""
    if len(t) < 2:
        return t[:0]
    explained = 0.5 * np.diff(t) * (ref_dot[1:] + ref_dot[:-1])
    jump = np.abs(np.diff(ref) - explained) > threshold
    return t[1:][jump]


def settling_start(result: Trajectory, axis: str) -> float:
    """The instant t0 [s] ``settling_time`` is measured from on ``axis``: the last reference jump
    (:func:`reference_jumps`, threshold = ``metrics.settling_band``: a smaller jump cannot by itself
    take a settled error out of the band), else t = 0, the start of the run. ``metrics.start_time``
    is deliberately not used: it excludes the transient from the error metrics, and the settling
    time is the measure of that transient."""
    t = result.column("time")
    jumps = reference_jumps(t, result.column(f"{axis}_ref"), result.column(f"{axis}_dot_ref"),
                            result.scenario.metrics.settling_band)
    return float(jumps[-1]) if len(jumps) else 0.0


def reaching_time(t: np.ndarray, S: np.ndarray, K: float, Ts: float) -> float | None:
    """First t_k where S has changed sign from S(0) or |S| <= K Ts; None when it never does."""
    if len(S) == 0 or not np.isfinite(S[0]):
        return None
    s0 = S[0]
    reached = (np.abs(S) <= K * Ts) | (np.sign(S) != np.sign(s0))
    idx = np.nonzero(reached & np.isfinite(S))[0]
    return float(t[idx[0]]) if len(idx) else None


def scenario_law(sc: Scenario) -> SlidingLaw | None:
    """The SlidingLaw of a scenario's ``type = "smc_tde"`` controller (None for any other type:
    :func:`trirotor.sim.controllers.sliding_law` knows plugins and controller FMUs)."""
    ctrl = sc.controller
    if not isinstance(ctrl, SmcTdeSpec):
        return None
    nom = ctrl.nominal
    return SlidingLaw(tuple(ctrl.K), tuple(ctrl.lam), tde_delay(sc), ctrl.switching, ctrl.use_tde,
                      (nom.Ix, nom.Iy, nom.Iz))


def bound_17_applicability(sc: Scenario, law: SlidingLaw | None = None) -> str | None:
    """None when bound (17) applies to the scenario as computed here, else the reason it does not.
    ``law``: the controller's K, lam, L (default: the scenario's smc_tde controller's).

    delta_i is taken from the injected h alone, so the bound holds only where h is the whole
    uncertainty: any model mismatch, external torque or thrust saturation adds TDE error terms whose
    Lipschitz constants the scenario does not state."""
    law = law if law is not None else scenario_law(sc)
    if law is None:
        return ("the controller states no sliding-mode law (K, lam, L): bound (17) needs them "
                "(smc_tde, a plugin's sliding_law, a controller FMU's K_*, lam_*, delay_samples)")
    if not law.use_tde:
        return "use_tde = false: the TDE error is h itself, not L dh/dt"
    if law.switching != "sign":
        return f"switching = '{law.switching}': a boundary layer gives up finite-time reaching"
    differ = _model_differs(sc, law)
    if differ:
        return f"the nominal model differs from the plant ({', '.join(differ)}): delta_i is unknown"
    if any(k.startswith("tau_d_") for k in sc.disturbance):
        return "an external torque tau_d adds to the uncertainty: delta_i is unknown"
    if sc.actuation.f_min is not None or sc.actuation.f_max is not None:
        return "thrust limits can saturate the control: the theorem assumes none"
    if sc.actuation.allocation == "tail_servo" and (sc.actuation.alpha_min is not None or sc.actuation.alpha_max is not None):
        return "tail-servo limits can saturate the control: the theorem assumes none"
    if not sc.plant.ideal_actuators:
        return "the plant's actuator limits or lags make the applied torque differ from the command: delta_i is unknown"
    if not sc.sensors.ideal:
        return "the controller sees a measured state (noise, bias, quantization or delay), not the state: delta_i is unknown"
    if sc.solver.method == "fmu":
        return "with the FMU's own step the disturbance is not evaluated at every stage: delta_i is not L max |dh/dt|"
    if sc.actuation.delay_samples:
        return (f"actuation.delay_samples = {sc.actuation.delay_samples}: the command acts late, the theorem "
                "assumes it acts at once")
    if sc.solver.hold_inputs:
        return "solver.hold_inputs: the disturbance is held over each sample, delta_i is not L max |dh/dt|"
    return None


def _bound_17(S0: float, K: float, delta: float) -> float | None:
    """Eq. (17) on one axis, None where the gain condition (16) fails (no finite-time guarantee)."""
    try:
        return reaching_time_bound(S0, K, delta)[0]
    except ValueError:
        return None


def model_acceleration(x: np.ndarray, v: np.ndarray, Ix: float, Iy: float, Iz: float) -> np.ndarray:
    """f(x) + g(x) v of eq. (8) [rad/s^2] for J = diag(Ix, Iy, Iz), vectorised over samples: ``x`` is
    (n, 6) (angles [rad], rates [rad/s]), ``v`` (n, 3) torques [N m]. The same closed forms as
    trirotor_control.model.f_and_g (f + g v = W^-1 J^-1 (v - N(x))), on arrays, because a
    per-sample Python call would cost a mismatch sweep ~30 ms a run (tests compare the two)."""
    return _acceleration(_kinematics(x), v, Ix, Iy, Iz)


def _kinematics(x: np.ndarray) -> tuple[np.ndarray, ...]:
    """The parts of :func:`model_acceleration` that depend on the state alone (computed once when
    the plant's and the nominal model's accelerations are both needed)."""
    phi, th, dphi, dth, dpsi = x[:, 0], x[:, 1], x[:, 3], x[:, 4], x[:, 5]
    sf, cf, st, ct = np.sin(phi), np.cos(phi), np.sin(th), np.cos(th)
    p, q, r = dphi - st * dpsi, cf * dth + ct * sf * dpsi, -sf * dth + ct * cf * dpsi  # omega = W x2
    wd1 = -ct * dth * dpsi  # W' x2
    wd2 = -sf * dphi * dth + (ct * cf * dphi - st * sf * dth) * dpsi
    wd3 = -cf * dphi * dth - (st * cf * dth + ct * sf * dphi) * dpsi
    tt, sec = np.tan(th), 1.0 / ct  # W^-1, closed form (det W = cos theta)
    return sf, cf, p, q, r, wd1, wd2, wd3, tt, sec


def _acceleration(kin: tuple[np.ndarray, ...], v: np.ndarray, Ix: float, Iy: float, Iz: float) -> np.ndarray:
    sf, cf, p, q, r, wd1, wd2, wd3, tt, sec = kin
    a1 = (v[:, 0] - Ix * wd1 - (Iz - Iy) * q * r) / Ix  # J^-1 (v - N)
    a2 = (v[:, 1] - Iy * wd2 - (Ix - Iz) * r * p) / Iy
    a3 = (v[:, 2] - Iz * wd3 - (Iy - Ix) * p * q) / Iz
    return np.column_stack((a1 + sf * tt * a2 + cf * tt * a3, cf * a2 - sf * a3, (sf * a2 + cf * a3) * sec))


def _columns(result: Trajectory, names: list[str]) -> np.ndarray:
    """(n, len(names)): the named columns, copied side by side."""
    return result.data[:, [result.columns.index(n) for n in names]]


def _tail_tilt_commanded(sc: Scenario) -> bool:
    """The tail tilt alpha is a commanded input (recorded as column ``alpha``), not the plant's."""
    return getattr(sc.actuation, "allocation", "fixed_tilt") == "tail_servo"


def _model_differs(sc: Scenario, law: SlidingLaw | None = None) -> list[str]:
    """The plant parameters the controller's nominal model has different from the plant's (the
    law's own inertias where it states them)."""
    nom, p = getattr(sc.controller, "nominal", None), sc.plant
    if nom is None:
        return []
    names = ("Ix", "Iy", "Iz")
    if sc.actuation.mode == "thrust":
        names += ("l1", "l2", "l3") + (() if _tail_tilt_commanded(sc) else ("alpha",))
    own = dict(zip(("Ix", "Iy", "Iz"), law.Ixyz)) if law is not None and law.Ixyz is not None else {}
    return [k for k in names if getattr(p, k) != own.get(k, getattr(nom, k))]


def _believed_torque(result: Trajectory) -> np.ndarray:
    """u [N m], (n, 3): the torque the controller's TDE takes as applied. Torque actuation: the
    command. Thrust actuation: eq. (6) of the recorded thrusts with the nominal geometry (and the
    commanded tilt where the tail servo sets it), which is the command unless the thrusts were
    limited, and then exactly the torque reported back to the controller."""
    sc = result.scenario
    if sc.actuation.mode != "thrust":
        return _columns(result, [f"tau_{a}" for a in AXES])
    nom = sc.controller.nominal
    f = _columns(result, ["f1", "f2", "f3"])
    alpha = result.column("alpha") if "alpha" in result.columns else np.full(len(f), nom.alpha)
    return np.column_stack((nom.l2 * (f[:, 0] - f[:, 1]),
                            -nom.l1 * (f[:, 0] + f[:, 1]) + nom.l3 * np.cos(alpha) * f[:, 2],
                            -nom.l3 * np.sin(alpha) * f[:, 2]))


def lumped_disturbance(result: Trajectory) -> np.ndarray:
    """h_total [rad/s^2], (n, 3): the lumped disturbance the TDE estimates, at each sample t_k.

    The plant is x2' = f_p(x) + g_p(x) (tau + tau_d) + h (the FMU, with the plant's J and geometry;
    tau the applied torque); the estimator models it as x2' = f_n(x) + g_n(x) u + h_total (eq. (8)
    with the nominal model; u the torque it takes as applied, :func:`_believed_torque`). Hence

        h_total = h + [f_p(x) + g_p(x) (tau + tau_d)] - [f_n(x) + g_n(x) u],

    which is h + g(x) tau_d = h + W^-1 J^-1 tau_d when the models agree. x is the true state (sensor
    errors are not part of h_total). With a nominal model equal to the plant and no tau_d the two
    brackets cancel (to rounding: tau and u are the same torque) and h itself is returned."""
    sc = result.scenario
    h = _columns(result, [f"h_{a}" for a in AXES])
    tau_d = _columns(result, [f"tau_d_{a}" for a in AXES])
    nom, p = getattr(sc.controller, "nominal", None), sc.plant
    if nom is None or (not _model_differs(sc) and not np.any(tau_d)):
        return h
    kin = _kinematics(_columns(result, list(AXES) + [f"{a}_dot" for a in AXES]))
    tau = _columns(result, [f"tau_{a}" for a in AXES])
    plant_side = _acceleration(kin, tau + tau_d, p.Ix, p.Iy, p.Iz)
    return h + plant_side - _acceleration(kin, _believed_torque(result), nom.Ix, nom.Iy, nom.Iz)


def _delta(L: float, H: np.ndarray, t: np.ndarray) -> np.ndarray:
    """delta_i of eq. (17) per axis: L max |dh_i/dt| [rad/s^2] from the recorded h (rows of ``H``;
    central differences)."""
    if H.shape[1] < 2:
        return np.zeros(len(H))
    return L * np.max(np.abs(np.gradient(H, t, axis=1)), axis=1)


def _rows(result: Trajectory, names: list[str]) -> np.ndarray:
    """The named columns as the contiguous rows of a (len(names), n) array: the per-axis metrics
    are computed for the three axes at once, and a row reduces exactly as a 1-D column would."""
    return np.ascontiguousarray(_columns(result, names).T)


def _error_metrics(t: np.ndarray, sel: np.ndarray, E: np.ndarray) -> dict[str, Any]:
    """rms_error, iae, itae, max_error and final_error of the errors ``E`` (3, n) [rad] per axis,
    on the samples ``sel`` (None where no sample is selected)."""
    Es, ts = np.ascontiguousarray(E[:, sel]), t[sel]
    n = Es.shape[1]
    AE = np.abs(Es)
    none = [None] * len(E)
    m: dict[str, Any] = {"rms_error": np.sqrt(np.mean(Es**2, axis=1)) if n else none}
    if n >= 2:
        dt = np.diff(ts)
        TAE = ts * AE
        m["iae"] = np.sum(0.5 * (AE[:, 1:] + AE[:, :-1]) * dt, axis=1)
        m["itae"] = np.sum(0.5 * (TAE[:, 1:] + TAE[:, :-1]) * dt, axis=1)
    else:
        m["iae"] = m["itae"] = [0.0] * len(E)
    m["max_error"] = np.max(AE, axis=1) if n else none
    m["final_error"] = np.abs(E[:, -1])
    return m


def _reaching(result: Trajectory, law: SlidingLaw | None) -> dict[str, list]:
    """reaching_time, reaching_bound (eq. (17), where it applies) and reaching_margin per axis."""
    sc = result.scenario
    if law is None:
        return {"reaching_time": [None] * 3, "reaching_bound": [None] * 3, "reaching_margin": [None] * 3}
    t, S = result.column("time"), _rows(result, [f"S_{a}" for a in AXES])
    K = list(law.K)
    times = [reaching_time(t, S[i], K[i], sc.Ts) for i in range(3)]
    bounds: list = [None] * 3
    if bound_17_applicability(sc, law) is None:
        delta = _delta(law.L, _rows(result, [f"h_{a}" for a in AXES]), t)
        bounds = [_bound_17(float(S[i, 0]), K[i], float(delta[i])) for i in range(3)]
    margins = [b + sc.Ts - r if r is not None and b is not None else None for r, b in zip(times, bounds)]
    return {"reaching_time": times, "reaching_bound": bounds, "reaching_margin": margins}


def compute_metrics(result: Trajectory, law: SlidingLaw | None = None) -> dict[str, Any]:
    """All metrics of a run, per axis: ``{"phi": {"rms_error": ..., ...}, ...}`` (None = undefined).
    ``law``: the controller's sliding law for reaching_* (default: the scenario's smc_tde's)."""
    sc: Scenario = result.scenario
    if result.data.shape[0] == 0:
        return {axis: {name: None for name in METRIC_UNITS} for axis in AXES}
    t = result.column("time")
    sel = t >= sc.metrics.start_time - 1e-12
    E = _rows(result, list(AXES)) - _rows(result, [f"{a}_ref" for a in AXES])
    m = _error_metrics(t, sel, E)
    band = sc.metrics.settling_band
    m["settling_time"] = [settling_time(t, E[i], band, settling_start(result, a)) for i, a in enumerate(AXES)]
    m.update(_reaching(result, law if law is not None else scenario_law(sc)))
    U = _rows(result, [f"tau_{a}" for a in AXES])
    m["control_tv"] = np.sum(np.abs(np.diff(U, axis=1)), axis=1) if U.shape[1] > 1 else [0.0] * 3
    m["peak_torque"] = np.max(np.abs(U), axis=1)
    herr = np.ascontiguousarray((lumped_disturbance(result).T - _rows(result, [f"h_hat_{a}" for a in AXES]))[:, sel])
    m["h_error_rms"] = np.sqrt(np.mean(herr**2, axis=1)) if herr.shape[1] else [None] * 3
    return {axis: {k: _finite_or_none(None if v[i] is None else float(v[i])) for k, v in m.items()}
            for i, axis in enumerate(AXES)}


def _nonfinite_or(values: np.ndarray, fallback: str) -> str:
    return "not finite: the recorded columns hold inf or NaN" if np.any(~np.isfinite(values)) else fallback


def undefined_reasons(result: Trajectory, metrics: dict[str, Any], law: SlidingLaw | None = None) -> dict[str, dict[str, str]]:
    """Why each undefined (None) metric of ``metrics`` is undefined, per axis: ``{"phi":
    {"reaching_margin": "..."}}``; a defined metric has no entry. ``law`` as for compute_metrics."""
    sc = result.scenario
    law = law if law is not None else scenario_law(sc)
    out: dict[str, dict[str, str]] = {a: {} for a in AXES}
    if result.data.shape[0] == 0:
        why = f"the run recorded no sample ({result.status}" + (f": {result.message})" if result.message else ")")
        return {a: {k: why for k, v in metrics.get(a, {}).items() if v is None} for a in AXES}
    t = result.column("time")
    sel = t >= sc.metrics.start_time - 1e-12
    for i, a in enumerate(AXES):
        e = result.column(a) - result.column(f"{a}_ref")
        S = result.column(f"S_{a}")
        h_hat = result.column(f"h_hat_{a}")
        reasons: dict[str, str] = {}
        no_sample = "no sample at or after metrics.start_time"
        for k in ("rms_error", "iae", "itae", "max_error", "final_error"):
            reasons[k] = _nonfinite_or(e[sel] if k != "final_error" else e[-1:], no_sample)
        band = sc.metrics.settling_band
        reasons["settling_time"] = _nonfinite_or(
            e, f"|e| is outside the settling band (+-{band:g} rad) at the last sample: the axis never settled")
        if law is None:
            reasons["reaching_time"] = bound_17_applicability(sc, None) or "no sliding-mode law"
        elif np.all(np.isnan(S)):
            reasons["reaching_time"] = "the controller records no S (declare it in telemetry)"
        else:
            reasons["reaching_time"] = (f"S never reached |S| <= K Ts = {law.K[i] * sc.Ts:g} rad/s nor changed "
                                        "sign during the run")
        why_bound = bound_17_applicability(sc, law) if law is not None else reasons["reaching_time"]
        if why_bound is None and law is not None:
            delta = float(_delta(law.L, _rows(result, [f"h_{x}" for x in AXES]), t)[i])
            why_bound = (f"the gain condition (16) fails: K = {law.K[i]:g} <= delta = L max|dh/dt| = {delta:.4g} "
                         "rad/s^2 (no finite-time guarantee)") if law.K[i] <= delta else "S(0) is not finite"
        reasons["reaching_bound"] = why_bound
        m = metrics.get(a, {})
        reasons["reaching_margin"] = reasons["reaching_time"] if m.get("reaching_time") is None else why_bound
        for k in ("control_tv", "peak_torque"):
            reasons[k] = _nonfinite_or(result.column(f"tau_{a}"), "no applied torque recorded")
        reasons["h_error_rms"] = ("the controller records no h_hat (declare it in telemetry)"
                                  if np.all(np.isnan(h_hat)) else _nonfinite_or(h_hat[sel], no_sample))
        out[a] = {k: reasons.get(k, "undefined") for k, v in m.items() if v is None}
    return out


@dataclass(frozen=True)
class Verdict:
    """The outcome of one criterion: the measured value against [min, max]. An undefined value
    (None) has ``reason``; with the criterion's ``undefined = "skip"`` it is ``skipped`` (and not
    a failure), else it fails."""

    metric: str
    axis: str
    value: float | None
    min: float | None
    max: float | None
    passed: bool
    description: str = ""
    reason: str = ""
    skipped: bool = False

    def value_text(self, fmt: str = ".6g") -> str:
        """The value, or ``undefined: <reason>``."""
        if self.value is None:
            return f"undefined: {self.reason}" if self.reason else "undefined"
        return format(self.value, fmt)

    def outcome(self) -> str:
        """``pass``, ``FAIL`` or ``skipped`` (an undefined value its criterion lets pass)."""
        return "skipped" if self.skipped else "pass" if self.passed else "FAIL"

    def bound_text(self) -> str:
        if self.min is not None and self.max is not None:
            return f"in [{self.min:g}, {self.max:g}]"
        return f"<= {self.max:g}" if self.max is not None else f">= {self.min:g}"

    def _binding(self) -> tuple[float, float] | None:
        """(signed distance to the nearer bound, that bound); None for an undefined value."""
        if self.value is None:
            return None
        sides = []
        if self.max is not None:
            sides.append((self.max - self.value, self.max))
        if self.min is not None:
            sides.append((self.value - self.min, self.min))
        return min(sides)

    @property
    def margin(self) -> float | None:
        """Signed distance from the value to its nearer bound, in the metric's unit: > 0 inside the
        bounds, < 0 outside by that much; None when the value is undefined."""
        b = self._binding()
        return None if b is None else b[0]

    @property
    def relative_margin(self) -> float | None:
        """:attr:`margin` over |that bound| (0.25: a quarter of the bound to spare); None when the
        value is undefined or the bound is 0 (no scale to relate to)."""
        b = self._binding()
        return None if b is None or b[1] == 0 else b[0] / abs(b[1])


def worst_verdict(verdicts: list[Verdict]) -> Verdict | None:
    """The criterion nearest to failing (or failing worst): failed ones first (an undefined value
    first of all), then the smallest relative margin; a criterion whose bound is 0 (no relative
    margin) ranks after those that have one. None without criteria."""
    def key(v: Verdict) -> tuple:
        rel = v.relative_margin
        return (v.passed, v.value is not None, rel is None, rel if rel is not None else v.margin or 0.0)

    return min((v for v in verdicts if not v.skipped), key=key, default=None)


def evaluate_criteria(scenario: Scenario, metrics: dict[str, Any], status: str,
                      reasons: dict[str, dict[str, str]] | None = None) -> list[Verdict]:
    """Each criterion passes when the run finished (status ok) and its metric lies in its bounds.
    An undefined metric (None) fails, unless its criterion says ``undefined = "skip"`` (then it is
    skipped, on a finished run only); ``reasons`` (:func:`undefined_reasons`) says why it is undefined."""
    verdicts = []
    for c in scenario.criteria:
        value = metrics.get(c.axis, {}).get(c.metric)
        ok = status == "ok" and value is not None
        if ok and c.max is not None:
            ok = value <= c.max
        if ok and c.min is not None:
            ok = value >= c.min
        reason = ""
        if value is None:
            reason = (reasons or {}).get(c.axis, {}).get(c.metric, "")
            if status != "ok":
                reason = f"the run ended early ({status})" + (f"; {reason}" if reason else "")
        skipped = value is None and status == "ok" and getattr(c, "undefined", "fail") == "skip"
        verdicts.append(Verdict(c.metric, c.axis, value, c.min, c.max, bool(ok or skipped), c.description,
                                reason, skipped))
    return verdicts


def verdict_table(verdicts: list[Verdict], status: str = "ok", message: str = "") -> str:
    """A plain-text table of criteria verdicts, for the terminal and for pytest failures; an
    undefined value is shown as ``undefined: <reason>`` after the verdict."""
    lines = [f"{'metric':<16} {'axis':<6} {'value':>12} {'unit':<8} {'bound':<22} verdict"]
    for v in verdicts:
        val = "undefined" if v.value is None else f"{v.value:.6g}"
        unit = METRIC_UNITS.get(v.metric, "")
        lines.append(f"{v.metric:<16} {v.axis:<6} {val:>12} {unit:<8} {v.bound_text():<22} "
                     f"{v.outcome()}" + (f"  ({v.value_text()})" if v.value is None else ""))
    if status != "ok":
        lines.append(f"run status: {status}: {message}")
    return "\n".join(lines)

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
from typing import Any, Callable, Sequence

import numpy as np

from trirotor_control import reaching_time_bound
from trirotor.sim.master import Trajectory
from trirotor.spec.plugins import SlidingLaw
from trirotor.spec.scenario import AXES, METRIC_UNITS, Scenario, SmcTdeSpec, tde_delay

__all__ = ["METRIC_UNITS", "Verdict", "compute_metrics", "compute_metrics_batch", "evaluate_criteria", "verdict_table",
           "bound_17_applicability", "reaching_time", "settling_time", "settling_start", "reference_jumps",
           "lumped_disturbance", "model_acceleration", "worst_verdict", "scenario_law", "undefined_reasons"]


def _finite_or_none(v: float | None) -> float | None:
    if v is None or not math.isfinite(v):
        return None
    return float(v)


# Every metric is defined once, on arrays with a leading runs axis (R runs of the same samples and
# columns, computed at once along that axis: a sweep's batch); a single run is a batch of one. The
# per-axis quantities are the contiguous rows of (R, 3, n) arrays, so that a row reduces exactly as
# a 1-D column would, and every elementwise expression is the one a single run evaluates: a run's
# metrics are the same doubles alone and in a batch (tests/test_metrics.py).

def _settling(t: np.ndarray, E: np.ndarray, band: Any, t0: np.ndarray) -> list:
    """settling_time of each row of ``E`` (..., n) on the samples ``t`` (n,), from ``t0`` (...,) on
    (None where undefined); ``band`` a scalar or broadcasting to t0's shape."""
    keep = t >= t0[..., None] - 1e-12
    outside = (np.abs(E) > np.asarray(band)[..., None]) & keep
    n = E.shape[-1]
    has_out = outside.any(axis=-1)
    last = n - 1 - np.argmax(outside[..., ::-1], axis=-1)
    first_kept = np.argmax(keep, axis=-1)
    at = np.where(has_out, np.minimum(last + 1, n - 1), first_kept)
    value = t[at] - t0
    undefined = ~keep.any(axis=-1) | (has_out & (last == n - 1))
    return [None if u else float(v) for u, v in zip(undefined.ravel().tolist(), value.ravel().tolist())]


def settling_time(t: np.ndarray, e: np.ndarray, band: float, t0: float = 0.0) -> float | None:
    """Time [s] from ``t0`` to the earliest t_k >= t0 from which |e| <= band until the end; None if
    the last sample is outside the band (or no sample lies at or after t0)."""
    t, e = np.asarray(t, dtype=float), np.asarray(e, dtype=float)
    if len(e) == 0:
        return None
    return _settling(t, e[None], band, np.array([float(t0)]))[0]


def _jumps(t: np.ndarray, ref: np.ndarray, ref_dot: np.ndarray, threshold: Any) -> np.ndarray:
    """(..., n - 1): whether sample k + 1 carries a jump of the reference rows ``ref`` (see
    :func:`reference_jumps`); ``threshold`` a scalar or (..., 1)."""
    explained = 0.5 * np.diff(t) * (ref_dot[..., 1:] + ref_dot[..., :-1])
    return np.abs(np.diff(ref, axis=-1) - explained) > threshold


def reference_jumps(t: np.ndarray, ref: np.ndarray, ref_dot: np.ndarray, threshold: float) -> np.ndarray:
    """The sample times t_k at which the reference jumps: ref_k - ref_k-1 differs from what its rate
    explains (the trapezoid Ts (ref_dot_k-1 + ref_dot_k) / 2) by more than ``threshold`` [rad]. A
    step, a square edge or a piecewise-constant table jumps; a smooth or piecewise-linear reference
    does not (its trapezoid error is O(Ts^2) or a kink's O(Ts)). t_k is the first sample that
    carries the new value, the first instant the controller sees it."""
    if len(t) < 2:
        return t[:0]
    return t[1:][_jumps(t, ref, ref_dot, threshold)]


def _settling_starts(t: np.ndarray, ref: np.ndarray, ref_dot: np.ndarray, band: np.ndarray) -> np.ndarray:
    """(..., ): the last reference jump of each row (threshold ``band``, broadcasting), else 0."""
    if len(t) < 2:
        return np.zeros(ref.shape[:-1])
    jump = _jumps(t, ref, ref_dot, band[..., None])
    n1 = jump.shape[-1]
    last = n1 - 1 - np.argmax(jump[..., ::-1], axis=-1)
    return np.where(jump.any(axis=-1), t[1:][last], 0.0)


def settling_start(result: Trajectory, axis: str) -> float:
    """The instant t0 [s] ``settling_time`` is measured from on ``axis``: the last reference jump
    (:func:`reference_jumps`, threshold = ``metrics.settling_band``: a smaller jump cannot by itself
    take a settled error out of the band), else t = 0, the start of the run. ``metrics.start_time``
    is deliberately not used: it excludes the transient from the error metrics, and the settling
    time is the measure of that transient."""
    t = result.column("time")
    ref, ref_dot = result.column(f"{axis}_ref"), result.column(f"{axis}_dot_ref")
    return float(_settling_starts(t, ref[None], ref_dot[None], np.array([result.scenario.metrics.settling_band]))[0])


def _reaching_times(t: np.ndarray, S: np.ndarray, band: np.ndarray) -> list:
    """reaching_time of each row of ``S`` (..., n), with ``band`` = K Ts (...,): the first t_k where
    S has changed sign from S(0) or |S| <= band; None when it never does or S(0) is not finite."""
    if S.shape[-1] == 0:
        return [None] * int(np.prod(S.shape[:-1]))
    s0 = S[..., :1]
    reached = ((np.abs(S) <= band[..., None]) | (np.sign(S) != np.sign(s0))) & np.isfinite(S)
    idx = np.argmax(reached, axis=-1)
    ok = reached.any(axis=-1) & np.isfinite(s0[..., 0])
    times = t[idx]
    return [float(v) if o else None for o, v in zip(ok.ravel().tolist(), times.ravel().tolist())]


def reaching_time(t: np.ndarray, S: np.ndarray, K: float, Ts: float) -> float | None:
    """First t_k where S has changed sign from S(0) or |S| <= K Ts; None when it never does."""
    S = np.asarray(S, dtype=float)
    return _reaching_times(np.asarray(t, dtype=float), S[None], np.array([K * Ts]))[0]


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


def model_acceleration(x: np.ndarray, v: np.ndarray, Ix: Any, Iy: Any, Iz: Any) -> np.ndarray:
    """f(x) + g(x) v of eq. (8) [rad/s^2] for J = diag(Ix, Iy, Iz), vectorised over samples: ``x`` is
    (..., n, 6) (angles [rad], rates [rad/s]), ``v`` (..., n, 3) torques [N m]; the inertias scalars
    or (..., 1) per run. The same closed forms as
    trirotor_control.model.f_and_g (f + g v = W^-1 J^-1 (v - N(x))), on arrays, because a
    per-sample Python call would cost a mismatch sweep ~30 ms a run (tests compare the two)."""
    return _acceleration(_kinematics(x), v, Ix, Iy, Iz)


def _kinematics(x: np.ndarray) -> tuple[np.ndarray, ...]:
    """The parts of :func:`model_acceleration` that depend on the state alone (computed once when
    the plant's and the nominal model's accelerations are both needed)."""
    phi, th, dphi, dth, dpsi = x[..., 0], x[..., 1], x[..., 3], x[..., 4], x[..., 5]
    sf, cf, st, ct = np.sin(phi), np.cos(phi), np.sin(th), np.cos(th)
    ctsf, ctcf = ct * sf, ct * cf  # (products used twice: a * b * c is (a * b) * c, the same doubles)
    p, q, r = dphi - st * dpsi, cf * dth + ctsf * dpsi, -sf * dth + ctcf * dpsi  # omega = W x2
    wd1 = -ct * dth * dpsi  # W' x2
    wd2 = -sf * dphi * dth + (ctcf * dphi - st * sf * dth) * dpsi
    wd3 = -cf * dphi * dth - (st * cf * dth + ctsf * dphi) * dpsi
    tt, sec = np.tan(th), 1.0 / ct  # W^-1, closed form (det W = cos theta)
    return sf, cf, p, q, r, wd1, wd2, wd3, sf * tt, cf * tt, sec


def _acceleration(kin: tuple[np.ndarray, ...], v: np.ndarray, Ix: float, Iy: float, Iz: float) -> np.ndarray:
    sf, cf, p, q, r, wd1, wd2, wd3, sftt, cftt, sec = kin
    a1 = (v[..., 0] - Ix * wd1 - (Iz - Iy) * q * r) / Ix  # J^-1 (v - N)
    a2 = (v[..., 1] - Iy * wd2 - (Ix - Iz) * r * p) / Iy
    a3 = (v[..., 2] - Iz * wd3 - (Iy - Ix) * p * q) / Iz
    return np.stack((a1 + sftt * a2 + cftt * a3, cf * a2 - sf * a3, (sf * a2 + cf * a3) * sec), axis=-1)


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


class _Runs:
    """R runs of the same samples and columns: ``data`` (R, n, w), their scenarios, and the
    per-run parameters as (R, 1) columns that broadcast along the samples."""

    def __init__(self, scenarios: Sequence[Scenario], data: np.ndarray, columns: Sequence[str]):
        self.scenarios, self.data, self.columns = list(scenarios), data, tuple(columns)
        self.t = data[0, :, self.columns.index("time")]

    def _where(self, names: list[str]) -> slice | list[int]:
        """The columns' indexes: a slice where they are side by side (a view, not a copy)."""
        idx = [self.columns.index(n) for n in names]
        return slice(idx[0], idx[-1] + 1) if idx == list(range(idx[0], idx[0] + len(idx))) else idx

    def cols(self, names: list[str], first: int = 0) -> np.ndarray:
        """(R, n - first, len(names)): the named columns side by side, from sample ``first`` on."""
        return self.data[:, first:, self._where(names)]

    def rows(self, names: list[str]) -> np.ndarray:
        """(R, len(names), n): the named columns as contiguous rows."""
        return np.ascontiguousarray(np.swapaxes(self.cols(names), 1, 2))

    def param(self, get: Callable[[Scenario], float]) -> np.ndarray:
        """(R, 1): one number per run."""
        return np.array([[get(sc)] for sc in self.scenarios], dtype=float)

    def subset(self, idx: list[int]) -> "_Runs":
        return self if len(idx) == len(self.scenarios) else _Runs([self.scenarios[i] for i in idx], self.data[idx],
                                                                   self.columns)


def _believed_torques(runs: _Runs, first: int = 0) -> np.ndarray:
    """u [N m], (R, n, 3): the torque the controller's TDE takes as applied. Torque actuation: the
    command. Thrust actuation: eq. (6) of the recorded thrusts with the nominal geometry (and the
    commanded tilt where the tail servo sets it), which is the command unless the thrusts were
    limited, and then exactly the torque reported back to the controller."""
    sc = runs.scenarios[0]
    if sc.actuation.mode != "thrust":
        return runs.cols([f"tau_{a}" for a in AXES], first)
    l1, l2, l3 = (runs.param(lambda s, k=k: getattr(s.controller.nominal, k)) for k in ("l1", "l2", "l3"))
    f = runs.cols(["f1", "f2", "f3"], first)
    if "alpha" in runs.columns:
        alpha = runs.data[:, first:, runs.columns.index("alpha")]
    else:  # the nominal tilt, (R, 1): its sine and cosine once a run, broadcast (the same doubles at every sample)
        alpha = runs.param(lambda s: s.controller.nominal.alpha)
    return np.stack((l2 * (f[..., 0] - f[..., 1]),
                     -l1 * (f[..., 0] + f[..., 1]) + l3 * np.cos(alpha) * f[..., 2],
                     -l3 * np.sin(alpha) * f[..., 2]), axis=-1)


def _lumped(runs: _Runs, first: int = 0) -> np.ndarray:
    """h_total (R, n - first, 3) of :func:`lumped_disturbance` for every run, from sample ``first``
    on (an elementwise quantity: the samples before are not needed for h_error_rms)."""
    h = runs.cols([f"h_{a}" for a in AXES], first)
    tau_d = runs.cols([f"tau_d_{a}" for a in AXES], first)
    need = [i for i, sc in enumerate(runs.scenarios)
            if getattr(sc.controller, "nominal", None) is not None and (_model_differs(sc) or np.any(tau_d[i]))]
    if not need:
        return h
    sub = runs.subset(need)
    kin = _kinematics(sub.cols(list(AXES) + [f"{a}_dot" for a in AXES], first))
    tau = sub.cols([f"tau_{a}" for a in AXES], first)
    plant = [sub.param(lambda s, k=k: getattr(s.plant, k)) for k in ("Ix", "Iy", "Iz")]
    nom = [sub.param(lambda s, k=k: getattr(s.controller.nominal, k)) for k in ("Ix", "Iy", "Iz")]
    plant_side = _acceleration(kin, tau + tau_d[need], *plant)
    h_need = h[need] + plant_side - _acceleration(kin, _believed_torques(sub, first), *nom)
    if len(need) == len(runs.scenarios):
        return h_need
    h = h.copy()
    h[need] = h_need
    return h


def lumped_disturbance(result: Trajectory) -> np.ndarray:
    """h_total [rad/s^2], (n, 3): the lumped disturbance the TDE estimates, at each sample t_k.

    The plant is x2' = f_p(x) + g_p(x) (tau + tau_d) + h (the FMU, with the plant's J and geometry;
    tau the applied torque); the estimator models it as x2' = f_n(x) + g_n(x) u + h_total (eq. (8)
    with the nominal model; u the torque it takes as applied, the recorded command or, with thrusts,
    eq. (6) of the recorded thrusts with the nominal geometry). Hence

        h_total = h + [f_p(x) + g_p(x) (tau + tau_d)] - [f_n(x) + g_n(x) u],

    which is h + g(x) tau_d = h + W^-1 J^-1 tau_d when the models agree. x is the true state (sensor
    errors are not part of h_total). With a nominal model equal to the plant and no tau_d the two
    brackets cancel (to rounding: tau and u are the same torque) and h itself is returned."""
    return _lumped(_Runs([result.scenario], result.data[None], result.columns))[0]


def _delta(L: np.ndarray, H: np.ndarray, t: np.ndarray) -> np.ndarray:
    """delta_i of eq. (17) per run and axis, (R, 3): L max |dh_i/dt| [rad/s^2] from the recorded h
    (rows of ``H``, (R, 3, n); central differences); ``L`` (R, 1)."""
    if H.shape[-1] < 2:
        return np.zeros(H.shape[:-1])
    return L * np.max(np.abs(np.gradient(H, t, axis=-1)), axis=-1)


def _error_metrics(t: np.ndarray, sel: np.ndarray, E: np.ndarray) -> dict[str, Any]:
    """rms_error, iae, itae, max_error and final_error of the errors ``E`` (R, 3, n) [rad] per run
    and axis, on the samples ``sel`` (None where no sample is selected)."""
    Es, ts = np.ascontiguousarray(E[..., sel]), t[sel]
    n = Es.shape[-1]
    AE = np.abs(Es)
    none = np.full(E.shape[:-1], None)
    m: dict[str, Any] = {"rms_error": np.sqrt(np.mean(Es**2, axis=-1)) if n else none}
    if n >= 2:
        dt = np.diff(ts)
        TAE = ts * AE
        m["iae"] = np.sum(0.5 * (AE[..., 1:] + AE[..., :-1]) * dt, axis=-1)
        m["itae"] = np.sum(0.5 * (TAE[..., 1:] + TAE[..., :-1]) * dt, axis=-1)
    else:
        m["iae"] = m["itae"] = np.zeros(E.shape[:-1])
    m["max_error"] = np.max(AE, axis=-1) if n else none
    m["final_error"] = np.abs(E[..., -1])
    return m


def _reaching(runs: _Runs, laws: Sequence[SlidingLaw | None]) -> dict[str, list]:
    """reaching_time, reaching_bound (eq. (17), where it applies) and reaching_margin per run and
    axis (lists of R x 3), from each run's sliding law (K, lam, L); all None without one (the runs of
    one call either all have a law or none: _kind)."""
    R, scs, t = len(runs.scenarios), runs.scenarios, runs.t
    if laws[0] is None:
        return {k: [[None] * 3 for _ in range(R)] for k in ("reaching_time", "reaching_bound", "reaching_margin")}
    S = runs.rows([f"S_{a}" for a in AXES])
    K = np.array([list(law.K) for law in laws], dtype=float)
    Ts = runs.param(lambda sc: sc.Ts)
    flat = _reaching_times(t, S, K * Ts)
    times = [flat[3 * i:3 * i + 3] for i in range(R)]
    bounds = [[None] * 3 for _ in range(R)]
    applies = [i for i, (sc, law) in enumerate(zip(scs, laws)) if bound_17_applicability(sc, law) is None]
    if applies:
        sub = runs.subset(applies)
        L = np.array([[laws[i].L] for i in applies], dtype=float)  # (R', 1), as runs.param gives
        delta = _delta(L, sub.rows([f"h_{a}" for a in AXES]), t)
        for j, i in enumerate(applies):
            bounds[i] = [_bound_17(float(S[i, a, 0]), float(K[i, a]), float(delta[j, a])) for a in range(3)]
    margins = [[b + sc.Ts - r if r is not None and b is not None else None for r, b in zip(tr, br)]
               for sc, tr, br in zip(scs, times, bounds)]
    return {"reaching_time": times, "reaching_bound": bounds, "reaching_margin": margins}


def _metrics_of(runs: _Runs, laws: Sequence[SlidingLaw | None]) -> list[dict[str, Any]]:
    """compute_metrics of R runs of one kind (the same samples, columns, Ts, metrics start time,
    controller type and actuation mode), at once along the runs axis."""
    scs, t = runs.scenarios, runs.t
    R = len(scs)
    sel = t >= scs[0].metrics.start_time - 1e-12
    ref = runs.rows([f"{a}_ref" for a in AXES])
    E = runs.rows(list(AXES)) - ref
    m: dict[str, Any] = dict(_error_metrics(t, sel, E))
    band = runs.param(lambda sc: sc.metrics.settling_band)
    t0 = _settling_starts(t, ref, runs.rows([f"{a}_dot_ref" for a in AXES]), band)
    m["settling_time"] = np.asarray(_settling(t, E, band, t0), dtype=object).reshape(R, 3)
    m.update({k: np.asarray(v, dtype=object).reshape(R, 3) for k, v in _reaching(runs, laws).items()})
    U = runs.rows([f"tau_{a}" for a in AXES])
    m["control_tv"] = np.sum(np.abs(np.diff(U, axis=-1)), axis=-1) if U.shape[-1] > 1 else np.zeros((R, 3))
    m["peak_torque"] = np.max(np.abs(U), axis=-1)
    k0 = int(np.argmax(sel)) if sel.any() else len(sel)
    if sel[k0:].all():  # the metrics' samples are the run's last ones (t grows): h_total of those only
        herr = np.ascontiguousarray(np.swapaxes(_lumped(runs, k0), 1, 2) - runs.rows([f"h_hat_{a}" for a in AXES])[..., k0:])
    else:
        herr = np.ascontiguousarray((np.swapaxes(_lumped(runs), 1, 2) - runs.rows([f"h_hat_{a}" for a in AXES]))[..., sel])
    m["h_error_rms"] = np.sqrt(np.mean(herr**2, axis=-1)) if herr.shape[-1] else np.full((R, 3), None)
    values = {k: np.asarray(v).tolist() for k, v in m.items()}
    return [{axis: {k: _finite_or_none(v[i][a]) for k, v in values.items()} for a, axis in enumerate(AXES)}
            for i in range(R)]


def _kind(sc: Scenario, law: SlidingLaw | None, data: np.ndarray, columns: Sequence[str]) -> tuple:
    """What runs computed together share: samples, columns and the metrics' branches."""
    return (tuple(columns), data.shape, sc.Ts, sc.metrics.start_time, law is not None, sc.actuation.mode)


def _stacked(datas: list[np.ndarray]) -> np.ndarray:
    """(R, n, w): the runs' rows side by side; no copy when they are consecutive rows of one block
    (the native engine's batch)."""
    if len(datas) == 1:
        return datas[0][None]
    base = datas[0].base
    if isinstance(base, np.ndarray) and base.ndim == 3 and base.shape[0] >= len(datas) and base.flags.c_contiguous:
        start = (datas[0].ctypes.data - base.ctypes.data) // (base.strides[0] or 1)
        if all(d.base is base and d.shape == base.shape[1:] for d in datas) and \
                all(d.ctypes.data == base.ctypes.data + (start + i) * base.strides[0] for i, d in enumerate(datas)):
            return base[start:start + len(datas)]
    return np.stack(datas)


def _by_column(data: np.ndarray) -> np.ndarray:
    """(R, n, w) ``data`` with each column contiguous (a view of an (R, w, n) copy): the metrics
    read columns, and every operation on a column strided by a row of w doubles costs more than
    the one copy (paper_tracking: 1.2-1.7 ms of metrics a run against 1.0 + 0.09 ms). The values
    are the same: elementwise operations do not depend on the layout, and every reduction is made
    on contiguous rows in either case."""
    if data.shape[1] < 2 or data.strides[1] == data.itemsize:
        return data
    return np.ascontiguousarray(data.transpose(0, 2, 1)).transpose(0, 2, 1)


#: Samples (runs x samples a run) computed at once: the arrays stay in the cache. Measured on
#: paper_tracking (3,335 samples a run, plant.Ix drawn) on a 2-core AMD EPYC VM: 1.26 ms a run one
#: at a time, 1.06 four at once (this value), 1.09 eight, 1.21 sixteen, 1.85 sixty-four (the
#: arrays no longer fit in the cache); short runs gain more from sharing the Python work of a call.
BATCH_SAMPLES = 16384


def compute_metrics_batch(results: Sequence[Trajectory],
                          laws: Sequence[SlidingLaw | None] | None = None) -> list[dict[str, Any]]:
    """:func:`compute_metrics` of every run of ``results`` (``laws``: each run's sliding law, default
    its scenario's smc_tde's), runs of the same kind (samples, columns, Ts, metrics start time, a law
    or none, actuation mode) computed at once along a runs axis; each run's metrics are the same
    doubles as computed alone."""
    laws = [scenario_law(r.scenario) for r in results] if laws is None else list(laws)
    out: list[dict[str, Any] | None] = [None] * len(results)
    kinds: dict[tuple, list[int]] = {}
    for i, r in enumerate(results):
        if r.data.shape[0] == 0:
            out[i] = {axis: {name: None for name in METRIC_UNITS} for axis in AXES}
        else:
            kinds.setdefault(_kind(r.scenario, laws[i], r.data, r.columns), []).append(i)
    for idx in kinds.values():
        t = results[idx[0]].column("time")
        same = [i for i in idx if np.array_equal(results[i].column("time"), t)]
        others = [[i] for i in idx if i not in set(same)]  # the same length, other sample times
        step = max(1, BATCH_SAMPLES // len(t))
        for part in [*(same[j:j + step] for j in range(0, len(same), step)), *others]:
            runs = _Runs([results[i].scenario for i in part], _by_column(_stacked([results[i].data for i in part])),
                         results[part[0]].columns)
            for i, m in zip(part, _metrics_of(runs, [laws[i] for i in part])):
                out[i] = m
    return out  # type: ignore[return-value]


def compute_metrics(result: Trajectory, law: SlidingLaw | None = None) -> dict[str, Any]:
    """All metrics of a run, per axis: ``{"phi": {"rms_error": ..., ...}, ...}`` (None = undefined).
    ``law``: the controller's sliding law for reaching_* (default: the scenario's smc_tde's)."""
    return compute_metrics_batch([result], [law if law is not None else scenario_law(result.scenario)])[0]


def _rows(result: Trajectory, names: list[str]) -> np.ndarray:
    """(len(names), n): the named columns of one run as contiguous rows."""
    return np.ascontiguousarray(np.array([result.column(n) for n in names], dtype=float))


def _nonfinite_or(values: np.ndarray, fallback: str) -> str:
    return "not finite: the recorded columns hold inf or NaN" if np.any(~np.isfinite(values)) else fallback


def undefined_reasons(result: Trajectory, metrics: dict[str, Any], law: SlidingLaw | None = None) -> dict[str, dict[str, str]]:
    """Why each undefined (None) metric of ``metrics`` is undefined, per axis: ``{"phi":
    {"reaching_margin": "..."}}``; a defined metric has no entry. ``law`` as for compute_metrics.
    Only the undefined metrics' reasons are worked out (each reads whole columns)."""
    out: dict[str, dict[str, str]] = {a: {} for a in AXES}
    missing = {a: [k for k, v in metrics.get(a, {}).items() if v is None] for a in AXES}
    if not any(missing.values()):
        return out  # nothing undefined: no reason to find (a sweep's usual run)
    sc = result.scenario
    law = law if law is not None else scenario_law(sc)
    if result.data.shape[0] == 0:
        why = f"the run recorded no sample ({result.status}" + (f": {result.message})" if result.message else ")")
        return {a: {k: why for k in missing[a]} for a in AXES}
    sel = result.column("time") >= sc.metrics.start_time - 1e-12
    shared: dict[str, str | None] = {}  # what every axis asks the same (bound (17)'s applicability)
    for i, a in enumerate(AXES):
        reasons = _AxisReasons(result, sc, law, i, a, sel, metrics.get(a, {}), shared)
        out[a] = {k: reasons.why(k) for k in missing[a]}
    return out


class _AxisReasons:
    """The reasons of one axis's undefined metrics, each worked out when asked (and once)."""

    NO_SAMPLE = "no sample at or after metrics.start_time"

    def __init__(self, result: Trajectory, sc: Scenario, law: SlidingLaw | None, i: int, axis: str,
                 sel: np.ndarray, m: dict[str, Any], shared: dict[str, str | None]):
        self.result, self.sc, self.law, self.i, self.axis, self.sel, self.m = result, sc, law, i, axis, sel, m
        self._known: dict[str, str] = {}
        self._shared = shared

    def why(self, key: str) -> str:
        if key not in self._known:
            self._known[key] = self._reason(key)
        return self._known[key]

    def _error(self) -> np.ndarray:
        return self.result.column(self.axis) - self.result.column(f"{self.axis}_ref")

    def _reason(self, key: str) -> str:
        a, sc, law = self.axis, self.sc, self.law
        if key in ("rms_error", "iae", "itae", "max_error"):
            return _nonfinite_or(self._error()[self.sel], self.NO_SAMPLE)
        if key == "final_error":
            return _nonfinite_or(self._error()[-1:], self.NO_SAMPLE)
        if key == "settling_time":
            return _nonfinite_or(self._error(), f"|e| is outside the settling band (+-{sc.metrics.settling_band:g} "
                                                "rad) at the last sample: the axis never settled")
        if key == "reaching_time":
            if law is None:
                return bound_17_applicability(sc, None) or "no sliding-mode law"
            if np.all(np.isnan(self.result.column(f"S_{a}"))):
                return "the controller records no S (declare it in telemetry)"
            return (f"S never reached |S| <= K Ts = {law.K[self.i] * sc.Ts:g} rad/s nor changed "
                    "sign during the run")
        if key == "reaching_bound":
            return self._why_bound()
        if key == "reaching_margin":
            return self.why("reaching_time") if self.m.get("reaching_time") is None else self._why_bound()
        if key in ("control_tv", "peak_torque"):
            return _nonfinite_or(self.result.column(f"tau_{a}"), "no applied torque recorded")
        if key == "h_error_rms":
            h_hat = self.result.column(f"h_hat_{a}")
            return ("the controller records no h_hat (declare it in telemetry)"
                    if np.all(np.isnan(h_hat)) else _nonfinite_or(h_hat[self.sel], self.NO_SAMPLE))
        return "undefined"

    def _why_bound(self) -> str:
        sc, law, i = self.sc, self.law, self.i
        if law is None:
            return self.why("reaching_time")
        if "bound_17" not in self._shared:
            self._shared["bound_17"] = bound_17_applicability(sc, law)
        why = self._shared["bound_17"]
        if why is not None:
            return why
        delta = float(_delta(law.L, _rows(self.result, [f"h_{x}" for x in AXES]), self.result.column("time"))[i])
        return (f"the gain condition (16) fails: K = {law.K[i]:g} <= delta = L max|dh/dt| = {delta:.4g} "
                "rad/s^2 (no finite-time guarantee)") if law.K[i] <= delta else "S(0) is not finite"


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

"""The co-simulation master: the controller sampled at Ts, the plant FMU integrated in between.

At each sample t_k = k Ts the master reads the state, evaluates the reference (value and two
derivatives), steps the controller and holds its command constant on [t_k, t_k+1) (zero-order hold);
the disturbance inputs are continuous-time signals evaluated at every integrator stage. The FMU is
integrated with fixed-step RK4 (``substeps`` per Ts) or, for checking, scipy's adaptive DOP853.
"""

from __future__ import annotations

import ctypes
import math
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from trirotor_control import (
    EulerSingularityError,
    NonFiniteInputError,
    NonFiniteOutputError,
    SampleTimeError,
    SmcTdeController,
    thrusts_to_torques,
)
from trirotor.plant import NX, VR_ALPHA, VR_H, VR_INPUTS, VR_TAU, VR_TAU_D, VR_THRUST, FmuError, PlantFMU
from trirotor.scenario import AXES, DISTURBANCE_INPUTS, NoControlSpec, Scenario, smc_tde_params
from trirotor.signals import BuildContext

COLUMNS = (
    "time", "phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot",
    "phi_ref", "theta_ref", "psi_ref",
    "tau_phi", "tau_theta", "tau_psi", "f1", "f2", "f3",
    "h_phi", "h_theta", "h_psi", "tau_d_phi", "tau_d_theta", "tau_d_psi",
    "h_hat_phi", "h_hat_theta", "h_hat_psi", "S_phi", "S_theta", "S_psi",
    "phi_dot_ref", "theta_dot_ref", "psi_dot_ref",
)

Status = str  # "ok" | "fmu-error" | "diverged" | "controller-error" | "input-error"


@dataclass
class RunResult:
    """What one run produced. ``data`` has one row per sample t_k and the columns of ``COLUMNS``."""

    scenario: Scenario
    status: Status
    message: str
    t_end: float
    data: np.ndarray
    fmu_sha256: str
    wall_time: float
    metrics: dict = field(default_factory=dict)
    verdicts: list = field(default_factory=list)

    def column(self, name: str) -> np.ndarray:
        """One column of ``data`` by name."""
        return self.data[:, COLUMNS.index(name)]

    @property
    def passed(self) -> bool:
        """True when the run finished and every criterion passed."""
        return self.status == "ok" and all(v.passed for v in self.verdicts)


class _ZeroController:
    """Zero torque (controller type 'none'); S and h_hat are not defined and recorded as NaN."""

    S = (math.nan, math.nan, math.nan)
    h_hat = (0.0, 0.0, 0.0)
    thrusts = (0.0, 0.0, 0.0)

    def step(self, t, x1, x2, x1d, x2d, x2d_dot):  # noqa: D401 - same signature as SmcTdeController
        return (0.0, 0.0, 0.0)

    def report_applied(self, tau) -> None:
        pass


def make_controller(scenario: Scenario):
    """Build the controller a scenario names (its parameters were validated at load)."""
    if isinstance(scenario.controller, NoControlSpec):
        return _ZeroController()
    return SmcTdeController(smc_tde_params(scenario))


# What the controller raises when it refuses a step (state untouched): the run ends with
# status "controller-error". ParameterError cannot happen here: parse_scenario checked.
CONTROLLER_ERRORS = (NonFiniteInputError, NonFiniteOutputError, EulerSingularityError, SampleTimeError)


class Simulator:
    """Runs scenarios on one FMU instance; reuse it for many runs (the instance is reset between)."""

    def __init__(self, fmu_path: Path | str | None = None):
        if fmu_path is None:
            from trirotor.fmu_build import ensure_fmu

            fmu_path = ensure_fmu()
        self.plant = PlantFMU(fmu_path)

    def close(self) -> None:
        self.plant.close()

    def __enter__(self) -> "Simulator":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def run(self, scenario: Scenario, progress: Callable[[float], None] | None = None) -> RunResult:
        """Co-simulate one scenario; errors of the FMU or divergence end the run with a status,
        never an exception. ``progress`` is called with the fraction done, about 50 times a run."""
        wall0 = _time.perf_counter()
        rows: list[tuple] = []
        status, message = "ok", ""
        t_end = 0.0
        try:
            t_end = self._run(scenario, rows, progress)
        except FmuError as exc:
            status, message = "fmu-error", str(exc)
        except _Diverged as exc:
            status, message = "diverged", str(exc)
        except _InputError as exc:
            status, message = "input-error", str(exc)
        except CONTROLLER_ERRORS as exc:  # the controller refused non-finite or singular input
            status, message = "controller-error", f"{type(exc).__name__}: {exc}"
        if rows:
            t_end = rows[-1][0]
        data = np.array(rows, dtype=float) if rows else np.empty((0, len(COLUMNS)))
        result = RunResult(scenario, status, message, t_end, data, self.plant.sha256,
                           _time.perf_counter() - wall0)
        from trirotor.metrics import compute_metrics, evaluate_criteria

        result.metrics = compute_metrics(result)
        result.verdicts = evaluate_criteria(scenario, result.metrics, status)
        return result

    # -- the loop ----------------------------------------------------------------------------------

    def _run(self, sc: Scenario, rows: list, progress: Callable[[float], None] | None) -> float:
        plant = self.plant
        Ts = sc.Ts
        N = sc.n_samples
        m = sc.solver.substeps if sc.solver.method == "rk4" else 1
        hstep = Ts / m
        ctx = BuildContext(base_dir=sc.base_dir, duration=sc.duration + Ts)

        # Reference: value, first and second derivative on the sample grid (precomputed, vectorized).
        t_grid = np.arange(N + 1) * Ts
        ref = np.zeros((3, 3, N + 1))  # [derivative order, axis, k]
        for i, axis in enumerate(AXES):
            spec = sc.reference.get(axis)
            if spec is not None:
                v, dv, ddv = spec.build(ctx).sample_derivs(t_grid)
                ref[0, i], ref[1, i], ref[2, i] = v, dv, ddv
        x1d_k = list(zip(*ref[0].tolist()))
        x2d_k = list(zip(*ref[1].tolist()))
        x2dd_k = list(zip(*ref[2].tolist()))

        # Disturbances: continuous-time signals on the stage grid t_i = i * hstep / 2.
        signals = {name: spec.build(ctx) for name, spec in sc.disturbance.items()}
        varying = [n for n in DISTURBANCE_INPUTS if n in signals and not signals[n].is_constant]
        constant_inputs = {VR_INPUTS[n]: signals[n].value(0.0) for n in signals if signals[n].is_constant}
        stage_t = np.arange(2 * m * N + 1) * (hstep / 2)
        dist_cols = {n: signals[n].sample(stage_t) if n in signals else None for n in DISTURBANCE_INPUTS}
        for name, col in dist_cols.items():  # parse_scenario checked the samples; this, every stage
            if col is not None and not np.all(np.isfinite(col)):
                i = int(np.nonzero(~np.isfinite(col))[0][0])
                raise _InputError(f"disturbance.{name} is not finite at t = {stage_t[i]:.6g} s")
        stage_vals = list(zip(*[dist_cols[n].tolist() for n in varying])) if varying else []
        # Disturbance values at the samples, for the record (columns in DISTURBANCE_INPUTS order).
        dist_at_samples = np.zeros((N + 1, len(DISTURBANCE_INPUTS)))
        for j, n in enumerate(DISTURBANCE_INPUTS):
            if dist_cols[n] is not None:
                dist_at_samples[:, j] = dist_cols[n][:: 2 * m]
        dist_rows = [tuple(r) for r in dist_at_samples.tolist()]

        # Plant set-up.
        p = sc.plant
        params = {"Ix": p.Ix, "Iy": p.Iy, "Iz": p.Iz, "l1": p.l1, "l2": p.l2, "l3": p.l3}
        if p.pitch_limit is not None:
            params["pitch_limit"] = p.pitch_limit
        inputs = {VR_ALPHA: p.alpha, **constant_inputs}
        for vr in VR_THRUST + VR_TAU_D:
            inputs.setdefault(vr, 0.0)
        plant.configure(params, sc.initial.as_tuple(), inputs, start_time=0.0)

        ctrl = make_controller(sc)
        thrust_mode = sc.actuation.mode == "thrust"
        f_min, f_max = sc.actuation.f_min, sc.actuation.f_max
        clip = thrust_mode and (f_min is not None or f_max is not None)
        lo = -math.inf if f_min is None else f_min
        hi = math.inf if f_max is None else f_max
        nom = getattr(sc.controller, "nominal", None)

        # Raw FMI calls (no argtypes) with preallocated ctypes arguments and buffers.
        raw = plant.raw
        c = plant.c_ptr
        set_real, get_real = raw.SetReal, raw.GetReal
        set_time, set_states = raw.SetTime, raw.SetContinuousStates
        get_derivs, completed = raw.GetDerivatives, raw.CompletedIntegratorStep
        n3, nx = ctypes.c_size_t(3), ctypes.c_size_t(NX)
        t_arg = ctypes.c_double(0.0)
        act_vr = plant.vr_array(VR_THRUST if thrust_mode else VR_TAU_D)
        act_buf = (ctypes.c_double * 3)()
        tau_vr = plant.vr_array(VR_TAU)
        tau_buf = (ctypes.c_double * 3)()
        dist_vr = plant.vr_array([VR_INPUTS[n] for n in varying])
        nd = len(varying)
        nd_arg = ctypes.c_size_t(nd)
        dist_buf = (ctypes.c_double * max(nd, 1))()
        xs = (ctypes.c_double * NX)()
        dx = (ctypes.c_double * NX)()
        event_flags = (ctypes.c_int(0), ctypes.c_int(0))  # enterEventMode, terminateSimulation
        completed_args = (c, ctypes.c_int(1), *map(ctypes.byref, event_flags))

        st = raw.GetContinuousStates(c, xs, nx)
        if st > 1:
            raise plant.fail("fmi2GetContinuousStates", st)
        x = list(xs)

        max_angle, max_rate = sc.bounds.max_abs_angle, sc.bounds.max_abs_rate
        ctrl_step = ctrl.step
        append = rows.append
        every = max(1, (N + 1) // 50)
        use_scipy = sc.solver.method == "scipy"
        # Our FMU declares completedIntegratorStepNotNeeded; another FMU may need the call.
        needs_completed = plant.needs_completed_integrator_step

        def eval_derivs(t: float, state, di: int | None, same_time: bool = False) -> list[float]:
            """Derivatives at (t, state); ``di`` indexes the precomputed disturbance values (None:
            dist_buf is already filled); ``same_time``: time and inputs are those of the last call."""
            if not same_time:
                t_arg.value = t
                if set_time(c, t_arg) > 1:
                    raise plant.fail(f"fmi2SetTime({t})", 3)
                if nd:
                    if di is not None:
                        dist_buf[:nd] = stage_vals[di]
                    st_ = set_real(c, dist_vr, nd_arg, dist_buf)
                    if st_ > 1:
                        raise plant.fail("fmi2SetReal(disturbance)", st_)
            xs[:] = state
            st_ = set_states(c, xs, nx)
            if st_ > 1:
                if not all(map(math.isfinite, state)):
                    raise _Diverged(f"the state became non-finite at t={t:.6g} s")
                raise plant.fail(f"fmi2SetContinuousStates at t={t:.6g}", st_)
            st_ = get_derivs(c, dx, nx)
            if st_ > 1:
                raise plant.fail(f"fmi2GetDerivatives at t={t:.6g}", st_)
            return dx[:]

        t = 0.0
        fresh = False  # True once the FMU holds the time and inputs of the current stage
        for k in range(N + 1):
            t = k * Ts
            if not (abs(x[0]) <= max_angle and abs(x[1]) <= max_angle and abs(x[2]) <= max_angle
                    and abs(x[3]) <= max_rate and abs(x[4]) <= max_rate and abs(x[5]) <= max_rate):
                raise _Diverged(f"state left the bounds at t={t:.6g} s: "
                                + ", ".join(f"{v:.4g}" for v in x))
            x1 = (x[0], x[1], x[2])
            x2 = (x[3], x[4], x[5])
            x1d = x1d_k[k]
            tau = ctrl_step(t, x1, x2, x1d, x2d_k[k], x2dd_k[k])
            if thrust_mode:
                f = ctrl.thrusts
                if clip and not (lo <= f[0] <= hi and lo <= f[1] <= hi and lo <= f[2] <= hi):
                    f = (min(max(f[0], lo), hi), min(max(f[1], lo), hi), min(max(f[2], lo), hi))
                    ctrl.report_applied(thrusts_to_torques(f, nom.l1, nom.l2, nom.l3, nom.alpha))
                act_buf[0], act_buf[1], act_buf[2] = f
            else:
                f = (math.nan, math.nan, math.nan)
                act_buf[0], act_buf[1], act_buf[2] = tau
            st = set_real(c, act_vr, n3, act_buf)
            if st > 1:
                raise plant.fail(f"fmi2SetReal(actuators) at t={t:.6g}", st)
            if thrust_mode:
                st = get_real(c, tau_vr, n3, tau_buf)
                if st > 1:
                    raise plant.fail("fmi2GetReal(tau)", st)
                tau_applied = (tau_buf[0], tau_buf[1], tau_buf[2])
            else:
                tau_applied = tau
            append((t, *x, *x1d, *tau_applied, *f, *dist_rows[k], *ctrl.h_hat, *ctrl.S, *x2d_k[k]))
            if progress is not None and k % every == 0:
                progress(k / N if N else 1.0)
            if k == N:
                break

            if use_scipy:
                x = self._scipy_interval(sc, t, x, eval_derivs, signals, varying, dist_buf)
            else:
                base = 2 * m * k
                h2, h6 = 0.5 * hstep, hstep / 6.0
                for j in range(m):
                    t0 = t + j * hstep
                    i0 = base + 2 * j
                    # After the first stage of the run, the FMU already holds this stage's time and
                    # disturbance values: the previous call was k4 of the previous step, same stage.
                    k1 = eval_derivs(t0, x, i0, fresh)
                    fresh = True
                    k2 = eval_derivs(t0 + h2, [a + h2 * b for a, b in zip(x, k1)], i0 + 1)
                    k3 = eval_derivs(t0 + h2, [a + h2 * b for a, b in zip(x, k2)], i0 + 1, True)
                    k4 = eval_derivs(t0 + hstep, [a + hstep * b for a, b in zip(x, k3)], i0 + 2)
                    x = [a + h6 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
                    if needs_completed:
                        self._completed_step(t0 + hstep, x, completed_args, event_flags)
            if use_scipy and needs_completed:
                self._completed_step(t + Ts, x, completed_args, event_flags)
        if progress is not None:
            progress(1.0)
        return t

    def _completed_step(self, t: float, x: list[float], completed_args: tuple, event_flags: tuple) -> None:
        """Hand the accepted state to the FMU and call fmi2CompletedIntegratorStep."""
        plant = self.plant
        if plant.f_set_time(plant.c, t) > 1:
            raise plant.fail(f"fmi2SetTime({t})", 3)
        if plant.f_set_states(plant.c, (ctypes.c_double * NX)(*x), NX) > 1:
            raise _Diverged(f"non-finite or invalid state at t={t:.6g} s: " + "; ".join(list(plant.log)[-2:]))
        st = plant.raw.CompletedIntegratorStep(*completed_args)
        if st > 1:
            raise plant.fail("fmi2CompletedIntegratorStep", st)
        enter_event_mode, terminate = (flag.value for flag in event_flags)
        if terminate:
            raise plant.fail(f"the FMU requested termination at t={t:.6g} s", 0)
        if enter_event_mode:
            raise plant.fail(f"the FMU requested event mode at t={t:.6g} s, which this master does "
                             "not support (the tri-rotor plant has no events)", 0)

    @staticmethod
    def _scipy_interval(sc: Scenario, t: float, x: list[float], eval_derivs, signals, varying,
                        dist_buf) -> list[float]:
        """One sample interval with scipy's DOP853; disturbances evaluated exactly at each stage."""
        from scipy.integrate import solve_ivp

        sigs = [signals[n] for n in varying]

        def rhs(tt: float, y: np.ndarray) -> list[float]:
            for i, s in enumerate(sigs):
                dist_buf[i] = s.value(tt)
            return eval_derivs(tt, y.tolist(), None)

        sol = solve_ivp(rhs, (t, t + sc.Ts), x, method="DOP853", rtol=sc.solver.rtol, atol=sc.solver.atol)
        if not sol.success:
            raise _Diverged(f"scipy integration failed at t={t:.6g} s: {sol.message}")
        return [float(v) for v in sol.y[:, -1]]


class _Diverged(RuntimeError):
    pass


class _InputError(RuntimeError):
    """An input signal is not finite where the integrator evaluates it."""

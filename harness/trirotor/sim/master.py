"""The co-simulation master: the controller sampled at Ts, the plant FMU integrated in between.

At each sample t_k = k Ts the loop reads the state, takes the reference (value and two derivatives)
from the input schedule, steps the controller and holds its command constant on [t_k, t_k+1)
(zero-order hold), applies it through the actuation (thrusts through the allocation, clipped to the
thrust limits with the applied torque reported back to the controller, or body torques), records
the sample, and advances the plant to t_k+1 with the integrator; the disturbance inputs are
continuous-time signals the integrator evaluates at every stage. The parts, each testable alone:
:mod:`trirotor.fmi.plant` (the FMU and its calls), :mod:`trirotor.sim.schedule` (inputs on the grid),
:mod:`trirotor.sim.integrators`, :mod:`trirotor.sim.controllers`, and the recorder (the rows packed
as doubles into one bytearray).
"""

from __future__ import annotations

import collections
import contextlib
import gc
import math
import struct
import time as _time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from trirotor_control import ThrustAllocator, thrusts_to_torques
from trirotor.sim.controllers import ControllerFailed, LoopController, make_controller
from trirotor.sim.integrators import Adaptive, FmuStep, Rk4
from trirotor.fmi.plant import (
    EXTERNAL_TORQUES, THRUSTS, TORQUES, FmuError, NonFiniteState, PlantFMU, open_plant, resolve_fmu,
)
from trirotor.spec.plugins import PluginError
from trirotor.sim.schedule import InputError, InputSchedule, SampledInputs, build_schedule
from trirotor.spec.scenario import DISTURBANCE_INPUTS, NoControlSpec, Scenario, SmcTdeSpec
from trirotor.sim.sensors import MEASURED_COLUMNS, make_sensors

COLUMNS = (
    "time", "phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot",
    "phi_ref", "theta_ref", "psi_ref",
    "tau_phi", "tau_theta", "tau_psi", "f1", "f2", "f3",
    "h_phi", "h_theta", "h_psi", "tau_d_phi", "tau_d_theta", "tau_d_psi",
    "h_hat_phi", "h_hat_theta", "h_hat_psi", "S_phi", "S_theta", "S_psi",
    "phi_dot_ref", "theta_dot_ref", "psi_dot_ref",
)

def _axes(fmt: str, unit: str, what: str) -> dict[str, tuple[str, str]]:
    return {fmt.format(a): (unit, what.format(a)) for a in ("phi", "theta", "psi")}


#: Unit and description of every column of COLUMNS (timeseries.json documents them for users).
COLUMN_INFO: dict[str, tuple[str, str]] = {
    "time": ("s", "sample time t_k = k Ts"),
    **_axes("{}", "rad", "Euler angle {} measured at t_k"),
    **_axes("{}_dot", "rad/s", "Euler-angle rate of {} at t_k"),
    **_axes("{}_ref", "rad", "reference angle of {}"),
    **_axes("tau_{}", "N m", "body torque on {} applied on [t_k, t_k+1) (after allocation and limits)"),
    "f1": ("N", "thrust of rotor 1 applied on [t_k, t_k+1) (empty in torque actuation)"),
    "f2": ("N", "thrust of rotor 2 applied on [t_k, t_k+1) (empty in torque actuation)"),
    "f3": ("N", "thrust of the tail rotor applied on [t_k, t_k+1) (empty in torque actuation)"),
    **_axes("h_{}", "rad/s^2", "lumped disturbance h injected on {} (eq. (8)) at t_k"),
    **_axes("tau_d_{}", "N m", "external disturbance torque on {} at t_k"),
    **_axes("h_hat_{}", "rad/s^2", "the controller's estimate of h on {} (empty: the controller has none)"),
    **_axes("S_{}", "rad/s", "sliding variable S on {}, eq. (9) (empty: the controller has none)"),
    **_axes("{}_dot_ref", "rad/s", "reference rate of {}"),
}
#: What the plant's actuators apply, recorded when [plant] sets a limit or a lag.
APPLIED_COLUMNS = ("f1_applied", "f2_applied", "f3_applied", "alpha_applied")
#: Columns recorded only in some runs (after COLUMNS and the controller's telemetry).
OPTIONAL_COLUMN_INFO: dict[str, tuple[str, str]] = {
    **{f"f{i}_applied": ("N", f"thrust rotor {i} applies at t_k (the plant's limits and motor lag)") for i in (1, 2, 3)},
    "alpha_applied": ("rad", "tail tilt the servo applies at t_k (its range, rate limit and lag)"),
    "alpha": ("rad", "tail tilt commanded by the tail-servo allocation on [t_k, t_k+1)"),
    **{f"{n}_meas": (u, f"{n} as the sensors measured it (noise, bias, quantization, delay)")
       for n, u in (("phi", "rad"), ("theta", "rad"), ("psi", "rad"), ("phi_dot", "rad/s"),
                    ("theta_dot", "rad/s"), ("psi_dot", "rad/s"))},
}
assert tuple(COLUMN_INFO) == tuple(sorted(COLUMN_INFO, key=COLUMNS.index))

Status = str  # "ok" | "fmu-error" | "diverged" | "controller-error" | "input-error"
_NAN3 = (math.nan, math.nan, math.nan)


@dataclass
class Trajectory:
    """What one run produced: ``data`` has one row per sample t_k, with the columns ``columns``
    (:data:`COLUMNS`, then any extra telemetry the controller declares)."""

    scenario: Scenario
    status: Status
    message: str
    t_end: float
    data: np.ndarray
    fmu_sha256: str
    wall_time: float
    columns: tuple[str, ...] = COLUMNS
    engine: str = "python"  # the loop that produced it: "python" or "native"

    def column(self, name: str) -> np.ndarray:
        """One column of ``data`` by name."""
        return self.data[:, self.columns.index(name)]


class Diverged(RuntimeError):
    """The state left the scenario's bounds."""


Actuate = Callable[[float, tuple[float, float, float]], tuple[tuple[float, ...], tuple[float, ...]]]


def make_actuation(sc: Scenario, ctrl: LoopController, plant: PlantFMU) -> Actuate:
    """``actuate(t, u) -> (tau_applied, f)``: sets the command ``u`` on the FMU's inputs."""
    if sc.actuation.mode == "torque":
        set_tau = plant.real_setter(EXTERNAL_TORQUES)

        def apply_torque(t: float, u):
            set_tau(t, u)
            return u, _NAN3

        return apply_torque
    if sc.actuation.allocation == "tail_servo":
        return _tail_servo(sc, ctrl, plant)
    set_f, get_tau = plant.real_setter(THRUSTS), plant.real_getter(TORQUES)
    lo = -math.inf if sc.actuation.f_min is None else sc.actuation.f_min
    hi = math.inf if sc.actuation.f_max is None else sc.actuation.f_max
    clip = math.isfinite(lo) or math.isfinite(hi)
    nom = getattr(sc.controller, "nominal", None)  # limits need a controller with a geometry (checked at load)
    geometry = (nom.l1, nom.l2, nom.l3, nom.alpha) if nom is not None else ()
    allocate = ctrl.allocate if ctrl.output == "torque" else None
    report = _reporter(ctrl)

    def apply_thrust(t: float, u):
        f = allocate(u) if allocate is not None else u
        if clip and not (lo <= f[0] <= hi and lo <= f[1] <= hi and lo <= f[2] <= hi):
            f = (min(max(f[0], lo), hi), min(max(f[1], lo), hi), min(max(f[2], lo), hi))
            report(t, thrusts_to_torques(f, *geometry))
        set_f(t, f)
        return get_tau(), f

    return apply_thrust


def _reporter(ctrl: LoopController) -> Callable[[float, tuple], None]:
    """``report(t, tau)``: the achieved torque to the controller; its failure ends the run."""
    report_applied = ctrl.report_applied

    def report(t: float, tau) -> None:
        try:
            report_applied(tau)
        except ControllerFailed:
            raise
        except Exception as exc:  # noqa: BLE001 - any failure of the controller ends the run
            raise ControllerFailed(f"report_applied: {type(exc).__name__}: {exc} (t = {t:.6g} s)") from None

    return report


def _tail_servo(sc: Scenario, ctrl: LoopController, plant: PlantFMU) -> Actuate:
    """Thrust-aware allocation with the tail tilt as an actuator (ActuationSpec)."""
    a, nom = sc.actuation, sc.controller.nominal
    allocator = ThrustAllocator(l1=nom.l1, l2=nom.l2, l3=nom.l3, mass=a.mass, f_min=a.f_min, f_max=a.f_max,
                                alpha_min=a.alpha_min, alpha_max=a.alpha_max)
    T = allocator.hover_thrust if a.thrust is None else a.thrust
    set_inputs, get_tau = plant.real_setter(THRUSTS + ("alpha",)), plant.real_getter(TORQUES)
    report = _reporter(ctrl)
    alphas: list[float] = []

    def apply_servo(t: float, u):
        out = allocator.allocate(u, T)
        if out.limited:
            report(t, out.tau)
        set_inputs(t, (*out.f, out.alpha))
        alphas.append(out.alpha)
        return get_tau(), out.f

    apply_servo.recorded = {"alpha": alphas}  # type: ignore[attr-defined]  # extra columns of the run
    return apply_servo


def delayed_actuation(sc: Scenario, ctrl: LoopController, actuate: Actuate,
                      restart: Callable[[tuple[float, ...]], None] | None = None) -> Actuate:
    """``actuate`` with ``[actuation] delay_samples`` d: the command of t_k acts from t_(k+d), u_0
    before that and from the plant's initialization on, as the SSP engines pass u_0 there
    (``restart(f)`` initializes the plant again with the thrusts f, for a plant whose motor states
    start at the command). With ``delay_compensation`` the controller is told, at each sample, the
    command that acts (a limit's report, made after, wins)."""
    d = sc.actuation.delay_samples
    if not d:
        return actuate
    pending: collections.deque = collections.deque()
    report = _reporter(ctrl) if sc.actuation.delay_compensation else None
    nom = getattr(sc.controller, "nominal", None)
    thrust_out = ctrl.output == "thrust" and nom is not None

    def delayed(t: float, u):
        nonlocal restart
        pending.append(u)
        acting = pending[0] if len(pending) <= d else pending.popleft()
        if report is not None:
            report(t, thrusts_to_torques(acting, nom.l1, nom.l2, nom.l3, nom.alpha) if thrust_out else acting)
        tau, f = actuate(t, acting)
        if restart is not None:  # k = 0: nothing integrated yet
            restart(f)
            restart = None
        return tau, f

    if hasattr(actuate, "recorded"):
        delayed.recorded = actuate.recorded  # type: ignore[attr-defined]
    return delayed


def _restart(sc: Scenario, plant: PlantFMU, constant: dict[str, float]):
    """With a delay and a motor lag: ``restart(f)`` initializes the plant again with the first
    thrusts f, so that its motor states start at u_0 as in an engine that passes u_0 at
    initialization (the states start at the command then: docs/fmu.md); else None."""
    if not (sc.actuation.delay_samples and sc.plant.tau_motor and sc.actuation.mode == "thrust"):
        return None

    def restart(f: tuple[float, ...]) -> None:
        configure_plant(plant, sc, {**constant, **dict(zip(THRUSTS, f))})

    return restart


class _FromPlantAtStart:
    """An integrator whose first step starts from the plant's states (after a restart at k = 0)."""

    def __init__(self, inner, plant: PlantFMU) -> None:
        inner_advance, states = inner.advance, plant.states
        self.nx = nx = getattr(inner, "nx", None)  # the states the inner integrator advances

        def advance(k: int, t: float, x: list[float]) -> list[float]:
            return inner_advance(k, t, states()[:nx] if k == 0 else x)

        self.advance = advance


def _from_plant_at_start(inner, plant: PlantFMU, restart):
    return inner if restart is None else _FromPlantAtStart(inner, plant)


class _HeldInputs:
    """An integrator whose disturbance inputs the loop sets at each sample t_k and the plant holds
    over [t_k, t_k+1) (``[solver] hold_inputs``)."""

    def __init__(self, names: tuple[str, ...], values: list[tuple[float, ...]], plant: PlantFMU, inner) -> None:
        set_values, inner_advance = plant.real_setter(names), inner.advance
        self.nx = getattr(inner, "nx", None)  # the states the inner integrator advances

        def advance(k: int, t: float, x: list[float]) -> list[float]:
            set_values(t, values[k])
            return inner_advance(k, t, x)

        self.advance = advance


def held_inputs(schedule: InputSchedule, plant: PlantFMU, inner):
    """``inner`` with the schedule's varying disturbances held at their sample values."""
    idx = [DISTURBANCE_INPUTS.index(n) for n in schedule.varying]
    values = [tuple(row[i] for i in idx) for row in schedule.at_samples]
    return _HeldInputs(schedule.varying, values, plant, inner)


def configure_plant(plant: PlantFMU, sc: Scenario, constant_inputs: dict[str, float]) -> None:
    """Start the plant for a run: the scenario's parameters (Table I overrides, pitch limit, the
    real actuators' limits and lags), its initial state, the tail tilt and the constant inputs."""
    plant.configure(*plant_start_values(plant, sc, constant_inputs), start_time=0.0)


def plant_start_values(plant: PlantFMU, sc: Scenario,
                       constant_inputs: dict[str, float]) -> tuple[dict[str, float], tuple[float, ...], dict[str, float]]:
    """What :func:`configure_plant` sets before the plant's initialization: (parameters by name,
    the initial state, inputs by name), in that order (the native engine's batches set the same)."""
    p = sc.plant
    params = {"Ix": p.Ix, "Iy": p.Iy, "Iz": p.Iz, "l1": p.l1, "l2": p.l2, "l3": p.l3}
    if p.pitch_limit is not None:
        params["pitch_limit"] = p.pitch_limit
    for name in p.ACTUATOR_FIELDS:
        if getattr(p, name) is not None:
            if name not in plant.vr:
                raise FmuError(f"{plant.fmu_path}: plant.{name} is set but the FMU has no parameter {name}")
            params[name] = getattr(p, name)
    inputs = {"alpha": p.alpha, **constant_inputs}
    for name in THRUSTS + EXTERNAL_TORQUES:
        inputs.setdefault(name, 0.0)
    return params, sc.initial.as_tuple(), inputs


#: Columns of COLUMNS that come from the input schedule, not from the loop's rows (see _table).
SCHEDULE_COLUMNS = 12


def _table(rows: bytes | bytearray, sampled: SampledInputs | None, width: int) -> np.ndarray:
    """The run's array in the order of COLUMNS (then the extra columns): a row of the loop holds
    (t, the state, tau, f, the telemetry, then the extras), packed as ``width - SCHEDULE_COLUMNS``
    native doubles; the references, their rates and the disturbances at t_k were known before the
    run and come from the schedule's arrays, the very doubles the loop handed the controller and
    the FMU."""
    if not rows:
        return np.empty((0, width))
    r = np.frombuffer(rows, dtype=float).reshape(-1, width - SCHEDULE_COLUMNS)
    n = len(r)
    return np.concatenate((r[:, :7], sampled.x1d[:n], r[:, 7:13], sampled.at_samples[:n], r[:, 13:19],
                           sampled.x2d[:n], r[:, 19:]), axis=1)


@contextlib.contextmanager
def _no_gc_pauses(ours: bool) -> Iterator[None]:
    """The cyclic garbage collector off during a run's loop when every piece of it is ours
    (``ours``: the smc_tde or none controller), back as it was after: the loop makes thousands of
    tuples a run (stage states, inputs), which trigger collections that find nothing (our code makes no
    cycles), about 6 % of the loop; reference counting still frees everything. A plugin or an FMU
    controller may make cycles every step: with it the collector stays on."""
    if not ours:
        yield
        return
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


class Simulator:
    """Runs scenarios on one FMU instance; reuse it for many runs (the instance is reset between)."""

    def __init__(self, fmu_path: Path | str | None = None):
        self.plant = open_plant(resolve_fmu(fmu_path))  # for scenarios with the default plant.fmu
        self._plants: dict[tuple[str, str], PlantFMU] = {("fmi2", "me"): self.plant}

    def plant_for(self, sc: Scenario) -> PlantFMU:
        """The FMU instance a scenario asks for (``plant.fmu``, Model Exchange or, with
        ``solver.method = "fmu"``, Co-Simulation), opened once and reused."""
        key = (sc.plant.fmu if sc.plant.fmu in ("fmi2", "fmi3") else str(sc.base_dir / sc.plant.fmu),
               "cs" if sc.solver.method == "fmu" else "me")
        if key not in self._plants:
            if key[0] == "fmi2":
                path = self.plant.fmu_path
            elif key[0] == "fmi3":
                path = resolve_fmu(None, variant="fmi3")
            else:
                path = resolve_fmu(key[0])
            self._plants[key] = open_plant(path, interface=key[1])
        return self._plants[key]

    def close(self) -> None:
        for plant in self._plants.values():
            plant.close()
        self._plants.clear()

    def __enter__(self) -> "Simulator":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def run(self, scenario: Scenario, progress: Callable[[float], None] | None = None) -> Trajectory:
        """Co-simulate one scenario. Errors of the FMU or the controller and divergence end the run
        with a status, never an exception. ``progress`` gets the fraction done, ~50 times a run."""
        wall0 = _time.perf_counter()
        rows = bytearray()  # the loop's rows, packed (a list of tuples cost its conversion and a collection)
        recorded: dict[str, list[float]] = {}
        inputs: dict[str, SampledInputs] = {}
        columns = COLUMNS
        status, message = "ok", ""
        plant = self.plant_for(scenario)
        ctrl = None
        try:
            ctrl = make_controller(scenario)
            columns = (COLUMNS + ctrl.extra_columns + (() if scenario.sensors.ideal else MEASURED_COLUMNS)
                       + (() if scenario.plant.ideal_actuators else APPLIED_COLUMNS))
            with _no_gc_pauses(isinstance(scenario.controller, (SmcTdeSpec, NoControlSpec))):
                self._loop(scenario, plant, ctrl, rows, recorded, progress, inputs)
        except FmuError as exc:
            status, message = "fmu-error", str(exc)
        except (Diverged, NonFiniteState) as exc:
            status, message = "diverged", str(exc)
        except InputError as exc:
            status, message = "input-error", str(exc)
        except (ControllerFailed, PluginError) as exc:
            status, message = "controller-error", str(exc)
        finally:
            close = getattr(ctrl.impl, "close", None) if ctrl is not None else None
            if close is not None:  # a controller that holds an FMU instance
                close()
        data = _table(rows, inputs.get("sampled"), len(columns))
        if recorded:  # columns the actuation records (the commanded tail tilt)
            columns += tuple(recorded)
            data = np.column_stack([data] + [np.array(v[: len(data)]) for v in recorded.values()])
        t_end = float(data[-1, 0]) if len(data) else 0.0
        return Trajectory(scenario, status, message, t_end, data, plant.sha256,
                          _time.perf_counter() - wall0, columns)

    @staticmethod
    def _setup(sc: Scenario, plant: PlantFMU, ctrl: LoopController):
        """Schedule, plant configuration, integrator and actuation of one run."""
        m = sc.solver.substeps if sc.solver.method == "rk4" else 1
        schedule = full = build_schedule(sc, m)
        if sc.solver.hold_inputs:  # the integrator sees no varying input; the loop holds them (held_inputs)
            schedule = replace(schedule, varying=(), stage_values=[])
        configure_plant(plant, sc, schedule.constant)
        restart = _restart(sc, plant, schedule.constant)
        actuate = delayed_actuation(sc, ctrl, make_actuation(sc, ctrl, plant), restart)
        if sc.solver.method == "fmu":
            step = plant.cs_step_function(schedule.varying)
            integrator = _from_plant_at_start(FmuStep(step, plant.states, sc.Ts, schedule), plant, restart)
            return full, held_inputs(full, plant, integrator) if schedule is not full else integrator, actuate
        # Our FMU declares completedIntegratorStepNotNeeded; another FMU may need the call.
        completed = plant.completed_step_function() if plant.needs_completed_integrator_step else None
        if sc.solver.method == "scipy":
            derivs = plant.derivative_function(schedule.varying)
            integrator = Adaptive(derivs, sc.Ts, schedule, sc.solver.rtol, sc.solver.atol, completed)
        else:
            # Inert actuator states (tau_motor = tau_servo = 0) stay out of RK4: their derivatives
            # are 0, so RK4 would return them unchanged; leaving them out is the same numbers.
            nx = plant.active_states() if completed is None else plant.nx
            derivs = plant.derivative_function(schedule.varying, nx)
            integrator = Rk4(derivs, sc.Ts, m, schedule, completed, nx=nx)
        integrator = _from_plant_at_start(integrator, plant, restart)
        return full, held_inputs(full, plant, integrator) if schedule is not full else integrator, actuate

    def _loop(self, sc: Scenario, plant: PlantFMU, ctrl: LoopController, rows: bytearray, recorded: dict[str, list[float]],
              progress: Callable[[float], None] | None, inputs: dict[str, SampledInputs]) -> None:
        """The sample loop (the algorithm of the module docstring); the hot path of every run.
        ``recorded`` gets the columns the actuation records besides the rows (filled as it runs);
        ``inputs["sampled"]`` the schedule's arrays, whose references and disturbances
        :func:`_table` puts beside the rows (a row holds what only the run knows)."""
        sched: InputSchedule
        sched, integrator, actuate = self._setup(sc, plant, ctrl)
        inputs["sampled"] = sched.sampled
        recorded.update(getattr(actuate, "recorded", {}))
        x1d_k, x2d_k, x2dd_k = sched.x1d, sched.x2d, sched.x2d_dot
        step, telemetry, extra, advance = ctrl.step, ctrl.telemetry, ctrl.extra, integrator.advance
        measure = make_sensors(sc)
        applied = None if sc.plant.ideal_actuators else plant.real_getter(APPLIED_COLUMNS)
        max_angle, max_rate = sc.bounds.max_abs_angle, sc.bounds.max_abs_rate
        N, Ts, extend = sc.n_samples, sc.Ts, rows.extend
        width = 19 + 3 * len(ctrl.extra_names) + (0 if measure is None else 6) + (0 if applied is None else 4)
        pack = struct.Struct(f"{width}d").pack  # a row as doubles: no tuple kept, nothing for the collector
        plain = extra is None and measure is None and applied is None
        every = max(1, (N + 1) // 50)
        x = plant.states()[: getattr(integrator, "nx", None)]  # the states the integrator advances
        for k in range(N + 1):
            t = k * Ts
            # -b <= v <= b is abs(v) <= b for every double (NaN and infinities included), without the calls
            if not (-max_angle <= x[0] <= max_angle and -max_angle <= x[1] <= max_angle
                    and -max_angle <= x[2] <= max_angle and -max_rate <= x[3] <= max_rate
                    and -max_rate <= x[4] <= max_rate and -max_rate <= x[5] <= max_rate):
                raise Diverged(f"state left the bounds at t={t:.6g} s: " + ", ".join(f"{v:.4g}" for v in x[:6]))
            x1d = x1d_k[k]
            try:
                if measure is None:  # ideal sensors: the controller sees the state itself
                    u = step(t, (x[0], x[1], x[2]), (x[3], x[4], x[5]), x1d, x2d_k[k], x2dd_k[k])
                else:
                    y1, y2 = measure(k, x)
                    u = step(t, y1, y2, x1d, x2d_k[k], x2dd_k[k])
            except ControllerFailed:  # a checked controller (sim.controllers) says what failed
                raise
            except Exception as exc:  # noqa: BLE001 - any failure of the controller ends the run
                raise ControllerFailed(f"{type(exc).__name__}: {exc} (t = {t:.6g} s)") from None
            chk = u[0] + u[1] + u[2]
            if chk - chk != 0.0:  # NaN or inf: caught here, where it enters the loop
                raise ControllerFailed(f"step returned a non-finite command {tuple(u)!r} (t = {t:.6g} s)")
            tau, f = actuate(t, u)
            if plain:  # see _table
                extend(pack(t, x[0], x[1], x[2], x[3], x[4], x[5], *tau, *f, *telemetry()))
            else:
                row = (t, x[0], x[1], x[2], x[3], x[4], x[5], *tau, *f, *telemetry())
                if extra is not None:
                    row += extra()
                if measure is not None:
                    row += y1 + y2
                extend(pack(*row) if applied is None else pack(*row, *applied()))
            if progress is not None and k % every == 0:
                progress(k / N if N else 1.0)
            if k == N:
                break
            x = advance(k, t, x)
        if progress is not None:
            progress(1.0)

"""The native engine: a scenario's whole sample loop compiled in C, with the Python master's numbers.

The loop (harness/trirotor/sim/native/loop.c, with the C SMC+TDE law of controller/trirotor_control/c/smc_tde.c) does what
:meth:`trirotor.sim.master.Simulator._loop` does, operation for operation: bounds check, controller step,
allocation and thrust limits with the achieved torque reported to the controller, the actuator
inputs set on the FMU (and the applied torques read back in thrust mode), the row of
:data:`trirotor.sim.master.COLUMNS`, and RK4 through the loaded FMU's own fmi2 functions, called through
the addresses :meth:`trirotor.fmi.plant.PlantFMU.native_handles` gives, in the same call sequence. Every
recorded column equals the Python master's bit for bit (tests/test_native.py).

Python does the rest once per run: the input schedule on the sample and stage grids
(:func:`trirotor.sim.schedule.sample_inputs`, the arrays the Python master's lists come from), the FMU's configuration (as
``Simulator._setup``), the buffers, and after a failure the message, with the same status and text
as the Python master: the FMU's log lines are collected by the Python logger callback, so the C loop
returns at the failing call and the message is made here.

What it runs: the smc_tde controller (``implementation`` python or c: the same law) and ``none``,
RK4 with any substeps, torque actuation, thrusts through the fixed-tilt allocation with thrust
limits or through the tail-servo allocator (controller/trirotor_control/c/thrust_allocation.c), the sensor model of
:mod:`trirotor.sim.sensors` (noise drawn here with numpy as there, the rest per sample in C) and the
plant's actuator limits and lags (their applied values read from the FMU and recorded). Anything
else (:func:`unsupported` says what) stays with the Python master.

    >>> engine = NativeEngine(plant)                  # builds the C library once (build cache)
    >>> data, status, message = engine.run(scenario)  # data: float64, one row per sample t_k

One NativeEngine per PlantFMU; ``run`` is not reentrant (one run at a time per engine). The C call
releases the GIL (ctypes), so engines on separate FMU instances run in parallel threads.
"""

from __future__ import annotations

import ctypes
import math
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from trirotor_control import SmcTdeParams, ThrustAllocator
from trirotor_control.cbuild import build_shared_library
from trirotor_control.thrust_allocation import STANDARD_GRAVITY
from trirotor_control.c_binding import AllocParams, allocation_sources, c_params, c_sources
from trirotor.sim.controllers import ControllerFailed, make_controller
from trirotor.sim.master import APPLIED_COLUMNS, COLUMNS, configure_plant, make_actuation, plant_start_values
from trirotor.fmi.plant import EXTERNAL_TORQUES, NX, STATES, THRUSTS, TORQUES, FmuError, PlantFMU
from trirotor.sim.schedule import InputError, sample_inputs
from trirotor.spec.scenario import NoControlSpec, Scenario, SmcTdeSpec, smc_tde_params
from trirotor.sim.sensors import MEASURED_COLUMNS, sensor_noise

__all__ = ["NativeEngine", "NativeUnsupported", "native_columns", "native_sources", "unsupported"]

NATIVE_DIR = Path(__file__).resolve().parent / "native"
_DEFAULT_MAX_DELAY = 16  # SMC_TDE_MAX_DELAY of smc_tde.h
MAX_NX = 16  # TRN_MAX_NX of loop.h: the most continuous states a plant may have
_TIME_TOLERANCE = 1e-3  # SmcTdeController's default, which controllers.make_controller uses

# enum trn_result, enum trn_call, enum trn_actuation and enum trn_sensor_error of loop.h
_OK, _DIVERGED, _NONFINITE_STATE, _FMU_ERROR, _CONTROLLER_ERROR = 0, 1, 2, 3, 4
_RESTART_ERROR = 9  # TRN_RESTART_ERROR of trn_run_batch
_SENSOR_ERROR = 8
_CALL_SET_TIME, _CALL_SET_DISTURBANCE, _CALL_SET_STATES, _CALL_GET_DERIVATIVES = 1, 2, 3, 4
_CALL_SET_ACTUATORS, _CALL_GET_TORQUES, _CALL_GET_APPLIED = 5, 6, 7
_THRUST, _TORQUE, _TAIL_SERVO = 0, 1, 2
# What trirotor.sim.sensors raises where the C sensor model stops (round() of inf or NaN, math.sin(inf)).
_SENSOR_EXCEPTIONS = {1: "OverflowError: cannot convert float infinity to integer",
                      2: "ValueError: cannot convert float NaN to integer", 3: "ValueError: math domain error"}
# smc_tde statuses whose exception a fresh controller raises with the same text (the inputs
# alone decide them: non-finite inputs, the Euler singularity); the others depend on its history.
_STATELESS_STATUSES = frozenset({-40, -41, -42, -43, -44, -45, -48})


class NativeUnsupported(ValueError):
    """The native engine cannot run this scenario; ``str()`` says why (see :func:`unsupported`)."""


def native_sources() -> tuple[Path, ...]:
    """The C files of the native loop: loop.h, loop.c, smc_tde.h, smc_tde.c, thrust_allocation.h,
    thrust_allocation.c."""
    return (NATIVE_DIR / "loop.h", NATIVE_DIR / "loop.c", *c_sources(), *allocation_sources())


def _tail_servo(sc: Scenario) -> bool:
    return sc.actuation.mode == "thrust" and getattr(sc.actuation, "allocation", "fixed_tilt") == "tail_servo"


def native_columns(sc: Scenario) -> tuple[str, ...]:
    """The columns of the rows :meth:`NativeEngine.run` returns for ``sc``, those of the Python
    master's Trajectory: COLUMNS, the measured state (non-ideal sensors), the actuators' applied
    values (plant actuator limits or lags) and the commanded tail tilt (tail-servo allocation)."""
    return (COLUMNS + (() if sc.sensors.ideal else MEASURED_COLUMNS)
            + (() if sc.plant.ideal_actuators else APPLIED_COLUMNS) + (("alpha",) if _tail_servo(sc) else ()))


def plant_nx(plant: PlantFMU) -> int:
    """The plant's number of continuous states (its model description's <Derivatives>); the
    attitude states phi..psi_dot are the first NX of them."""
    return getattr(plant, "nx", None) or len(plant.model_description.derivatives)


def unsupported(sc: Scenario, plant: PlantFMU | None = None) -> str | None:
    """Why the native engine cannot run ``sc`` (on ``plant``, when given), or None when it can."""
    ctrl = sc.controller
    if not isinstance(ctrl, (SmcTdeSpec, NoControlSpec)):
        return (f"controller.type = {getattr(ctrl, 'type', '?')!r}: the native engine runs the "
                "smc_tde and none controllers only (a Python plugin controller needs engine = 'python')")
    if sc.solver.method != "rk4":
        return (f"solver.method = {sc.solver.method!r}: the native engine integrates with rk4 only "
                "(scipy's solver needs engine = 'python')")
    if sc.actuation.delay_samples:
        return "actuation.delay_samples: the native engine applies each command at once (use engine = 'python')"
    if sc.solver.hold_inputs:
        return ("solver.hold_inputs: the native engine evaluates disturbances at every stage "
                "(use engine = 'python')")
    if getattr(sc.plant, "fmu", "fmi2") == "fmi3":
        return "plant.fmu = 'fmi3': the native engine drives FMI 2.0 Model Exchange plants only (use engine = 'python')"
    if plant is not None and (getattr(plant, "fmi3", False) or getattr(plant, "interface", "me") != "me"):
        return (f"the FMU {plant.fmu_path.name} is not loaded as FMI 2.0 Model Exchange, the only interface "
                "the native engine drives (use engine = 'python')")
    if plant is not None and plant.needs_completed_integrator_step:
        return (f"the FMU {plant.fmu_path.name} needs fmi2CompletedIntegratorStep, which the native "
                "engine does not call (use engine = 'python')")
    if plant is not None and not NX <= plant_nx(plant) <= MAX_NX:
        return (f"the FMU {plant.fmu_path.name} has {plant_nx(plant)} continuous states; the native engine "
                f"integrates {NX} to {MAX_NX} (use engine = 'python')")
    return None


# -- the C structs of loop.h -------------------------------------------------------------------------

_D, _P = ctypes.c_double, ctypes.c_void_p


class _Plant(ctypes.Structure):
    _fields_ = [("component", _P), ("set_real", _P), ("get_real", _P), ("set_time", _P),
                ("set_states", _P), ("get_derivatives", _P)]


class _Sensors(ctypes.Structure):
    """struct trn_sensors of loop.h."""

    _fields_ = [("angle_noise", _P), ("rate_noise", _P), ("angle_bias", _D * 3), ("rate_bias", _D * 3),
                ("angle_step", _D * 3), ("rate_step", _D * 3), ("delay", ctypes.c_longlong),
                ("gyro", ctypes.c_int), ("reserved", ctypes.c_int)]


class _Run(ctypes.Structure):
    """struct trn_run of loop.h (checked against trn_sizeof_run at load)."""

    _fields_ = [
        ("plant", _Plant), ("controller", _P),
        ("x1d", _P), ("x2d", _P), ("x2d_dot", _P), ("at_samples", _P), ("stage_values", _P), ("rows", _P),
        ("Ts", _D), ("max_abs_angle", _D), ("max_abs_rate", _D), ("f_min", _D), ("f_max", _D),
        ("geometry", _D * 4), ("n_samples", ctypes.c_longlong),
        ("substeps", ctypes.c_int), ("n_varying", ctypes.c_int), ("actuation", ctypes.c_int),
        ("controller_kind", ctypes.c_int), ("nx", ctypes.c_int), ("reserved0", ctypes.c_int),
        ("vr_actuators", ctypes.c_uint * 4), ("vr_torques", ctypes.c_uint * 3), ("vr_varying", ctypes.c_uint * 6),
        ("vr_applied", ctypes.c_uint * 4), ("row_width", ctypes.c_int), ("use_sensors", ctypes.c_int),
        ("record_applied", ctypes.c_int), ("reserved1", ctypes.c_int), ("sensors", _Sensors),
        ("servo", _P), ("servo_thrust", _D),
        ("x", _D * MAX_NX), ("k", ctypes.c_longlong), ("fresh", ctypes.c_int), ("reserved", ctypes.c_int),
        ("y", _D * 6),
        ("error_call", ctypes.c_int), ("fmi_status", ctypes.c_int), ("controller_status", ctypes.c_int),
        ("reserved2", ctypes.c_int), ("error_t", _D),
    ]


class _Restart(ctypes.Structure):
    """struct trn_restart of loop.h: the fmi2 functions that restart the instance between runs."""

    _fields_ = [(name, _P) for name in ("reset", "setup_experiment", "enter_initialization_mode",
                                        "exit_initialization_mode", "new_discrete_states",
                                        "enter_continuous_time_mode", "get_continuous_states")]


_RESTART_FUNCTIONS = ("fmi2Reset", "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode",
                      "fmi2NewDiscreteStates", "fmi2EnterContinuousTimeMode", "fmi2GetContinuousStates")


class _BatchRun(ctypes.Structure):
    """struct trn_batch_run of loop.h."""

    _fields_ = [("run", _P), ("start_vr", _P), ("start_values", _P), ("n_start", ctypes.c_longlong),
                ("controller_params", _P), ("time_tolerance", _D), ("start_time", _D), ("restart", ctypes.c_int),
                ("result", ctypes.c_int), ("restart_status", ctypes.c_int), ("reserved", ctypes.c_int)]


def _max_delay(n: int) -> int:
    """SMC_TDE_MAX_DELAY to compile with for a TDE delay of n samples (as CSmcTdeController)."""
    return _DEFAULT_MAX_DELAY if n <= _DEFAULT_MAX_DELAY else -(-n // 16) * 16


def load_native_library(build_dir: Path | str | None = None, max_delay: int = _DEFAULT_MAX_DELAY) -> ctypes.CDLL:
    """Build (once, content-addressed in the build folder) and load the native loop library."""
    loop_h, loop_c, smc_h, smc_c, alloc_h, alloc_c = native_sources()
    defines = () if max_delay == _DEFAULT_MAX_DELAY else (f"SMC_TDE_MAX_DELAY={max_delay}",)
    path = build_shared_library("trirotor_native", [loop_c, smc_c, alloc_c], depends=[loop_h, smc_h, alloc_h],
                                build_dir=build_dir, defines=defines)
    lib = ctypes.CDLL(str(path))
    lib.trn_run_samples.argtypes = (_P, ctypes.c_longlong)
    lib.trn_run_samples.restype = ctypes.c_int
    lib.trn_run_batch.argtypes = (_P, ctypes.c_longlong, _P)
    lib.trn_run_batch.restype = ctypes.c_longlong
    lib.trn_sizeof_run.restype = ctypes.c_ulong
    lib.trn_max_nx.restype = ctypes.c_int
    lib.smc_tde_sizeof.restype = ctypes.c_ulong
    lib.smc_tde_init.argtypes = (_P, _P, _D)
    lib.smc_tde_init.restype = ctypes.c_int
    lib.smc_tde_status_string.restype = ctypes.c_char_p
    lib.thrust_alloc_init.argtypes = (_P, _P)
    lib.thrust_alloc_init.restype = ctypes.c_int
    if lib.trn_sizeof_run() != ctypes.sizeof(_Run) or lib.trn_max_delay() != max_delay or lib.trn_max_nx() != MAX_NX:
        raise RuntimeError(f"{path}: struct trn_run has {lib.trn_sizeof_run()} bytes, SMC_TDE_MAX_DELAY "
                           f"{lib.trn_max_delay()} and TRN_MAX_NX {lib.trn_max_nx()}; the binding expects "
                           f"{ctypes.sizeof(_Run)}, {max_delay} and {MAX_NX}")
    return lib


# -- per-run preparation -------------------------------------------------------------------------

_NO_VARYING = np.zeros((1, 1))  # a valid address for a run whose disturbances are all constant
_ALLOC_BYTES = 16 * 8  # struct thrust_alloc (10 doubles, 2 ints) with room to spare, as c_binding


def _address(a: np.ndarray) -> int:
    return a.ctypes.data


class NativeEngine:
    """Runs scenarios in the compiled loop on ``plant`` (a configured-per-run PlantFMU instance).

    ``build_dir``: where the C library is built and cached (default: the FMUs' build folder).
    """

    def __init__(self, plant: PlantFMU, build_dir: Path | str | None = None) -> None:
        if getattr(plant, "fmi3", False) or getattr(plant, "interface", "me") != "me":
            raise NativeUnsupported(f"{plant.fmu_path.name}: the native engine drives FMI 2.0 Model Exchange "
                                    "instances only")
        nx = plant_nx(plant)
        if not NX <= nx <= MAX_NX:
            raise NativeUnsupported(f"{plant.fmu_path.name}: {nx} continuous states; the native engine integrates "
                                    f"{NX} to {MAX_NX}")
        self.plant = plant
        self.nx = nx
        self._build_dir = build_dir
        self._libs: dict[int, tuple[ctypes.CDLL, ctypes.Array]] = {}
        self._lib(_DEFAULT_MAX_DELAY)  # build and check once, up front
        h = plant.native_handles()
        self._run = _Run()
        r = self._run
        r.nx = nx
        r.plant = _Plant(h["component"], h["fmi2SetReal"], h["fmi2GetReal"], h["fmi2SetTime"],
                         h["fmi2SetContinuousStates"], h["fmi2GetDerivatives"])
        vr = plant.value_reference
        r.vr_torques[:] = [vr(n) for n in TORQUES]
        self._vr_thrusts = [vr(n) for n in THRUSTS]
        self._vr_external = [vr(n) for n in EXTERNAL_TORQUES]
        self._vr = vr
        # struct thrust_alloc (8-byte aligned) and the sensor noise, by their parameters: a sweep's runs
        # share them (a few kept; a batch holds its own until its call returns)
        self._allocs: dict[tuple, ctypes.Array] = {}
        self._noises: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self._restart = _Restart(*(ctypes.cast(getattr(plant.fmu.dll, n), _P).value for n in _RESTART_FUNCTIONS))
        self._start_vr = {n: vr(n) for n in STATES}
        self._keep: list = []  # what the struct(s) of the current call point into
        self._reused: np.ndarray | None = None  # run_batch(reuse=True)'s block
        #: The columns of the rows the last :meth:`run` returned (:func:`native_columns`, less the
        #: tail tilt when the run failed before its actuation was made, as the Python master's).
        self.columns: tuple[str, ...] = COLUMNS

    def _lib(self, max_delay: int) -> tuple[ctypes.CDLL, ctypes.Array]:
        """The library built with SMC_TDE_MAX_DELAY = max_delay and a controller buffer for it."""
        got = self._libs.get(max_delay)
        if got is None:
            lib = load_native_library(self._build_dir, max_delay)
            mem = (ctypes.c_double * -(-lib.smc_tde_sizeof() // 8))()  # 8-byte aligned
            got = self._libs[max_delay] = (lib, mem)
        return got

    def unsupported(self, sc: Scenario) -> str | None:
        """:func:`unsupported` for this engine's plant."""
        return unsupported(sc, self.plant)

    def run(self, sc: Scenario, progress: Callable[[float], None] | None = None) -> tuple[np.ndarray, str, str]:
        """Co-simulate ``sc``: (rows with the columns :attr:`columns` [SI units]: those of
        :func:`native_columns`, status, message), the status and message as Simulator.run gives
        them; rows before a failure are kept. Raises NativeUnsupported when :func:`unsupported`
        names a reason."""
        why = self.unsupported(sc)
        if why is not None:
            raise NativeUnsupported(why)
        self.columns = columns = native_columns(sc)
        rows = np.empty((sc.n_samples + 1, len(columns)))
        self._keep = []
        try:
            result = self._simulate(sc, rows, progress)
        except (FmuError, InputError) as exc:  # before the loop: the master has made no actuation yet
            if _tail_servo(sc):
                self.columns = columns = columns[:-1]
            return np.empty((0, len(columns))), "fmu-error" if isinstance(exc, FmuError) else "input-error", str(exc)
        n = self._run.k
        data = rows if n == len(rows) else rows[:n].copy()
        if result == _OK:
            return data, "ok", ""
        status, message = self._outcome(sc, result, data)
        return data, status, message

    def run_batch(self, scenarios: Sequence[Scenario], schedules: dict | None = None,
                  reuse: bool = False) -> list[tuple[np.ndarray, str, str, tuple[str, ...]]]:
        """Co-simulate every scenario of ``scenarios`` in one call into the C loop: per run (rows,
        status, message, columns), each exactly what :meth:`run` gives for it alone (rows, status,
        message and :attr:`columns`). The loop over the runs is C's (trn_run_batch): the FMU
        instance is restarted between runs as PlantFMU.configure does (reset, start values,
        initialization) and the controller initialised there; the input schedules are sampled
        once for the batch (runs whose references and disturbances are the same share one; pass
        the same dict ``schedules`` to the calls of one sweep and its batches share them too, a
        few kept: the inputs' files must not change meanwhile); the
        rows of the runs of the same length and columns are one block (``rows[i]`` of a finished
        run is ``block[i]``, a view). A run whose outcome needs the FMU's log or the Python
        controller's words (an FMU or controller error), or whose set-up fails, is run again alone
        with :meth:`run`. ``reuse``: the block is the one the previous call with ``reuse`` wrote
        (when it is large enough), so the rows of that call are overwritten: for a caller that is
        done with them (a sweep worker: no fresh block a batch, 3.3 MB for 4 runs of
        paper_tracking, its pages faulted in and given back). Raises NativeUnsupported when a
        scenario is not supported."""
        out: list = [None] * len(scenarios)
        for sc in scenarios:
            why = self.unsupported(sc)
            if why is not None:
                raise NativeUnsupported(why)
        groups: dict[tuple, list[int]] = {}
        for i, sc in enumerate(scenarios):
            cols = native_columns(sc)
            groups.setdefault((sc.n_samples, cols), []).append(i)
        if schedules is None:
            schedules = {}
        elif len(schedules) > 8:  # a sweep's batches share a few (Ix drawn: one); drawn signals, many
            schedules.clear()
        for (n_samples, cols), idx in groups.items():
            block = self._block((len(idx), n_samples + 1, len(cols)), reuse and len(groups) == 1)
            self._batch(scenarios, idx, block, cols, schedules, out)
        for i, sc in enumerate(scenarios):
            if out[i] is None:  # redo alone: the single run's words (and its set-up's failure)
                data, status, message = self.run(sc)
                out[i] = (data, status, message, self.columns)
        self.columns = out[-1][3] if out else self.columns
        return out

    def _block(self, shape: tuple[int, int, int], reuse: bool) -> np.ndarray:
        """An uninitialised (runs, samples, columns) block: the kept one's first rows when
        ``reuse`` and it is large enough, else a new one (kept when ``reuse``)."""
        kept = self._reused
        if reuse and kept is not None and kept.shape[1:] == shape[1:] and kept.shape[0] >= shape[0]:
            return kept[:shape[0]]
        block = np.empty(shape)
        if reuse:
            self._reused = block
        return block

    def _schedule(self, sc: Scenario, schedules: dict):
        """sample_inputs(sc) shared by the runs of a batch with the same references and inputs."""
        key = (repr(sc.reference), repr(sc.disturbance), sc.n_samples, sc.Ts, sc.duration, str(sc.base_dir),
               sc.solver.substeps)
        got = schedules.get(key)
        if got is None:
            got = schedules[key] = sample_inputs(sc, sc.solver.substeps)
        return got

    def _batch(self, scenarios: Sequence[Scenario], idx: list[int], block: np.ndarray, cols: tuple[str, ...],
               schedules: dict, out: list) -> None:
        """The runs ``idx`` (one length, one set of columns) in trn_run_batch calls, one per library
        (a longer TDE delay is another build); their outcomes into ``out`` (None: run alone)."""
        n = len(idx)
        runs, batch = (_Run * n)(), (_BatchRun * n)()
        self._keep = keep = []
        template = bytes(self._run)  # the plant and the value references, set once
        libs: list[ctypes.CDLL | None] = [None] * n
        first = True
        for j, i in enumerate(idx):
            sc = scenarios[i]
            r, b = runs[j], batch[j]
            ctypes.memmove(ctypes.addressof(r), template, len(template))
            try:
                sched = self._schedule(sc, schedules)
                params, x0, inputs = plant_start_values(self.plant, sc, sched.constant)
                values = (*params.values(), *x0, *inputs.values())
                if not all(map(math.isfinite, values)):
                    continue  # set_reals' ValueError: the single run says it
                vr = self._vr
                vrs = (*(vr(k) for k in params), *(self._start_vr[k] for k in STATES), *(vr(k) for k in inputs))
                lib, mem, cparams = self._controller(sc, r)
                self._fill(sc, r, sched, block[j], lib)
            except (FmuError, InputError, KeyError):
                continue
            start_vr, start_values = (ctypes.c_uint * len(vrs))(*vrs), (_D * len(values))(*values)
            keep.append((sched, start_vr, start_values, cparams))
            b.run, b.start_vr, b.start_values, b.n_start = ctypes.addressof(r), ctypes.addressof(start_vr), \
                ctypes.addressof(start_values), len(values)
            b.controller_params = None if cparams is None else ctypes.addressof(cparams)
            b.time_tolerance, b.start_time, b.restart = _TIME_TOLERANCE, 0.0, 1
            if first:  # the first run's configuration in Python: PlantFMU's own state follows the instance
                try:
                    configure_plant(self.plant, sc, sched.constant)
                except FmuError:
                    continue
                b.restart, first = 0, False
            libs[j] = lib
        self.plant.log.clear()
        k = 0
        while k < n:  # consecutive runs of the same library in one call
            if libs[k] is None:
                k += 1
                continue
            e = k
            while e + 1 < n and libs[e + 1] is libs[k]:
                e += 1
            done = libs[k].trn_run_batch(ctypes.byref(batch, k * ctypes.sizeof(_BatchRun)), e - k + 1,
                                         ctypes.byref(self._restart))
            if done != e - k + 1:
                raise RuntimeError(f"trn_run_batch refused run {k + done} of the batch")
            k = e + 1
        self.plant.log.clear()  # what the FMU logged in runs that ended well (a failed one is redone)
        for j, i in enumerate(idx):
            if libs[j] is None:
                continue
            result, r = batch[j].result, runs[j]
            if result == _OK:
                out[i] = (block[j], "ok", "", cols)
            elif result in (_DIVERGED, _NONFINITE_STATE):
                status, message = self._diverged(result, r)
                out[i] = (block[j, :r.k], status, message, cols)
        self._keep = []

    @staticmethod
    def _diverged(result: int, r: _Run) -> tuple[str, str]:
        """The master's status and message of a run that left its bounds or became non-finite."""
        t = r.error_t
        if result == _DIVERGED:
            return "diverged", f"state left the bounds at t={t:.6g} s: " + ", ".join(f"{v:.4g}" for v in r.x[:NX])
        return "diverged", f"the state became non-finite at t={t:.6g} s"

    def _simulate(self, sc: Scenario, rows: np.ndarray, progress: Callable[[float], None] | None) -> int:
        """Prepare the run and call the C loop (in ~50 segments when progress is reported)."""
        lib, r, N = self._prepare(sc, rows), self._run, sc.n_samples
        if progress is None:
            return lib.trn_run_samples(ctypes.byref(r), N + 1)
        every = max(1, (N + 1) // 50)  # Simulator._loop's progress points: after rows 0, every, ...
        for k in range(0, N + 1, every):
            st = lib.trn_run_samples(ctypes.byref(r), k + 1)
            if st:
                return st
            progress(k / N if N else 1.0)
        st = lib.trn_run_samples(ctypes.byref(r), N + 1)
        if st == _OK:
            progress(1.0)
        return st

    def _prepare(self, sc: Scenario, rows: np.ndarray) -> ctypes.CDLL:
        """Schedule, FMU configuration, controller and the run struct; the library to call."""
        m = sc.solver.substeps
        sched = sample_inputs(sc, m)
        plant = self.plant
        configure_plant(plant, sc, sched.constant)  # as Simulator._setup
        r = self._run
        x0 = plant.states()  # all nx states (actuator states are calculated at initialization)
        if len(x0) != self.nx:
            raise RuntimeError(f"{plant.fmu_path.name}: {len(x0)} states read, {self.nx} expected")
        r.x[:self.nx] = x0
        r.k, r.fresh = 0, 0
        lib, mem, params = self._controller(sc, r)
        if params is not None:
            st = lib.smc_tde_init(mem, ctypes.byref(params), _TIME_TOLERANCE)
            if st:  # SmcTdeParams validated them: only a disagreement of the two rule sets
                raise RuntimeError(f"the C controller refused the parameters: {lib.smc_tde_status_string(st).decode()}")
        self._fill(sc, r, sched, rows, lib)
        self._sched = sched  # keeps the arrays alive for the call (and for a message afterwards)
        return lib

    def _fill(self, sc: Scenario, r: _Run, sched, rows: np.ndarray, lib: ctypes.CDLL) -> None:
        """The run struct's configuration: schedule, actuation, limits, sensors, recording."""
        m = sc.solver.substeps
        r.x1d, r.x2d, r.x2d_dot = _address(sched.x1d), _address(sched.x2d), _address(sched.x2d_dot)
        r.at_samples, r.rows = _address(sched.at_samples), _address(rows)
        r.stage_values = _address(sched.stage_values if sched.varying else _NO_VARYING)
        r.Ts, r.n_samples, r.substeps = sc.Ts, sc.n_samples, m
        r.max_abs_angle, r.max_abs_rate = sc.bounds.max_abs_angle, sc.bounds.max_abs_rate
        a = sc.actuation
        if a.mode == "torque":
            r.actuation, r.vr_actuators[:3] = _TORQUE, self._vr_external
        elif _tail_servo(sc):
            r.actuation, r.vr_actuators[:] = _TAIL_SERVO, (*self._vr_thrusts, self._vr("alpha"))
            self._setup_servo(sc, lib, r)
        else:
            r.actuation, r.vr_actuators[:3] = _THRUST, self._vr_thrusts
        r.f_min = -math.inf if a.f_min is None else a.f_min
        r.f_max = math.inf if a.f_max is None else a.f_max
        r.n_varying = len(sched.varying)
        for i, name in enumerate(sched.varying):
            r.vr_varying[i] = self._vr(name)
        r.use_sensors = 0 if sc.sensors.ideal else 1
        if r.use_sensors:
            self._setup_sensors(sc, r.sensors)
        r.record_applied = 0 if sc.plant.ideal_actuators else 1
        if r.record_applied:  # the master's plant.real_getter(APPLIED_COLUMNS)
            r.vr_applied[:] = [self._vr(n) for n in APPLIED_COLUMNS]
        r.row_width = rows.shape[1]

    def _setup_servo(self, sc: Scenario, lib: ctypes.CDLL, r: _Run) -> None:
        """The C ThrustAllocator of master._tail_servo (initialised again only when its parameters
        change) and the total thrust demand T."""
        a, nom = sc.actuation, sc.controller.nominal
        key = (nom.l1, nom.l2, nom.l3, a.mass, a.f_min, a.f_max, a.alpha_min, a.alpha_max)
        alloc = self._allocs.get(key)
        if alloc is None:
            if len(self._allocs) >= 16:
                self._allocs.clear()
            alloc = (ctypes.c_double * (_ALLOC_BYTES // 8))()
            inf = math.inf
            params = AllocParams(nom.l1, nom.l2, nom.l3, a.mass, STANDARD_GRAVITY,
                                  -inf if a.f_min is None else a.f_min, inf if a.f_max is None else a.f_max,
                                  -inf if a.alpha_min is None else a.alpha_min,
                                  inf if a.alpha_max is None else a.alpha_max, 0.0)
            st = lib.thrust_alloc_init(alloc, ctypes.byref(params))
            if st:  # the master's ThrustAllocator raises its ParameterError for the same parameters
                ThrustAllocator(l1=nom.l1, l2=nom.l2, l3=nom.l3, mass=a.mass, f_min=a.f_min, f_max=a.f_max,
                                alpha_min=a.alpha_min, alpha_max=a.alpha_max)
                raise RuntimeError(f"the C allocator refused parameters ThrustAllocator accepts (status {st})")
            self._allocs[key] = alloc
        self._keep.append(alloc)
        r.servo = ctypes.addressof(alloc)
        r.servo_thrust = a.mass * STANDARD_GRAVITY if a.thrust is None else a.thrust  # hover_thrust: m g

    def _setup_sensors(self, sc: Scenario, m: _Sensors) -> None:
        """The sensor model of trirotor.sim.sensors.make_sensors: the noise drawn here (once for a
        seed, length and standard deviations: a sweep's runs share it), the rest set for C."""
        spec = sc.sensors
        key = (spec.seed, sc.n_samples + 1, tuple(spec.angle_noise), tuple(spec.rate_noise))
        noise = self._noises.get(key)
        if noise is None:
            if len(self._noises) >= 4:
                self._noises.clear()
            noise = self._noises[key] = sensor_noise(spec, sc.n_samples + 1)
        self._keep.append(noise)
        n_a, n_r = noise
        m.angle_noise, m.rate_noise = _address(n_a), _address(n_r)
        m.angle_bias[:], m.rate_bias[:] = spec.angle_bias, spec.rate_bias
        m.angle_step[:], m.rate_step[:] = spec.angle_quantization, spec.rate_quantization
        m.delay, m.gyro = spec.delay, 1 if spec.gyro else 0

    def _controller(self, sc: Scenario, r: _Run) -> tuple[ctypes.CDLL, ctypes.Array, ctypes.Structure | None]:
        """The C controller of ``sc`` in the run struct (its kind, buffer and geometry): the library
        for its delay, the buffer, and the struct smc_tde_params to initialise it with (None: no
        controller)."""
        spec = sc.controller
        if isinstance(spec, NoControlSpec):
            lib, mem = self._lib(_DEFAULT_MAX_DELAY)
            r.controller_kind, r.controller = 1, None
            r.geometry[:] = [math.nan] * 4
            return lib, mem, None
        p: SmcTdeParams = smc_tde_params(sc)
        lib, mem = self._lib(_max_delay(p.n))
        nom = spec.nominal
        r.controller_kind, r.controller = 0, ctypes.addressof(mem)
        r.geometry[:] = [nom.l1, nom.l2, nom.l3, nom.alpha]
        return lib, mem, c_params(p)

    # -- the outcome of a failed run --------------------------------------------------------------

    def _outcome(self, sc: Scenario, result: int, data: np.ndarray) -> tuple[str, str]:
        """(status, message) of a run the C loop ended with ``result``, in the Python master's words."""
        r = self._run
        t = r.error_t
        if result in (_DIVERGED, _NONFINITE_STATE):
            return self._diverged(result, r)
        if result == _FMU_ERROR:
            return "fmu-error", str(self.plant.fail(self._call_label(sc, r.error_call, t), r.fmi_status))
        if result == _SENSOR_ERROR:  # what measure() raised inside the master's try
            return "controller-error", f"{_SENSOR_EXCEPTIONS[r.controller_status]} (t = {t:.6g} s)"
        if result == _CONTROLLER_ERROR and r.controller_status in _STATELESS_STATUSES:
            message = self._fresh_controller_message(sc, int(r.k), t)
            if message is not None:
                return "controller-error", message
        return "controller-error", self._replayed_message(sc, data)

    def _call_label(self, sc: Scenario, call: int, t: float) -> str:
        """The failing call as trirotor.fmi.plant's closures name it (derivs, real_setter, real_getter)."""
        if call == _CALL_SET_TIME:
            return f"fmi2SetTime({t})"
        if call == _CALL_SET_DISTURBANCE:
            return "fmi2SetReal(disturbance)"
        if call == _CALL_SET_STATES:
            return f"fmi2SetContinuousStates at t={t:.6g}"
        if call == _CALL_GET_DERIVATIVES:
            return f"fmi2GetDerivatives at t={t:.6g}"
        if call == _CALL_SET_ACTUATORS:
            names = EXTERNAL_TORQUES if sc.actuation.mode == "torque" else THRUSTS
            return f"fmi2SetReal({', '.join(names + (('alpha',) if _tail_servo(sc) else ()))}) at t={t:.6g}"
        if call == _CALL_GET_TORQUES:
            return f"fmi2GetReal({', '.join(TORQUES)})"
        if call == _CALL_GET_APPLIED:
            return f"fmi2GetReal({', '.join(APPLIED_COLUMNS)})"
        return f"fmi2 call {call}"

    def _fresh_controller_message(self, sc: Scenario, k: int, t: float) -> str | None:
        """The master's message for a step the inputs alone make fail: a fresh controller of the
        scenario's implementation raises the same exception (None if it does not). Its inputs are
        what the loop gave the controller (the state, or the sensors' output)."""
        s, x = self._sched, self._run.y[:]
        step = make_controller(sc).step
        try:
            step(t, (x[0], x[1], x[2]), (x[3], x[4], x[5]), *(tuple(a[k].tolist()) for a in (s.x1d, s.x2d, s.x2d_dot)))
        except Exception as exc:  # noqa: BLE001 - as Simulator._loop
            return f"{type(exc).__name__}: {exc} (t = {t:.6g} s)"
        return None

    def _replayed_message(self, sc: Scenario, data: np.ndarray) -> str:
        """The master's message for a controller failure whose words depend on the controller's
        history (an overflowing torque, a refused report_applied, ...): the scenario's own Python
        controller is replayed through the recorded samples, with master.make_actuation's
        allocation, limits and reports (the FMU left out), up to the failing sample. Rare (a failing
        run only) and at the controller's Python speed."""
        ctrl = make_controller(sc)
        actuate = make_actuation(sc, ctrl, _NoPlant())
        s, k_fail, Ts = self._sched, int(self._run.k), sc.Ts
        seen = data[:, 1:7] if sc.sensors.ideal else data[:, len(COLUMNS):len(COLUMNS) + 6]  # the controller's inputs
        for k in range(k_fail + 1):
            t = k * Ts
            x = seen[k].tolist() if k < k_fail else self._run.y[:]
            refs = (tuple(a[k].tolist()) for a in (s.x1d, s.x2d, s.x2d_dot))
            try:  # the words of Simulator._loop
                u = ctrl.step(t, (x[0], x[1], x[2]), (x[3], x[4], x[5]), *refs)
            except Exception as exc:  # noqa: BLE001 - any failure of the controller ends the run
                return f"{type(exc).__name__}: {exc} (t = {t:.6g} s)"
            chk = u[0] + u[1] + u[2]
            if chk - chk != 0.0:
                return f"step returned a non-finite command {tuple(u)!r} (t = {t:.6g} s)"
            try:
                actuate(t, u)
            except ControllerFailed as exc:  # report_applied refused the achieved torque
                return str(exc)
        raise RuntimeError(f"{sc.name}: the native engine's controller failed at t = {k_fail * Ts:.6g} s, "
                           "a Python replay of the same samples did not")


class _NoPlant:
    """What master.make_actuation needs of a plant, for a replay: inputs go nowhere, torques are NaN."""

    @staticmethod
    def real_setter(names: tuple[str, ...]) -> Callable[[float, tuple[float, ...]], None]:
        return lambda t, values: None

    @staticmethod
    def real_getter(names: tuple[str, ...]) -> Callable[[], tuple[float, ...]]:
        return lambda: (math.nan,) * len(names)

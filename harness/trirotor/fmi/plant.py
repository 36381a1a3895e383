"""The plant I/O: the FMU instance, its call sequence, and the fast raw calls of the sample loop.

FMI 2.0 and 3.0, Model Exchange (the master integrates) and Co-Simulation (the FMU's own step);
the FMI version is read from the model description, the interface chosen by the caller. Each
combination is a thin adapter (:class:`Fmi2ModelExchange`, :class:`Fmi2CoSimulation`,
:class:`Fmi3ModelExchange`, :class:`Fmi3CoSimulation`, as fmpy's FMU2Model and FMU2Slave) made of a
version half (the standard's calls) and an interface half; ``PlantFMU(path, interface=...)`` picks
it, and no call on the hot path branches on the version or the interface.

fmpy does the loading (extract, read the model description, bind the library); value references come
from the model description by name. Everything that touches ctypes, value-reference arrays or the
raw fmi2 functions lives here: the rest of the harness names variables and gets plain floats back.
The hot-path functions (:meth:`PlantFMU.derivative_function` and friends) are closures over
preallocated ctypes buffers and call the library without ``argtypes``, because fmpy's wrappers cost
about 40 % more per call and the master makes ~14 calls per sample.
"""

from __future__ import annotations

import collections
import ctypes
import functools
import math
import os
import shutil
import struct
import tempfile
from pathlib import Path
from types import SimpleNamespace
from typing import Callable, Sequence

from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (
    FMU2Model,
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2EventInfo,
)
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.util import sha256_checksum

from trirotor.errors import EXIT_BAD_INPUT, EXIT_BUILD, TrirotorError
from trirotor.spec.schema import FmuArchiveProblem, check_fmu_archive
from trirotor.fmi.fmu_build import MODEL_IDENTIFIER

NX = 6  # the attitude states, first in every plant FMU; an FMU may have more (actuator dynamics)
STATES = ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")
THRUSTS = ("f1", "f2", "f3")
TORQUES = ("tau_phi", "tau_theta", "tau_psi")
EXTERNAL_TORQUES = ("tau_d_phi", "tau_d_theta", "tau_d_psi")

_OK_OR_WARNING = 1  # fmi2OK = 0, fmi2Warning = 1
_STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}


class FmuError(RuntimeError):
    """An FMI call returned Discard, Error or Fatal. The message carries the FMU's own log lines."""


class NonFiniteState(RuntimeError):
    """The integrator handed the plant a non-finite state: the run diverged."""


class FmuUnavailable(TrirotorError):
    """The FMU could not be built or loaded (exit code 3)."""

    exit_code = EXIT_BUILD


class FmuFileMissing(TrirotorError):
    """A user-given FMU path is not a file (bad input, exit code 2)."""

    exit_code = EXIT_BAD_INPUT


def resolve_fmu(path: Path | str | None = None, variant: str = "fmi2") -> Path:
    """The plant FMU to use: ``path`` when given (it must be a file), else ours of ``variant``
    ("fmi2" or "fmi3"), built when needed.

    The one place that maps FMU problems to errors: FmuFileMissing (exit 2), FmuUnavailable (exit 3).
    """
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise FmuFileMissing(f"--fmu {path}: no such file")
        return path
    from trirotor.fmi.fmu_build import ensure_fmu  # noqa: PLC0415 - builds only when asked

    try:
        return ensure_fmu(variant)
    except Exception as exc:  # FmuBuildError, a missing compiler, an unwritable build folder
        raise FmuUnavailable(f"could not build the FMU: {exc}") from None


def open_plant(path: Path | str, instance_name: str = "plant", interface: str = "me") -> "PlantFMU":
    """Load and instantiate the plant FMU at ``path``; any failure (not a zip, a truncated or
    corrupted archive, a binary that does not load, a model description that is not ours) is
    FmuUnavailable (exit 3) with the file and the reason, never a traceback."""
    cwd = os.getcwd()
    try:
        check_fmu_archive(Path(path))  # member sizes, from the zip directory: before anything is extracted
    except FmuArchiveProblem as exc:
        raise FmuUnavailable(f"cannot load the FMU {path}: {exc}") from None
    try:
        return PlantFMU(path, instance_name, interface=interface)
    except Exception as exc:  # noqa: BLE001 - zipfile, XML, ctypes and fmpy errors alike
        raise FmuUnavailable(f"cannot load the FMU {path}: {type(exc).__name__}: {exc}") from None
    finally:
        # fmpy changes into the binary's folder to load it and stays there when loading fails;
        # that folder is removed with the extracted files.
        os.chdir(cwd)


def status_text(status: int) -> str:
    """``fmi2Error (3)`` style name of an fmi2Status."""
    return f"fmi2{_STATUS.get(status, 'Unknown')} ({status})"


def _fresh(dll: ctypes.CDLL, name: str):
    """A raw (argtypes-free) pointer to one function of ``dll``: a call costs about 0.3 us instead
    of 0.6 us, but every argument must already be a ctypes object. Returns the status (int)."""
    fn = dll._FuncPtr((name, dll))  # a fresh pointer: the CDLL attribute carries argtypes
    fn.restype = ctypes.c_int
    return fn


def _holding_the_gil(dll: ctypes.CDLL) -> ctypes.PyDLL:
    """The same loaded library (no second dlopen) as a PyDLL: its calls keep the GIL instead of
    releasing and re-taking it around each call, about 0.1 us of the 0.4 us a call costs. The FMU's
    functions return within microseconds and call back only into our logger, so nothing waits on
    them; the library itself stays loaded and unloaded by fmpy."""
    return ctypes.PyDLL(dll._name, handle=dll._handle)


class PlantFMU:
    """One instance of an FMI 2.0 or 3.0 plant, Model Exchange (``interface="me"``) or
    Co-Simulation (``"cs"``), instantiated once and reset between runs.

    Variables are named as in the model description (``phi``, ``f1``, ``h_psi``, ``Ix``, ...).

    ``PlantFMU(path, interface=...)`` gives the adapter of the FMU's FMI version and the interface,
    as fmpy has FMU2Model and FMU2Slave: :class:`Fmi2ModelExchange`, :class:`Fmi2CoSimulation`,
    :class:`Fmi3ModelExchange` or :class:`Fmi3CoSimulation`. The version half (:class:`Fmi2Calls`,
    :class:`Fmi3Calls`) holds its standard's functions, names and call sequence; the interface half
    (:class:`ModelExchange`, :class:`CoSimulation`) what differs between integrating the FMU and
    stepping it; this class everything they share. No method branches on either.
    """

    #: FMI version of the adapter: True for FMI 3.0 (set by the version half).
    fmi3: bool
    #: "me" or "cs" (set by the interface half).
    interface: str
    #: The standard's name of each raw call (SetReal -> fmi2SetReal / fmi3SetFloat64, ...).
    CALLS: dict[str, str]
    PREFIX: str  # "fmi2" or "fmi3": the prefix of the calls named alike in both versions

    def __new__(cls, fmu_path: Path | str, instance_name: str = "plant", log_all: bool = False,
                interface: str = "me") -> "PlantFMU":
        if cls is not PlantFMU:
            return super().__new__(cls)
        md = read_model_description(Path(fmu_path))
        adapter = _ADAPTERS.get((md.fmiVersion[:1], interface))
        if adapter is None:
            raise ValueError(f"no plant adapter for FMI {md.fmiVersion} with interface {interface!r}: the FMI "
                             "version must be 2.0 or 3.0, the interface must be 'me' (Model Exchange) or 'cs' "
                             "(Co-Simulation)")
        self = super().__new__(adapter)
        self._read_description = md  # read once: __init__ takes it
        return self

    def __init__(self, fmu_path: Path | str, instance_name: str = "plant", log_all: bool = False,
                 interface: str = "me"):
        self.fmu_path = Path(fmu_path)
        self.sha256 = sha256_checksum(self.fmu_path)
        md = self.__dict__.pop("_read_description", None) or read_model_description(self.fmu_path)
        kind = self._kind(md)
        if kind is None:
            raise FmuError(f"{self.fmu_path}: the FMU has no {self.INTERFACE_NAME} interface")
        self.model_description = md
        #: Continuous states the FMU declares: the 6 attitude states first, then any others (e.g.
        #: motor and servo lags). A Co-Simulation instance is read through its 6 attitude outputs.
        self.nx = self._state_count(md)
        if self.nx < NX:
            raise FmuError(f"{self.fmu_path}: the FMU has {self.nx} continuous states; the attitude needs {NX}")
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        missing = [n for n in STATES + THRUSTS + TORQUES + EXTERNAL_TORQUES if n not in self.vr]
        if missing:
            raise FmuError(f"{self.fmu_path}: the FMU lacks the variables {', '.join(missing)}")
        self.needs_completed_integrator_step = bool(getattr(kind, "needsCompletedIntegratorStep", False))
        self.can_interpolate_inputs = bool(getattr(kind, "canInterpolateInputs", False))
        self.log: collections.deque[str] = collections.deque(maxlen=64)
        self._tmp = Path(tempfile.mkdtemp(prefix="trirotor-fmu-"))
        try:
            # No fmpy logger proxy: it keeps one Python logger per process, so two instances'
            # messages would mix; each instance logs into its own deque.
            unzipdir = extract(str(self.fmu_path), unzipdir=str(self._tmp))
            self.fmu = self._FMPY_CLASS(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=kind.modelIdentifier,
                                        instanceName=instance_name)
            self._instantiate(log_all)
            self._dll = _holding_the_gil(self.fmu.dll)
            self._raw = self._raw_calls(self._dll)
        except BaseException:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise
        self._c = self.fmu.component
        self._c_ptr = ctypes.c_void_p(self._c)
        self._used = False  # configured at least once: reset before the next configuration
        self._initialized = False
        self._failed = False  # an FMI call failed: the instance is in Error until reset
        self._closed = False

    def _log(self, status: int, category: bytes | None, message: bytes | None) -> None:
        # Our FMU pre-formats its messages and escapes a literal '%' as '%%' and '#' as '##'.
        text = message.decode("utf-8", "replace").replace("%%", "%").replace("##", "#") if message else ""
        cat = category.decode("utf-8", "replace") if category else ""
        self.log.append(f"[{cat}] {text}" if cat else text)

    # -- the halves' contract (the version half: _instantiate, _raw_calls, _enter_initialization,
    # _event_iteration, _do_step, _input_derivatives; the interface half: _kind, _state_count,
    # _enter_mode, states) ------------------------------------------------------------------------

    _FMPY_CLASS: type
    INTERFACE_NAME: str

    # -- errors ----------------------------------------------------------------------------------

    def fail(self, what: str, status: int | None = None) -> FmuError:
        """An FmuError for a failed call (``status`` None: the FMU asked for it), with its last log lines."""
        self._failed = True
        tail = "; ".join(list(self.log)[-3:])
        said = f" returned {status_text(status)}" if status is not None else ""
        return FmuError(f"{what}{said}" + (f": {tail}" if tail else ""))

    def _check(self, what: str, status: int) -> None:
        if status > _OK_OR_WARNING:
            raise self.fail(what, status)

    def _vrs(self, names: Sequence[str]) -> ctypes.Array:
        return (ctypes.c_uint * len(names))(*(self.vr[n] for n in names))

    def _fn(self, name: str):
        """A raw (argtypes-free) pointer to one function of the loaded library."""
        return _fresh(self._dll, name)

    # -- slow path (set-up, tests) -----------------------------------------------------------------

    def set_reals(self, names: Sequence[str], values: Sequence[float]) -> None:
        """Set real variables by name."""
        for n, v in zip(names, values):
            if not math.isfinite(v):
                raise ValueError(f"non-finite value {v!r} for {n}")
        st = self._raw.SetReal(self._c_ptr, self._vrs(names), ctypes.c_size_t(len(names)),
                               (ctypes.c_double * len(names))(*values))
        self._check(f"{self.CALLS['SetReal']}({', '.join(names)})", st)

    def get_reals(self, names: Sequence[str]) -> list[float]:
        """Read real variables by name."""
        buf = (ctypes.c_double * len(names))()
        st = self._raw.GetReal(self._c_ptr, self._vrs(names), ctypes.c_size_t(len(names)), buf)
        self._check(f"{self.CALLS['GetReal']}({', '.join(names)})", st)
        return list(buf)

    def set_time(self, t: float) -> None:
        """Set the independent variable [s] (fmi2SetTime / fmi3SetTime)."""
        self._check(f"{self.CALLS['SetTime']}({t})", self._raw.SetTime(self._c_ptr, ctypes.c_double(t)))

    # -- call sequence ---------------------------------------------------------------------------

    def configure(self, params: dict[str, float], x0: Sequence[float], inputs: dict[str, float],
                  start_time: float = 0.0) -> None:
        """(Re)start the instance: reset, set parameters, start states and inputs (by name),
        initialize, and enter continuous-time mode (Model Exchange) or step mode (Co-Simulation)
        at ``start_time`` [s]."""
        self.log.clear()
        p, c = self.PREFIX, self._c_ptr
        if self._used:
            self._check(f"{p}Reset", self._fn(f"{p}Reset")(c))
        self._used = True
        self._failed = False
        self._initialized = False
        for name, value in params.items():
            self.set_reals([name], [value])
        self.set_reals(STATES, list(x0))
        for name, value in inputs.items():
            self.set_reals([name], [value])
        self._enter_initialization(start_time)
        self._check(f"{p}ExitInitializationMode", self._fn(f"{p}ExitInitializationMode")(c))
        self._initialized = True
        self._enter_mode()

    # -- hot path --------------------------------------------------------------------------------

    def real_setter(self, names: Sequence[str]) -> Callable[[float, Sequence[float]], None]:
        """``set(t, values)``: set the real variables ``names`` (``t`` [s] is for the error message)."""
        raw_set, c, fail = self._raw.SetReal, self._c_ptr, self.fail
        n = len(names)
        vr, n_arg, buf = self._vrs(names), ctypes.c_size_t(n), (ctypes.c_double * n)()
        label = f"{self.CALLS['SetReal']}({', '.join(names)})"

        def set_values(t: float, values: Sequence[float]) -> None:
            buf[:n] = values
            st = raw_set(c, vr, n_arg, buf)
            if st > 1:
                raise fail(f"{label} at t={t:.6g}", st)

        return set_values

    def real_getter(self, names: Sequence[str]) -> Callable[[], tuple[float, ...]]:
        """``get() -> values``: read the real variables ``names``."""
        raw_get, c, fail = self._raw.GetReal, self._c_ptr, self.fail
        n = len(names)
        vr, n_arg, buf = self._vrs(names), ctypes.c_size_t(n), (ctypes.c_double * n)()
        label = f"{self.CALLS['GetReal']}({', '.join(names)})"
        read = struct.Struct(f"{n}d").unpack_from

        def get_values() -> tuple[float, ...]:
            st = raw_get(c, vr, n_arg, buf)
            if st > 1:
                raise fail(label, st)
            return read(buf)  # struct reads the doubles in one C call: 4x faster than iterating buf

        return get_values

    def value_reference(self, name: str) -> int:
        """The value reference of a variable, by name."""
        return self.vr[name]

    # -- end -------------------------------------------------------------------------------------

    def close(self) -> None:
        """Free the instance, unload the library and remove the extracted files."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._initialized and not self._failed:
                self._fn(f"{self.PREFIX}Terminate")(self._c_ptr)
            self.fmu.freeInstance()
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self) -> "PlantFMU":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# -- the interface halves ----------------------------------------------------------------------------


class ModelExchange(PlantFMU):
    """Model Exchange: the master integrates the FMU's continuous states."""

    interface = "me"
    INTERFACE_NAME = "Model Exchange"
    _FMI3_INSTANTIATE: dict = {}

    @staticmethod
    def _kind(md):
        return md.modelExchange

    @staticmethod
    def _state_count(md) -> int:
        return len(md.derivatives)

    def _enter_mode(self) -> None:
        self._event_iteration()
        p = self.PREFIX
        self._check(f"{p}EnterContinuousTimeMode", self._fn(f"{p}EnterContinuousTimeMode")(self._c_ptr))

    def states(self) -> list[float]:
        """The continuous states (phi, theta, psi [rad], their rates [rad/s], then any others)."""
        xs = (ctypes.c_double * self.nx)()
        self._check(self.CALLS["GetContinuousStates"],
                    self._raw.GetContinuousStates(self._c_ptr, xs, ctypes.c_size_t(self.nx)))
        return list(xs)

    def derivatives_at(self, x: Sequence[float]) -> list[float]:
        """Set the continuous states and return the derivatives (at the time last set)."""
        n = self.nx
        xs, dx = (ctypes.c_double * n)(*x), (ctypes.c_double * n)()
        self._check(self.CALLS["SetContinuousStates"], self._raw.SetContinuousStates(self._c_ptr, xs, ctypes.c_size_t(n)))
        self._check(self.CALLS["GetDerivatives"], self._raw.GetDerivatives(self._c_ptr, dx, ctypes.c_size_t(n)))
        return list(dx)

    def active_states(self) -> int:
        """How many leading states evolve in the run just configured: NX when the states past the
        attitude are our model's actuator lags with tau_motor = tau_servo = 0 (fmu_src/model.c: then
        their derivatives are exactly 0 and nothing reads them; the actuators apply their inputs
        directly), else all ``nx``. An integrator may leave the inert ones out, bit for bit."""
        md = self.model_description
        ours = md.modelExchange.modelIdentifier == MODEL_IDENTIFIER and self.nx == NX + 4
        if not (ours and "tau_motor" in self.vr and "tau_servo" in self.vr):
            return self.nx
        return NX if self.get_reals(("tau_motor", "tau_servo")) == [0.0, 0.0] else self.nx

    def derivative_function(self, varying: Sequence[str], n_states: int | None = None) -> Callable[..., tuple[float, ...]]:
        """``derivs(t, x, values, same_time=False) -> dx``: the derivatives at (t, x) with the
        time-varying inputs ``varying`` set to ``values`` (a tuple; None: keep those last set).
        ``same_time``: time and inputs are those of the previous call, so neither is set again.

        ``n_states`` (default all ``nx``): x and dx are the first n_states states only; the others
        keep the values the FMU holds now (for inert states, :meth:`active_states`).
        ``derivs.same_time(t, x)`` is ``derivs(t, x, None, True)`` for a caller that knows (RK4's
        second and third stage share their time), one branch and one call layer less.
        ``derivs.at(t, values, x0, ..., xn)`` and ``derivs.same(t, x0, ..., xn)`` are ``derivs`` and
        ``derivs.same_time`` with the state as n separate floats, for a generated integrator that
        holds the state in local variables: no list is built, one struct call writes the state."""
        raw, c, fail, calls = self._raw, self._c_ptr, self.fail, self.CALLS
        set_time, set_real, set_states, get_derivs = raw.SetTime, raw.SetReal, raw.SetContinuousStates, raw.GetDerivatives
        nx = ctypes.c_size_t(self.nx)
        t_arg = ctypes.c_double(0.0)
        nd = len(varying)
        nd_arg = ctypes.c_size_t(nd)
        vr = self._vrs(varying)
        buf = (ctypes.c_double * max(nd, 1))()
        xs, dx = (ctypes.c_double * self.nx)(), (ctypes.c_double * self.nx)()
        read = struct.Struct(f"{self.nx if n_states is None else n_states}d").unpack_from  # dx[:n], faster
        n = self.nx if n_states is None else n_states
        if n < self.nx:  # set-up only: the inert states' current values stay in xs
            xs[:] = self.states()
        set_time_name, set_real_name = calls["SetTime"], f"{calls['SetReal']}(disturbance)"
        set_states_name, get_derivs_name = calls["SetContinuousStates"], calls["GetDerivatives"]

        def states_failed(t: float, state, st: int) -> Exception:
            if not all(map(math.isfinite, state)):
                return NonFiniteState(f"the state became non-finite at t={t:.6g} s")
            return fail(f"{set_states_name} at t={t:.6g}", st)

        def derivs_same_time(t: float, state) -> list[float]:
            xs[:n] = state
            st = set_states(c, xs, nx)
            if st > 1:
                raise states_failed(t, state, st)
            st = get_derivs(c, dx, nx)
            if st > 1:
                raise fail(f"{get_derivs_name} at t={t:.6g}", st)
            return read(dx)

        def derivs(t: float, state, values, same_time: bool = False) -> list[float]:
            if not same_time:
                t_arg.value = t
                st = set_time(c, t_arg)
                if st > 1:
                    raise fail(f"{set_time_name}({t})", st)
                if nd:
                    if values is not None:
                        buf[:nd] = values
                    st = set_real(c, vr, nd_arg, buf)
                    if st > 1:
                        raise fail(set_real_name, st)
            xs[:n] = state  # as derivs_same_time, written out: one call layer less on the hot path
            st = set_states(c, xs, nx)
            if st > 1:
                raise states_failed(t, state, st)
            st = get_derivs(c, dx, nx)
            if st > 1:
                raise fail(f"{get_derivs_name} at t={t:.6g}", st)
            return read(dx)

        scope = {"set_time": set_time, "set_real": set_real, "set_states": set_states, "get_derivs": get_derivs,
                 "c": c, "t_arg": t_arg, "nd": nd, "vr": vr, "nd_arg": nd_arg, "buf": buf, "xs": xs, "dx": dx,
                 "nx": nx, "read": read, "pack": struct.Struct(f"{n}d").pack_into, "fail": fail,
                 "states_failed": states_failed, "set_time_name": set_time_name, "set_real_name": set_real_name,
                 "get_derivs_name": get_derivs_name}
        exec(_scalar_derivs_code(n, nd > 0), scope)  # noqa: S102 - our own generated source
        derivs.same_time = derivs_same_time  # type: ignore[attr-defined]  # (t, x): time and inputs kept
        # Popped from their own globals (no reference cycle: freed by reference counting).
        derivs.at, derivs.same = scope.pop("at"), scope.pop("same")  # type: ignore[attr-defined]  # the state as n floats
        return derivs

    def completed_step_function(self) -> Callable[[float, Sequence[float]], None]:
        """``completed(t, x)``: hand the accepted state to the FMU, call CompletedIntegratorStep."""
        raw, c, fail, calls = self._raw, self._c_ptr, self.fail, self.CALLS
        t_arg, xs, nx = ctypes.c_double(0.0), (ctypes.c_double * self.nx)(), ctypes.c_size_t(self.nx)
        flags = (ctypes.c_int(0), ctypes.c_int(0))  # enterEventMode, terminateSimulation
        args = (c, ctypes.c_int(1), *map(ctypes.byref, flags))

        def completed(t: float, x: Sequence[float]) -> None:
            t_arg.value = t
            st = raw.SetTime(c, t_arg)
            if st > 1:
                raise fail(f"{calls['SetTime']}({t})", st)
            xs[:] = x
            st = raw.SetContinuousStates(c, xs, nx)
            if st > 1:
                if not all(map(math.isfinite, x)):
                    raise NonFiniteState(f"the state became non-finite at t={t:.6g} s")
                raise fail(f"{calls['SetContinuousStates']} at t={t:.6g}", st)
            st = raw.CompletedIntegratorStep(*args)
            if st > 1:
                raise fail(calls["CompletedIntegratorStep"], st)
            if flags[1].value:
                raise fail(f"the FMU requested termination at t={t:.6g} s")
            if flags[0].value:
                raise fail(f"the FMU requested event mode at t={t:.6g} s, which this master does "
                           "not support (the tri-rotor plant has no events)")

        return completed


@functools.lru_cache(maxsize=None)
def _scalar_derivs_code(n: int, inputs: bool):
    """:func:`_scalar_derivs_source` compiled once per process for each (n, inputs)."""
    return compile(_scalar_derivs_source(n, inputs), f"<derivatives n={n}>", "exec")


def _scalar_derivs_source(n: int, inputs: bool) -> str:
    """Source of ``at(t, values, x0, ..., x{n-1})`` and ``same(t, x0, ...)`` (see
    :meth:`ModelExchange.derivative_function`): the calls and checks of ``derivs`` and
    ``derivs.same_time``, in the same order, with the state as n arguments written by one
    ``struct.pack_into`` (about half the cost of a list built and copied in by slice assignment)."""
    xs = ", ".join(f"x{i}" for i in range(n))
    inputs_src = """\
    if values is not None:
        buf[:nd] = values
    st = set_real(c, vr, nd_arg, buf)
    if st > 1:
        raise fail(set_real_name, st)
""" if inputs else ""
    states_src = f"""\
    pack(xs, 0, {xs})
    st = set_states(c, xs, nx)
    if st > 1:
        raise states_failed(t, ({xs},), st)
    st = get_derivs(c, dx, nx)
    if st > 1:
        raise fail(f"{{get_derivs_name}} at t={{t:.6g}}", st)
    return read(dx)
"""
    return f"""\
def at(t, values, {xs}):
    t_arg.value = t
    st = set_time(c, t_arg)
    if st > 1:
        raise fail(f"{{set_time_name}}({{t}})", st)
{inputs_src}{states_src}

def same(t, {xs}):
{states_src}"""


class CoSimulation(PlantFMU):
    """Co-Simulation: the FMU steps itself; the attitude is read through its 6 outputs."""

    interface = "cs"
    INTERFACE_NAME = "Co-Simulation"
    _FMI3_INSTANTIATE = {"earlyReturnAllowed": True}

    @staticmethod
    def _kind(md):
        return md.coSimulation

    @staticmethod
    def _state_count(md) -> int:
        return NX

    def _enter_mode(self) -> None:
        """Step mode follows initialization directly."""

    def states(self) -> list[float]:
        """The attitude (phi, theta, psi [rad], their rates [rad/s]) as the FMU outputs it."""
        return self.get_reals(STATES)

    def cs_step_function(self, varying: Sequence[str]) -> Callable[..., None]:
        """``step(t, h, values, slopes)``: Co-Simulation from t to t + h [s] with the time-varying
        inputs ``varying`` set to ``values`` at t and, where the FMU interpolates inputs (FMI 2.0
        canInterpolateInputs), their first derivatives ``slopes``; else held. A step the FMU ends
        early (the pitch limit) raises FmuError naming the last successful time."""
        raw, c, fail = self._raw, self._c_ptr, self.fail
        nd = len(varying)
        vr, nd_arg = self._vrs(varying), ctypes.c_size_t(nd)
        buf, dbuf = (ctypes.c_double * max(nd, 1))(), (ctypes.c_double * max(nd, 1))()
        order = (ctypes.c_int * max(nd, 1))(*([1] * max(nd, 1)))
        set_der = self._input_derivatives()
        do_step = self._do_step()
        set_real_name = f"{self.CALLS['SetReal']}(disturbance)"

        def step(t: float, h: float, values, slopes) -> None:
            if nd:
                buf[:nd] = values
                st = raw.SetReal(c, vr, nd_arg, buf)
                if st > 1:
                    raise fail(set_real_name, st)
                if set_der is not None:
                    dbuf[:nd] = slopes
                    st = set_der(c, vr, nd_arg, order, dbuf)
                    if st > 1:
                        raise fail("fmi2SetRealInputDerivatives", st)
            do_step(t, h)

        return step


# -- the version halves ------------------------------------------------------------------------------

_CALLS2 = {"SetReal": "fmi2SetReal", "GetReal": "fmi2GetReal", "SetTime": "fmi2SetTime",
           "SetContinuousStates": "fmi2SetContinuousStates", "GetContinuousStates": "fmi2GetContinuousStates",
           "GetDerivatives": "fmi2GetDerivatives", "CompletedIntegratorStep": "fmi2CompletedIntegratorStep"}
_CALLS3 = {"SetReal": "fmi3SetFloat64", "GetReal": "fmi3GetFloat64", "SetTime": "fmi3SetTime",
           "SetContinuousStates": "fmi3SetContinuousStates", "GetContinuousStates": "fmi3GetContinuousStates",
           "GetDerivatives": "fmi3GetContinuousStateDerivatives",
           "CompletedIntegratorStep": "fmi3CompletedIntegratorStep"}


class Fmi2Calls(PlantFMU):
    """FMI 2.0: fmi2 callbacks at instantiation, fmi2SetupExperiment, fmi2NewDiscreteStates,
    fmi2DoStep with Discard and fmi2LastSuccessfulTime, input derivatives."""

    fmi3 = False
    PREFIX = "fmi2"
    CALLS = _CALLS2

    def _instantiate(self, log_all: bool) -> None:
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: self._log(status, cat, msg))
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = callbacks  # keep the C callbacks alive as long as the instance
        self.fmu.instantiate(callbacks=callbacks, loggingOn=log_all)

    @staticmethod
    def _raw_calls(dll: ctypes.CDLL) -> SimpleNamespace:
        """The hot-path fmi2 functions without ctypes ``argtypes``, under their names without prefix."""
        return SimpleNamespace(**{op: _fresh(dll, name) for op, name in _CALLS2.items()})

    def _enter_initialization(self, start_time: float) -> None:
        c, d, no = self._c_ptr, ctypes.c_double, ctypes.c_int(0)
        self._check("fmi2SetupExperiment", self._fn("fmi2SetupExperiment")(c, no, d(0.0), d(start_time), no, d(0.0)))
        self._check("fmi2EnterInitializationMode", self._fn("fmi2EnterInitializationMode")(c))

    def _event_iteration(self) -> None:
        """The event iteration at initialization (none is expected of the tri-rotor)."""
        info = fmi2EventInfo()
        info.newDiscreteStatesNeeded = 1
        new_discrete_states = self._fn("fmi2NewDiscreteStates")
        while info.newDiscreteStatesNeeded:
            self._check("fmi2NewDiscreteStates", new_discrete_states(self._c_ptr, ctypes.byref(info)))
            if info.terminateSimulation:
                raise self.fail("fmi2NewDiscreteStates requested termination")

    def _input_derivatives(self):
        """fmi2SetRealInputDerivatives where the FMU interpolates inputs, else None."""
        return self._fn("fmi2SetRealInputDerivatives") if self.can_interpolate_inputs else None

    def _do_step(self) -> Callable[[float, float], None]:
        """``do_step(t, h)``: fmi2DoStep; Discard (the step ended early) names fmi2LastSuccessfulTime."""
        c, fail = self._c_ptr, self.fail
        do_step, status = self._fn("fmi2DoStep"), self._fn("fmi2GetRealStatus")
        t_arg, h_arg, yes, last, last_kind = (ctypes.c_double(0.0), ctypes.c_double(0.0), ctypes.c_int(1),
                                              ctypes.c_double(0.0), ctypes.c_int(2))  # fmi2LastSuccessfulTime

        def step(t: float, h: float) -> None:
            t_arg.value, h_arg.value = t, h
            st = do_step(c, t_arg, h_arg, yes)
            if st == 2:  # fmi2Discard: the step ended early (the pitch limit)
                status(c, last_kind, ctypes.byref(last))
                raise fail(f"fmi2DoStep({t:.6g}, {h:.6g}) ended early at fmi2LastSuccessfulTime = "
                           f"{last.value:.9g} s", st)
            if st > 1:
                raise fail(f"fmi2DoStep({t:.6g}, {h:.6g})", st)

        return step

    def native_handles(self) -> dict[str, int]:
        """Addresses for a compiled engine that calls this instance itself: ``component`` (the
        fmi2Component) and each fmi2 function of the loaded library, by its standard name."""
        out = {name: ctypes.cast(getattr(self.fmu.dll, name), ctypes.c_void_p).value for name in _CALLS2.values()}
        out["component"] = self._c
        return out


class Fmi3Calls(PlantFMU):
    """FMI 3.0: the logger at instantiation and debug-logging categories, fmi3EnterInitializationMode
    with the experiment, fmi3UpdateDiscreteStates, fmi3DoStep with early return, Float64 calls."""

    fmi3 = True
    PREFIX = "fmi3"
    CALLS = _CALLS3

    def _instantiate(self, log_all: bool) -> None:
        def logger3(env, status, category, message):
            self._log(status, category, message)

        self._logger_ref = logger3
        self.fmu.instantiate(loggingOn=True, logMessage=logger3, **self._FMI3_INSTANTIATE)
        if not log_all:  # FMI 3.0 logs only enabled categories: errors always, everything with log_all
            cats = (ctypes.c_char_p * 2)(b"logStatusError", b"logStatusDiscard")
            self.fmu.dll.fmi3SetDebugLogging(ctypes.c_void_p(self.fmu.component), ctypes.c_int(1),
                                             ctypes.c_size_t(2), cats)

    @staticmethod
    def _raw_calls(dll: ctypes.CDLL) -> SimpleNamespace:
        """The hot-path fmi3 functions under the FMI 2.0 names (fmi3SetFloat64 and fmi3GetFloat64 take
        the number of values as a fifth argument, equal to the number of value references here)."""
        raw = SimpleNamespace(**{op: _fresh(dll, name) for op, name in _CALLS3.items()})
        set_f64, get_f64 = raw.SetReal, raw.GetReal
        raw.SetReal = lambda c, vr, n, buf: set_f64(c, vr, n, buf, n)
        raw.GetReal = lambda c, vr, n, buf: get_f64(c, vr, n, buf, n)
        return raw

    def _enter_initialization(self, start_time: float) -> None:
        c, d, no = self._c_ptr, ctypes.c_double, ctypes.c_bool(False)
        self._check("fmi3EnterInitializationMode",
                    self._fn("fmi3EnterInitializationMode")(c, no, d(0.0), d(start_time), no, d(0.0)))

    def _event_iteration(self) -> None:
        """The event iteration at initialization (none is expected of the tri-rotor)."""
        flags = [ctypes.c_bool(True)] + [ctypes.c_bool(False) for _ in range(4)]
        next_time = ctypes.c_double(0.0)
        update = self._fn("fmi3UpdateDiscreteStates")
        while flags[0].value:
            st = update(self._c_ptr, *map(ctypes.byref, flags), ctypes.byref(next_time))
            self._check("fmi3UpdateDiscreteStates", st)
            if flags[1].value:
                raise self.fail("fmi3UpdateDiscreteStates requested termination")

    def _input_derivatives(self):
        """None: inputs are held over an FMI 3.0 step."""
        return None

    def _do_step(self) -> Callable[[float, float], None]:
        """``do_step(t, h)``: fmi3DoStep; an early return names lastSuccessfulTime."""
        c, fail = self._c_ptr, self.fail
        do_step = self._fn("fmi3DoStep")
        flags = [ctypes.c_bool(False) for _ in range(3)]  # eventHandlingNeeded, terminate, earlyReturn
        last = ctypes.c_double(0.0)
        t_arg, h_arg, yes = ctypes.c_double(0.0), ctypes.c_double(0.0), ctypes.c_bool(True)
        out_args = (*map(ctypes.byref, flags), ctypes.byref(last))

        def step(t: float, h: float) -> None:
            t_arg.value, h_arg.value = t, h
            st = do_step(c, t_arg, h_arg, yes, *out_args)
            if st <= 1 and (flags[2].value or flags[1].value):
                raise fail(f"fmi3DoStep({t:.6g}, {h:.6g}) returned early at lastSuccessfulTime = "
                           f"{last.value:.9g} s")
            if st > 1:
                raise fail(f"fmi3DoStep({t:.6g}, {h:.6g})", st)

        return step


class Fmi2ModelExchange(Fmi2Calls, ModelExchange):
    """An FMI 2.0 plant through Model Exchange (fmpy's FMU2Model)."""

    _FMPY_CLASS = FMU2Model


class Fmi2CoSimulation(Fmi2Calls, CoSimulation):
    """An FMI 2.0 plant through Co-Simulation (fmpy's FMU2Slave)."""

    _FMPY_CLASS = FMU2Slave


class Fmi3ModelExchange(Fmi3Calls, ModelExchange):
    """An FMI 3.0 plant through Model Exchange (fmpy's FMU3Model)."""

    _FMPY_CLASS = FMU3Model


class Fmi3CoSimulation(Fmi3Calls, CoSimulation):
    """An FMI 3.0 plant through Co-Simulation (fmpy's FMU3Slave)."""

    _FMPY_CLASS = FMU3Slave


#: (FMI major version, interface) -> adapter class.
_ADAPTERS: dict[tuple[str, str], type[PlantFMU]] = {
    ("2", "me"): Fmi2ModelExchange, ("2", "cs"): Fmi2CoSimulation,
    ("3", "me"): Fmi3ModelExchange, ("3", "cs"): Fmi3CoSimulation,
}

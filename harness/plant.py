"""The plant I/O: the FMU instance, its call sequence, and the fast raw calls of the sample loop.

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
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable, Sequence

from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (
    FMU2Model,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2EventInfo,
)
from fmpy.util import sha256_checksum

from trirotor.errors import EXIT_BAD_INPUT, EXIT_BUILD, TrirotorError

NX = 6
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


def resolve_fmu(path: Path | str | None = None) -> Path:
    """The plant FMU to use: ``path`` when given (it must be a file), else ours, built when needed.

    The one place that maps FMU problems to errors: FmuFileMissing (exit 2), FmuUnavailable (exit 3).
    """
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise FmuFileMissing(f"--fmu {path}: no such file")
        return path
    from trirotor.fmu_build import ensure_fmu

    try:
        return ensure_fmu()
    except Exception as exc:  # FmuBuildError, a missing compiler, an unwritable build folder
        raise FmuUnavailable(f"could not build the FMU: {exc}") from None


def open_plant(path: Path | str, instance_name: str = "plant") -> "PlantFMU":
    """Load and instantiate the plant FMU at ``path``; any failure (not a zip, a truncated or
    corrupted archive, a binary that does not load, a model description that is not ours) is
    FmuUnavailable (exit 3) with the file and the reason, never a traceback."""
    cwd = os.getcwd()
    try:
        return PlantFMU(path, instance_name)
    except Exception as exc:  # noqa: BLE001 - zipfile, XML, ctypes and fmpy errors alike
        raise FmuUnavailable(f"cannot load the FMU {path}: {type(exc).__name__}: {exc}") from None
    finally:
        # fmpy changes into the binary's folder to load it and stays there when loading fails;
        # that folder is removed with the extracted files.
        os.chdir(cwd)


def status_text(status: int) -> str:
    """``fmi2Error (3)`` style name of an fmi2Status."""
    return f"fmi2{_STATUS.get(status, 'Unknown')} ({status})"


class _RawFmi2:
    """The hot-path fmi2 functions without ctypes ``argtypes``: a call costs about 0.3 us instead of
    0.6 us, but every argument must already be a ctypes object. Each returns the fmi2Status."""

    NAMES = ("fmi2SetReal", "fmi2GetReal", "fmi2SetTime", "fmi2SetContinuousStates",
             "fmi2GetContinuousStates", "fmi2GetDerivatives", "fmi2CompletedIntegratorStep")

    def __init__(self, dll: ctypes.CDLL):
        for name in self.NAMES:
            fn = dll._FuncPtr((name, dll))  # a fresh pointer: the CDLL attribute carries argtypes
            fn.restype = ctypes.c_int
            setattr(self, name.removeprefix("fmi2"), fn)


class PlantFMU:
    """One instance of an FMI 2.0 Model Exchange plant, instantiated once and reset between runs.

    Variables are named as in the model description (``phi``, ``f1``, ``h_psi``, ``Ix``, ...).
    """

    def __init__(self, fmu_path: Path | str, instance_name: str = "plant", log_all: bool = False):
        self.fmu_path = Path(fmu_path)
        self.sha256 = sha256_checksum(self.fmu_path)
        md = read_model_description(self.fmu_path)
        if md.modelExchange is None:
            raise FmuError(f"{self.fmu_path}: the FMU has no Model Exchange interface")
        self.model_description = md
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        missing = [n for n in STATES + THRUSTS + TORQUES + EXTERNAL_TORQUES if n not in self.vr]
        if missing:
            raise FmuError(f"{self.fmu_path}: the FMU lacks the variables {', '.join(missing)}")
        self.needs_completed_integrator_step = bool(md.modelExchange.needsCompletedIntegratorStep)
        self.log: collections.deque[str] = collections.deque(maxlen=64)
        self._tmp = Path(tempfile.mkdtemp(prefix="trirotor-fmu-"))
        try:
            self._instantiate(md, instance_name, log_all)
        except BaseException:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise
        self._used = False  # configured at least once: reset before the next configuration
        self._initialized = False
        self._failed = False  # an FMI call failed: the instance is in Error until fmi2Reset
        self._closed = False

    def _instantiate(self, md, instance_name: str, log_all: bool) -> None:
        unzipdir = extract(str(self.fmu_path), unzipdir=str(self._tmp))

        # No fmpy logger proxy: it keeps one Python logger per process, so two instances' messages
        # would mix. Our FMU pre-formats its messages and escapes a literal '%' as '%%' and '#' as '##'.
        def _logger(env, instance, status, category, message):
            text = message.decode("utf-8", "replace").replace("%%", "%").replace("##", "#") if message else ""
            cat = category.decode("utf-8", "replace") if category else ""
            self.log.append(f"[{cat}] {text}" if cat else text)

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(_logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = callbacks  # keep the C callbacks alive as long as the instance
        self._logger_ref = _logger
        self.fmu = FMU2Model(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.modelExchange.modelIdentifier, instanceName=instance_name)
        self.fmu.instantiate(callbacks=callbacks, loggingOn=log_all)
        self._c = self.fmu.component
        self._raw = _RawFmi2(self.fmu.dll)
        self._c_ptr = ctypes.c_void_p(self._c)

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

    # -- slow path (set-up, tests) -----------------------------------------------------------------

    def set_reals(self, names: Sequence[str], values: Sequence[float]) -> None:
        """Set real variables by name."""
        for n, v in zip(names, values):
            if not math.isfinite(v):
                raise ValueError(f"non-finite value {v!r} for {n}")
        st = self._raw.SetReal(self._c_ptr, self._vrs(names), ctypes.c_size_t(len(names)),
                               (ctypes.c_double * len(names))(*values))
        self._check(f"fmi2SetReal({', '.join(names)})", st)

    def get_reals(self, names: Sequence[str]) -> list[float]:
        """Read real variables by name."""
        buf = (ctypes.c_double * len(names))()
        st = self._raw.GetReal(self._c_ptr, self._vrs(names), ctypes.c_size_t(len(names)), buf)
        self._check(f"fmi2GetReal({', '.join(names)})", st)
        return list(buf)

    def set_time(self, t: float) -> None:
        """fmi2SetTime [s]."""
        self._check(f"fmi2SetTime({t})", self._raw.SetTime(self._c_ptr, ctypes.c_double(t)))

    def derivatives_at(self, x: Sequence[float]) -> list[float]:
        """Set the continuous states and return the derivatives (at the time last set)."""
        xs, dx = (ctypes.c_double * NX)(*x), (ctypes.c_double * NX)()
        self._check("fmi2SetContinuousStates", self._raw.SetContinuousStates(self._c_ptr, xs, ctypes.c_size_t(NX)))
        self._check("fmi2GetDerivatives", self._raw.GetDerivatives(self._c_ptr, dx, ctypes.c_size_t(NX)))
        return list(dx)

    def states(self) -> list[float]:
        """The continuous states (phi, theta, psi [rad], their rates [rad/s])."""
        xs = (ctypes.c_double * NX)()
        self._check("fmi2GetContinuousStates", self._raw.GetContinuousStates(self._c_ptr, xs, ctypes.c_size_t(NX)))
        return list(xs)

    # -- call sequence ---------------------------------------------------------------------------

    def configure(self, params: dict[str, float], x0: Sequence[float], inputs: dict[str, float],
                  start_time: float = 0.0) -> None:
        """(Re)start the instance: reset, set parameters, start states and inputs (by name),
        initialize, and enter continuous-time mode at ``start_time`` [s]."""
        self.log.clear()
        dll = self.fmu.dll
        if self._used:
            self._check("fmi2Reset", dll.fmi2Reset(self._c))
        self._used = True
        self._failed = False
        self._initialized = False
        for name, value in params.items():
            self.set_reals([name], [value])
        self.set_reals(STATES, list(x0))
        for name, value in inputs.items():
            self.set_reals([name], [value])
        self._check("fmi2SetupExperiment", dll.fmi2SetupExperiment(self._c, 0, 0.0, start_time, 0, 0.0))
        self._check("fmi2EnterInitializationMode", dll.fmi2EnterInitializationMode(self._c))
        self._check("fmi2ExitInitializationMode", dll.fmi2ExitInitializationMode(self._c))
        self._initialized = True
        info = fmi2EventInfo()
        info.newDiscreteStatesNeeded = 1
        while info.newDiscreteStatesNeeded:  # event iteration at initialization (none expected)
            self._check("fmi2NewDiscreteStates", dll.fmi2NewDiscreteStates(self._c, ctypes.byref(info)))
            if info.terminateSimulation:
                raise self.fail("fmi2NewDiscreteStates requested termination")
        self._check("fmi2EnterContinuousTimeMode", dll.fmi2EnterContinuousTimeMode(self._c))

    # -- hot path --------------------------------------------------------------------------------

    def derivative_function(self, varying: Sequence[str]) -> Callable[..., list[float]]:
        """``derivs(t, x, values, same_time=False) -> dx``: the derivatives at (t, x) with the
        time-varying inputs ``varying`` set to ``values`` (a tuple; None: keep those last set).
        ``same_time``: time and inputs are those of the previous call, so neither is set again."""
        raw, c, fail = self._raw, self._c_ptr, self.fail
        set_time, set_real, set_states, get_derivs = raw.SetTime, raw.SetReal, raw.SetContinuousStates, raw.GetDerivatives
        nx = ctypes.c_size_t(NX)
        t_arg = ctypes.c_double(0.0)
        nd = len(varying)
        nd_arg = ctypes.c_size_t(nd)
        vr = self._vrs(varying)
        buf = (ctypes.c_double * max(nd, 1))()
        xs, dx = (ctypes.c_double * NX)(), (ctypes.c_double * NX)()

        def derivs(t: float, state, values, same_time: bool = False) -> list[float]:
            if not same_time:
                t_arg.value = t
                st = set_time(c, t_arg)
                if st > 1:
                    raise fail(f"fmi2SetTime({t})", st)
                if nd:
                    if values is not None:
                        buf[:nd] = values
                    st = set_real(c, vr, nd_arg, buf)
                    if st > 1:
                        raise fail("fmi2SetReal(disturbance)", st)
            xs[:] = state
            st = set_states(c, xs, nx)
            if st > 1:
                if not all(map(math.isfinite, state)):
                    raise NonFiniteState(f"the state became non-finite at t={t:.6g} s")
                raise fail(f"fmi2SetContinuousStates at t={t:.6g}", st)
            st = get_derivs(c, dx, nx)
            if st > 1:
                raise fail(f"fmi2GetDerivatives at t={t:.6g}", st)
            return dx[:]

        return derivs

    def real_setter(self, names: Sequence[str]) -> Callable[[float, Sequence[float]], None]:
        """``set(t, values)``: fmi2SetReal of ``names`` (``t`` [s] is for the error message)."""
        raw_set, c, fail = self._raw.SetReal, self._c_ptr, self.fail
        n = len(names)
        vr, n_arg, buf = self._vrs(names), ctypes.c_size_t(n), (ctypes.c_double * n)()
        label = f"fmi2SetReal({', '.join(names)})"

        def set_values(t: float, values: Sequence[float]) -> None:
            buf[:n] = values
            st = raw_set(c, vr, n_arg, buf)
            if st > 1:
                raise fail(f"{label} at t={t:.6g}", st)

        return set_values

    def real_getter(self, names: Sequence[str]) -> Callable[[], tuple[float, ...]]:
        """``get() -> values``: fmi2GetReal of ``names``."""
        raw_get, c, fail = self._raw.GetReal, self._c_ptr, self.fail
        n = len(names)
        vr, n_arg, buf = self._vrs(names), ctypes.c_size_t(n), (ctypes.c_double * n)()
        label = f"fmi2GetReal({', '.join(names)})"

        def get_values() -> tuple[float, ...]:
            st = raw_get(c, vr, n_arg, buf)
            if st > 1:
                raise fail(label, st)
            return tuple(buf)

        return get_values

    def completed_step_function(self) -> Callable[[float, Sequence[float]], None]:
        """``completed(t, x)``: hand the accepted state to the FMU, call fmi2CompletedIntegratorStep."""
        raw, c, fail = self._raw, self._c_ptr, self.fail
        t_arg, xs, nx = ctypes.c_double(0.0), (ctypes.c_double * NX)(), ctypes.c_size_t(NX)
        flags = (ctypes.c_int(0), ctypes.c_int(0))  # enterEventMode, terminateSimulation
        args = (c, ctypes.c_int(1), *map(ctypes.byref, flags))

        def completed(t: float, x: Sequence[float]) -> None:
            t_arg.value = t
            st = raw.SetTime(c, t_arg)
            if st > 1:
                raise fail(f"fmi2SetTime({t})", st)
            xs[:] = x
            st = raw.SetContinuousStates(c, xs, nx)
            if st > 1:
                if not all(map(math.isfinite, x)):
                    raise NonFiniteState(f"the state became non-finite at t={t:.6g} s")
                raise fail(f"fmi2SetContinuousStates at t={t:.6g}", st)
            st = raw.CompletedIntegratorStep(*args)
            if st > 1:
                raise fail("fmi2CompletedIntegratorStep", st)
            if flags[1].value:
                raise fail(f"the FMU requested termination at t={t:.6g} s")
            if flags[0].value:
                raise fail(f"the FMU requested event mode at t={t:.6g} s, which this master does "
                           "not support (the tri-rotor plant has no events)")

        return completed

    def native_handles(self) -> dict[str, int]:
        """Addresses for a compiled engine that calls this instance itself: ``component`` (the
        fmi2Component) and each fmi2 function of the loaded library, by its standard name."""
        names = ("fmi2SetReal", "fmi2GetReal", "fmi2SetTime", "fmi2SetContinuousStates",
                 "fmi2GetContinuousStates", "fmi2GetDerivatives", "fmi2CompletedIntegratorStep")
        out = {name: ctypes.cast(getattr(self.fmu.dll, name), ctypes.c_void_p).value for name in names}
        out["component"] = self._c
        return out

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
                self.fmu.dll.fmi2Terminate(self._c)
            self.fmu.freeInstance()
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self) -> "PlantFMU":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

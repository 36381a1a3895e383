"""The plant FMU seen from the master: loading, the FMI 2.0 ME call sequence, and fast raw calls.

fmpy does the loading (extract, read the model description, bind the library). The inner loop calls
the library's functions directly through ctypes with preallocated buffers, because fmpy's wrappers
cost about 40 % more per call and the master makes ~16 calls per sample.
"""

from __future__ import annotations

import collections
import ctypes
import hashlib
import math
import shutil
import tempfile
from pathlib import Path
from typing import Sequence

from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Model,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2EventInfo,
)
from fmpy import calloc, free

# Value references, fixed by fmu_src/config.h (docs/fmu.md).
VR_STATES = (0, 1, 2, 3, 4, 5)
VR_THRUST = (12, 13, 14)
VR_ALPHA = 15
VR_TAU_D = (16, 17, 18)
VR_H = (19, 20, 21)
VR_TAU = (22, 23, 24)
VR_RATES = (25, 26, 27)
VR_PARAMS = {"Ix": 28, "Iy": 29, "Iz": 30, "l1": 31, "l2": 32, "l3": 33, "pitch_limit": 34}
VR_INPUTS = {"h_phi": 19, "h_theta": 20, "h_psi": 21, "tau_d_phi": 16, "tau_d_theta": 17, "tau_d_psi": 18}
NX = 6

_OK_OR_WARNING = 1  # fmi2OK = 0, fmi2Warning = 1


class FmuError(RuntimeError):
    """An FMI call returned Error/Fatal (or Discard). The message carries the FMU's own log lines."""


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 16), b""):
            h.update(block)
    return h.hexdigest()


class RawFmi2:
    """The hot-path fmi2 functions without ctypes ``argtypes``: a call costs about 0.3 us instead of
    0.6 us, but every argument must already be a ctypes object (c_void_p component, c_size_t counts,
    c_double time, ctypes arrays). Each returns the fmi2Status as an int."""

    NAMES = ("fmi2SetReal", "fmi2GetReal", "fmi2SetTime", "fmi2SetContinuousStates",
             "fmi2GetContinuousStates", "fmi2GetDerivatives", "fmi2CompletedIntegratorStep")

    def __init__(self, dll: ctypes.CDLL):
        for name in self.NAMES:
            fn = dll._FuncPtr((name, dll))  # a fresh pointer: the CDLL attribute carries argtypes
            fn.restype = ctypes.c_int
            setattr(self, name.removeprefix("fmi2"), fn)


def _completed_step_not_needed(unzipdir: Path) -> bool:
    """The FMI 2.0 ModelExchange flag completedIntegratorStepNotNeeded (fmpy 0.3 does not parse it)."""
    import xml.etree.ElementTree as ET

    me = ET.parse(unzipdir / "modelDescription.xml").getroot().find("ModelExchange")
    return me is not None and me.get("completedIntegratorStepNotNeeded", "false") in ("true", "1")


class PlantFMU:
    """One instance of TriRotorAttitude.fmu, instantiated once and reset between runs.

    ``configure(params, x0, alpha)`` brings the instance into continuous-time mode with the given
    parameters and initial state; ``rhs``-level calls are on the raw ctypes functions.
    """

    def __init__(self, fmu_path: Path | str, instance_name: str = "plant", log_all: bool = False):
        self.fmu_path = Path(fmu_path)
        self.sha256 = sha256_of(self.fmu_path)
        self._tmp = Path(tempfile.mkdtemp(prefix="trirotor-fmu-"))
        unzipdir = extract(str(self.fmu_path), unzipdir=str(self._tmp))
        md = read_model_description(self.fmu_path)
        if md.modelExchange is None:
            raise FmuError(f"{self.fmu_path}: the FMU has no Model Exchange interface")
        self.model_description = md
        self.needs_completed_integrator_step = not _completed_step_not_needed(Path(unzipdir))
        self.log: collections.deque[str] = collections.deque(maxlen=64)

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

        self.fmu = FMU2Model(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.modelExchange.modelIdentifier,
            instanceName=instance_name,
        )
        self.fmu.instantiate(callbacks=callbacks, loggingOn=log_all)
        self.c = self.fmu.component
        dll = self.fmu.dll
        self.f_set_real = dll.fmi2SetReal
        self.f_get_real = dll.fmi2GetReal
        self.f_set_time = dll.fmi2SetTime
        self.f_set_states = dll.fmi2SetContinuousStates
        self.f_get_states = dll.fmi2GetContinuousStates
        self.f_get_derivatives = dll.fmi2GetDerivatives
        self.f_completed_step = dll.fmi2CompletedIntegratorStep
        self.raw = RawFmi2(dll)
        self.c_ptr = ctypes.c_void_p(self.c)
        self._used = False  # configured at least once: reset before the next configuration
        self._initialized = False
        self._failed = False  # an FMI call failed: the instance is in Error until fmi2Reset
        self._closed = False

    # -- helpers -------------------------------------------------------------------------------

    def fail(self, what: str, status: int) -> FmuError:
        """Build an FmuError for a failed call, with the FMU's last log lines."""
        self._failed = True
        tail = "; ".join(list(self.log)[-3:])
        return FmuError(f"{what} returned status {status}" + (f": {tail}" if tail else ""))

    def _check(self, what: str, status: int) -> None:
        if status > _OK_OR_WARNING:
            raise self.fail(what, status)

    @staticmethod
    def vr_array(vrs: Sequence[int]) -> ctypes.Array:
        return (ctypes.c_uint * len(vrs))(*vrs)

    def set_reals(self, vrs: Sequence[int], values: Sequence[float]) -> None:
        """Set real variables by value reference (slow path; for setup)."""
        for v in values:
            if not math.isfinite(v):
                raise ValueError(f"non-finite value {v!r} for value references {list(vrs)}")
        st = self.f_set_real(self.c, self.vr_array(vrs), len(vrs), (ctypes.c_double * len(vrs))(*values))
        self._check(f"fmi2SetReal{tuple(vrs)}", st)

    def get_reals(self, vrs: Sequence[int]) -> list[float]:
        buf = (ctypes.c_double * len(vrs))()
        st = self.f_get_real(self.c, self.vr_array(vrs), len(vrs), buf)
        self._check(f"fmi2GetReal{tuple(vrs)}", st)
        return list(buf)

    # -- call sequence -------------------------------------------------------------------------

    def configure(self, params: dict[str, float], x0: Sequence[float], inputs: dict[int, float],
                  start_time: float = 0.0) -> None:
        """(Re)start the instance: reset, set parameters, start states and inputs, initialize, and
        enter continuous-time mode at ``start_time`` [s]."""
        self.log.clear()
        dll = self.fmu.dll
        if self._used:
            self._check("fmi2Reset", dll.fmi2Reset(self.c))
        self._used = True
        self._failed = False
        self._initialized = False
        for name, value in params.items():
            self.set_reals([VR_PARAMS[name]], [value])
        self.set_reals(VR_STATES, list(x0))
        for vr, value in inputs.items():
            self.set_reals([vr], [value])
        self._check("fmi2SetupExperiment", dll.fmi2SetupExperiment(self.c, 0, 0.0, start_time, 0, 0.0))
        self._check("fmi2EnterInitializationMode", dll.fmi2EnterInitializationMode(self.c))
        self._check("fmi2ExitInitializationMode", dll.fmi2ExitInitializationMode(self.c))
        self._initialized = True
        info = fmi2EventInfo()
        info.newDiscreteStatesNeeded = 1
        while info.newDiscreteStatesNeeded:  # event iteration at initialization (none expected)
            self._check("fmi2NewDiscreteStates", dll.fmi2NewDiscreteStates(self.c, ctypes.byref(info)))
            if info.terminateSimulation:
                raise self.fail("fmi2NewDiscreteStates requested termination", 0)
        self._check("fmi2EnterContinuousTimeMode", dll.fmi2EnterContinuousTimeMode(self.c))

    def close(self) -> None:
        """Free the instance, unload the library and remove the extracted files."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._initialized and not self._failed:
                self.fmu.dll.fmi2Terminate(self.c)
            self.fmu.freeInstance()
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self) -> "PlantFMU":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

"""Helpers shared by the FMU tests (tests/test_fmu_*.py).

The FMU is built once per test session into a temporary folder (``built_fmu``), extracted once
(``unzipped``); ``Instance`` drives one FMI 2.0 instance through the raw ctypes functions so a
test sees the status codes and the log lines the FMU produced.
"""

from __future__ import annotations

import atexit
import ctypes
import functools
import math
import shutil
import tempfile
from pathlib import Path
from typing import Sequence

from fmpy import extract
from fmpy.fmi2 import (
    FMU2Model,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2EventInfo,
)
from fmpy import calloc, free

from trirotor.fmu_build import build_fmu

REPO_ROOT = Path(__file__).resolve().parents[1]
GUID = "{d522ec3b-47d6-48dc-b413-c16f01d79cd1}"
MODEL_IDENTIFIER = "TriRotorAttitude"

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
MODEL_EXCHANGE, CO_SIMULATION = 0, 1

NAMES = ["phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot",
         "der(phi)", "der(theta)", "der(psi)", "der(phi_dot)", "der(theta_dot)", "der(psi_dot)",
         "f1", "f2", "f3", "alpha", "tau_d_phi", "tau_d_theta", "tau_d_psi",
         "h_phi", "h_theta", "h_psi", "tau_phi", "tau_theta", "tau_psi", "p", "q", "r",
         "Ix", "Iy", "Iz", "l1", "l2", "l3", "pitch_limit"]
VR = {name: i for i, name in enumerate(NAMES)}
STATES = [0, 1, 2, 3, 4, 5]
DERIVATIVES = [6, 7, 8, 9, 10, 11]

PARAMS = {"Ix": 0.111132, "Iy": 0.13282, "Iz": 0.249039, "l1": 0.275, "l2": 0.42, "l3": 0.52,
          "pitch_limit": math.radians(89.0)}
ALPHA_DEFAULT = math.pi / 6


@functools.cache
def built_fmu() -> Path:
    """Build the FMU once per session into a fresh temporary folder."""
    folder = Path(tempfile.mkdtemp(prefix="trirotor-fmu-tests-"))
    atexit.register(shutil.rmtree, folder, True)
    return build_fmu(folder, force=True)


@functools.cache
def unzipped() -> Path:
    folder = Path(tempfile.mkdtemp(prefix="trirotor-fmu-unzipped-"))
    atexit.register(shutil.rmtree, folder, True)
    extract(str(built_fmu()), unzipdir=str(folder))
    return folder


def library_path() -> Path:
    return unzipped() / "binaries" / "linux64" / f"{MODEL_IDENTIFIER}.so"


def load(unzipdir: Path | None = None, name: str = "test") -> FMU2Model:
    """Load the binary with fmpy (this also sets argtypes/restype on the ctypes functions)."""
    return FMU2Model(guid=GUID, unzipDirectory=str(unzipdir or unzipped()),
                     modelIdentifier=MODEL_IDENTIFIER, instanceName=name)


class Callbacks:
    """fmi2CallbackFunctions whose logger records (environment, instance, status, category, text).

    fmpy's native logger proxy is not used: it keeps one Python logger per process, so with two
    instances alive every message would land in the last one's list. The FMU hands over messages
    as printf format strings without arguments (a literal '%' doubled), so "%%" -> "%" is all
    the formatting they need.
    """

    def __init__(self, environment: int | None = None) -> None:
        self.records: list[tuple[int | None, str, int, str, str]] = []

        def logger(env, instance, status, category, message):
            self.records.append((env, (instance or b"").decode(), status, (category or b"").decode(),
                                 (message or b"").decode("utf-8", "replace").replace("%%", "%")))

        self._logger = logger
        self.struct = fmi2CallbackFunctions()
        self.struct.logger = fmi2CallbackLoggerTYPE(logger)
        self.struct.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.struct.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.struct.componentEnvironment = environment

    @property
    def messages(self) -> list[str]:
        return [r[4] for r in self.records]

    def text(self) -> str:
        return "\n".join(self.messages)


class Instance:
    """One FMI 2.0 ME instance, called through raw ctypes functions (statuses, no exceptions)."""

    def __init__(self, name: str = "test", logging_on: bool = False, environment: int | None = None,
                 model: FMU2Model | None = None) -> None:
        self.model = model or load(name=name)
        self.dll = self.model.dll
        self.callbacks = Callbacks(environment)
        self.c = self.dll.fmi2Instantiate(name.encode(), MODEL_EXCHANGE, GUID.encode(),
                                          unzipped().as_uri().encode(),
                                          ctypes.byref(self.callbacks.struct), 0, int(logging_on))
        assert self.c, f"fmi2Instantiate returned NULL: {self.callbacks.text()}"
        self.model.component = self.c

    # raw calls --------------------------------------------------------------------------------
    def call(self, function: str, *args) -> int:
        return getattr(self.dll, function)(self.c, *args)

    def set_real(self, vrs: Sequence[int], values: Sequence[float]) -> int:
        n = len(vrs)
        return self.call("fmi2SetReal", (ctypes.c_uint * n)(*vrs), n, (ctypes.c_double * n)(*values))

    def get_real(self, vrs: Sequence[int]) -> tuple[int, list[float]]:
        n = len(vrs)
        buf = (ctypes.c_double * n)()
        status = self.call("fmi2GetReal", (ctypes.c_uint * n)(*vrs), n, buf)
        return status, list(buf)

    def set(self, **values: float) -> int:
        return self.set_real([VR[k] for k in values], list(values.values()))

    def get(self, *names: str) -> list[float]:
        status, values = self.get_real([VR[n] for n in names])
        assert status == OK, self.callbacks.text()
        return values

    def set_states(self, x: Sequence[float]) -> int:
        return self.call("fmi2SetContinuousStates", (ctypes.c_double * len(x))(*x), len(x))

    def get_states(self) -> list[float]:
        buf = (ctypes.c_double * 6)()
        assert self.call("fmi2GetContinuousStates", buf, 6) == OK, self.callbacks.text()
        return list(buf)

    def derivatives(self) -> tuple[int, list[float]]:
        buf = (ctypes.c_double * 6)()
        status = self.call("fmi2GetDerivatives", buf, 6)
        return status, list(buf)

    # call sequence ----------------------------------------------------------------------------
    def initialize(self, start_time: float = 0.0) -> None:
        assert self.call("fmi2SetupExperiment", 0, 0.0, start_time, 0, 0.0) == OK, self.callbacks.text()
        assert self.call("fmi2EnterInitializationMode") == OK, self.callbacks.text()
        assert self.call("fmi2ExitInitializationMode") == OK, self.callbacks.text()

    def to_continuous_time(self, start_time: float = 0.0) -> None:
        self.initialize(start_time)
        info = fmi2EventInfo()
        assert self.call("fmi2NewDiscreteStates", ctypes.byref(info)) == OK, self.callbacks.text()
        assert not info.newDiscreteStatesNeeded and not info.terminateSimulation
        assert self.call("fmi2EnterContinuousTimeMode") == OK, self.callbacks.text()

    def close(self) -> None:
        if self.c:
            self.dll.fmi2FreeInstance(self.c)
            self.c = None
            self.model.freeLibrary()

    def __enter__(self) -> "Instance":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

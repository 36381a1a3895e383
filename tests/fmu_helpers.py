"""Helpers shared by the FMU tests (tests/test_fmu_*.py).

Each FMU (``fmi2``: TriRotorAttitude.fmu, ``fmi3``: TriRotorAttitude-fmi3.fmu) is built once per test
session into a temporary folder (``built_fmu``) and extracted once (``unzipped``). ``Instance`` (FMI 2.0)
and ``Instance3`` (FMI 3.0) drive one instance, Model Exchange or Co-Simulation, through the raw ctypes
functions, so a test sees the status codes and the log lines the FMU produced; both have the same
methods, so ``make_instance(version, interface)`` gives tests one interface to all four.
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

from fmpy import calloc, extract, free
from fmpy.fmi2 import (
    FMU2Model,
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2EventInfo,
)
from fmpy.fmi3 import FMU3Model, FMU3Slave, fmi3IntermediateUpdateCallback, fmi3LogMessageCallback

from trirotor.fmi.fmu_build import build_fmu

REPO_ROOT = Path(__file__).resolve().parents[1]
GUID = "{d522ec3b-47d6-48dc-b413-c16f01d79cd1}"
MODEL_IDENTIFIER = "TriRotorAttitude"
VERSIONS = ("fmi2", "fmi3")
INTERFACES = ("me", "cs")
COMBINATIONS = [(v, i) for v in VERSIONS for i in INTERFACES]
PLATFORM_DIR = {"fmi2": "linux64", "fmi3": "x86_64-linux"}

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
MODEL_EXCHANGE, CO_SIMULATION = 0, 1
# fmi2StatusKind
DO_STEP_STATUS, PENDING_STATUS, LAST_SUCCESSFUL_TIME, TERMINATED = 0, 1, 2, 3

NAMES = ["phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot",
         "der(phi)", "der(theta)", "der(psi)", "der(phi_dot)", "der(theta_dot)", "der(psi_dot)",
         "f1", "f2", "f3", "alpha", "tau_d_phi", "tau_d_theta", "tau_d_psi",
         "h_phi", "h_theta", "h_psi", "tau_phi", "tau_theta", "tau_psi", "p", "q", "r",
         "Ix", "Iy", "Iz", "l1", "l2", "l3", "pitch_limit", "cs_max_step", "time",
         "f_min", "f_max", "tau_motor", "alpha_min", "alpha_max", "alpha_rate_max", "tau_servo",
         "f1_applied", "f2_applied", "f3_applied", "alpha_applied",
         "f1_motor", "f2_motor", "f3_motor", "alpha_servo",
         "der(f1_motor)", "der(f2_motor)", "der(f3_motor)", "der(alpha_servo)",
         "phi_0", "theta_0", "psi_0", "phi_dot_0", "theta_dot_0", "psi_dot_0"]
VR = {name: i for i, name in enumerate(NAMES)}
NX = 10  # 6 attitude states, then the 4 actuator states
STATES = [0, 1, 2, 3, 4, 5]  # the attitude states (settable start values)
INITIAL_STATE_PARAM_VRS = [VR[f"{NAMES[i]}_0"] for i in range(6)]  # phi_0 .. psi_dot_0
ACTUATOR_STATES = [48, 49, 50, 51]  # f1_motor, f2_motor, f3_motor, alpha_servo (initial = calculated)
ALL_STATES = STATES + ACTUATOR_STATES  # the state vector's order
DERIVATIVES = [6, 7, 8, 9, 10, 11]
ACTUATOR_DERIVATIVES = [52, 53, 54, 55]
ALL_DERIVATIVES = DERIVATIVES + ACTUATOR_DERIVATIVES
INPUTS = list(range(12, 22))
OUTPUTS = [0, 1, 2, 3, 4, 5, 22, 23, 24, 25, 26, 27]
APPLIED = [44, 45, 46, 47]  # f1_applied, f2_applied, f3_applied, alpha_applied
ALL_OUTPUTS = OUTPUTS + APPLIED
PARAM_VRS = list(range(28, 34))
ACTUATOR_PARAM_VRS = list(range(37, 44))  # f_min .. tau_servo
INF = math.inf
#: The ideal actuators (the defaults).
ACTUATOR_DEFAULTS = {"f_min": -INF, "f_max": INF, "tau_motor": 0.0, "alpha_min": -INF, "alpha_max": INF,
                     "alpha_rate_max": INF, "tau_servo": 0.0}

PARAMS = {"Ix": 0.111132, "Iy": 0.13282, "Iz": 0.249039, "l1": 0.275, "l2": 0.42, "l3": 0.52,
          "pitch_limit": math.radians(89.0)}
ALPHA_DEFAULT = math.pi / 6
CS_MAX_STEP_DEFAULT = 0.005


@functools.cache
def built_fmu(variant: str = "fmi2") -> Path:
    """Build an FMU once per session into a fresh temporary folder."""
    folder = Path(tempfile.mkdtemp(prefix=f"trirotor-fmu-tests-{variant}-"))
    atexit.register(shutil.rmtree, folder, True)
    return build_fmu(folder, force=True, variant=variant)


@functools.cache
def unzipped(variant: str = "fmi2") -> Path:
    folder = Path(tempfile.mkdtemp(prefix=f"trirotor-fmu-unzipped-{variant}-"))
    atexit.register(shutil.rmtree, folder, True)
    extract(str(built_fmu(variant)), unzipdir=str(folder))
    return folder


def library_path(variant: str = "fmi2") -> Path:
    return unzipped(variant) / "binaries" / PLATFORM_DIR[variant] / f"{MODEL_IDENTIFIER}.so"


def load(unzipdir: Path | None = None, name: str = "test", interface: str = "me"):
    """Load the FMI 2.0 binary with fmpy (this also sets argtypes/restype on the ctypes functions)."""
    cls = FMU2Model if interface == "me" else FMU2Slave
    return cls(guid=GUID, unzipDirectory=str(unzipdir or unzipped("fmi2")), modelIdentifier=MODEL_IDENTIFIER,
               instanceName=name)


def load3(unzipdir: Path | None = None, name: str = "test", interface: str = "me"):
    """Load the FMI 3.0 binary with fmpy."""
    cls = FMU3Model if interface == "me" else FMU3Slave
    kwargs = dict(guid=GUID, unzipDirectory=str(unzipdir or unzipped("fmi3")), modelIdentifier=MODEL_IDENTIFIER)
    return cls(instanceName=name, **kwargs)


def _text(message: bytes | None) -> str:
    return (message or b"").decode("utf-8", "replace")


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
            self.records.append((env, (instance or b"").decode(), status, _text(category),
                                 _text(message).replace("%%", "%")))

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


class Logger3:
    """An fmi3LogMessageCallback recording (environment, instance name '', status, category, text)."""

    def __init__(self) -> None:
        self.records: list[tuple[int | None, str, int, str, str]] = []

        def log(env, status, category, message):
            self.records.append((env, "", status, _text(category), _text(message)))

        self.callback = fmi3LogMessageCallback(log)

    @property
    def messages(self) -> list[str]:
        return [r[4] for r in self.records]

    def text(self) -> str:
        return "\n".join(self.messages)


def _doubles(values: Sequence[float]) -> ctypes.Array:
    return (ctypes.c_double * len(values))(*values)


def _vrs(vrs: Sequence[int]) -> ctypes.Array:
    return (ctypes.c_uint * len(vrs))(*vrs)


class _Common:
    """Methods both versions share (they differ only in the raw calls below)."""

    version: str
    interface: str

    def set(self, **values: float) -> int:
        return self.set_real([VR[k] for k in values], list(values.values()))

    def get(self, *names: str) -> list[float]:
        status, values = self.get_real([VR[n] for n in names])
        assert status == OK, self.callbacks.text()
        return values

    def _state_vector(self, x: Sequence[float]) -> tuple[ctypes.Array, int]:
        """(x, nx) for SetContinuousStates: 6 attitude states are completed with the FMU's current
        actuator states (so attitude-only tests need not carry them); any other length is passed on."""
        x = list(x)
        if len(x) == len(STATES):
            buf = (ctypes.c_double * NX)()
            if self.call(f"{self.version}GetContinuousStates", buf, NX) == OK:
                x += list(buf)[len(STATES):]
        return _doubles(x), len(x)

    def last_error(self) -> str:
        errors = [r for r in self.callbacks.records if r[2] == ERROR]
        assert errors, "no error was logged"
        return errors[-1][4]

    def directional(self, unknowns: Sequence[int], knowns: Sequence[int], seed: Sequence[float]):
        out = (ctypes.c_double * max(len(unknowns), 1))()
        status = self._directional(_vrs(unknowns), len(unknowns), _vrs(knowns), len(knowns), _doubles(seed),
                                   len(seed), out, len(unknowns))
        return status, list(out)[:len(unknowns)]

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Instance(_Common):
    """One FMI 2.0 instance (Model Exchange or Co-Simulation), called through raw ctypes functions."""

    version = "fmi2"

    def __init__(self, name: str = "test", logging_on: bool = False, environment: int | None = None,
                 model=None, interface: str = "me") -> None:
        self.interface = interface
        self.model = model or load(name=name, interface=interface)
        self.dll = self.model.dll
        self.callbacks = Callbacks(environment)
        fmu_type = MODEL_EXCHANGE if interface == "me" else CO_SIMULATION
        self.c = self.dll.fmi2Instantiate(name.encode(), fmu_type, GUID.encode(),
                                          unzipped("fmi2").as_uri().encode(),
                                          ctypes.byref(self.callbacks.struct), 0, int(logging_on))
        assert self.c, f"fmi2Instantiate returned NULL: {self.callbacks.text()}"
        self.model.component = self.c

    # raw calls --------------------------------------------------------------------------------
    def call(self, function: str, *args) -> int:
        # c_void_p: functions of the other interface have no argtypes in fmpy (a bare int would be cut to 32 bits)
        return getattr(self.dll, function)(ctypes.c_void_p(self.c), *args)

    def set_real(self, vrs: Sequence[int], values: Sequence[float]) -> int:
        n = len(vrs)
        return self.call("fmi2SetReal", _vrs(vrs), n, _doubles(values))

    def get_real(self, vrs: Sequence[int]) -> tuple[int, list[float]]:
        n = len(vrs)
        buf = (ctypes.c_double * n)()
        status = self.call("fmi2GetReal", _vrs(vrs), n, buf)
        return status, list(buf)

    def set_states(self, x: Sequence[float]) -> int:
        return self.call("fmi2SetContinuousStates", *self._state_vector(x))

    def get_states(self) -> list[float]:
        buf = (ctypes.c_double * NX)()
        assert self.call("fmi2GetContinuousStates", buf, NX) == OK, self.callbacks.text()
        return list(buf)

    def derivatives(self) -> tuple[int, list[float]]:
        buf = (ctypes.c_double * NX)()
        status = self.call("fmi2GetDerivatives", buf, NX)
        return status, list(buf)

    def _directional(self, unknowns, n_unknowns, knowns, n_knowns, seed, n_seed, out, n_out) -> int:
        assert n_seed == n_knowns and n_out == n_unknowns
        return self.call("fmi2GetDirectionalDerivative", unknowns, n_unknowns, knowns, n_knowns, seed, out)

    def do_step(self, t: float, h: float) -> tuple[int, bool, float]:
        """fmi2DoStep; returns (status, ended early, time reached)."""
        status = self.call("fmi2DoStep", ctypes.c_double(t), ctypes.c_double(h), 1)
        if status == DISCARD:
            last = ctypes.c_double()
            assert self.call("fmi2GetRealStatus", LAST_SUCCESSFUL_TIME, ctypes.byref(last)) == OK
            return status, True, last.value
        return status, False, t + h

    def set_input_derivatives(self, vrs: Sequence[int], values: Sequence[float]) -> int:
        n = len(vrs)
        return self.call("fmi2SetRealInputDerivatives", _vrs(vrs), n, (ctypes.c_int * n)(*([1] * n)),
                         _doubles(values))

    # FMU state --------------------------------------------------------------------------------
    def get_state(self, state: ctypes.c_void_p | None = None) -> ctypes.c_void_p:
        state = state or ctypes.c_void_p()
        assert self.call("fmi2GetFMUstate", ctypes.byref(state)) == OK, self.callbacks.text()
        return state

    def set_state(self, state: ctypes.c_void_p) -> int:
        return self.call("fmi2SetFMUstate", state)

    def free_state(self, state: ctypes.c_void_p) -> int:
        return self.call("fmi2FreeFMUstate", ctypes.byref(state))

    def serialize(self, state: ctypes.c_void_p) -> bytes:
        size = ctypes.c_size_t()
        assert self.call("fmi2SerializedFMUstateSize", state, ctypes.byref(size)) == OK
        buf = ctypes.create_string_buffer(size.value)
        assert self.call("fmi2SerializeFMUstate", state, buf, size) == OK
        return buf.raw

    def deserialize(self, data: bytes) -> tuple[int, ctypes.c_void_p]:
        state = ctypes.c_void_p()
        status = self.call("fmi2DeSerializeFMUstate", ctypes.create_string_buffer(data, len(data)), len(data),
                           ctypes.byref(state))
        return status, state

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

    def start(self, start_time: float = 0.0) -> None:
        """Continuous-Time Mode (ME) or stepComplete (CS)."""
        if self.interface == "me":
            self.to_continuous_time(start_time)
        else:
            self.initialize(start_time)

    def close(self) -> None:
        if self.c:
            self.dll.fmi2FreeInstance(self.c)
            self.c = None
            self.model.freeLibrary()


class Instance3(_Common):
    """One FMI 3.0 instance (Model Exchange or Co-Simulation), called through raw ctypes functions.

    Logging is on by default: FMI 3.0 logs only in enabled categories."""

    version = "fmi3"

    def __init__(self, name: str = "test", logging_on: bool = True, model=None, interface: str = "me",
                 early_return_allowed: bool = True, event_mode_used: bool = False) -> None:
        self.interface = interface
        self.model = model or load3(name=name, interface=interface)
        self.dll = self.model.dll
        self.callbacks = Logger3()
        resources = (unzipped("fmi3") / "resources").as_posix().encode()
        if interface == "me":
            self.c = self.dll.fmi3InstantiateModelExchange(name.encode(), GUID.encode(), resources, False,
                                                           logging_on, None, self.callbacks.callback)
        else:
            self._intermediate = fmi3IntermediateUpdateCallback()
            self.c = self.dll.fmi3InstantiateCoSimulation(
                name.encode(), GUID.encode(), resources, False, logging_on, event_mode_used,
                early_return_allowed, (ctypes.c_uint * 0)(), 0, None, self.callbacks.callback, self._intermediate)
        assert self.c, f"fmi3Instantiate returned NULL: {self.callbacks.text()}"
        self.model.component = self.c

    def call(self, function: str, *args) -> int:
        # c_void_p: functions of the other interface have no argtypes in fmpy (a bare int would be cut to 32 bits)
        return getattr(self.dll, function)(ctypes.c_void_p(self.c), *args)

    def set_real(self, vrs: Sequence[int], values: Sequence[float]) -> int:
        n = len(vrs)
        return self.call("fmi3SetFloat64", _vrs(vrs), n, _doubles(values), n)

    def get_real(self, vrs: Sequence[int]) -> tuple[int, list[float]]:
        n = len(vrs)
        buf = (ctypes.c_double * n)()
        status = self.call("fmi3GetFloat64", _vrs(vrs), n, buf, n)
        return status, list(buf)

    def set_states(self, x: Sequence[float]) -> int:
        return self.call("fmi3SetContinuousStates", *self._state_vector(x))

    def get_states(self) -> list[float]:
        buf = (ctypes.c_double * NX)()
        assert self.call("fmi3GetContinuousStates", buf, NX) == OK, self.callbacks.text()
        return list(buf)

    def derivatives(self) -> tuple[int, list[float]]:
        buf = (ctypes.c_double * NX)()
        status = self.call("fmi3GetContinuousStateDerivatives", buf, NX)
        return status, list(buf)

    def _directional(self, unknowns, n_unknowns, knowns, n_knowns, seed, n_seed, out, n_out) -> int:
        return self.call("fmi3GetDirectionalDerivative", unknowns, n_unknowns, knowns, n_knowns, seed, n_seed,
                         out, n_out)

    def adjoint(self, unknowns: Sequence[int], knowns: Sequence[int], seed: Sequence[float]):
        out = (ctypes.c_double * max(len(knowns), 1))()
        status = self.call("fmi3GetAdjointDerivative", _vrs(unknowns), len(unknowns), _vrs(knowns), len(knowns),
                           _doubles(seed), len(seed), out, len(knowns))
        return status, list(out)[:len(knowns)]

    def do_step_full(self, t: float, h: float) -> tuple[int, bool, bool, bool, float]:
        """fmi3DoStep: (status, eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime)."""
        flags = [ctypes.c_bool() for _ in range(3)]
        last = ctypes.c_double()
        status = self.call("fmi3DoStep", ctypes.c_double(t), ctypes.c_double(h), True,
                           *map(ctypes.byref, flags), ctypes.byref(last))
        return status, flags[0].value, flags[1].value, flags[2].value, last.value

    def do_step(self, t: float, h: float) -> tuple[int, bool, float]:
        status, _, _, early, last = self.do_step_full(t, h)
        return status, early, last

    # FMU state --------------------------------------------------------------------------------
    def get_state(self, state: ctypes.c_void_p | None = None) -> ctypes.c_void_p:
        state = state or ctypes.c_void_p()
        assert self.call("fmi3GetFMUState", ctypes.byref(state)) == OK, self.callbacks.text()
        return state

    def set_state(self, state: ctypes.c_void_p) -> int:
        return self.call("fmi3SetFMUState", state)

    def free_state(self, state: ctypes.c_void_p) -> int:
        return self.call("fmi3FreeFMUState", ctypes.byref(state))

    def serialize(self, state: ctypes.c_void_p) -> bytes:
        size = ctypes.c_size_t()
        assert self.call("fmi3SerializedFMUStateSize", state, ctypes.byref(size)) == OK
        buf = (ctypes.c_uint8 * size.value)()
        assert self.call("fmi3SerializeFMUState", state, buf, size) == OK
        return bytes(buf)

    def deserialize(self, data: bytes) -> tuple[int, ctypes.c_void_p]:
        state = ctypes.c_void_p()
        status = self.call("fmi3DeserializeFMUState", (ctypes.c_uint8 * len(data))(*data), len(data),
                           ctypes.byref(state))
        return status, state

    # call sequence ----------------------------------------------------------------------------
    def initialize(self, start_time: float = 0.0) -> None:
        assert self.call("fmi3EnterInitializationMode", False, 0.0, start_time, False, 0.0) == OK, \
            self.callbacks.text()
        assert self.call("fmi3ExitInitializationMode") == OK, self.callbacks.text()

    def to_continuous_time(self, start_time: float = 0.0) -> None:
        self.initialize(start_time)
        flags = [ctypes.c_bool() for _ in range(5)]
        t_next = ctypes.c_double()
        assert self.call("fmi3UpdateDiscreteStates", *map(ctypes.byref, flags), ctypes.byref(t_next)) == OK
        assert not flags[0].value and not flags[1].value
        assert self.call("fmi3EnterContinuousTimeMode") == OK, self.callbacks.text()

    def start(self, start_time: float = 0.0) -> None:
        """Continuous-Time Mode (ME) or Step Mode (CS)."""
        if self.interface == "me":
            self.to_continuous_time(start_time)
        else:
            self.initialize(start_time)

    def close(self) -> None:
        if self.c:
            self.dll.fmi3FreeInstance(self.c)
            self.c = None
            self.model.freeLibrary()


def make_instance(version: str, interface: str, name: str = "test", **kwargs):
    """An Instance (fmi2) or Instance3 (fmi3) of the given interface ("me" or "cs")."""
    cls = Instance if version == "fmi2" else Instance3
    return cls(name=name, interface=interface, **kwargs)

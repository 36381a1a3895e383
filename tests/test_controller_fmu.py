"""The controller FMU (build/SmcTdeController.fmu): built and stamped, fmpy-valid, only fmi2* symbols,
equal to the Python controller (replayed sample by sample and in the closed loop), strict about
its call sequence and arguments, and leak-free under valgrind."""

from __future__ import annotations

import ctypes
import math
import os
import shutil
import subprocess
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract
from fmpy.validation import validate_fmu

from trirotor.fmi.controller_fmu import (
    DEFAULT_MAPPING,
    ControllerFmuCallError,
    ControllerFmuMappingError,
    FmuController,
    build_controller_fmu,
    ensure_controller_fmu,
)
from trirotor.fmi.fmu_build import FMU_SRC
from trirotor.sim.master import COLUMNS, Simulator
from trirotor.fmi.plant import FmuFileMissing
from trirotor.spec.scenario import load_scenario, parse_scenario, smc_tde_params
from trirotor.sim.schedule import build_schedule
from trirotor_control import SmcTdeController

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
REFERENCES = ROOT / "tests" / "reference"
PAPER = ("paper_stabilization", "paper_tracking")
GUID = "{06b6c02e-3eed-4ede-b56c-b2ed7b8f698e}"
DRIVER = ROOT / "tests" / "c_controller_fmu" / "leak_driver.c"
RTOL = 1e-12

# value references (fmu_src/controller/config.h)
VR = {n: i for i, n in enumerate(
    ["phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot", "phi_ref", "theta_ref", "psi_ref",
     "phi_dot_ref", "theta_dot_ref", "psi_dot_ref", "phi_ddot_ref", "theta_ddot_ref", "psi_ddot_ref",
     "tau_phi_applied", "tau_theta_applied", "tau_psi_applied", "tau_phi", "tau_theta", "tau_psi",
     "f1", "f2", "f3", "S_phi", "S_theta", "S_psi", "h_hat_phi", "h_hat_theta", "h_hat_psi",
     "lam_phi", "lam_theta", "lam_psi", "K_phi", "K_theta", "K_psi", "Ts", "Ix", "Iy", "Iz", "l1", "l2", "l3",
     "alpha", "phi_b", "cos_theta_min", "delay_samples", "switching", "use_tde", "tau_applied_valid"])}
VR["switching_code"] = 51  # after FMI 3.0's time (vr 50)


@pytest.fixture(scope="module")
def fmu_path() -> Path:
    return ensure_controller_fmu()


def _rel(a: float, b: float) -> float:
    return 0.0 if a == b else abs(a - b) / max(abs(b), 1e-300)


# ---- build and structure -------------------------------------------------------------------------


def test_the_fmu_validates_and_carries_its_sources(fmu_path: Path) -> None:
    assert validate_fmu(str(fmu_path)) == []
    with zipfile.ZipFile(fmu_path) as zf:
        names = set(zf.namelist())
        assert zf.comment.startswith(b"trirotor-controller-fmu-build sha256=")
    assert {"modelDescription.xml", "binaries/linux64/SmcTdeController.so", "sources/smc_tde.c",
            "sources/smc_tde.h", "sources/controller.c", "sources/instance.c", "sources/fmi2_wrapper.c", "sources/config.h",
            "sources/instance.h",
            "documentation/index.html"} <= names


def test_a_second_build_is_skipped_and_force_rebuilds_the_same_bytes(fmu_path: Path) -> None:
    before = fmu_path.stat().st_mtime_ns
    assert build_controller_fmu(fmu_path.parent) == fmu_path
    assert fmu_path.stat().st_mtime_ns == before
    data = fmu_path.read_bytes()
    build_controller_fmu(fmu_path.parent, force=True)
    assert fmu_path.read_bytes() == data  # fixed timestamps, same compiler: reproducible


def test_only_the_standards_symbols_are_exported(fmu_path: Path, tmp_path: Path) -> None:
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm not available")
    with zipfile.ZipFile(fmu_path) as zf:
        zf.extract("binaries/linux64/SmcTdeController.so", tmp_path)
    out = subprocess.run([nm, "-D", "--defined-only", str(tmp_path / "binaries/linux64/SmcTdeController.so")],
                         capture_output=True, text=True, check=True).stdout
    symbols = [line.split()[-1] for line in out.splitlines() if line.split()[1] in "TDBR"]
    assert symbols and all(s.startswith("fmi2") for s in symbols), symbols


def test_the_model_description_lists_the_interface_of_the_issue(fmu_path: Path) -> None:
    from fmpy import read_model_description

    md = read_model_description(str(fmu_path))
    by_name = {v.name: v for v in md.modelVariables}
    assert {n: v.valueReference for n, v in by_name.items()} == VR
    assert [v.name for v in md.modelVariables if v.causality == "output"] == list(VR)[18:30]
    assert {n for n, v in by_name.items() if v.causality == "parameter"} == set(list(VR)[30:49]) | {"switching_code"}
    assert not md.coSimulation.canHandleVariableCommunicationStepSize
    # direct feedthrough declared: every torque depends on every state and reference input
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert deps["tau_phi"] == set(list(VR)[:15]) and deps["S_phi"] == {"phi", "phi_dot", "phi_ref", "phi_dot_ref"}
    assert set(DEFAULT_MAPPING.values()) <= set(VR)


# ---- equal to the Python controller --------------------------------------------------------------


@pytest.mark.parametrize("name", PAPER)
def test_replayed_sample_by_sample_it_equals_the_python_controller(fmu_path: Path, name: str,
                                                                   record_property) -> None:
    """Both controllers get the pinned run's measured state and the scenario's reference (with its
    second derivative from the schedule); torques, S and h_hat agree to 1e-12 relative."""
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    sched = build_schedule(sc, 1)
    ref = dict(np.load(REFERENCES / f"{name}.npz"))  # decompressed once, not at every ref[...]
    py = SmcTdeController(smc_tde_params(sc))
    worst = 0.0
    with FmuController(fmu_path, Ts=sc.Ts) as fmu:
        for k in range(len(ref["time"])):
            t = k * sc.Ts
            x1 = tuple(float(ref[a][k]) for a in ("phi", "theta", "psi"))
            x2 = tuple(float(ref[f"{a}_dot"][k]) for a in ("phi", "theta", "psi"))
            args = (t, x1, x2, tuple(sched.x1d[k]), tuple(sched.x2d[k]), tuple(sched.x2d_dot[k]))
            want = (*py.step(*args), *py.S, *py.h_hat)
            got = (*fmu.step(*args), *fmu.S, *fmu.h_hat)
            worst = max(worst, *(_rel(g, w) for g, w in zip(got, want)))
            assert worst <= RTOL, (k, got, want)
    record_property("max_rel_diff", worst)


ADAPTER = '''
from trirotor.fmi.controller_fmu import FmuController


class FmuInTheLoop(FmuController):
    """The controller FMU through the plugin protocol (what [controller] type = "fmu" will do)."""

    def __init__(self, *, Ts, fmu):
        super().__init__(fmu, Ts=Ts)
'''


def _plugin_scenario(name: str, fmu: Path, folder: Path):
    data = tomllib.loads((SCENARIOS / f"{name}.toml").read_text(encoding="utf-8"))
    keep = {k: v for k, v in data["controller"].items() if k == "nominal"}
    data["controller"] = {"type": "python", "class": "fmu_adapter:FmuInTheLoop", "params": {"fmu": str(fmu)}, **keep}
    (folder / "fmu_adapter.py").write_text(ADAPTER, encoding="utf-8")
    return parse_scenario(data, folder / f"{name}.toml")


@pytest.mark.parametrize("name", (*PAPER, "fast_reference"))
def test_in_the_closed_loop_it_gives_the_pinned_columns(fmu_path: Path, tmp_path: Path, name: str,
                                                        record_property) -> None:
    """The plant FMU through trirotor.sim.master.Simulator, the controller FMU in the loop: every recorded
    column equals the Python controller's pinned trace to 1e-12 relative (fast_reference saturates the
    thrusts, so report_applied reaches the FMU's TDE through tau_*_applied)."""
    sc = _plugin_scenario(name, fmu_path, tmp_path)
    ref = dict(np.load(REFERENCES / f"{name}.npz"))  # decompressed once, not at every ref[...]
    with Simulator() as sim:
        res = sim.run(sc)
    assert res.status == str(ref["status"]), res.message
    worst = 0.0
    for i, col in enumerate(COLUMNS):
        got, want = res.data[:, i], ref[col]
        assert got.shape == want.shape and np.array_equal(np.isnan(got), np.isnan(want)), col
        ok = ~np.isnan(want)
        rel = float(np.max(np.abs(got[ok] - want[ok]) / np.maximum(np.abs(want[ok]), 1e-300), initial=0.0))
        assert rel <= RTOL, (col, rel)
        worst = max(worst, rel)
    record_property("max_rel_diff", worst)


def test_report_applied_reaches_the_tde(fmu_path: Path) -> None:
    """A reported torque changes h_hat of the next step exactly as in the Python controller."""
    py = SmcTdeController(smc_tde_params(load_scenario(SCENARIOS / "paper_stabilization.toml")))
    z = (0.0, 0.0, 0.0)
    with FmuController(fmu_path, Ts=0.003) as fmu:
        for k, x in enumerate(((0.1, 0.2, -0.1), (0.11, 0.19, -0.09), (0.12, 0.17, -0.08))):
            args = (k * 0.003, x, (0.5 * k, -0.2, 0.1 * k), z, z, z)
            assert py.step(*args) == fmu.step(*args)
            assert py.h_hat == fmu.h_hat
            py.report_applied((0.01, -0.02, 0.03))
            fmu.report_applied((0.01, -0.02, 0.03))
        assert fmu.h_hat != (0.0, 0.0, 0.0)


# ---- FmuController: refusals ----------------------------------------------------------------------


def test_fmu_controller_refuses_bad_set_up(fmu_path: Path, tmp_path: Path) -> None:
    with pytest.raises(FmuFileMissing):
        FmuController(tmp_path / "none.fmu", Ts=0.003)
    with pytest.raises(ControllerFmuMappingError, match="unknown keys"):
        FmuController(fmu_path, Ts=0.003, mapping={"roll": "phi"})
    with pytest.raises(ControllerFmuMappingError, match="no variable 'roll'"):
        FmuController(fmu_path, Ts=0.003, mapping={"phi": "roll"})
    with pytest.raises(ControllerFmuMappingError, match="must be an input"):
        FmuController(fmu_path, Ts=0.003, mapping={"phi": "tau_phi"})
    with pytest.raises(ControllerFmuMappingError, match="no input for"):
        FmuController(fmu_path, Ts=0.003, mapping={"phi": None})
    with pytest.raises(ControllerFmuMappingError, match="switching"):
        FmuController(fmu_path, Ts=0.003, params={"switching": "smooth"})
    with pytest.raises(ControllerFmuMappingError, match="refused K_phi"):
        FmuController(fmu_path, Ts=0.003, params={"K_phi": -1.0})
    with pytest.raises(ControllerFmuMappingError, match="passed as Ts"):
        FmuController(fmu_path, Ts=0.003, params={"Ts": 0.001})
    with pytest.raises(ControllerFmuMappingError, match="Ts"):
        FmuController(fmu_path, Ts=math.nan)


def test_fmu_controller_params_mapping_and_thrust_output(fmu_path: Path) -> None:
    from trirotor_control import SmcTdeParams

    z = (0.0, 0.0, 0.0)
    py = SmcTdeController(SmcTdeParams(lam=(5.0, 6.0, 7.0), switching="sat", phi_b=0.1, L=0.006))
    with FmuController(fmu_path, Ts=0.003, params={"lam_phi": 5.0, "lam_theta": 6.0, "lam_psi": 7.0,
                                                   "switching": "sat", "phi_b": 0.1, "delay_samples": 2},
                       mapping={"tau_phi": None}) as fmu:
        assert fmu.output == "thrust" and fmu.telemetry == ("h_hat", "S")
        for k in range(5):
            args = (k * 0.003, (0.1 * k, 0.02, 0.0), (0.3, 0.0, -0.1 * k), z, z, z)
            u = py.step(*args)
            assert fmu.step(*args) == py.thrusts and fmu.S == py.S and fmu.h_hat == py.h_hat, u


def test_switching_code_is_switching_as_an_integer(fmu_path: Path) -> None:
    """switching_code (Integer, for engines that set no Enumeration: libcosim, ecos) and switching
    are one value: the Integer runs the law the Enumeration names, and either reads what was set last."""
    from trirotor_control import SmcTdeParams

    z = (0.0, 0.0, 0.0)
    for code, name in ((2, "sat"), (3, "tanh")):
        py = SmcTdeController(SmcTdeParams(switching=name, phi_b=0.1))
        with FmuController(fmu_path, Ts=0.003, params={"switching_code": code, "phi_b": 0.1}) as fmu:
            for k in range(5):
                args = (k * 0.003, (0.01 * k, 0.002, 0.0), (0.03, 0.0, -0.01 * k), z, z, z)
                assert fmu.step(*args) == py.step(*args), (name, k)
    with FmuController(fmu_path, Ts=0.003, params={"switching": "sat", "switching_code": 1, "phi_b": 0.1}) as fmu:
        py = SmcTdeController(SmcTdeParams(switching="sign", phi_b=0.1))
        args = (0.0, (0.01, 0.002, 0.0), (0.03, 0.0, -0.01), z, z, z)
        assert fmu.step(*args) == py.step(*args)


def test_a_wrong_sample_time_in_the_loop_is_an_error_with_the_fmus_words(fmu_path: Path) -> None:
    z = (0.0, 0.0, 0.0)
    with FmuController(fmu_path, Ts=0.003) as fmu:
        fmu.step(0.0, z, z, z, z, z)
        with pytest.raises(ControllerFmuCallError, match=r"communicationStepSize = 0\.006.*Ts = 0\.003"):
            fmu.step(0.006, z, z, z, z, z)
        fmu.reset()  # and the instance is usable again
        assert fmu.step(0.0, (0.1, 0, 0), z, z, z, z)[0] != 0.0


# ---- hostile calls through the raw FMI 2.0 API ------------------------------------------------------


LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)


class _Callbacks(ctypes.Structure):
    _fields_ = [("logger", LOGGER), ("allocateMemory", ctypes.c_void_p), ("freeMemory", ctypes.c_void_p),
                ("stepFinished", ctypes.c_void_p), ("componentEnvironment", ctypes.c_void_p)]


class Raw:
    """The FMU's library with typed fmi2 functions and a logger that keeps every message."""

    def __init__(self, fmu: Path, folder: Path):
        unzip = Path(extract(str(fmu), unzipdir=str(folder)))
        self.lib = ctypes.CDLL(str(unzip / "binaries" / "linux64" / "SmcTdeController.so"))
        self.messages: list[tuple[int, str, str]] = []
        self._logger = LOGGER(lambda env, name, st, cat, msg: self.messages.append((st, cat.decode(), msg.decode())))
        self.callbacks = _Callbacks(self._logger, None, None, None, None)
        L = self.lib
        L.fmi2Instantiate.restype = ctypes.c_void_p
        L.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
                                      ctypes.POINTER(_Callbacks), ctypes.c_int, ctypes.c_int]
        for name in ("fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2DoStep",
                     "fmi2SetReal", "fmi2GetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2GetInteger",
                     "fmi2Reset", "fmi2Terminate", "fmi2GetFMUstate", "fmi2SetDebugLogging", "fmi2GetRealStatus",
                     "fmi2GetStatus", "fmi2SetString"):
            getattr(L, name).restype = ctypes.c_int
        L.fmi2FreeInstance.argtypes = [ctypes.c_void_p]
        L.fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        L.fmi2SetupExperiment.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_double,
                                          ctypes.c_int, ctypes.c_double]
        for name in ("fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Reset", "fmi2Terminate"):
            getattr(L, name).argtypes = [ctypes.c_void_p]

    def new(self, name: bytes = b"ctl", guid: bytes = GUID.encode(), kind: int = 1) -> int | None:
        return self.lib.fmi2Instantiate(name, kind, guid, None, ctypes.byref(self.callbacks), 0, 0)

    def ready(self, start: float = 0.0) -> int:
        c = self.new()
        assert self.lib.fmi2SetupExperiment(c, 0, 0.0, start, 0, 0.0) == 0
        assert self.lib.fmi2EnterInitializationMode(c) == 0
        assert self.lib.fmi2ExitInitializationMode(c) == 0
        return c

    def set(self, c, names, values) -> int:
        vr = (ctypes.c_uint * len(names))(*(VR[n] for n in names))
        return self.lib.fmi2SetReal(ctypes.c_void_p(c), vr, ctypes.c_size_t(len(names)),
                                    (ctypes.c_double * len(names))(*values))

    def get(self, c, names):
        vr = (ctypes.c_uint * len(names))(*(VR[n] for n in names))
        out = (ctypes.c_double * len(names))()
        st = self.lib.fmi2GetReal(ctypes.c_void_p(c), vr, ctypes.c_size_t(len(names)), out)
        return st, list(out)

    def set_int(self, c, fn, name, value) -> int:
        return getattr(self.lib, fn)(ctypes.c_void_p(c), (ctypes.c_uint * 1)(VR[name]), ctypes.c_size_t(1),
                                     (ctypes.c_int * 1)(value))

    def last(self) -> str:
        return self.messages[-1][2] if self.messages else ""

    def free(self, c) -> None:
        self.lib.fmi2FreeInstance(c)


@pytest.fixture
def raw(fmu_path: Path, tmp_path: Path) -> Raw:
    return Raw(fmu_path, tmp_path)


def test_instantiation_refusals_are_logged(raw: Raw) -> None:
    assert raw.new(guid=b"{wrong}") is None and "wrong GUID" in raw.last()
    assert raw.new(kind=0) is None and "Co-Simulation" in raw.last() and "only" in raw.last()
    assert raw.new(name=b"") is None and "instanceName" in raw.last()
    assert raw.lib.fmi2Instantiate(b"x", 1, GUID.encode(), None, None, 0, 0) is None  # no callbacks: nothing to log to


def test_calls_out_of_order_are_illegal_call_sequences(raw: Raw) -> None:
    c = raw.new()
    assert raw.lib.fmi2DoStep(c, 0.0, 0.003, 0) == 3
    assert "fmi2DoStep: Illegal call sequence: not allowed in Instantiated" in raw.last()
    # the instance is now in the Error mode: only getters, Reset and FreeInstance lead on
    assert raw.lib.fmi2EnterInitializationMode(c) == 3 and "not allowed in Error" in raw.last()
    assert raw.lib.fmi2Reset(c) == 0
    assert raw.get(c, ["tau_phi"])[0] == 3 and "Illegal call sequence" in raw.last()  # not before init (FMI 2.0 CS)
    raw.lib.fmi2Reset(c)
    assert raw.lib.fmi2ExitInitializationMode(c) == 3 and "Illegal call sequence" in raw.last()
    raw.lib.fmi2Reset(c)
    assert raw.lib.fmi2Terminate(c) == 3
    raw.free(c)
    c = raw.ready()
    assert raw.lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == 3 and "Illegal call sequence" in raw.last()
    raw.free(c)


def test_null_pointers_foreign_handles_and_unknown_value_references(raw: Raw) -> None:
    assert raw.lib.fmi2DoStep(None, 0.0, 0.003, 0) == 3
    junk = (ctypes.c_char * 4096)()
    assert raw.lib.fmi2DoStep(ctypes.addressof(junk), 0.0, 0.003, 0) == 3  # not an instance: refused, not crashed
    raw.lib.fmi2FreeInstance(None)
    c = raw.ready()
    assert raw.lib.fmi2GetReal(ctypes.c_void_p(c), None, ctypes.c_size_t(1), None) == 3
    assert "argument vr must not be NULL" in raw.last()
    raw.lib.fmi2Reset(c)
    c2 = raw.ready()
    assert raw.lib.fmi2GetReal(ctypes.c_void_p(c2), None, ctypes.c_size_t(0), None) == 0  # nvr = 0: nothing to do
    st = raw.lib.fmi2GetReal(ctypes.c_void_p(c2), (ctypes.c_uint * 1)(999), ctypes.c_size_t(1), (ctypes.c_double * 1)())
    assert st == 3 and "unknown value reference 999" in raw.last()
    raw.free(c2)
    c3 = raw.ready()
    assert raw.set_int(c3, "fmi2SetInteger", "phi", 1) == 3 and "phi (vr 0) is a Real variable, not Integer" in raw.last()
    raw.free(c3)
    c4 = raw.ready()
    st = raw.lib.fmi2SetString(ctypes.c_void_p(c4), (ctypes.c_uint * 1)(0), ctypes.c_size_t(1), (ctypes.c_char_p * 1)(b"x"))
    assert st == 3 and "no String variables" in raw.last()
    raw.free(c4)
    raw.free(c)


@pytest.mark.parametrize("name", list(VR)[:18])
def test_a_nan_input_is_refused_naming_the_variable(raw: Raw, name: str) -> None:
    c = raw.ready()
    assert raw.set(c, ["phi", name], [0.1, math.nan]) == 3
    assert f"{name} (vr {VR[name]}) = nan refused: not a finite number" in raw.last()
    raw.free(c)


def test_refused_calls_change_nothing(raw: Raw) -> None:
    c = raw.ready()
    assert raw.set(c, ["phi"], [0.2]) == 0
    assert raw.set(c, ["phi", "theta"], [0.3, math.inf]) == 3
    raw.lib.fmi2Reset(c)
    c = raw.ready()
    raw.set(c, ["phi"], [0.2])
    st, before = raw.get(c, ["phi", "tau_phi"])
    assert st == 0 and before[0] == 0.2 and before[1] != 0.0
    raw.free(c)


def test_parameters_and_outputs_cannot_be_set_where_they_must_not(raw: Raw) -> None:
    c = raw.ready()
    assert raw.set(c, ["lam_phi"], [3.0]) == 3 and "fixed parameter can only be set before" in raw.last()
    raw.lib.fmi2Reset(c)
    assert raw.set(c, ["tau_phi"], [1.0]) == 3 and "is an output" in raw.last()
    raw.lib.fmi2Reset(c)
    assert raw.set(c, ["K_psi"], [0.0]) == 3 and "K_psi (vr 35) = 0 refused: must be > 0" in raw.last()
    raw.lib.fmi2Reset(c)
    assert raw.set(c, ["alpha"], [4.0]) == 3 and "(0, pi)" in raw.last()
    raw.lib.fmi2Reset(c)
    assert raw.set_int(c, "fmi2SetInteger", "delay_samples", 17) == 3 and "n in [1, 16]" in raw.last()
    raw.lib.fmi2Reset(c)
    assert raw.set_int(c, "fmi2SetInteger", "switching", 0) == 3 and "1 (sign), 2 (sat) or 3 (tanh)" in raw.last()
    raw.lib.fmi2Reset(c)
    assert raw.set_int(c, "fmi2SetInteger", "switching_code", 4) == 3 and "1 (sign), 2 (sat) or 3 (tanh)" in raw.last()
    raw.lib.fmi2Reset(c)
    assert raw.set_int(c, "fmi2SetBoolean", "use_tde", 2) == 3 and "a Boolean is 0 or 1" in raw.last()
    raw.free(c)


def test_an_inconsistent_parameter_set_fails_at_initialization_naming_it(raw: Raw) -> None:
    c = raw.new()
    raw.lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0)
    assert raw.set_int(c, "fmi2SetInteger", "switching", 2) == 0  # sat without a boundary layer
    raw.lib.fmi2EnterInitializationMode(c)
    assert raw.lib.fmi2ExitInitializationMode(c) == 3
    assert "parameter phi_b (with switching) refused: phi_b must be > 0" in raw.last()
    raw.free(c)


def test_step_size_and_communication_point_rules(raw: Raw) -> None:
    c = raw.ready(start=1.5)
    assert raw.lib.fmi2DoStep(c, 1.5, 0.001, 0) == 3
    assert "communicationStepSize = 0.001" in raw.last() and "exactly one sample, Ts = 0.003" in raw.last()
    raw.lib.fmi2Reset(c)
    c = raw.ready(start=1.5)
    assert raw.lib.fmi2DoStep(c, 1.5, 0.003, 0) == 0
    assert raw.lib.fmi2DoStep(c, 1.5, 0.003, 0) == 3 and "sample k = 1, t_k = 1.50" in raw.last()
    raw.free(c)
    c = raw.ready()
    t = 0.0
    for _ in range(1000):  # a master's t += h drifts; it stays within the tolerance
        assert raw.lib.fmi2DoStep(c, t, 0.003, 0) == 0, raw.last()
        t += 0.003
    value = ctypes.c_double()
    raw.lib.fmi2GetRealStatus.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(ctypes.c_double)]
    assert raw.lib.fmi2GetRealStatus(c, 2, ctypes.byref(value)) == 0 and value.value == pytest.approx(3.0)
    raw.free(c)


def test_the_euler_singularity_is_an_error_with_its_reason(raw: Raw) -> None:
    c = raw.ready()
    assert raw.set(c, ["theta"], [math.pi / 2]) == 0
    st, _ = raw.get(c, ["tau_phi"])
    assert st == 3 and "cos_theta_min = 0.05" in raw.last() and "Euler" in raw.last()
    raw.free(c)


def test_not_provided_capabilities_are_errors(raw: Raw) -> None:
    c = raw.ready()
    state = ctypes.c_void_p()
    assert raw.lib.fmi2GetFMUstate(ctypes.c_void_p(c), ctypes.byref(state)) == 3
    assert "canGetAndSetFMUstate = false" in raw.last()
    raw.free(c)


def test_log_messages_are_escaped_for_the_fmi2_logger(raw: Raw) -> None:
    c = raw.ready()
    cats = (ctypes.c_char_p * 1)(b"50% #1")
    assert raw.lib.fmi2SetDebugLogging(ctypes.c_void_p(c), 1, ctypes.c_size_t(1), cats) == 1  # fmi2Warning
    assert raw.last() == 'fmi2SetDebugLogging: unknown log category "50%% ##1" ignored.'
    raw.free(c)


def test_direct_feedthrough_and_held_outputs(raw: Raw) -> None:
    """Outputs follow the inputs of t_k; after DoStep they hold u_k until the inputs of t_(k+1) are
    set; a DoStep without new inputs steps with the held inputs."""
    py = SmcTdeController()
    z = (0.0, 0.0, 0.0)
    c = raw.ready()
    raw.set(c, ["phi", "phi_dot"], [0.1, 0.2])
    u0 = raw.get(c, ["tau_phi", "tau_theta", "tau_psi"])[1]
    assert tuple(u0) == py.step(0.0, (0.1, 0, 0), (0.2, 0, 0), z, z, z)
    raw.set(c, ["phi"], [0.05])  # changed within the same sample: recomputed, not committed twice
    u0 = raw.get(c, ["tau_phi", "tau_theta", "tau_psi"])[1]
    py = SmcTdeController()
    assert tuple(u0) == py.step(0.0, (0.05, 0, 0), (0.2, 0, 0), z, z, z)
    assert raw.lib.fmi2DoStep(c, 0.0, 0.003, 0) == 0
    assert raw.get(c, ["tau_phi", "tau_theta", "tau_psi"])[1] == u0  # held
    assert raw.lib.fmi2DoStep(c, 0.003, 0.003, 0) == 0  # no new inputs: the held ones at t_1
    py.step(0.003, (0.05, 0, 0), (0.2, 0, 0), z, z, z)
    raw.set(c, ["phi_dot"], [0.25])
    assert tuple(raw.get(c, ["tau_phi", "tau_theta", "tau_psi"])[1]) == py.step(0.006, (0.05, 0, 0), (0.25, 0, 0),
                                                                                 z, z, z)
    raw.free(c)


# ---- leaks -----------------------------------------------------------------------------------------


CYCLES = 10_000
VALGRIND = ["--leak-check=full", "--errors-for-leak-kinds=definite,indirect,possible",
            "--show-leak-kinds=definite,indirect,possible", "--error-exitcode=99", "-q"]


@pytest.fixture(scope="module")
def driver(fmu_path: Path, tmp_path_factory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("ctl_leaks")
    exe = folder / "leak_driver"
    cc = os.environ.get("CC", "").split() or ["cc"]
    result = subprocess.run([*cc, "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-g", "-O1",
                             f"-I{FMU_SRC / 'include'}", str(DRIVER), "-ldl", "-o", str(exe)],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    with zipfile.ZipFile(fmu_path) as zf:
        zf.extract("binaries/linux64/SmcTdeController.so", folder)
    return exe, folder / "binaries/linux64/SmcTdeController.so"


def test_the_leak_driver_walks_every_path(driver) -> None:
    exe, lib = driver
    result = subprocess.run([str(exe), str(lib), GUID, "200"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "cycles=200 " in result.stdout and "failures=0" in result.stdout


@pytest.fixture(scope="module")
def valgrind() -> str:
    path = shutil.which("valgrind")
    if path is None:
        if os.environ.get("TRIROTOR_REQUIRE_LEAK_CHECK"):
            pytest.fail("valgrind is not on PATH and TRIROTOR_REQUIRE_LEAK_CHECK is set")
        pytest.skip("valgrind is not on PATH")
    return path


def test_valgrind_sees_a_deliberate_leak(valgrind: str, driver) -> None:
    exe, lib = driver
    result = subprocess.run([valgrind, *VALGRIND, str(exe), str(lib), GUID, "3", "--leak-on-purpose"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 99 and "definitely lost" in result.stderr


@pytest.mark.slow
def test_no_leaks_or_memory_errors_under_valgrind(valgrind: str, driver, record_property) -> None:
    """10,000 instantiate/initialize/step/error/reset/free cycles, the FMU's own binary dlopen'ed."""
    exe, lib = driver
    result = subprocess.run([valgrind, *VALGRIND, str(exe), str(lib), GUID, str(CYCLES)],
                            capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout + result.stderr[-4000:]
    assert f"cycles={CYCLES} " in result.stdout and "failures=0" in result.stdout
    record_property("valgrind", result.stdout.strip())

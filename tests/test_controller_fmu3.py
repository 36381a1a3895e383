"""The FMI 3.0 controller FMU (build/SmcTdeController-fmi3.fmu): built and stamped, fmpy-valid, only
fmi3* symbols, the FMI 2.0 FMU's interface (names, value references, units, descriptions), equal
to the Python controller when the pinned paper_tracking run is replayed through fmpy's FMU3Slave,
and strict about its call sequence, step size and inputs (error statuses with log lines)."""

from __future__ import annotations

import math
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from trirotor.fmi.controller_fmu import (
    CONTROLLER_FMU3,
    FmuBuildError,
    build_controller_fmu,
    ensure_controller_fmu,
)
from trirotor.spec.scenario import load_scenario, smc_tde_params
from trirotor.sim.schedule import build_schedule
from trirotor_control import SmcTdeController

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
REFERENCES = ROOT / "tests" / "reference"
TOKEN = "{06b6c02e-3eed-4ede-b56c-b2ed7b8f698e}"
RTOL = 1e-12
AXES = ("phi", "theta", "psi")
INPUTS = (*AXES, *(f"{a}_dot" for a in AXES), *(f"{a}_ref" for a in AXES), *(f"{a}_dot_ref" for a in AXES),
          *(f"{a}_ddot_ref" for a in AXES))
OUTPUTS = (*(f"tau_{a}" for a in AXES), *(f"S_{a}" for a in AXES), *(f"h_hat_{a}" for a in AXES))
ERROR = r"failed with status 3 \(error\)"


@pytest.fixture(scope="module")
def fmu_path() -> Path:
    return ensure_controller_fmu("3.0")


@pytest.fixture(scope="module")
def md(fmu_path: Path):
    return read_model_description(str(fmu_path))


def _rel(a: float, b: float) -> float:
    return 0.0 if a == b else abs(a - b) / max(abs(b), 1e-300)


class Slave:
    """An FMU3Slave instance with a logger that keeps every message (logging on: FMI 3.0 logs
    only in enabled categories)."""

    def __init__(self, fmu: Path, folder: Path, md) -> None:
        self.messages: list[tuple[int, str, str]] = []
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU3Slave(guid=md.guid, unzipDirectory=extract(str(fmu), unzipdir=str(folder)),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName="controller")
        self.fmu.instantiate(loggingOn=True, logMessage=self._log)

    def _log(self, env, status, category, message) -> None:
        self.messages.append((status, category.decode(), message.decode()))

    def ready(self, start: float = 0.0) -> Slave:
        self.fmu.enterInitializationMode(startTime=start)
        self.fmu.exitInitializationMode()
        return self

    def set(self, **values: float) -> None:
        self.fmu.setFloat64([self.vr[n] for n in values], list(values.values()))

    def get(self, *names: str) -> list[float]:
        return self.fmu.getFloat64([self.vr[n] for n in names])

    def last(self) -> str:
        return self.messages[-1][2] if self.messages else ""

    def close(self) -> None:
        self.fmu.freeInstance()
        self.fmu.freeLibrary()


@pytest.fixture
def slave(fmu_path: Path, md, tmp_path: Path):
    s = Slave(fmu_path, tmp_path, md)
    yield s
    s.close()


# ---- build and structure -------------------------------------------------------------------------


def test_the_fmu_validates_and_carries_its_sources(fmu_path: Path) -> None:
    assert fmu_path.name == CONTROLLER_FMU3 == "SmcTdeController-fmi3.fmu"
    assert validate_fmu(str(fmu_path)) == []
    with zipfile.ZipFile(fmu_path) as zf:
        names = set(zf.namelist())
        assert zf.comment.startswith(b"trirotor-controller-fmu-build sha256=")
        build = zf.read("sources/buildDescription.xml").decode()
    assert {"modelDescription.xml", "binaries/x86_64-linux/SmcTdeController.so", "sources/smc_tde.c",
            "sources/controller.c", "sources/instance.c", "sources/fmi3_wrapper.c", "sources/config.h", "sources/fmi3Functions.h",
            "documentation/index.html"} <= names
    assert "sources/fmi2_wrapper.c" not in names
    assert all(f'<SourceFile name="{n}"' in build for n in ("law.c", "trig.c", "controller.c", "instance.c", "fmi3_wrapper.c"))
    assert '<SourceFile name="smc_tde.c"' not in build  # law.c includes it


def test_a_second_build_is_skipped_and_force_rebuilds_the_same_bytes(fmu_path: Path) -> None:
    before = fmu_path.stat().st_mtime_ns
    assert build_controller_fmu(fmu_path.parent, fmi_version="3.0") == fmu_path
    assert fmu_path.stat().st_mtime_ns == before
    data = fmu_path.read_bytes()
    build_controller_fmu(fmu_path.parent, force=True, fmi_version="3.0")
    assert fmu_path.read_bytes() == data
    with pytest.raises(FmuBuildError, match="fmi_version '1.0'"):
        build_controller_fmu(fmu_path.parent, fmi_version="1.0")


def test_only_fmi3_symbols_are_exported(fmu_path: Path, tmp_path: Path) -> None:
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm not available")
    so = "binaries/x86_64-linux/SmcTdeController.so"
    with zipfile.ZipFile(fmu_path) as zf:
        zf.extract(so, tmp_path)
    out = subprocess.run([nm, "-D", "--defined-only", str(tmp_path / so)], capture_output=True, text=True,
                         check=True).stdout
    symbols = [line.split()[-1] for line in out.splitlines() if line.split()[1] in "TDBR"]
    assert symbols and all(s.startswith("fmi3") for s in symbols), symbols
    assert {"fmi3InstantiateCoSimulation", "fmi3DoStep", "fmi3GetFloat64", "fmi3SetInt64", "fmi3GetBoolean"} <= set(symbols)


def test_the_interface_is_the_fmi2_fmus(md) -> None:
    """Every FMI 2.0 variable with the same name, value reference, unit, description (up to the
    function's name), causality, variability and start; Int32, Enumeration and Boolean where FMI 2.0
    has Integer, Enumeration and Boolean; time as the independent variable."""
    md2 = read_model_description(str(ensure_controller_fmu()))
    types = {"Real": "Float64", "Integer": "Int32", "Enumeration": "Enumeration", "Boolean": "Boolean"}
    v3 = {v.name: v for v in md.modelVariables}
    for v in md2.modelVariables:
        w = v3.pop(v.name)
        assert (w.valueReference, w.unit, w.causality, w.variability, w.start, w.declaredType is None) == (
            v.valueReference, v.unit, v.causality, v.variability, v.start, v.declaredType is None), v.name
        assert w.type == types[v.type] and w.description == v.description.replace("fmi2", "fmi3"), v.name
    assert [(v.name, v.causality, v.valueReference) for v in v3.values()] == [("time", "independent", 50)]
    assert md.guid == TOKEN and md.coSimulation.canHandleVariableCommunicationStepSize is False
    # direct feedthrough: each output depends on the inputs it is computed from, as in FMI 2.0
    deps3 = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    deps2 = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md2.outputs}
    assert deps3 == deps2 and deps3["tau_phi"] == sorted(INPUTS)
    assert [u.variable.name for u in md.initialUnknowns] == [u.variable.name for u in md.outputs]


# ---- equal to the Python controller --------------------------------------------------------------


def test_paper_tracking_replayed_through_fmu3slave_equals_the_python_controller(slave: Slave,
                                                                                record_property) -> None:
    """The pinned run's measured state and the scenario's reference (with its second derivative) into
    both controllers, sample by sample: torques, S and h_hat agree (0 expected, 1e-12 asserted)."""
    sc = load_scenario(SCENARIOS / "paper_tracking.toml")
    sched = build_schedule(sc, 1)
    ref = dict(np.load(REFERENCES / "paper_tracking.npz"))  # decompressed once, not at every ref[...]
    py = SmcTdeController(smc_tde_params(sc))
    fmu = slave.fmu
    slave.set(Ts=sc.Ts)
    slave.ready()
    in_vr = [slave.vr[n] for n in INPUTS]
    out_vr = [slave.vr[n] for n in OUTPUTS]
    worst = 0.0
    n = len(ref["time"])
    for k in range(n):
        t = k * sc.Ts
        if k > 0:
            assert fmu.doStep(t - sc.Ts, sc.Ts) == (False, False, False, pytest.approx(t, rel=1e-15, abs=1e-15))
        x1 = tuple(float(ref[a][k]) for a in AXES)
        x2 = tuple(float(ref[f"{a}_dot"][k]) for a in AXES)
        args = (t, x1, x2, tuple(sched.x1d[k]), tuple(sched.x2d[k]), tuple(sched.x2d_dot[k]))
        want = (*py.step(*args), *py.S, *py.h_hat)
        fmu.setFloat64(in_vr, [*x1, *x2, *args[3], *args[4], *args[5]])
        got = fmu.getFloat64(out_vr)
        worst = max(worst, *(_rel(g, w) for g, w in zip(got, want)))
        assert worst <= RTOL, (k, got, want)
    assert n > 1000 and slave.get("time") == [pytest.approx((n - 1) * sc.Ts, rel=1e-12)]
    assert not [m for m in slave.messages if m[0] > 1]
    record_property("max_rel_diff", worst)


def test_integer_enumeration_and_boolean_parameters_reach_the_law(slave: Slave) -> None:
    from trirotor_control import SmcTdeParams

    fmu, z = slave.fmu, (0.0, 0.0, 0.0)
    py = SmcTdeController(SmcTdeParams(switching="sat", phi_b=0.1, L=0.006, use_tde=False))
    fmu.setInt32([slave.vr["delay_samples"]], [2])
    fmu.setInt64([slave.vr["switching"]], [2])
    fmu.setBoolean([slave.vr["use_tde"]], [False])
    slave.set(phi_b=0.1)
    slave.ready()
    assert fmu.getInt32([slave.vr["delay_samples"]]) == [2] and fmu.getInt64([slave.vr["switching"]]) == [2]
    assert fmu.getInt32([slave.vr["switching_code"]]) == [2]  # one value under two names
    assert fmu.getBoolean([slave.vr["use_tde"], slave.vr["tau_applied_valid"]]) == [False, False]
    for k in range(4):
        if k:
            fmu.doStep((k - 1) * 0.003, 0.003)
        args = (k * 0.003, (0.1 * k, 0.02, 0.0), (0.3, 0.0, -0.1 * k), z, z, z)
        slave.set(**dict(zip(INPUTS, (*args[1], *args[2], *z, *z, *z))))
        assert tuple(slave.get(*OUTPUTS[:3])) == py.step(*args)


# ---- hostile calls ---------------------------------------------------------------------------------


def test_calls_out_of_order_are_illegal_call_sequences(slave: Slave) -> None:
    fmu = slave.fmu
    with pytest.raises(FMICallException, match=ERROR):
        fmu.doStep(0.0, 0.003)
    assert "fmi3DoStep: Illegal call sequence: not allowed in Instantiated" in slave.last()
    # now in the Error mode: only getters, Reset and FreeInstance lead on
    with pytest.raises(FMICallException, match=ERROR):
        fmu.enterInitializationMode()
    assert "not allowed in Error" in slave.last()
    fmu.reset()
    with pytest.raises(FMICallException, match=ERROR):
        slave.get("tau_phi")  # not before initialization
    assert "fmi3GetFloat64: Illegal call sequence" in slave.last()
    fmu.reset()
    with pytest.raises(FMICallException, match=ERROR):
        fmu.exitInitializationMode()
    fmu.reset()
    slave.ready()
    with pytest.raises(FMICallException, match=ERROR):
        slave.set(lam_phi=3.0)
    assert "fixed parameter can only be set before" in slave.last()
    fmu.reset()
    slave.ready()
    fmu.terminate()
    with pytest.raises(FMICallException, match=ERROR):
        fmu.doStep(0.0, 0.003)
    assert "not allowed in Terminated" in slave.last()


def test_fmi3_do_step_must_advance_by_ts(slave: Slave) -> None:
    fmu = slave.fmu
    slave.ready(start=1.5)
    with pytest.raises(FMICallException, match=ERROR):
        fmu.doStep(1.5, 0.001)
    assert "fmi3DoStep: communicationStepSize = 0.001" in slave.last()
    assert "exactly one sample, Ts = 0.003" in slave.last()
    fmu.reset()
    slave.ready(start=1.5)
    assert fmu.doStep(1.5, 0.003)[3] == pytest.approx(1.503)
    with pytest.raises(FMICallException, match=ERROR):
        fmu.doStep(1.5, 0.003)  # the same point again: a gap or a repeat is refused
    assert "sample k = 1, t_k = 1.50" in slave.last()


@pytest.mark.parametrize("name", INPUTS[::4])
def test_a_nan_input_is_refused_naming_the_variable(slave: Slave, name: str) -> None:
    slave.ready()
    with pytest.raises(FMICallException, match=ERROR):
        slave.set(psi_dot_ref=0.1, **{name: math.nan})
    assert f"fmi3SetFloat64: {name} (vr {slave.vr[name]}) = nan refused: not a finite number" in slave.last()
    slave.fmu.reset()
    slave.ready()
    assert slave.get("psi_dot_ref") == [0.0]  # the refused call changed nothing


def test_wrong_types_counts_and_the_independent_variable_are_refused(slave: Slave) -> None:
    fmu, vr = slave.fmu, slave.vr
    slave.ready()
    with pytest.raises(FMICallException, match=ERROR):
        fmu.getInt32([vr["switching"]])
    assert "switching (vr 47) is an Enumeration variable, not Int32" in slave.last()
    fmu.reset()
    slave.ready()
    with pytest.raises(FMICallException, match=ERROR):
        fmu.getInt64([vr["delay_samples"]])
    assert "delay_samples (vr 46) is a Integer variable, not Enumeration" in slave.last()
    fmu.reset()
    slave.ready()
    with pytest.raises(FMICallException, match=ERROR):
        fmu.getFloat64([vr["phi"], vr["theta"]], nValues=1)
    assert "nValues = 1, but 2 scalar variables were given" in slave.last()
    fmu.reset()
    slave.ready()
    with pytest.raises(FMICallException, match=ERROR):
        slave.set(time=1.0)
    assert "time (vr 50) is the independent variable" in slave.last()
    fmu.reset()
    with pytest.raises(FMICallException, match=ERROR):
        fmu.setInt64([vr["switching"]], [2**40])
    assert "1 (sign), 2 (sat) or 3 (tanh)" in slave.last()
    fmu.reset()
    with pytest.raises(FMICallException, match=ERROR):
        fmu.setInt64([vr["switching"]], [0])
    assert "switching (vr 47) = 0 refused" in slave.last()


def test_instantiation_refusals(fmu_path: Path, md, tmp_path: Path) -> None:
    messages: list[str] = []

    def log(env, st, cat, msg) -> None:
        messages.append(msg.decode())

    fmu = FMU3Slave(guid="{wrong}", unzipDirectory=extract(str(fmu_path), unzipdir=str(tmp_path)),
                    modelIdentifier="SmcTdeController", instanceName="c")
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(loggingOn=True, logMessage=log)
    assert "wrong instantiationToken \"{wrong}\"" in messages[-1]
    fmu.guid = md.guid
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(loggingOn=True, eventModeUsed=True, logMessage=log)
    assert "hasEventMode = false" in messages[-1]
    fmu.freeLibrary()


# ---- leaks and memory errors -------------------------------------------------------------------------

LEAK_DRIVER = r"""
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include "fmi3Functions.h"

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    (void)env; (void)status; (void)category; (void)message;
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name)

int main(int argc, char **argv)
{
    void *lib = argc == 4 ? dlopen(argv[1], RTLD_NOW) : NULL;
    int cycles = argc == 4 ? atoi(argv[3]) : 0, k, i, failures = 0;
    fmi3ValueReference many[100], in[15], out[12];
    fmi3Boolean flags[100];
    fmi3Int64 enums[100];
    fmi3Float64 x[15], y[12];
    if (lib == NULL) { return 2; }
    LOAD(fmi3InstantiateCoSimulation); LOAD(fmi3FreeInstance); LOAD(fmi3EnterInitializationMode);
    LOAD(fmi3ExitInitializationMode); LOAD(fmi3SetFloat64); LOAD(fmi3GetFloat64); LOAD(fmi3DoStep);
    LOAD(fmi3Reset); LOAD(fmi3SetBoolean); LOAD(fmi3GetInt64); LOAD(fmi3Terminate);
    for (i = 0; i < 15; i++) { in[i] = (fmi3ValueReference)i; x[i] = 0.01 * i; }
    for (i = 0; i < 12; i++) { out[i] = (fmi3ValueReference)(18 + i); }
    for (i = 0; i < 100; i++) { many[i] = 49; flags[i] = fmi3False; }
    for (k = 0; k < cycles; k++) {
        fmi3Boolean a, b, c; fmi3Float64 t;
        fmi3Instance inst = fmi3InstantiateCoSimulation("c", argv[2], "", fmi3False, fmi3True, fmi3False, fmi3False,
                                                        NULL, 0, NULL, logger, NULL);
        if (inst == NULL) { failures++; continue; }
        failures += fmi3SetBoolean(inst, many, 100, flags, 100) != fmi3OK;       /* > 64: the allocated buffer */
        failures += fmi3EnterInitializationMode(inst, fmi3False, 0.0, 0.0, fmi3False, 0.0) != fmi3OK;
        failures += fmi3ExitInitializationMode(inst) != fmi3OK;
        for (i = 0; i < 100; i++) { many[i] = 47; }
        failures += fmi3GetInt64(inst, many, 100, enums, 100) != fmi3OK || enums[99] != 1;
        for (i = 0; i < 100; i++) { many[i] = 49; }
        failures += fmi3SetFloat64(inst, in, 15, x, 15) != fmi3OK;
        failures += fmi3GetFloat64(inst, out, 12, y, 12) != fmi3OK;
        failures += fmi3DoStep(inst, 0.0, 0.003, fmi3True, &a, &b, &c, &t) != fmi3OK;
        failures += fmi3DoStep(inst, 0.003, 0.001, fmi3True, &a, &b, &c, &t) != fmi3Error; /* wrong step */
        failures += fmi3Reset(inst) != fmi3OK;
        if (k % 2) {
            failures += fmi3EnterInitializationMode(inst, fmi3False, 0.0, 0.0, fmi3False, 0.0) != fmi3OK;
            failures += fmi3ExitInitializationMode(inst) != fmi3OK;
            failures += fmi3Terminate(inst) != fmi3OK;
        }
        fmi3FreeInstance(inst);
    }
    printf("cycles=%d failures=%d\n", cycles, failures);
    dlclose(lib);
    return failures != 0;
}
"""
VALGRIND = ["--leak-check=full", "--errors-for-leak-kinds=definite,indirect,possible",
            "--show-leak-kinds=definite,indirect,possible", "--error-exitcode=99", "-q"]


@pytest.fixture(scope="module")
def leak_driver(fmu_path: Path, tmp_path_factory) -> tuple[Path, Path]:
    import os

    from trirotor.fmi.fmu_build import FMU_SRC

    folder = tmp_path_factory.mktemp("ctl3_leaks")
    (folder / "driver.c").write_text(LEAK_DRIVER, encoding="utf-8")
    cc = os.environ.get("CC", "").split() or ["cc"]
    result = subprocess.run([*cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-g", "-O1", f"-I{FMU_SRC / 'include'}",
                             str(folder / "driver.c"), "-ldl", "-o", str(folder / "driver")],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
    so = "binaries/x86_64-linux/SmcTdeController.so"
    with zipfile.ZipFile(fmu_path) as zf:
        zf.extract(so, folder)
    return folder / "driver", folder / so


def test_no_leaks_or_memory_errors_under_valgrind(leak_driver: tuple[Path, Path], record_property) -> None:
    """1,000 instantiate/set/initialize/step/error/reset/free cycles (the >64-value conversion buffer
    included), the FMU's own binary dlopen'ed, under valgrind."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not on PATH")
    exe, lib = leak_driver
    result = subprocess.run([valgrind, *VALGRIND, str(exe), str(lib), TOKEN, "1000"], capture_output=True,
                            text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stdout + result.stderr[-4000:]
    assert "cycles=1000 failures=0" in result.stdout
    record_property("valgrind", result.stdout.strip())

"""The signal-source FMU (fmu_src/source/, issue 22): fmpy-valid in both FMI versions, its outputs
connect one to one to the controller FMU's reference inputs and the plant FMU's disturbance inputs,
they equal the table at the sample times bit for bit (sample-and-hold, and linear interpolation in
between with interpolation = 1), and a bad table (missing, malformed, non-monotonic, non-finite)
refuses the instance with a log line naming the file and the line."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import calloc, extract, free, read_model_description, simulate_fmu
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from trirotor.fmi.fmu_build import FMU_SRC
from trirotor.fmi.source_fmu import SOURCE_OUTPUTS, TABLE_FILE, ensure_source_fmu, write_signal_table

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the FMUs are built on Linux")

VERSIONS = ("2.0", "3.0")
TS = 0.003
N = 40


def _table() -> tuple[list[float], dict[str, list[float]]]:
    """Sample times k Ts (computed as the harness does, k * Ts) and values that are no round numbers."""
    t = [k * TS for k in range(N)]
    cols = {name: [math.sin(0.37 * (i + 1) * k + 0.1 * i) * 10.0 ** (i % 4 - 2) for k in range(N)]
            for i, name in enumerate(SOURCE_OUTPUTS)}
    return t, cols


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("source-build")


@pytest.fixture(scope="module", params=VERSIONS)
def fmu(request, build_dir: Path) -> tuple[str, Path]:
    path = ensure_source_fmu(_table(), build_dir / f"table-{request.param}.fmu", fmi_version=request.param,
                             build_dir=build_dir)
    return request.param, path


class Slave:
    """An instance of a source FMU of either version, every log message kept."""

    def __init__(self, version: str, fmu: Path, folder: Path) -> None:
        self.messages: list[str] = []
        md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.v3 = version == "3.0"
        cls = FMU3Slave if self.v3 else FMU2Slave
        self.fmu = cls(guid=md.guid, unzipDirectory=extract(str(fmu), unzipdir=str(folder)),
                       modelIdentifier=md.coSimulation.modelIdentifier, instanceName="source")
        if self.v3:
            self.fmu.instantiate(loggingOn=True, logMessage=lambda env, st, cat, msg: self._log(msg))
        else:
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, st, cat, msg: self._log(msg))
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self._cb = cb
            self.fmu.instantiate(callbacks=cb)

    def _log(self, message: bytes) -> None:
        self.messages.append(message.decode())

    def start(self, interpolation: int | None = None) -> Slave:
        if self.v3:
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        if interpolation is not None:
            self.set_interpolation(interpolation)
        self.fmu.exitInitializationMode()
        return self

    def set_interpolation(self, value: int) -> None:
        (self.fmu.setInt32 if self.v3 else self.fmu.setInteger)([self.vr["interpolation"]], [value])

    def get(self, names=SOURCE_OUTPUTS) -> list[float]:
        getter = self.fmu.getFloat64 if self.v3 else self.fmu.getReal
        return getter([self.vr[n] for n in names])

    def step(self, t: float, h: float) -> None:
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def close(self) -> None:
        self.fmu.freeInstance()
        self.fmu.freeLibrary()


_LAST: list[str] = []


def _refused(version: str, fmu: Path, folder: Path) -> str:
    s = Slave.__new__(Slave)
    s.messages = _LAST
    _LAST.clear()
    md = read_model_description(str(fmu))
    cls = FMU3Slave if version == "3.0" else FMU2Slave
    s.fmu = cls(guid=md.guid, unzipDirectory=extract(str(fmu), unzipdir=str(folder)),
                modelIdentifier=md.coSimulation.modelIdentifier, instanceName="source")
    with pytest.raises(Exception, match="Failed to instantiate"):
        if version == "3.0":
            s.fmu.instantiate(loggingOn=True, logMessage=lambda env, st, cat, msg: _LAST.append(msg.decode()))
        else:
            cb = fmi2CallbackFunctions()
            cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, st, cat, msg: _LAST.append(msg.decode()))
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            s._cb = cb
            s.fmu.instantiate(callbacks=cb)
    s.fmu.freeLibrary()
    assert _LAST, "the refusal was not logged"
    return _LAST[-1]


# ---- the FMU -----------------------------------------------------------------------------------------


def test_the_fmu_validates_and_carries_its_table_and_sources(fmu: tuple[str, Path]) -> None:
    version, path = fmu
    assert validate_fmu(str(path)) == []
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
        table = zf.read(f"resources/{TABLE_FILE}").decode()
    assert {"sources/source.c", "sources/instance.c", "sources/config.h", "sources/instance.h",
            f"sources/fmi{version[0]}_wrapper.c", "documentation/index.html"} <= names
    assert table.splitlines()[0] == ",".join(f'"{n}"' for n in ("time", *SOURCE_OUTPUTS))
    md = read_model_description(str(path))
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert outputs == list(SOURCE_OUTPUTS)
    assert not [v for v in md.modelVariables if v.causality == "input"]


def test_the_outputs_are_named_as_the_inputs_they_drive() -> None:
    plant = {v.name for v in read_model_description(str(FMU_SRC / "modelDescription.xml")).modelVariables
             if v.causality == "input"}
    controller = {v.name for v in read_model_description(str(FMU_SRC / "controller" / "modelDescription.xml"))
                  .modelVariables if v.causality == "input"}
    assert {n for n in SOURCE_OUTPUTS if n.endswith("_ref")} <= controller
    assert {n for n in SOURCE_OUTPUTS if not n.endswith("_ref")} <= plant
    assert all(n in plant | controller for n in SOURCE_OUTPUTS)


def test_fmpy_reproduces_the_table_at_the_sample_times_bit_for_bit(fmu: tuple[str, Path]) -> None:
    version, path = fmu
    t, cols = _table()
    r = simulate_fmu(str(path), stop_time=(N - 1) * TS, output_interval=TS, fmi_type="CoSimulation")
    assert len(r) == N
    for name in SOURCE_OUTPUTS:
        assert np.array_equal(r[name], np.array(cols[name])), name


def test_hold_between_samples_and_linear_interpolation(fmu: tuple[str, Path], tmp_path: Path) -> None:
    version, path = fmu
    t, cols = _table()
    hold = Slave(version, path, tmp_path / "hold").start()
    lin = Slave(version, path, tmp_path / "lin").start(interpolation=1)
    try:
        now = 0.0
        for k in range(2 * (N - 1)):  # half steps: on a row, then between rows
            row = k // 2
            expected_hold = [cols[n][row] for n in SOURCE_OUTPUTS]
            assert hold.get() == expected_hold, k
            if k % 2 == 0:
                assert lin.get() == expected_hold, k  # on a row: the row exactly
            else:
                w = (now - t[row]) / (t[row + 1] - t[row])
                want = [cols[n][row] + w * (cols[n][row + 1] - cols[n][row]) for n in SOURCE_OUTPUTS]
                assert lin.get() == pytest.approx(want, rel=1e-12, abs=1e-15), k
            for s in (hold, lin):
                s.step(now, TS / 2)
            now += TS / 2
        for s in (hold, lin):  # after the last row: the last row
            s.step(now, 1.0)
            assert s.get() == [cols[n][-1] for n in SOURCE_OUTPUTS]
    finally:
        hold.close()
        lin.close()


def test_a_time_a_hair_before_a_row_is_that_row(fmu: tuple[str, Path], tmp_path: Path) -> None:
    """A master that adds its step (t += h) lands a few ulp off k Ts: the exact-time tolerance."""
    version, path = fmu
    t, cols = _table()
    s = Slave(version, path, tmp_path).start()
    try:
        now = 0.0
        for k in range(1, 11):
            s.step(now, 0.1 * TS)
            now += 0.1 * TS  # ten steps of 0.1 Ts: 0.003 -> 0.0030000000000000005 or so
        assert now != t[1] and abs(now - t[1]) < 1e-15
        assert s.get() == [cols[n][1] for n in SOURCE_OUTPUTS]
    finally:
        s.close()


def test_reset_keeps_the_table_and_restores_the_parameter(fmu: tuple[str, Path], tmp_path: Path) -> None:
    version, path = fmu
    t, cols = _table()
    s = Slave(version, path, tmp_path).start(interpolation=1)
    try:
        s.step(0.0, 2.5 * TS)
        s.fmu.reset()
        s.start()
        assert s.get() == [cols[n][0] for n in SOURCE_OUTPUTS]
        s.step(0.0, 2.5 * TS)
        assert s.get() == [cols[n][2] for n in SOURCE_OUTPUTS]  # hold again: the default
    finally:
        s.close()


def test_hostile_calls_are_errors_with_a_message(fmu: tuple[str, Path], tmp_path: Path) -> None:
    version, path = fmu
    s = Slave(version, path, tmp_path)
    try:
        with pytest.raises(Exception, match="status 3"):
            s.set_interpolation(2)
        assert "interpolation (vr 15) = 2 refused: must be 0 (sample-and-hold) or 1" in s.messages[-1]
        s.fmu.reset()
        s.start()
        with pytest.raises(Exception, match="status 3"):
            s.set_interpolation(1)  # a fixed parameter, after initialization
        assert "fixed parameter can only be set before ExitInitializationMode" in s.messages[-1]
        s.fmu.reset()
        s.start()
        with pytest.raises(Exception, match="status 3"):
            s.step(0.5, TS)
        assert "currentCommunicationPoint = 0.5" in s.messages[-1]
        s.fmu.reset()
        s.start()
        with pytest.raises(Exception, match="status 3"):
            s.step(0.0, -TS)
        assert "the step > 0" in s.messages[-1]
        s.fmu.reset()
        s.start()
        with pytest.raises(Exception, match="status 3"):
            (s.fmu.setFloat64 if s.v3 else s.fmu.setReal)([s.vr["phi_ref"]], [1.0])
        assert "phi_ref (vr 0) is an output" in s.messages[-1]
    finally:
        s.close()


# ---- bad tables ------------------------------------------------------------------------------------------

HEADER = ",".join(("time", *SOURCE_OUTPUTS))
ROW = ",".join(["0.5"] * len(SOURCE_OUTPUTS))
BAD_TABLES = {
    "short row": (f"{HEADER}\n0,{ROW}\n0.003,1,2\n", "line 3: 3 fields, the header has 16"),
    "long row": (f"{HEADER}\n0,{ROW},7\n", "line 2: more fields than the header's 16"),
    "not a number": (f"# a comment\n{HEADER}\n0,{ROW}\n0.003,{ROW[:-4]},abc\n",
                     'line 4: column 16 (h_psi): "abc" is not a number'),
    "non-monotonic": (f"{HEADER}\n0,{ROW}\n0.003,{ROW}\n0.003,{ROW}\n",
                      "line 4: time 0.0030000000000000001 s is not after the previous row's"),
    "time going back": (f"{HEADER}\n0.003,{ROW}\n\n0,{ROW}\n", "line 4: time 0 s is not after"),
    "nan": (f"{HEADER}\n0,{ROW}\n0.003,nan,{ROW[4:]}\n", 'line 3: column 2 (phi_ref): "nan" is not finite'),
    "inf time": (f"{HEADER}\ninf,{ROW}\n", 'line 2: column 1 (time): "inf" is not finite'),
    "unknown column": (HEADER.replace("psi_ref", "psi_rf") + f"\n0,{ROW}\n", 'line 1: unknown column "psi_rf"'),
    "missing column": (HEADER.replace(",h_psi", "") + f"\n0,{ROW[4:]}\n", 'line 1: the header lacks column "h_psi"'),
    "column twice": (HEADER.replace("h_psi", "h_phi") + f"\n0,{ROW}\n", 'line 1: a column twice: "h_phi"'),
    "no time": (HEADER.replace("time", "t") + f"\n0,{ROW}\n", 'the header must start with "time", not "t"'),
    "no rows": (f"{HEADER}\n", "no data rows after the header"),
    "empty": ("", "no header"),
}


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("case", list(BAD_TABLES))
def test_a_bad_table_refuses_the_instance_naming_file_and_line(version: str, case: str, build_dir: Path,
                                                                tmp_path: Path) -> None:
    text, expected = BAD_TABLES[case]
    table = tmp_path / "bad.csv"
    table.write_text(text, encoding="utf-8")
    path = ensure_source_fmu(table, tmp_path / "bad.fmu", fmi_version=version, build_dir=build_dir)
    message = _refused(version, path, tmp_path / "x")
    assert f"{TABLE_FILE} " in message and expected in message, message
    assert str(tmp_path / "x" / "resources") in message


@pytest.mark.parametrize("version", VERSIONS)
def test_a_missing_table_refuses_the_instance(version: str, fmu, build_dir: Path, tmp_path: Path) -> None:
    path = ensure_source_fmu(_table(), tmp_path / "t.fmu", fmi_version=version, build_dir=build_dir)
    folder = tmp_path / "x"
    extract(str(path), unzipdir=str(folder))
    (folder / "resources" / TABLE_FILE).unlink()
    stripped = tmp_path / "stripped.fmu"
    shutil.make_archive(str(stripped.with_suffix("")), "zip", folder)
    shutil.move(str(stripped.with_suffix(".zip")), stripped)
    message = _refused(version, stripped, tmp_path / "y")
    assert "cannot open the signal table" in message and TABLE_FILE in message
    assert "No such file" in message


def test_write_signal_table_refuses_what_the_fmu_would(tmp_path: Path) -> None:
    t, cols = _table()
    with pytest.raises(ValueError, match="missing"):
        write_signal_table(tmp_path / "a.csv", t, {k: v for k, v in cols.items() if k != "h_psi"})
    with pytest.raises(ValueError, match="not finite"):
        write_signal_table(tmp_path / "a.csv", t, {**cols, "phi_ref": [math.nan] * N})
    with pytest.raises(ValueError, match="is not after"):
        write_signal_table(tmp_path / "a.csv", [0.0, 0.0] + t[2:], cols)
    with pytest.raises(ValueError, match="has 3 values"):
        write_signal_table(tmp_path / "a.csv", t, {**cols, "h_phi": [0.0, 1.0, 2.0]})


# ---- memory ------------------------------------------------------------------------------------------------

DRIVER = r"""
#include <dlfcn.h>
#include <stdio.h>
#include <string.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...)
{
    (void)e; (void)n; (void)s; (void)c; (void)m;
}

int main(int argc, char **argv)
{
    void *lib = dlopen(argv[1], RTLD_NOW);
    fmi2CallbackFunctions cb = {logger, NULL, NULL, NULL, NULL};
    int k, failures = 0;
    if (lib == NULL || argc < 5) return 2;
    fmi2InstantiateTYPE *inst = (fmi2InstantiateTYPE *)dlsym(lib, "fmi2Instantiate");
    fmi2FreeInstanceTYPE *freeI = (fmi2FreeInstanceTYPE *)dlsym(lib, "fmi2FreeInstance");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)dlsym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)dlsym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exitI = (fmi2ExitInitializationModeTYPE *)dlsym(lib, "fmi2ExitInitializationMode");
    fmi2DoStepTYPE *step = (fmi2DoStepTYPE *)dlsym(lib, "fmi2DoStep");
    fmi2GetRealTYPE *get = (fmi2GetRealTYPE *)dlsym(lib, "fmi2GetReal");
    fmi2ResetTYPE *reset = (fmi2ResetTYPE *)dlsym(lib, "fmi2Reset");
    for (k = 0; k < 20; k++) {
        fmi2Component c = inst("s", fmi2CoSimulation, argv[2], argv[3], &cb, fmi2False, fmi2False);
        fmi2Component bad = inst("s", fmi2CoSimulation, argv[2], argv[4], &cb, fmi2False, fmi2False);
        fmi2ValueReference vr[15] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14};
        fmi2Real y[15];
        int j;
        failures += c == NULL || bad != NULL;
        if (c == NULL) continue;
        failures += setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK || enter(c) != fmi2OK || exitI(c) != fmi2OK;
        for (j = 0; j < 50; j++) {
            failures += step(c, j * 0.001, 0.001, fmi2True) != fmi2OK || get(c, vr, 15, y) != fmi2OK;
        }
        failures += reset(c) != fmi2OK;
        freeI(c);
    }
    printf("failures=%d\n", failures);
    dlclose(lib);
    return failures != 0;
}
"""


def test_no_leak_or_memory_error_under_valgrind(build_dir: Path, tmp_path: Path) -> None:
    valgrind, cc = shutil.which("valgrind"), shutil.which("cc")
    if valgrind is None or cc is None:
        pytest.skip("valgrind and cc needed")
    good = ensure_source_fmu(_table(), tmp_path / "good.fmu", build_dir=build_dir)
    (tmp_path / "bad.csv").write_text(f"{HEADER}\n0,{ROW}\n0,{ROW}\n", encoding="utf-8")
    bad = ensure_source_fmu(tmp_path / "bad.csv", tmp_path / "bad.fmu", build_dir=build_dir)
    good_dir, bad_dir = Path(extract(str(good), str(tmp_path / "g"))), Path(extract(str(bad), str(tmp_path / "b")))
    (tmp_path / "driver.c").write_text(DRIVER, encoding="utf-8")
    exe = tmp_path / "driver"
    subprocess.run([cc, "-std=c99", "-g", f"-I{FMU_SRC / 'include'}", str(tmp_path / "driver.c"), "-o", str(exe),
                    "-ldl"], check=True, capture_output=True)
    md = read_model_description(str(good))
    result = subprocess.run([valgrind, "--leak-check=full", "--errors-for-leak-kinds=definite,indirect",
                             "--error-exitcode=9", str(exe), str(good_dir / "binaries/linux64/SignalSource.so"),
                             md.guid, (good_dir / "resources").as_uri(), (bad_dir / "resources").as_uri()],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr[-3000:]
    assert "failures=0" in result.stdout
    assert "ERROR SUMMARY: 0 errors" in result.stderr

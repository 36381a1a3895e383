"""The FMU build (harness/fmu_build.py) and the artefact: zip layout, stamp, errors, fmpy validate,
exported symbols, and the shipped sources compiled by another tool (fmpy + cmake)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmu_helpers as H  # noqa: E402

from trirotor import fmu_build  # noqa: E402
from trirotor.fmu_build import FmuBuildError, build_fmu  # noqa: E402

EXPECTED_SYMBOLS = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset",
    "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString",
    "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString",
    "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate", "fmi2GetDirectionalDerivative",
    "fmi2EnterEventMode", "fmi2NewDiscreteStates", "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep", "fmi2SetTime", "fmi2SetContinuousStates", "fmi2GetDerivatives",
    "fmi2GetEventIndicators", "fmi2GetContinuousStates", "fmi2GetNominalsOfContinuousStates",
}


@pytest.fixture
def src_copy(tmp_path, monkeypatch):
    """A private copy of fmu_src/ that the build module uses instead of the real one."""
    copy = tmp_path / "fmu_src"
    shutil.copytree(fmu_build.FMU_SRC, copy)
    monkeypatch.setattr(fmu_build, "FMU_SRC", copy)
    return copy


def test_public_api():
    assert fmu_build.FMU_SRC == H.REPO_ROOT / "fmu_src"
    assert fmu_build.DEFAULT_BUILD_DIR == H.REPO_ROOT / "build"
    assert callable(fmu_build.ensure_fmu)
    assert issubclass(FmuBuildError, Exception)


def test_zip_layout():
    with zipfile.ZipFile(H.built_fmu()) as zf:
        names = set(zf.namelist())
        assert zf.comment.startswith(b"trirotor-fmu-build sha256=")
    assert names == {
        "modelDescription.xml",
        "binaries/linux64/TriRotorAttitude.so",
        "sources/model.c", "sources/fmi2_wrapper.c", "sources/model.h", "sources/config.h",
        "sources/fmi2Functions.h", "sources/fmi2FunctionTypes.h", "sources/fmi2TypesPlatform.h",
    }


def test_fmpy_validate_reports_no_problems():
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(H.built_fmu())) == []


def test_model_description_capabilities():
    from fmpy import read_model_description

    md = read_model_description(str(H.built_fmu()))
    assert md.fmiVersion == "2.0" and md.guid == H.GUID
    assert md.coSimulation is None
    me = md.modelExchange
    assert me.modelIdentifier == "TriRotorAttitude"
    assert me.needsExecutionTool is False
    assert me.canNotUseMemoryManagementFunctions is True
    assert me.canGetAndSetFMUstate is True and me.canSerializeFMUstate is True
    assert me.providesDirectionalDerivative is False
    assert [v.valueReference for v in md.modelVariables] == list(range(35))
    assert [v.name for v in md.modelVariables] == H.NAMES
    assert {u.name for u in md.unitDefinitions} >= {"rad", "rad/s", "rad/s2", "N", "N.m", "kg.m2", "m"}
    assert {c.name for c in md.logCategories} >= {"logEvents", "logStatusWarning", "logStatusError", "logAll"}
    # states are outputs, initial exact; derivatives point at them in state order
    assert [d.variable.name for d in md.derivatives] == [f"der({n})" for n in H.NAMES[:6]]
    assert [d.variable.derivative.name for d in md.derivatives] == H.NAMES[:6]
    for v in md.modelVariables[:6]:
        assert (v.causality, v.variability, v.initial) == ("output", "continuous", "exact")
    starts = {v.name: float(v.start) for v in md.modelVariables if v.start is not None}
    assert starts["alpha"] == pytest.approx(H.ALPHA_DEFAULT, abs=0, rel=1e-16)
    for name, value in H.PARAMS.items():
        assert starts[name] == value


def test_only_fmi2_symbols_exported():
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm (binutils) is not on PATH")
    out = subprocess.run([nm, "-D", "--defined-only", str(H.library_path())],
                         capture_output=True, text=True, check=True).stdout
    symbols = {line.split()[-1] for line in out.splitlines() if line.strip()}
    assert symbols == EXPECTED_SYMBOLS


def test_shipped_sources_honour_fmi2_function_prefix(tmp_path):
    """A tool that compiles the sources with FMI2_FUNCTION_PREFIX (source FMU, static linking,
    FMI 2.0 section 2.1.1) gets <prefix>fmi2... names and no plain fmi2 symbol."""
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm (binutils) is not on PATH")
    with zipfile.ZipFile(H.built_fmu()) as z:
        z.extractall(tmp_path)
    src = tmp_path / "sources"
    objs = []
    for c_file in sorted(src.glob("*.c")):
        obj = tmp_path / (c_file.stem + ".o")
        subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror",
                        "-DFMI2_FUNCTION_PREFIX=TriRotorAttitude_", f"-I{src}", "-c", str(c_file),
                        "-o", str(obj)], check=True, capture_output=True, text=True)
        objs.append(str(obj))
    out = subprocess.run([nm, "--defined-only", *objs], capture_output=True, text=True, check=True).stdout
    defined = {line.split()[-1] for line in out.splitlines() if " T " in line}
    assert {f"TriRotorAttitude_{name}" for name in EXPECTED_SYMBOLS} <= defined
    assert not {name for name in defined if name.startswith("fmi2")}


def test_second_build_is_skipped_and_force_rebuilds(tmp_path):
    first = build_fmu(tmp_path)
    stamp_time = first.stat().st_mtime_ns
    time.sleep(0.01)
    t0 = time.perf_counter()
    assert build_fmu(tmp_path) == first
    assert time.perf_counter() - t0 < 0.5  # only hashing
    assert first.stat().st_mtime_ns == stamp_time
    build_fmu(tmp_path, force=True)
    assert first.stat().st_mtime_ns != stamp_time
    assert [p.name for p in tmp_path.iterdir()] == ["TriRotorAttitude.fmu"]  # no temp files left


def test_source_change_triggers_rebuild(src_copy, tmp_path):
    fmu = build_fmu(tmp_path)
    before = zipfile.ZipFile(fmu).comment
    model_c = src_copy / "model.c"
    model_c.write_text(model_c.read_text() + "\n/* touched by a test */\n")
    build_fmu(tmp_path)
    with zipfile.ZipFile(fmu) as zf:
        assert zf.comment != before
        assert b"touched by a test" in zf.read("sources/model.c")


def test_compiler_error_raises_with_compiler_output(src_copy, tmp_path):
    model_c = src_copy / "model.c"
    model_c.write_text(model_c.read_text() + "\nint broken(void) { return undeclared_symbol; }\n")
    with pytest.raises(FmuBuildError) as info:
        build_fmu(tmp_path)
    assert "undeclared_symbol" in info.value.output
    assert "undeclared_symbol" in str(info.value)
    assert not (tmp_path / "TriRotorAttitude.fmu").exists()


def test_warning_is_an_error(src_copy, tmp_path):
    model_c = src_copy / "model.c"
    model_c.write_text(model_c.read_text() + "\nstatic int unused_helper(void) { return 1; }\n")
    with pytest.raises(FmuBuildError, match="unused"):
        build_fmu(tmp_path)


def test_missing_compiler_from_CC(monkeypatch, tmp_path):
    monkeypatch.setenv("CC", "/nonexistent/cc-for-test")
    with pytest.raises(FmuBuildError, match="cc-for-test"):
        build_fmu(tmp_path, force=True)


def test_CC_is_honoured(monkeypatch, tmp_path):
    log = tmp_path / "cc.log"
    wrapper = tmp_path / "mycc"
    wrapper.write_text(f'#!/bin/sh\necho "$@" >> "{log}"\nexec cc "$@"\n')
    wrapper.chmod(0o755)
    monkeypatch.setenv("CC", str(wrapper))
    build_fmu(tmp_path / "out", force=True)
    args = log.read_text()
    for flag in ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-fvisibility=hidden",
                 "-fPIC", "-O2", "-shared"):
        assert flag in args.split()


def test_guid_mismatch_is_refused(src_copy, tmp_path):
    xml = src_copy / "modelDescription.xml"
    xml.write_text(xml.read_text().replace(H.GUID, "{00000000-0000-0000-0000-000000000000}"))
    with pytest.raises(FmuBuildError, match="GUID"):
        build_fmu(tmp_path)


def test_shipped_sources_compile_with_fmpy_build(tmp_path, monkeypatch):
    """Another tool (fmpy + cmake) compiles sources/ alone into a working binary."""
    from fmpy import extract

    venv_bin = Path(sys.executable).parent
    monkeypatch.setenv("PATH", f"{venv_bin}{os.pathsep}{os.environ.get('PATH', '')}")
    if shutil.which("cmake") is None:
        pytest.skip("cmake is not installed (pip install cmake, part of the [test] extra)")
    unzipdir = tmp_path / "fmu"
    extract(str(H.built_fmu()), unzipdir=str(unzipdir))
    shutil.rmtree(unzipdir / "binaries")
    (tmp_path / "cmake-build").mkdir()
    result = subprocess.run(  # in a child process: cmake's chatter stays out of the test log
        [sys.executable, "-c",
         "import sys; from fmpy.build import build_platform_binary as b; b(sys.argv[1], sys.argv[2])",
         str(unzipdir), str(tmp_path / "cmake-build")],
        capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    library = unzipdir / "binaries" / "linux64" / "TriRotorAttitude.so"
    assert library.is_file()

    inst = H.Instance("cmake-built", model=H.load(unzipdir))
    try:
        assert inst.set(phi=0.1, theta=0.2, phi_dot=0.3, f1=2.0) == H.OK
        inst.to_continuous_time()
        status, dx = inst.derivatives()
        assert status == H.OK
        assert dx[0] == pytest.approx(0.3)
        assert dx[3] != 0.0
        # same numbers as the binary built by harness/fmu_build.py
        with H.Instance("reference") as ref:
            ref.set(phi=0.1, theta=0.2, phi_dot=0.3, f1=2.0)
            ref.to_continuous_time()
            assert ref.derivatives()[1] == pytest.approx(dx, rel=1e-13, abs=1e-13)
    finally:
        inst.close()

"""The FMU build (harness/trirotor/fmi/fmu_build.py) and the artefact: zip layout, stamp, errors, fmpy validate,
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

from trirotor.fmi import fmu_build  # noqa: E402
from trirotor.fmi.fmu_build import FmuBuildError, build_fmu  # noqa: E402

EXPECTED_SYMBOLS_FMI2 = {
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
    # Co-Simulation
    "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives", "fmi2DoStep", "fmi2CancelStep",
    "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus",
}
EXPECTED_SYMBOLS = EXPECTED_SYMBOLS_FMI2


def fmi3_api_names() -> set[str]:
    """Every function the official fmi3Functions.h declares (the vendored copy)."""
    import re

    text = (fmu_build.FMU_SRC / "include" / "fmi3Functions.h").read_text()
    return set(re.findall(r"^FMI3_Export\s+fmi3\w+TYPE\s+(fmi3\w+);", text, flags=re.M))


@pytest.fixture
def src_copy(tmp_path, monkeypatch):
    """A private copy of fmu_src/ that the build module uses instead of the real one."""
    copy = tmp_path / "fmu_src"
    shutil.copytree(fmu_build.FMU_SRC, copy)
    monkeypatch.setattr(fmu_build, "FMU_SRC", copy)
    return copy


def test_public_api():
    import inspect

    from trirotor_control.cbuild import default_build_dir

    assert fmu_build.FMU_SRC == H.REPO_ROOT / "fmu_src"  # a checkout: the sources themselves
    assert fmu_build.default_build_dir is default_build_dir
    assert list(fmu_build.VARIANTS) == ["fmi2", "fmi3"]
    assert str(inspect.signature(fmu_build.build_fmu)) == \
        "(build_dir: 'Path | str | None' = None, force: 'bool' = False, variant: 'str' = 'fmi2') -> 'Path'"
    assert str(inspect.signature(fmu_build.ensure_fmu)) == "(variant: 'str' = 'fmi2') -> 'Path'"
    assert str(inspect.signature(fmu_build.build_all)) == ("(build_dir: 'Path | str | None' = None, force: 'bool' = "
                                                           "False, names: 'Iterable[str] | None' = None) -> 'list[Path]'")
    assert issubclass(FmuBuildError, Exception)


CORE = {"sources/model.c", "sources/trig.c", "sources/cosim.c", "sources/plant.c", "sources/instance.c", "sources/model.h",
        "sources/config.h", "sources/trig.h", "sources/cosim.h", "sources/instance.h",
        "documentation/index.html", "documentation/externalDependencies.txt", "modelDescription.xml"}


def test_zip_layout_fmi2():
    with zipfile.ZipFile(H.built_fmu("fmi2")) as zf:
        names = set(zf.namelist())
        assert zf.comment.startswith(b"trirotor-fmu-build sha256=")
    assert names == CORE | {
        "binaries/linux64/TriRotorAttitude.so", "sources/fmi2_wrapper.c",
        "sources/fmi2Functions.h", "sources/fmi2FunctionTypes.h", "sources/fmi2TypesPlatform.h",
    }


def test_zip_layout_fmi3():
    with zipfile.ZipFile(H.built_fmu("fmi3")) as zf:
        names = set(zf.namelist())
    assert names == CORE | {
        "binaries/x86_64-linux/TriRotorAttitude.so", "sources/fmi3_wrapper.c", "sources/buildDescription.xml",
        "sources/fmi3Functions.h", "sources/fmi3FunctionTypes.h", "sources/fmi3PlatformTypes.h",
    }


def test_build_all_and_unknown_names(tmp_path):
    paths = fmu_build.build_all(tmp_path)
    assert [p.name for p in paths] == ["TriRotorAttitude.fmu", "TriRotorAttitude-fmi3.fmu"]
    assert fmu_build.build_all(tmp_path, names=["fmi3"]) == [paths[1]]
    with pytest.raises(FmuBuildError, match="unknown FMU variant 'fmi4'"):
        fmu_build.build_all(tmp_path / "other", names=["fmi2", "fmi4"])
    assert not (tmp_path / "other").exists()  # nothing was built


def test_default_build_dir_follows_the_rule(tmp_path, monkeypatch):
    monkeypatch.setenv("TRIROTOR_BUILD_DIR", str(tmp_path / "cache"))
    assert fmu_build.ensure_fmu("fmi3") == tmp_path / "cache" / "TriRotorAttitude-fmi3.fmu"
    assert fmu_build.ensure_fmu() == tmp_path / "cache" / "TriRotorAttitude.fmu"


@pytest.mark.parametrize("variant", H.VERSIONS)
def test_fmpy_validate_reports_no_problems(variant):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(H.built_fmu(variant))) == []


def test_model_description_capabilities():
    from fmpy import read_model_description

    md = read_model_description(str(H.built_fmu()))
    assert md.fmiVersion == "2.0" and md.guid == H.GUID
    for me in (md.modelExchange, md.coSimulation):
        assert me.modelIdentifier == "TriRotorAttitude"
        assert me.needsExecutionTool is False
        assert me.canNotUseMemoryManagementFunctions is True
        assert me.canGetAndSetFMUstate is True and me.canSerializeFMUstate is True
        assert me.providesDirectionalDerivative is True
    cs = md.coSimulation
    assert cs.canHandleVariableCommunicationStepSize is True and cs.canInterpolateInputs is True
    assert cs.maxOutputDerivativeOrder == 0
    assert [v.valueReference for v in md.modelVariables] == list(range(62))
    assert [v.name for v in md.modelVariables] == H.NAMES
    assert {u.name for u in md.unitDefinitions} >= {"rad", "rad/s", "rad/s2", "N", "N/s", "N.m", "kg.m2", "m"}
    assert {c.name for c in md.logCategories} >= {"logEvents", "logStatusWarning", "logStatusError", "logAll"}
    # attitude states are outputs, initial exact; then the actuator states (local, initial calculated);
    # derivatives point at them in state order
    state_names = [H.NAMES[vr] for vr in H.ALL_STATES]
    assert md.numberOfContinuousStates == H.NX == 10
    assert [d.variable.name for d in md.derivatives] == [f"der({n})" for n in state_names]
    assert [d.variable.derivative.name for d in md.derivatives] == state_names
    for v in md.modelVariables[:6]:
        assert (v.causality, v.variability, v.initial) == ("output", "continuous", "exact")
    for vr in H.ACTUATOR_STATES:
        v = md.modelVariables[vr]
        assert (v.causality, v.variability, v.initial, v.start) == ("local", "continuous", "calculated", None)
    for vr in H.APPLIED:
        assert (md.modelVariables[vr].causality, md.modelVariables[vr].initial) == ("output", "calculated")
    starts = {v.name: float(v.start) for v in md.modelVariables if v.start is not None}
    for name, value in H.ACTUATOR_DEFAULTS.items():  # the ideal actuators: +-INF limits, zero lags
        assert starts[name] == value and md.modelVariables[H.VR[name]].causality == "parameter"
    assert starts["alpha"] == pytest.approx(H.ALPHA_DEFAULT, abs=0, rel=1e-16)
    for name, value in H.PARAMS.items():
        assert starts[name] == value
    assert starts["cs_max_step"] == H.CS_MAX_STEP_DEFAULT
    assert md.defaultExperiment.stepSize == "0.003"


def test_model_description_fmi3_matches_fmi2():
    """Same names, value references, causalities, units, starts and descriptions (bar the version's
    status names); the same dependencies, by value reference."""
    from fmpy import read_model_description

    md2 = read_model_description(str(H.built_fmu("fmi2")))
    md3 = read_model_description(str(H.built_fmu("fmi3")))
    assert md3.fmiVersion == "3.0" and md3.instantiationToken == H.GUID
    for interface in (md3.modelExchange, md3.coSimulation):
        assert interface.modelIdentifier == "TriRotorAttitude"
        assert interface.providesAdjointDerivatives is True
        assert interface.canGetAndSetFMUstate is True and interface.canSerializeFMUstate is True
    assert md3.coSimulation.canHandleVariableCommunicationStepSize is True
    assert md3.coSimulation.mightReturnEarlyFromDoStep is True and md3.coSimulation.hasEventMode is True
    import xml.etree.ElementTree as ET  # fmpy 0.3 does not read providesDirectionalDerivatives (FMI 3.0)

    with zipfile.ZipFile(H.built_fmu("fmi3")) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    for name in ("ModelExchange", "CoSimulation"):
        assert root.find(name).get("providesDirectionalDerivatives") == "true"
    for v2, v3 in zip(md2.modelVariables, md3.modelVariables, strict=True):
        assert v3.type == "Float64"
        for attr in ("name", "valueReference", "causality", "variability", "initial", "unit", "start",
                     "min", "max", "displayUnit"):
            assert getattr(v2, attr) == getattr(v3, attr), (v2.name, attr)
        assert v2.description.replace("fmi2", "fmi3").replace("an error", "fmi3Error") == v3.description
        assert (v2.derivative and v2.derivative.valueReference) == (v3.derivative and v3.derivative.valueReference)

    def deps(unknowns):
        return [(u.variable.valueReference, sorted(d.valueReference for d in u.dependencies)) for u in unknowns]

    assert deps(md2.outputs) == deps(md3.outputs)
    assert deps(md2.derivatives) == deps(md3.derivatives)
    assert deps(md2.initialUnknowns) == deps(md3.initialUnknowns)
    assert {u.name for u in md2.unitDefinitions} == {u.name for u in md3.unitDefinitions}


def test_documentation_lists_every_variable():
    with zipfile.ZipFile(H.built_fmu("fmi3")) as zf:
        page = zf.read("documentation/index.html").decode()
    for name in H.NAMES:
        assert f"<td>{name}</td>" in page
    for topic in ("pitch_limit", "eq. (1)", "cs_max_step", "fmi2LastSuccessfulTime", "earlyReturn"):
        assert topic in page


def test_build_description_declares_libm_and_the_sources():
    import xml.etree.ElementTree as ET

    with zipfile.ZipFile(H.built_fmu("fmi3")) as zf:
        root = ET.fromstring(zf.read("sources/buildDescription.xml"))
        names = set(zf.namelist())
    config = root.find("BuildConfiguration")
    assert config.get("modelIdentifier") == "TriRotorAttitude"
    files = [f.get("name") for f in config.findall("SourceFileSet/SourceFile")]
    assert files == ["model.c", "trig.c", "cosim.c", "plant.c", "instance.c", "fmi3_wrapper.c"]
    assert all(f"sources/{f}" in names for f in files)
    assert [(lib.get("name"), lib.get("external")) for lib in config.findall("Library")] == [("m", "true")]


def _exported(library: Path) -> set[str]:
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm (binutils) is not on PATH")
    out = subprocess.run([nm, "-D", "--defined-only", str(library)], capture_output=True, text=True,
                         check=True).stdout
    return {line.split()[-1] for line in out.splitlines() if line.strip()}


def test_only_fmi2_symbols_exported():
    assert _exported(H.library_path("fmi2")) == EXPECTED_SYMBOLS_FMI2


def test_only_fmi3_symbols_exported():
    expected = fmi3_api_names()
    assert len(expected) == 75  # every function of FMI 3.0.2's fmi3Functions.h, Scheduled Execution's included
    assert _exported(H.library_path("fmi3")) == expected


@pytest.mark.parametrize("variant", H.VERSIONS)
def test_binary_needs_libm(variant):
    readelf = shutil.which("readelf")
    if readelf is None:
        pytest.skip("readelf (binutils) is not on PATH")
    out = subprocess.run([readelf, "-d", str(H.library_path(variant))], capture_output=True, text=True,
                         check=True).stdout
    assert "libm.so" in out  # weak references to sin/cos must not drop the dependency


@pytest.mark.parametrize("variant", H.VERSIONS)
def test_shipped_sources_compile_alone_with_all_warnings(variant, tmp_path):
    """Each shipped source compiles on its own (only sources/ on the include path) as C99 with
    -Wall -Wextra -Wpedantic -Werror, with gcc's defaults and with -O3 as CMake's Release uses."""
    with zipfile.ZipFile(H.built_fmu(variant)) as z:
        z.extractall(tmp_path)
    src = tmp_path / "sources"
    for c_file in sorted(src.glob("*.c")):
        for opt in ("-O0", "-O3"):
            result = subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", opt,
                                     f"-I{src}", "-c", str(c_file), "-o", str(tmp_path / "x.o")],
                                    capture_output=True, text=True)
            assert result.returncode == 0, f"{c_file.name} {opt}: {result.stderr}"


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
    for c_file in sorted(src.glob("*.c")):  # every file: model_* etc. are hidden, not prefixed
        obj = tmp_path / (c_file.stem + ".o")
        subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror",
                        "-DFMI2_FUNCTION_PREFIX=TriRotorAttitude_", f"-I{src}", "-c", str(c_file),
                        "-o", str(obj)], check=True, capture_output=True, text=True)
        objs.append(str(obj))
    out = subprocess.run([nm, "--defined-only", *objs], capture_output=True, text=True, check=True).stdout
    defined = {line.split()[-1] for line in out.splitlines() if " T " in line}
    assert {f"TriRotorAttitude_{name}" for name in EXPECTED_SYMBOLS} <= defined
    assert not {name for name in defined if name.startswith("fmi2")}


def test_shipped_sources_honour_fmi3_function_prefix(tmp_path):
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm (binutils) is not on PATH")
    with zipfile.ZipFile(H.built_fmu("fmi3")) as z:
        z.extractall(tmp_path)
    src = tmp_path / "sources"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror",
                    "-DFMI3_FUNCTION_PREFIX=TriRotorAttitude_", f"-I{src}", "-c", str(src / "fmi3_wrapper.c"),
                    "-o", str(tmp_path / "w.o")], check=True, capture_output=True, text=True)
    out = subprocess.run([nm, "--defined-only", str(tmp_path / "w.o")], capture_output=True, text=True,
                         check=True).stdout
    defined = {line.split()[-1] for line in out.splitlines() if " T " in line}
    assert defined == {f"TriRotorAttitude_{name}" for name in fmi3_api_names()}


@pytest.mark.slow  # two full builds; fast sibling: tests/test_controller_fmu.py::test_a_second_build_is_skipped_and_force_rebuilds_the_same_bytes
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
    build_fmu(tmp_path, variant="fmi3")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["TriRotorAttitude-fmi3.fmu", "TriRotorAttitude.fmu"]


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
                 "-fPIC", "-O2", "-ffp-contract=off", "-shared"):
        assert flag in args.split()


@pytest.mark.parametrize("variant,xml_name", [("fmi2", "modelDescription.xml"),
                                              ("fmi3", "modelDescription-fmi3.xml")])
def test_guid_mismatch_is_refused(src_copy, tmp_path, variant, xml_name):
    xml = src_copy / xml_name
    xml.write_text(xml.read_text().replace(H.GUID, "{00000000-0000-0000-0000-000000000000}"))
    with pytest.raises(FmuBuildError, match="GUID"):
        build_fmu(tmp_path, variant=variant)


def test_source_lists_must_match_the_build(src_copy, tmp_path):
    bd = src_copy / "buildDescription.xml"
    bd.write_text(bd.read_text().replace('<SourceFile name="trig.c"/>', ""))
    with pytest.raises(FmuBuildError, match="buildDescription.xml lists"):
        build_fmu(tmp_path, variant="fmi3")
    md = src_copy / "modelDescription.xml"
    md.write_text(md.read_text().replace('<File name="cosim.c"/>', "", 1))
    with pytest.raises(FmuBuildError, match="SourceFiles"):
        build_fmu(tmp_path, variant="fmi2")


def _rebuild_with_fmpy(variant: str, tmp_path: Path, monkeypatch) -> Path:
    """Extract the FMU, drop its binary and let fmpy's CMake build compile sources/ alone
    (no -lm: fmpy's CMakeLists links nothing). Returns the extracted folder."""
    from fmpy import extract

    venv_bin = Path(sys.executable).parent
    monkeypatch.setenv("PATH", f"{venv_bin}{os.pathsep}{os.environ.get('PATH', '')}")
    if shutil.which("cmake") is None:
        pytest.skip("cmake is not installed (pip install cmake, part of the [test] extra)")
    unzipdir = tmp_path / "fmu"
    extract(str(H.built_fmu(variant)), unzipdir=str(unzipdir))
    shutil.rmtree(unzipdir / "binaries")
    (tmp_path / "cmake-build").mkdir()
    result = subprocess.run(  # in a child process: cmake's chatter stays out of the test log
        [sys.executable, "-c",
         "import sys; from fmpy.build import build_platform_binary as b; b(sys.argv[1], sys.argv[2])",
         str(unzipdir), str(tmp_path / "cmake-build")],
        capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    return unzipdir


@pytest.mark.slow  # fmpy.build runs cmake; fast sibling: test_shipped_sources_compile_alone_with_all_warnings
def test_shipped_sources_compile_with_fmpy_build(tmp_path, monkeypatch):
    """Another tool (fmpy + cmake) compiles sources/ alone into a working binary."""
    unzipdir = _rebuild_with_fmpy("fmi2", tmp_path, monkeypatch)
    library = unzipdir / "binaries" / "linux64" / "TriRotorAttitude.so"
    assert library.is_file()
    assert _exported(library) == EXPECTED_SYMBOLS_FMI2  # internal functions hidden by the sources

    inst = H.Instance("cmake-built", model=H.load(unzipdir))
    try:
        assert inst.set(phi=0.1, theta=0.2, phi_dot=0.3, f1=2.0) == H.OK
        inst.to_continuous_time()
        status, dx = inst.derivatives()
        assert status == H.OK
        assert dx[0] == pytest.approx(0.3)
        assert dx[3] != 0.0
        # the same numbers as the binary built by harness/trirotor/fmi/fmu_build.py: libm is in this process
        with H.Instance("reference") as ref:
            ref.set(phi=0.1, theta=0.2, phi_dot=0.3, f1=2.0)
            ref.to_continuous_time()
            assert ref.derivatives()[1] == dx
    finally:
        inst.close()


IMPORTER = Path(__file__).resolve().parent / "c" / "no_libm_importer.c"


@pytest.fixture(scope="module")
def no_libm_importer(tmp_path_factory) -> Path:
    exe = tmp_path_factory.mktemp("importer") / "no_libm_importer"
    cc = os.environ.get("CC", "").split() or ["cc"]
    subprocess.run([*cc, "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror",
                    f"-I{fmu_build.FMU_SRC / 'include'}", str(IMPORTER), "-o", str(exe), "-ldl"],
                   check=True, capture_output=True, text=True)
    ldd = shutil.which("ldd")
    if ldd is not None:
        deps = subprocess.run([ldd, str(exe)], capture_output=True, text=True).stdout
        assert "libm." not in deps, deps
    return exe


def _importer_values(exe: Path, library: Path, version: str) -> list[float]:
    result = subprocess.run([str(exe), str(library), version[-1], H.GUID], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    return [float(v) for v in result.stdout.split()]


@pytest.mark.slow  # fmpy.build runs cmake; fast sibling: test_shipped_sources_compile_alone_with_all_warnings
@pytest.mark.parametrize("variant", H.VERSIONS)
def test_fmpy_rebuilt_binary_loads_in_a_process_without_libm(variant, tmp_path, monkeypatch,
                                                             no_libm_importer, record_property):
    """Issue 10: fmpy's CMake does not link libm and gcc fuses sin/cos into sincos; the binary must
    still load where libm is absent (weak references, own sin/cos) and give the right numbers."""
    unzipdir = _rebuild_with_fmpy(variant, tmp_path, monkeypatch)
    library = unzipdir / "binaries" / H.PLATFORM_DIR[variant] / "TriRotorAttitude.so"
    readelf = shutil.which("readelf")
    if readelf is not None:  # the situation of the issue: the rebuilt binary does not need libm
        assert "libm.so" not in subprocess.run([readelf, "-d", str(library)], capture_output=True,
                                               text=True).stdout
    rebuilt = _importer_values(no_libm_importer, library, variant)
    official = _importer_values(no_libm_importer, H.library_path(variant), variant)  # loads libm itself
    assert len(rebuilt) == len(official) == 13  # 10 derivatives, 3 torques
    worst = max(abs(a - b) / max(abs(b), 1e-300) for a, b in zip(rebuilt, official) if b != 0.0)
    record_property("max_relative_difference_without_libm", worst)
    assert worst < 1e-14  # own sin/cos: within an ulp or two of libm's


def test_fallback_sin_cos_agree_with_libm(tmp_path, record_property):
    """trig.c's own sin/cos (used only where libm is absent) against libm, 1e6 arguments per range."""
    exe = tmp_path / "trig_check"
    cc = os.environ.get("CC", "").split() or ["cc"]
    subprocess.run([*cc, "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-O2", f"-I{fmu_build.FMU_SRC}",
                    f"-I{fmu_build.FMU_SRC / 'fmi'}", str(Path(__file__).resolve().parent / "c" / "trig_check.c"),
                    str(fmu_build.FMU_SRC / "fmi" / "trig.c"),
                    "-lm", "-o", str(exe)], check=True, capture_output=True, text=True)
    out = subprocess.run([str(exe), "1000000"], capture_output=True, text=True, check=True, timeout=120).stdout
    rows = [line.split() for line in out.splitlines()]
    assert [float(r[0]) for r in rows] == [0.5, 4.0, 100.0, 1e4, 1e6]
    worst = max(float(v) for r in rows for v in r[1:])
    record_property("max_ulp_difference_from_libm", worst)
    assert worst <= 1.0

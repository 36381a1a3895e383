"""The controller FMU's sources build, with a tool that links no libm (fmpy.build's CMake), into a
binary that loads and runs in a process without libm (issue 22: FMUComplianceChecker), as the plant's
do: the law's libm calls are weak references with fallbacks (fmu_src/controller/law.c, fmu_src/fmi/
trig.c). Where libm is present the binary calls libm itself (the shipped FMU's commands, bit for bit
those of the Python law, tests/test_controller_fmu.py); where it is absent the fallbacks stay within a
few ulp of libm."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description

from trirotor.fmi.controller_fmu import build_controller_fmu
from trirotor.fmi.fmu_build import FMU_SRC
from trirotor_control.c_binding import C_SOURCE_DIR

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="ELF weak references: Linux")
C_DIR = Path(__file__).resolve().parent / "c"
LIBM_NAMES = ("exp", "expm1", "tanh", "floor", "fmax", "sin", "cos", "sincos")


def _cc() -> list[str]:
    return os.environ.get("CC", "").split() or ["cc"]


def test_law_fallbacks_agree_with_libm(tmp_path: Path, record_property) -> None:
    exe = tmp_path / "law_fallback_check"
    subprocess.run([*_cc(), "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-O2", "-ffp-contract=off",
                    f"-I{FMU_SRC / 'include'}", f"-I{FMU_SRC / 'controller'}", f"-I{FMU_SRC / 'fmi'}",
                    f"-I{C_SOURCE_DIR}", str(C_DIR / "law_fallback_check.c"), str(FMU_SRC / "fmi" / "trig.c"),
                    "-lm", "-o", str(exe)], check=True, capture_output=True, text=True)
    out = subprocess.run([str(exe), "300000"], capture_output=True, text=True, check=True, timeout=120).stdout
    worst = {name: float(v) for name, v in (line.split() for line in out.splitlines())}
    record_property("max_ulp", worst)
    assert worst["exp"] <= 2 and worst["expm1"] <= 8 and worst["tanh"] <= 8, worst
    assert worst["floor"] == 0 and worst["fmax"] == 0, worst  # exact (counts of differences)


@pytest.fixture(scope="module")
def rebuilt(tmp_path_factory) -> tuple[Path, Path, str]:
    """The FMI 2.0 controller FMU's shipped binary, the binary fmpy.build makes of its sources/ alone,
    and the GUID."""
    if shutil.which("cmake") is None:
        pytest.skip("cmake is not installed (pip install cmake, part of the [test] extra)")
    root = tmp_path_factory.mktemp("ctl-rebuild")
    fmu = build_controller_fmu(root / "build", fmi_version="2.0")
    shipped = Path(extract(str(fmu), str(root / "shipped"))) / "binaries" / "linux64" / "SmcTdeController.so"
    unzipdir = Path(extract(str(fmu), str(root / "unzip")))
    (unzipdir / "binaries" / "linux64" / "SmcTdeController.so").unlink()
    (root / "cmake").mkdir()
    result = subprocess.run(  # in a child process: cmake's chatter stays out of the test log
        [sys.executable, "-c",
         "import sys; from fmpy.build import build_platform_binary as b; b(sys.argv[1], sys.argv[2])",
         str(unzipdir), str(root / "cmake")], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    return shipped, unzipdir / "binaries" / "linux64" / "SmcTdeController.so", read_model_description(str(fmu)).guid


def _run(driver: Path, library: Path, guid: str) -> tuple[str, np.ndarray]:
    out = subprocess.run([str(driver), str(library), guid], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout[-1000:] + out.stderr[-2000:]
    lines = out.stdout.splitlines()
    return lines[0], np.array([[float(v) for v in line.split()] for line in lines[1:]])


def test_fmpy_rebuilt_controller_runs_in_a_process_without_libm(rebuilt, tmp_path: Path) -> None:
    shipped, library, guid = rebuilt
    nm = shutil.which("nm")
    if nm is not None:  # every libm function the law calls is a weak reference, none strong
        undefined = subprocess.run([nm, "-u", str(library)], capture_output=True, text=True, check=True).stdout
        strong = {line.split()[-1] for line in undefined.splitlines() if line.split()[0] == "U"}
        assert not strong & set(LIBM_NAMES), strong
    driver = tmp_path / "no_libm_controller"
    subprocess.run([*_cc(), "-std=c99", "-Wall", "-Wextra", "-Werror", f"-I{FMU_SRC / 'include'}",
                    str(C_DIR / "no_libm_controller.c"), "-o", str(driver), "-ldl"], check=True,
                   capture_output=True, text=True)
    head, fallback = _run(driver, library, guid)
    assert head == "libm_before=0 libm_after=0"  # the fallbacks ran
    head, with_libm = _run(driver, shipped, guid)
    assert head == "libm_before=0 libm_after=1"  # the shipped binary brings libm (DT_NEEDED)
    assert fallback.shape == with_libm.shape == (300, 6)
    assert np.max(np.abs(with_libm[:, :3])) > 0.01  # real commands
    np.testing.assert_allclose(fallback, with_libm, rtol=1e-12, atol=1e-15)

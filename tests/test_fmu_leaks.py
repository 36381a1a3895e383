"""10,000 instantiate/use/free cycles without leaks: under LeakSanitizer (the FMU sources compiled
into an ASan+UBSan driver) and under valgrind (the FMU's own binary, dlopen'ed). Each checker is first
shown a deliberate leak, so a silent checker cannot pass the test."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmu_helpers as H  # noqa: E402

from trirotor.fmi.fmu_build import FMU_SRC  # noqa: E402

DRIVERS = {"fmi2": Path(__file__).resolve().parent / "c" / "leak_driver.c",
           "fmi3": Path(__file__).resolve().parent / "c" / "leak_driver3.c"}
CORE_SOURCES = ["model.c", "fmi/trig.c", "cosim.c", "plant.c", "fmi/instance.c"]
WRAPPERS = {"fmi2": "fmi/fmi2_wrapper.c", "fmi3": "fmi/fmi3_wrapper.c"}
CYCLES = 10_000


def _cc() -> list[str]:
    return (os.environ.get("CC", "").split() or ["cc"])


def _compile(args: list[str], output: Path) -> None:
    result = subprocess.run([*_cc(), *args, "-o", str(output)], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.fixture(scope="module", params=H.VERSIONS)
def asan_driver(request, tmp_path_factory) -> tuple[str, Path]:
    variant = request.param
    exe = tmp_path_factory.mktemp("lsan") / f"leak_driver_asan_{variant}"
    sources = [str(FMU_SRC / name) for name in (*CORE_SOURCES, WRAPPERS[variant])]
    try:
        _compile(["-std=c99", "-Wall", "-Wextra", "-Werror", "-g", "-O1",
                  "-fsanitize=address,undefined", "-fno-sanitize-recover=undefined",
                  "-fno-omit-frame-pointer", "-DLINKED_FMU", f"-I{FMU_SRC / 'include'}", f"-I{FMU_SRC}", f"-I{FMU_SRC / 'fmi'}",
                  str(DRIVERS[variant]), *sources, "-lm", "-ldl"],
                 exe)
    except AssertionError as e:
        if "sanitize" in str(e) or "asan" in str(e).lower():
            pytest.skip(f"the C compiler cannot build with -fsanitize=address,undefined: {e}")
        raise
    return variant, exe


@pytest.fixture(scope="module", params=H.VERSIONS)
def dlopen_driver(request, tmp_path_factory) -> tuple[str, Path]:
    variant = request.param
    exe = tmp_path_factory.mktemp("valgrind") / f"leak_driver_{variant}"
    _compile(["-std=c99", "-Wall", "-Wextra", "-Werror", "-g", "-O1", f"-I{FMU_SRC / 'include'}",
              str(DRIVERS[variant]), "-ldl"], exe)
    return variant, exe


def _run_lsan(exe: Path, *extra: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:exitcode=23")
    return subprocess.run([str(exe), "-", H.GUID, *extra], capture_output=True, text=True, env=env,
                          timeout=300)


def test_leak_sanitizer_is_awake(asan_driver):
    _, exe = asan_driver
    result = _run_lsan(exe, "3", "--leak-on-purpose")
    if "LeakSanitizer has encountered a fatal error" in result.stderr or "ptrace" in result.stderr:
        pytest.skip(f"LeakSanitizer cannot run here: {result.stderr.strip()[:300]}")
    assert result.returncode != 0 and "LeakSanitizer: detected memory leaks" in result.stderr
    assert "4242 byte(s)" in result.stderr


def test_no_leaks_under_leak_sanitizer(asan_driver, record_property):
    variant, exe = asan_driver
    result = _run_lsan(exe, str(CYCLES))
    if "LeakSanitizer has encountered a fatal error" in result.stderr:
        pytest.skip(f"LeakSanitizer cannot run here: {result.stderr.strip()[:300]}")
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"cycles={CYCLES} " in result.stdout and "failures=0" in result.stdout
    assert "ERROR" not in result.stderr
    record_property(f"lsan_{variant}", result.stdout.strip())


VALGRIND = ["--leak-check=full", "--errors-for-leak-kinds=definite,indirect,possible",
            "--show-leak-kinds=definite,indirect,possible", "--error-exitcode=99", "-q"]


@pytest.fixture(scope="module")
def valgrind() -> str:
    path = shutil.which("valgrind")
    if path is None:
        if os.environ.get("TRIROTOR_REQUIRE_LEAK_CHECK"):
            pytest.fail("valgrind is not on PATH and TRIROTOR_REQUIRE_LEAK_CHECK is set (.ci/run sets it)")
        pytest.skip("valgrind is not on PATH (.ci/run installs it); the LeakSanitizer test covers leaks")
    return path


def test_valgrind_is_awake(valgrind, dlopen_driver):
    variant, exe = dlopen_driver
    result = subprocess.run([valgrind, *VALGRIND, str(exe), str(H.library_path(variant)), H.GUID, "3",
                             "--leak-on-purpose"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 99 and "definitely lost" in result.stderr


@pytest.mark.slow
def test_no_leaks_or_memory_errors_under_valgrind(valgrind, dlopen_driver, record_property):
    """10,000 cycles of each interface of each FMU, the FMU's own binary dlopen'ed (slow: valgrind)."""
    variant, exe = dlopen_driver
    result = subprocess.run([valgrind, *VALGRIND, str(exe), str(H.library_path(variant)), H.GUID,
                             str(CYCLES)], capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout + result.stderr[-4000:]
    assert f"cycles={CYCLES} " in result.stdout and "failures=0" in result.stdout
    record_property(f"valgrind_{variant}", result.stdout.strip())

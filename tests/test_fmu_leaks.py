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

from trirotor.fmu_build import FMU_SRC  # noqa: E402

DRIVER = Path(__file__).resolve().parent / "c" / "leak_driver.c"
CYCLES = 10_000


def _cc() -> list[str]:
    return (os.environ.get("CC", "").split() or ["cc"])


def _compile(args: list[str], output: Path) -> None:
    result = subprocess.run([*_cc(), *args, "-o", str(output)], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.fixture(scope="module")
def asan_driver(tmp_path_factory) -> Path:
    exe = tmp_path_factory.mktemp("lsan") / "leak_driver_asan"
    try:
        _compile(["-std=c99", "-Wall", "-Wextra", "-Werror", "-g", "-O1",
                  "-fsanitize=address,undefined", "-fno-sanitize-recover=undefined",
                  "-fno-omit-frame-pointer", "-DLINKED_FMU", f"-I{FMU_SRC / 'include'}", f"-I{FMU_SRC}",
                  str(DRIVER), str(FMU_SRC / "model.c"), str(FMU_SRC / "fmi2_wrapper.c"), "-lm", "-ldl"],
                 exe)
    except AssertionError as e:
        if "sanitize" in str(e) or "asan" in str(e).lower():
            pytest.skip(f"the C compiler cannot build with -fsanitize=address,undefined: {e}")
        raise
    return exe


@pytest.fixture(scope="module")
def dlopen_driver(tmp_path_factory) -> Path:
    exe = tmp_path_factory.mktemp("valgrind") / "leak_driver"
    _compile(["-std=c99", "-Wall", "-Wextra", "-Werror", "-g", "-O1", f"-I{FMU_SRC / 'include'}",
              str(DRIVER), "-ldl"], exe)
    return exe


def _run_lsan(exe: Path, *extra: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:exitcode=23")
    return subprocess.run([str(exe), "-", H.GUID, *extra], capture_output=True, text=True, env=env,
                          timeout=120)


def test_leak_sanitizer_is_awake(asan_driver):
    result = _run_lsan(asan_driver, "3", "--leak-on-purpose")
    if "LeakSanitizer has encountered a fatal error" in result.stderr or "ptrace" in result.stderr:
        pytest.skip(f"LeakSanitizer cannot run here: {result.stderr.strip()[:300]}")
    assert result.returncode != 0 and "LeakSanitizer: detected memory leaks" in result.stderr
    assert "4242 byte(s)" in result.stderr


def test_no_leaks_under_leak_sanitizer(asan_driver, record_property):
    result = _run_lsan(asan_driver, str(CYCLES))
    if "LeakSanitizer has encountered a fatal error" in result.stderr:
        pytest.skip(f"LeakSanitizer cannot run here: {result.stderr.strip()[:300]}")
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"cycles={CYCLES} " in result.stdout and "failures=0" in result.stdout
    assert "ERROR" not in result.stderr
    record_property("lsan", result.stdout.strip())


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
    result = subprocess.run([valgrind, *VALGRIND, str(dlopen_driver), str(H.library_path()), H.GUID, "3",
                             "--leak-on-purpose"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 99 and "definitely lost" in result.stderr


def test_no_leaks_or_memory_errors_under_valgrind(valgrind, dlopen_driver, record_property):
    result = subprocess.run([valgrind, *VALGRIND, str(dlopen_driver), str(H.library_path()), H.GUID,
                             str(CYCLES)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr[-4000:]
    assert f"cycles={CYCLES} " in result.stdout and "failures=0" in result.stdout
    record_property("valgrind", result.stdout.strip())

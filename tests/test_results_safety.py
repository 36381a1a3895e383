"""Results are never lost, never misleading, never written where they do not belong; bad input is
exit 2 with a message, never a traceback (one test per class of failure)."""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

from trirotor.outputs import report
from trirotor.app.cli import main

pytest_plugins = ["pytester"]

ROOT = Path(__file__).resolve().parents[1]

SCENARIO = """\
kind = "trirotor.scenario"
name = "{name}"
duration = 0.3
Ts = 0.003
[initial]
phi = 0.1
[controller]
type = "smc_tde"
[[criteria]]
metric = "peak_torque"
axis = "phi"
max = 100.0
"""


def write(folder: Path, name: str = "s", text: str | None = None, file: str | None = None) -> Path:
    p = folder / (file or f"{name}.toml")
    p.write_text(text if text is not None else SCENARIO.format(name=name), encoding="utf-8")
    return p


def run(*args: str | Path) -> int:
    return main(["run", *map(str, args), "--no-figures"])


# -- where results go ----------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["../../x", "/tmp/abs", ".", "..", "a/b", "nul\u0000name", "sp ace"])
def test_a_name_that_is_no_folder_name_is_bad_input(tmp_path: Path, capsys, name: str) -> None:
    text = SCENARIO.replace('name = "{name}"', f"name = {json.dumps(name)}")
    p = write(tmp_path, file="bad.toml", text=text)
    for cmd in (["check", str(p)], ["run", str(p), "-o", str(tmp_path / "out")]):
        assert main(cmd) == 2
        assert "is used as a folder name" in capsys.readouterr().err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
    assert not Path("/tmp/abs").exists() or name != "/tmp/abs"


def test_a_file_name_that_is_no_folder_name_needs_a_name(tmp_path: Path, capsys) -> None:
    p = write(tmp_path, file="two words.toml", text=SCENARIO.replace('name = "{name}"\n', ""))
    assert main(["check", str(p)]) == 2
    assert "name: not given, and the file name cannot be used instead" in capsys.readouterr().err


def test_the_pytest_results_option_refuses_the_same_names(pytester: pytest.Pytester) -> None:
    pytester.makefile(".toml", evil=SCENARIO.replace('name = "{name}"', 'name = "../escaped"'))
    result = pytester.runpytest("-p", "trirotor", "--trirotor-results", "out")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(["*is used as a folder name*"])
    assert not (pytester.path / "escaped").exists()


# -- outputs are atomic and never stale --------------------------------------------------------------

def test_a_complete_run_leaves_only_the_result(tmp_path: Path) -> None:
    assert run(write(tmp_path, "a"), "-o", tmp_path / "r") == 0
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == ["a"]
    files = sorted(p.name for p in (tmp_path / "r" / "a").iterdir())
    assert files == ["metrics.json", "report.html", "report.md", "timeseries.csv", "timeseries.json"]


def test_an_interrupted_write_leaves_a_partial_folder_and_marks_the_old_result(tmp_path: Path, monkeypatch) -> None:
    sc, out = write(tmp_path, "a"), tmp_path / "r"
    assert run(sc, "-o", out) == 0
    old = (out / "a" / "metrics.json").read_text()

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(report, "write_report", boom)
    assert run(sc, "-o", out) == 130
    assert not (out / "a").exists(), "the old result must not look current"
    assert (out / "a.previous" / "metrics.json").read_text() == old
    assert (out / "a.partial" / "timeseries.csv").exists() and not (out / "a.partial" / "report.md").exists()
    assert not (out / "a.lock").exists()
    monkeypatch.undo()
    assert run(sc, "-o", out) == 0  # the next run cleans up
    assert sorted(p.name for p in out.iterdir()) == ["a"]


def test_a_second_writer_refuses_while_the_first_is_alive(tmp_path: Path, capsys) -> None:
    sc, out = write(tmp_path, "a"), tmp_path / "r"
    out.mkdir()
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        (out / "a.lock").write_text(f"{sleeper.pid}\n")
        assert run(sc, "-o", out) == 4  # results cannot be written now: exit 4, the holder named
        assert f"another trirotor process (pid {sleeper.pid})" in capsys.readouterr().err
        assert not (out / "a").exists()
    finally:
        sleeper.kill()
        sleeper.wait()
    assert run(sc, "-o", out) == 0  # the owner is gone: a stale lock is taken over
    assert not (out / "a.lock").exists()


def test_a_write_failure_is_reported_as_such(tmp_path: Path, capsys, monkeypatch) -> None:
    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(report, "write_report", full)
    assert run(write(tmp_path, "a"), "-o", tmp_path / "r") == 4
    err = capsys.readouterr().err
    assert "cannot write the results of a" in err and "No space left on device" in err
    assert "bad input" not in err.lower()


def test_several_scenarios_interrupted_leave_no_empty_folders(tmp_path: Path, monkeypatch) -> None:
    from trirotor.app import cli

    calls = []

    def interrupted(sim, sc, progress=None):
        calls.append(sc.name)
        raise KeyboardInterrupt

    import trirotor.analysis.evaluate

    monkeypatch.setattr(trirotor.analysis.evaluate, "evaluate", interrupted)
    assert cli.main(["run", str(write(tmp_path, "a")), str(write(tmp_path, "b")), "-o", str(tmp_path / "r")]) == 130
    assert calls == ["a"] and list((tmp_path / "r").iterdir()) == []


# -- bad input is exit 2, never a traceback -----------------------------------------------------------

def test_deeply_nested_toml(tmp_path: Path, capsys) -> None:
    p = write(tmp_path, file="deep.toml", text="kind = 'trirotor.scenario'\nx = " + "[" * 5000 + "]" * 5000 + "\n")
    assert main(["check", str(p)]) == 2
    assert "nested too deeply" in capsys.readouterr().err


def test_a_symlink_loop(tmp_path: Path, capsys) -> None:
    loop = tmp_path / "loop.toml"
    loop.symlink_to(tmp_path / "loop.toml")
    assert main(["check", str(loop)]) == 2
    assert "loop.toml: cannot read" in capsys.readouterr().err


def test_a_fifo_does_not_hang(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    r = subprocess.run([sys.executable, "-m", "trirotor", "check", str(fifo)], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "not a regular file" in r.stderr, r.stderr


def test_an_oversized_file(tmp_path: Path, capsys) -> None:
    p = write(tmp_path, file="big.toml", text=SCENARIO.format(name="big") + "#" * (5 * 1024 * 1024) + "\n")
    assert main(["check", str(p)]) == 2
    assert "such files are limited to" in capsys.readouterr().err


def test_encodings(tmp_path: Path, capsys) -> None:
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + SCENARIO.format(name="bom").encode())
    assert main(["check", str(bom)]) == 0
    u16 = tmp_path / "u16.toml"
    u16.write_bytes(SCENARIO.format(name="u16").encode("utf-16"))
    assert main(["check", str(u16)]) == 2
    assert "is UTF-16 text; TOML files must be UTF-8" in capsys.readouterr().err
    latin = tmp_path / "latin.toml"
    latin.write_bytes(SCENARIO.format(name="latin").encode() + b"# caf\xe9\n")
    assert main(["check", str(latin)]) == 2
    assert "is not UTF-8 text (invalid byte at offset" in capsys.readouterr().err


@pytest.mark.parametrize("content", [b"", b"not a zip at all", b"PK\x03\x04truncated"])
def test_a_broken_fmu_file_is_exit_3(tmp_path: Path, capsys, content: bytes) -> None:
    fmu = tmp_path / "broken.fmu"
    fmu.write_bytes(content)
    assert run(write(tmp_path, "a"), "--fmu", fmu, "-o", tmp_path / "r") == 3
    err = capsys.readouterr().err
    assert f"cannot load the FMU {fmu}" in err and "Traceback" not in err


def test_an_fmu_with_a_corrupted_binary_is_exit_3(tmp_path: Path, capsys) -> None:
    from trirotor.fmi.plant import resolve_fmu

    good = resolve_fmu()
    bad = tmp_path / "corrupt.fmu"
    with zipfile.ZipFile(good) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            zout.writestr(item, b"\x7fELF garbage" if item.filename.startswith("binaries/") else data)
    assert run(write(tmp_path, "a"), "--fmu", bad, "-o", tmp_path / "r") == 3
    assert "cannot load the FMU" in capsys.readouterr().err


@pytest.mark.parametrize("line, expected", [
    ("duration = true", "duration: Input should be a valid number"),
    ('duration = "0.3"', "duration: Input should be a valid number"),
])
def test_no_lax_coercion_of_numbers(tmp_path: Path, capsys, line: str, expected: str) -> None:
    p = write(tmp_path, file="lax.toml", text=SCENARIO.format(name="lax").replace("duration = 0.3", line))
    assert main(["check", str(p)]) == 2
    assert expected in capsys.readouterr().err


def test_no_lax_coercion_of_bools(tmp_path: Path, capsys) -> None:
    p = write(tmp_path, file="lax.toml", text=SCENARIO.format(name="lax").replace('type = "smc_tde"', 'type = "smc_tde"\nuse_tde = "no"'))
    assert main(["check", str(p)]) == 2
    assert "controller.use_tde: Input should be a valid boolean" in capsys.readouterr().err


def test_a_criterion_with_min_above_max(tmp_path: Path, capsys) -> None:
    p = write(tmp_path, file="c.toml", text=SCENARIO.format(name="c").replace("max = 100.0", "max = 1.0\nmin = 2.0"))
    assert main(["check", str(p)]) == 2
    assert "criteria[0]: min (2) is greater than max (1): no value can pass" in capsys.readouterr().err


@pytest.mark.parametrize("old, new, expected", [
    ('metric = "peak_torque"', 'metric = "rms_erorr"', "(did you mean 'rms_error'?)"),
    ('type = "smc_tde"', 'type = "smc_tde"\nswitching = "tanhh"\nphi_b = 0.1', "(did you mean 'tanh'?)"),
    ("[[criteria]]", '[solver]\nmethod = "rk5"\n[[criteria]]', "(did you mean 'rk4'?)"),
])
def test_did_you_mean_for_values(tmp_path: Path, capsys, old: str, new: str, expected: str) -> None:
    p = write(tmp_path, file="v.toml", text=SCENARIO.format(name="v").replace(old, new))
    assert main(["check", str(p)]) == 2
    err = capsys.readouterr().err
    assert expected in err, err


def test_an_internal_error_is_said_briefly(monkeypatch, capsys) -> None:
    from trirotor.app import cli

    def bug(args):
        raise RuntimeError("a bug")

    monkeypatch.setattr(cli, "cmd_build", bug)
    monkeypatch.delenv("TRIROTOR_DEBUG", raising=False)
    assert cli.main(["build-fmu"]) == 70
    err = capsys.readouterr().err
    assert "internal error: RuntimeError: a bug" in err and "Traceback" not in err


# -- the pytest plugin: no false green -------------------------------------------------------------

def test_the_plugin_collects_whatever_check_accepts(pytester: pytest.Pytester) -> None:
    good = SCENARIO.format(name="{}")
    (pytester.path / "bom.toml").write_bytes(b"\xef\xbb\xbf" + good.replace("{}", "bom").encode())
    (pytester.path / "quoted.toml").write_text(good.replace("{}", "quoted").replace("kind =", '"kind" ='))
    (pytester.path / "u16.toml").write_bytes(good.replace("{}", "u16").encode("utf-16"))
    (pytester.path / "locked.toml").write_text(good.replace("{}", "locked"))
    (pytester.path / "other.toml").write_text("[tool.x]\nkind = 'trirotor.scenario'\n")
    # Tests run as root here, so a file cannot be made unreadable: the reader says it is.
    pytester.makeconftest("""
        import trirotor.spec.scenario as s
        from trirotor.spec.schema import FileProblem
        real = s.read_text_file
        def read(path, *a, **k):
            if path.name == "locked.toml":
                raise FileProblem("cannot read: Permission denied")
            return real(path, *a, **k)
        s.read_text_file = read
    """)
    result = pytester.runpytest("-p", "trirotor", "-v")
    result.assert_outcomes(passed=2, failed=2)
    result.stdout.fnmatch_lines(["*bom.toml::bom PASSED*", "*quoted.toml::quoted PASSED*"])
    result.stdout.fnmatch_lines(["*u16.toml::u16 FAILED*"])
    result.stdout.fnmatch_lines(["*locked.toml::locked FAILED*"])
    result.stdout.fnmatch_lines(["*locked.toml: cannot read: Permission denied; a scenario file cannot be checked unread*"])
    assert "other.toml::" not in result.stdout.str()

"""`trirotor run`: exit codes, the terminal table and the files it writes."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

from trirotor.app.cli import main
from trirotor.sim.master import COLUMNS

SHORT = """
kind = "trirotor.scenario"
name = "{name}"
duration = 0.6
Ts = 0.003
[initial]
phi = 0.1
[controller]
type = "smc_tde"
[reference.psi]
type = "sine"
amplitude = 0.2
frequency = 0.5
[disturbance.h_theta]
type = "sine"
amplitude = 1.0
frequency = 0.3
[[criteria]]
metric = "peak_torque"
axis = "phi"
max = {bound}
"""


def write(tmp_path: Path, name: str, bound: float) -> Path:
    p = tmp_path / f"{name}.toml"
    p.write_text(textwrap.dedent(SHORT.format(name=name, bound=bound)), encoding="utf-8")
    return p


def test_run_pass_writes_all_outputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scen = write(tmp_path, "short_ok", 100.0)
    out = tmp_path / "res"
    assert main(["run", str(scen), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "peak_torque" in text and "pass" in text and "PASS" in text
    d = out / "short_ok"
    header = (d / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert tuple(header) == COLUMNS
    data = np.loadtxt(d / "timeseries.csv", delimiter=",", skiprows=1)
    assert data.shape == (201, len(COLUMNS)) and data[-1, 0] == pytest.approx(0.6)
    summary = json.loads((d / "metrics.json").read_text())
    assert summary["status"] == "ok" and summary["passed"] is True
    assert len(summary["fmu_sha256"]) == 64 and "fmpy" in summary["versions"]
    assert summary["scenario_spec"]["reference"]["psi"]["amplitude"] == 0.2
    assert summary["criteria"][0]["passed"] is True
    for fig in ("disturbance", "angles", "tracking_error", "torques", "sliding_surface", "h_hat"):
        assert (d / f"{fig}.png").stat().st_size > 1000
        assert f"({fig}.png)" in (d / "report.md").read_text()


def test_run_fail_exit_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ok, bad = write(tmp_path, "a_ok", 100.0), write(tmp_path, "b_fail", 1e-6)
    assert main(["run", str(ok), str(bad), "-o", str(tmp_path / "r"), "--no-figures"]) == 1
    text = capsys.readouterr().out
    assert "FAIL" in text
    assert not list((tmp_path / "r" / "b_fail").glob("*.png"))
    assert json.loads((tmp_path / "r" / "b_fail" / "metrics.json").read_text())["passed"] is False


def test_duplicate_names_are_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a = write(tmp_path, "same", 1.0)
    b = tmp_path / "other.toml"
    b.write_text(a.read_text())
    assert main(["run", str(a), str(b), "-o", str(tmp_path / "r")]) == 2
    assert "several scenarios are named same" in capsys.readouterr().err


def test_missing_fmu_file_is_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a = write(tmp_path, "x", 1.0)
    assert main(["run", str(a), "--fmu", str(tmp_path / "none.fmu")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_build_fmu_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["build-fmu"]) == 0
    out = capsys.readouterr().out.split()
    assert [Path(p).name for p in out] == ["TriRotorAttitude.fmu", "TriRotorAttitude-fmi3.fmu"]
    assert main(["build-fmu", "fmi3", "-o", str(tmp_path)]) == 0
    assert capsys.readouterr().out.split() == [str(tmp_path / "TriRotorAttitude-fmi3.fmu")]
    assert main(["build-fmu", "fmi4"]) == 2
    assert "unknown FMU fmi4; known: fmi2, fmi3" in capsys.readouterr().err


def test_output_that_is_a_file_cannot_be_written(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # exit 4 since the results-folder work of 923721f: the results cannot be written there
    scen = write(tmp_path, "short_ok", 100.0)
    blocker = tmp_path / "afile"
    blocker.write_text("")
    assert main(["run", str(scen), "-o", str(blocker)]) == 4
    err = capsys.readouterr().err
    assert "cannot create the results folder" in err and "Traceback" not in err


def test_several_runs_end_with_one_summary_line_and_the_worst_exit_code(tmp_path: Path, capsys) -> None:
    ok, bad = write(tmp_path, "a_ok", 100.0), write(tmp_path, "b_fail", 1e-6)
    assert main(["run", str(ok), str(bad), "-o", str(tmp_path / "r"), "--no-figures"]) == 1
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last == "2 scenarios: 1 passed, 1 failed, 0 errors (runs that ended early)"


def test_run_skips_sweep_files_with_a_note(tmp_path: Path, capsys) -> None:
    ok = write(tmp_path, "a_ok", 100.0)
    sweep = tmp_path / "sw.toml"
    sweep.write_text('kind = "trirotor.sweep"\nbase = "a_ok.toml"\n[[dimension]]\npath = "plant.Ix"\nvalues = [0.1]\n')
    assert main(["run", str(ok), str(sweep), "-o", str(tmp_path / "r"), "--no-figures"]) == 0
    assert f"note: {sweep} is a sweep file, skipped" in capsys.readouterr().err
    assert main(["run", str(sweep), "-o", str(tmp_path / "r")]) == 2
    assert "no scenario file among the arguments" in capsys.readouterr().err


def test_version_and_list(capsys) -> None:
    with pytest.raises(SystemExit) as ex:
        main(["--version"])
    assert ex.value.code == 0 and capsys.readouterr().out.startswith("trirotor 0.2.0 (trirotor-control 0.2.0")
    from trirotor.spec.scenario import METRIC_UNITS

    assert main(["list", "metrics"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == list(METRIC_UNITS)
    assert main(["list", "signals"]) == 0
    lines = capsys.readouterr().out.splitlines()
    tags = [ln.split()[0] for ln in lines[3:] if ln and not ln.startswith(" ")]
    assert {"sine", "table", "pulse", "1-cos"} <= set(tags) and len(tags) == len(set(tags))
    assert main(["list", "controllers"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("smc_tde") and "\npython " in out and "trirotor_control.baselines:SmcTde" in out


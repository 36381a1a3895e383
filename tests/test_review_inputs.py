"""Hostile inputs found in review: each was a traceback (exit 70), a hint that led to an error, or
a results file clobbered by the run's own report files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from trirotor.app.cli import _parser, main
from trirotor.errors import EXIT_BAD_INPUT
from trirotor.spec.schema import MAX_FOLDER_NAME, check_folder_name

SCENARIO = """
kind = "trirotor.scenario"
name = "{name}"
duration = 0.3
Ts = 0.003
[controller]
type = "smc_tde"
{extra}
[[criteria]]
metric = "peak_torque"
axis = "phi"
max = 100.0
"""


def write(folder: Path, name: str, extra: str = "") -> Path:
    p = folder / "case.toml"
    p.write_text(SCENARIO.format(name=name, extra=extra), encoding="utf-8")
    return p


@pytest.mark.parametrize("length, ok", [(MAX_FOLDER_NAME, True), (MAX_FOLDER_NAME + 1, False), (300, False)])
def test_a_folder_name_has_a_bounded_length(length: int, ok: bool) -> None:
    name = "n" * length
    if ok:
        assert check_folder_name(name) == name
    else:
        with pytest.raises(ValueError, match="characters, more than"):
            check_folder_name(name)


def test_a_300_character_name_is_bad_input_for_check_and_run(tmp_path: Path, capsys) -> None:
    # was: check ok, then run exit 70 (OSError: File name too long) on the lock file
    f = write(tmp_path, "n" * 300)
    assert main(["check", str(f)]) == EXIT_BAD_INPUT
    assert main(["run", str(f), "-o", str(tmp_path / "out"), "--no-figures"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "300 characters" in err and "internal error" not in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_new_with_a_300_character_name_is_bad_input(tmp_path: Path, capsys) -> None:
    # was: exit 70 (OSError from Path.exists on a name over 255 bytes)
    assert main(["new", "n" * 300, "-d", str(tmp_path)]) == EXIT_BAD_INPUT
    assert "300 characters" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_the_degrees_hint_of_a_reference_field_is_a_value_the_field_accepts(tmp_path: Path, capsys) -> None:
    # was: 'reference.psi.amplitude = 30: ... degrees? write "30 deg"', and "30 deg" there is refused
    f = write(tmp_path, "ref_deg", '[reference.psi]\ntype = "sine"\namplitude = 30\nfrequency = 0.5')
    assert main(["check", str(f)]) == 0
    out = capsys.readouterr()
    line = next(x for x in (out.out + out.err).splitlines() if "reference.psi.amplitude" in x)
    assert '"30 deg"' not in line and "0.523599" in line
    # the hint, followed, is valid and quiet
    g = write(tmp_path, "ref_deg", '[reference.psi]\ntype = "sine"\namplitude = 0.523599\nfrequency = 0.5')
    assert main(["check", "--strict", str(g)]) == 0


@pytest.mark.parametrize("where", ["inside", "folder", "same"])
def test_report_files_never_land_in_a_results_folder(tmp_path: Path, where: str, capsys) -> None:
    # was: --json out/case/metrics.json silently replaced the run's metrics.json (exit 1 as if fine);
    # --json X --junitxml X kept only the JUnit file
    f = write(tmp_path, "case")
    out = tmp_path / "out"
    args = ["run", str(f), "-o", str(out), "--no-figures"]
    if where == "inside":
        args += ["--json", str(out / "case" / "metrics.json")]
    elif where == "folder":
        args += ["--junitxml", str(out / "case.partial" / "x.xml")]
    else:
        args += ["--json", str(tmp_path / "r.out"), "--junitxml", str(tmp_path / "." / "r.out")]
    assert main(args) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert ("inside the results folder" in err) if where != "same" else ("the same file" in err)
    assert not (out / "case").exists()  # refused before anything ran


def test_report_files_beside_the_results_are_written(tmp_path: Path) -> None:
    f = write(tmp_path, "case")
    out = tmp_path / "out"
    assert main(["run", str(f), "-o", str(out), "--no-figures", "--json", str(out / "summary.json")]) == 0
    assert json.loads((out / "summary.json").read_text())["totals"]["passed"] == 1
    assert json.loads((out / "case" / "metrics.json").read_text()).get("tool") is None


def test_export_ssp_scenario_argument_has_help() -> None:
    sub = next(a for a in _parser()._actions if a.dest == "command")
    p = sub.choices["export-ssp"]
    assert all(a.help for a in p._actions if a.dest == "scenario")


def test_compare_refuses_a_parameter_given_twice() -> None:
    # was: --controller "scenario:K=4.0,K=5.0" ran K = 5.0 silently
    from trirotor.app.compare import parse_contender
    from trirotor.errors import BadInput

    with pytest.raises(BadInput, match="K is given twice"):
        parse_contender("scenario:K=4.0,K=5.0", {"type": "smc_tde", "K": 2.0})
    with pytest.raises(BadInput, match="kp is given twice"):
        parse_contender("pid:kp=1,kp=2", {"type": "smc_tde"})
    assert parse_contender("scenario:K=4.0,lam=5.0", {"type": "smc_tde"}).controller["K"] == 4.0


@pytest.mark.parametrize("args", [["run", "{f}", "-o", ""], ["run", "{f}", "--json", ""], ["new", "x", "-d", ""]])
def test_an_empty_path_argument_is_bad_input(tmp_path: Path, monkeypatch, capsys, args: list[str]) -> None:
    # was: `trirotor run f.toml -o ""` wrote the results into the current folder (Path("") is ".")
    f = write(tmp_path, "case")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main([a.format(f=f) for a in args])
    assert exc.value.code == EXIT_BAD_INPUT
    assert "an empty argument" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case.toml"]

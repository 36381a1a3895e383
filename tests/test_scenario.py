"""Scenario schema: valid files load, every kind of mistake gives file + field + what is wrong."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import pytest

from trirotor.app.cli import main
from trirotor.spec.scenario import ScenarioError, is_scenario_file, load_scenario
from trirotor.spec.sweep_spec import load_any

ROOT = Path(__file__).resolve().parents[1]
MINIMAL = """
kind = "trirotor.scenario"
duration = 1.0
Ts = 0.003
[controller]
type = "smc_tde"
"""


def write(tmp_path: Path, text: str, name: str = "case.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text), encoding="utf-8")
    return p


def problems(path: Path) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert all(str(path) in line for line in str(info.value).splitlines())
    return info.value.problems


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "scenarios").glob("*.toml")))
def test_shipped_files_are_valid(name: str) -> None:
    from trirotor.spec.falsification import FALSIFICATION_KIND, load_falsification
    from trirotor.spec.scenario import declares_kind

    if declares_kind(ROOT / "scenarios" / name, FALSIFICATION_KIND):  # trirotor falsify's files
        assert load_falsification(ROOT / "scenarios" / name).name
        return
    kind, obj = load_any(ROOT / "scenarios" / name)
    assert kind in ("scenario", "sweep")
    assert obj.name


def test_minimal_defaults(tmp_path: Path) -> None:
    sc = load_scenario(write(tmp_path, MINIMAL))
    assert sc.name == "case"  # the file name when no name is given
    assert sc.controller.K == (2.0, 2.0, 2.0) and sc.controller.lam == (10.0, 10.0, 10.0)
    assert sc.plant.alpha == pytest.approx(math.pi / 6)
    assert sc.n_samples == 334  # ceil(1 / 0.003): the run covers at least the duration
    assert sc.base_dir == tmp_path.resolve()


def test_misspelled_field_gets_a_suggestion(tmp_path: Path) -> None:
    p = write(tmp_path, MINIMAL + "lamda = 3\n")
    assert problems(p) == ["controller.lamda: unknown field 'lamda' (did you mean 'lam'?)"]


def test_misspelled_top_level_and_signal_fields(tmp_path: Path) -> None:
    p = write(tmp_path, MINIMAL.replace("duration", "duraton") + """
[reference.phj]
type = "sine"
amplitude = 1.0
frequency = 1.0
[disturbance.h_phi]
type = "sin"
""")
    lines = problems(p)
    assert "duraton: unknown field 'duraton' (did you mean 'duration'?)" in lines
    assert "duration: required field is missing" in lines
    assert any(l.startswith("reference.phj: unknown name 'phj' (did you mean 'phi'?)") for l in lines)
    assert any(l.startswith("disturbance.h_phi.type: unknown type 'sin' (did you mean 'sine'?)")
               for l in lines)


@pytest.mark.parametrize("extra, expected", [
    ("K = -1\n", "controller.K: must be a finite number > 0, got -1"),
    ("K = [1, 2]\n", "controller.K: must be a positive number or a list of 3 positive numbers"),
    ("K = [1, nan, 2]\n", "controller.K: [1] must be a finite number > 0, got nan"),
    ("L = 0.0045\n", "L must be a positive integer multiple of Ts (L/Ts = 1.5)"),
    ("switching = \"sgn\"\n", "controller.smc_tde.switching" if False else "controller.switching"),
])
def test_controller_field_errors(tmp_path: Path, extra: str, expected: str) -> None:
    lines = problems(write(tmp_path, MINIMAL + extra))
    assert any(expected in l for l in lines), lines


def test_non_finite_numbers_are_refused(tmp_path: Path) -> None:
    lines = problems(write(tmp_path, MINIMAL + "[initial]\nphi = inf\n".replace("[controller]", "")))
    assert any(l.startswith("initial.phi:") and "finite" in l for l in lines), lines


def test_syntax_error_and_missing_file(tmp_path: Path) -> None:
    bad = write(tmp_path, "kind = \"trirotor.spec.scenario\"\nduration = = 1\n")
    (line,) = problems(bad)
    assert line.startswith("TOML syntax error:") and "line 2" in line
    assert problems(tmp_path / "nope.toml") == ["file not found"]


def test_missing_kind(tmp_path: Path) -> None:
    (line,) = problems(write(tmp_path, "duration = 1.0\n"))
    assert line.startswith("kind: missing")


def test_cross_field_rules(tmp_path: Path) -> None:
    assert any("shorter than Ts" in l for l in problems(write(tmp_path, MINIMAL.replace("1.0", "0.001"))))
    lines = problems(write(tmp_path, MINIMAL + "[actuation]\nmode = \"torque\"\n"
                           "[disturbance.tau_d_phi]\ntype = \"constant\"\nvalue = 0.1\n"))
    assert any("tau_d_* disturbance" in l for l in lines)
    lines = problems(write(tmp_path, MINIMAL + "[actuation]\nf_min = 2.0\nf_max = 1.0\n"))
    assert any(l.startswith("actuation:") and "f_min" in l for l in lines)
    lines = problems(write(tmp_path, MINIMAL + "[[criteria]]\nmetric = \"rms_error\"\naxis = \"phi\"\n"))
    assert any(l.startswith("criteria[0]:") and "'max' or 'min'" in l for l in lines)
    lines = problems(write(tmp_path, MINIMAL + "[[criteria]]\nmetric = \"rms\"\naxis = \"phi\"\nmax = 1\n"))
    assert any(l.startswith("criteria[0].metric:") for l in lines)


def test_is_scenario_file(tmp_path: Path) -> None:
    assert is_scenario_file(write(tmp_path, MINIMAL))
    assert not is_scenario_file(write(tmp_path, "[project]\nname = 'x'\nkind = \"trirotor.spec.scenario\"\n",
                                      "pyproject.toml"))
    assert not is_scenario_file(ROOT / "pyproject.toml")


def test_check_command_exit_codes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    good = write(tmp_path, MINIMAL, "good.toml")
    bad = write(tmp_path, MINIMAL + "lamda = 3\n", "bad.toml")
    assert main(["check", str(good)]) == 0
    assert "ok" in capsys.readouterr().out
    assert main(["check", str(good), str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}: controller.lamda: unknown field 'lamda' (did you mean 'lam'?)" in err
    assert "Traceback" not in err


def test_run_command_bad_input_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = write(tmp_path, MINIMAL + "K = 0\n", "bad.toml")
    assert main(["run", str(bad), "-o", str(tmp_path / "out")]) == 2
    assert "controller.K" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    with pytest.raises(SystemExit) as info:
        main(["frobnicate"])
    assert info.value.code == 2


def test_signal_problems_are_found_at_load(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "nan.csv").write_text("time,value\n0,0\n1,nan\n")
    cases = {
        "missing": ('[reference.phi]\ntype = "table"\nfile = "nope.csv"\n', "reference.phi:", "nope.csv"),
        "nan": ('[reference.theta]\ntype = "table"\nfile = "nan.csv"\n', "reference.theta:", "not finite"),
        "noise": ('[disturbance.h_phi]\ntype = "noise"\nstd = 1.0\nseed = 1\nsample_time = 1e-12\n',
                  "disturbance.h_phi:", "knots"),
        "inf_derivative": ('[reference.psi]\ntype = "sine"\namplitude = 1e308\nfrequency = 1e10\n',
                           "reference.psi: the first derivative is not finite", "t = 0"),
    }
    for name, (table, field, detail) in cases.items():
        p = write(tmp_path, MINIMAL + table, f"{name}.toml")
        lines = problems(p)
        assert any(l.startswith(field) and detail in l for l in lines), (name, lines)
        assert main(["check", str(p)]) == 2
        assert main(["run", str(p), "-o", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err
        assert field in err and "Traceback" not in err


def test_run_length_is_bounded(tmp_path: Path) -> None:
    lines = problems(write(tmp_path, MINIMAL.replace("duration = 1.0", "duration = 1e9")))
    assert any("samples" in l and "more than" in l for l in lines), lines
    lines = problems(write(tmp_path, MINIMAL.replace("duration = 1.0", "duration = 2000.0")
                           + "[solver]\nsubsteps = 10\n"))
    assert any("substeps" in l for l in lines), lines


def test_thrust_limits_need_a_controller(tmp_path: Path) -> None:
    text = MINIMAL.replace('type = "smc_tde"', 'type = "none"') + "[actuation]\nf_min = 1.0\n"
    assert any("need a controller" in l for l in problems(write(tmp_path, text)))


def test_kind_line_may_carry_a_comment(tmp_path: Path) -> None:
    p = write(tmp_path, MINIMAL.replace('kind = "trirotor.scenario"', "kind = 'trirotor.scenario'  # ours"))
    assert is_scenario_file(p)
    assert not is_scenario_file(write(tmp_path, 'kind = "trirotor.scenarios"\n', "other.toml"))


def test_a_shared_check_cache_still_finds_every_bad_signal() -> None:
    # the planning of a sweep shares one `checked` dict: a signal checked once is not sampled
    # again, but a different (drawn) signal is, and a cached problem is reported again
    from trirotor.spec.scenario import parse_scenario

    def data(slope: float) -> dict:
        return {"kind": "trirotor.scenario", "name": "ramp", "duration": 2.0, "Ts": 0.01,
                "controller": {"type": "none"}, "reference": {"phi": {"type": "ramp", "slope": slope}}}

    checked: dict = {}
    parse_scenario(data(1.0), "ramp.toml", checked=checked)
    assert len(checked) == 1
    for _ in range(2):
        with pytest.raises(ScenarioError, match="reference.phi: the value is not finite"):
            parse_scenario(data(1.7e308), "ramp.toml", checked=checked)  # inf from t = 1.06 s
    parse_scenario(data(1.0), "ramp.toml", checked=checked)  # the good one still passes
    assert len(checked) == 2

"""STL requirements (rtamt): exact robustness on synthetic trajectories, bounds in seconds, load-time
errors naming the field, and a requirement's robustness in metrics.json, the report and JUnit."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from trirotor.analysis.evaluate import judge
from trirotor.analysis.requirements import evaluate_requirements
from trirotor.spec.falsification import objective_names
from trirotor.app.cli import main
from trirotor.app.pytest_plugin import run_properties
from trirotor.sim.master import COLUMNS, OPTIONAL_COLUMN_INFO, Trajectory
from trirotor.spec.scenario import ScenarioError, parse_scenario
from trirotor.spec.stl import RECORDED_NAMES, StlProblem, compile_stl

Ts = 0.003
N = 1000  # t in [0, 3] s


def make(columns: dict[str, Any], requirements: list[dict], status: str = "ok", **extra: Any) -> Trajectory:
    spec = {"kind": "trirotor.scenario", "name": "synthetic", "duration": N * Ts, "Ts": Ts,
            "controller": {"type": "smc_tde"}, "requirement": requirements, **extra}
    sc = parse_scenario(spec)
    t = np.arange(N + 1) * Ts
    data = np.zeros((N + 1, len(COLUMNS)))
    data[:, 0] = t
    for name, value in columns.items():
        data[:, COLUMNS.index(name)] = value(t) if callable(value) else value
    return Trajectory(sc, status, "", float(t[-1]), data, "0" * 64, 0.0, COLUMNS)


def test_the_vocabulary_is_every_recorded_column() -> None:
    assert RECORDED_NAMES == (set(COLUMNS) | set(OPTIONAL_COLUMN_INFO)) - {"time"}


@pytest.mark.parametrize("a, b", [(2.0, 3.0), (0.3, 0.9), (0.0, 3.0), (1.0005, 1.0025)])
def test_always_abs_is_the_minimum_over_the_samples_in_the_window(a: float, b: float) -> None:
    """always[a:b](c - abs(x) >= 0) at t = 0 is min(c - |x_k|) over a <= t_k <= b, bit for bit."""
    rng = np.random.default_rng(7)
    psi = rng.normal(0, 1e-3, N + 1)
    traj = make({"psi": psi}, [{"name": "r", "stl": f"always[{a}:{b}](0.002 - abs(e_psi) >= 0)"},
                               {"name": "same", "stl": f"always[{a}:{b}](abs(e_psi) <= 0.002)"}])
    t = np.arange(N + 1) * Ts
    k = np.arange(N + 1)
    inside = (k >= np.ceil(a / Ts - 1e-9)) & (k <= np.floor(b / Ts + 1e-9))
    assert inside.any() and np.all(t[inside] >= a - 1e-12) and np.all(t[inside] <= b + 1e-12)
    want = float(np.min(0.002 - np.abs(0.0 - psi[inside])))
    r, same = evaluate_requirements(traj)
    assert r.robustness == want and same.robustness == want
    assert r.passed == (want >= 0)


def test_a_violation_is_negative_and_fails_and_eventually_is_a_maximum() -> None:
    traj = make({"phi": lambda t: np.where(np.abs(t - 1.5) < 1e-9, 0.05, 0.0), "phi_ref": 0.0},
                [{"name": "bounded", "stl": "always[1:2](abs(e_phi) <= 0.01)"},
                 {"name": "reach", "stl": "eventually[0:3](phi >= 0.04)"}])
    bounded, reach = evaluate_requirements(traj)
    assert bounded.robustness == pytest.approx(0.01 - 0.05) and not bounded.passed
    assert reach.robustness == pytest.approx(0.05 - 0.04) and reach.passed


def test_a_run_that_ended_early_fails_its_requirements() -> None:
    traj = make({}, [{"name": "r", "stl": "always(abs(phi) <= 1)"}], status="diverged")
    (r,) = evaluate_requirements(traj)
    assert r.robustness == 1.0 and not r.passed and "ended early" in r.message


def test_a_column_the_run_leaves_empty_is_undefined_and_fails() -> None:
    traj = make({"h_hat_phi": np.nan}, [{"name": "r", "stl": "always(abs(h_hat_phi) <= 1)"}])
    (r,) = evaluate_requirements(traj)
    assert r.robustness is None and not r.passed and "not finite" in r.message


def test_bounds_in_seconds_become_sample_offsets() -> None:
    c = compile_stl("always[2:10](abs(e_psi) <= 0.001) and eventually[300ms:0.9](phi > 0)", 0.003)
    assert c.sample_text == "always[667:3333](abs(e_psi) <= 0.001) and eventually[100:300](phi > 0)"
    assert c.signals == ("e_psi", "phi") and c.horizon == 10.0


@pytest.mark.parametrize("stl, words", [
    ("always(abs(e_pis) <= 1)", "unknown signal 'e_pis' (did you mean 'e_psi'?)"),
    ("always[0:1](abs(phi) <= ", "not rtamt STL"),
    ("always[0.001:0.002](phi <= 1)", "holds no sample"),
    ("always[2:1](phi <= 1)", "ends before it starts"),
    ("always[0:5](phi <= 1)", "past the end of the run"),
    ("", "empty"),
])
def test_a_bad_requirement_names_the_file_and_the_field(stl: str, words: str) -> None:
    spec = {"kind": "trirotor.scenario", "name": "bad", "duration": 3.0, "Ts": Ts,
            "controller": {"type": "smc_tde"}, "requirement": [{"name": "r", "stl": stl}]}
    with pytest.raises(ScenarioError) as err:
        parse_scenario(spec, "my/bad.toml")
    assert f"my/bad.toml: requirement[0].stl: " in str(err.value) and words in str(err.value)


def test_requirement_names_are_unique_and_plain() -> None:
    base = {"kind": "trirotor.scenario", "name": "bad", "duration": 3.0, "Ts": Ts, "controller": {"type": "smc_tde"}}
    with pytest.raises(ScenarioError, match="several requirements are named r"):
        parse_scenario({**base, "requirement": [{"name": "r", "stl": "always(phi < 1)"}] * 2})
    with pytest.raises(ScenarioError, match=r"requirement\[0\]\.name"):
        parse_scenario({**base, "requirement": [{"name": "a b", "stl": "always(phi < 1)"}]})
    with pytest.raises(StlProblem):
        compile_stl("always(time < 1)", Ts)


def test_objective_names_cover_requirements_and_criteria() -> None:
    traj = make({}, [{"name": "r", "stl": "always(phi < 1)"}],
                criteria=[{"metric": "max_error", "axis": "psi", "max": 1.0},
                          {"metric": "rms_error", "axis": "phi", "max": 1.0},
                          {"metric": "rms_error", "axis": "phi", "min": 0.0}])
    names = objective_names(traj.scenario)
    assert names["r"] == ("requirement", 0) and names["max_error[psi]"] == ("criterion", 0)
    assert "rms_error[phi]" not in names and names["criteria[2]"] == ("criterion", 2)


def test_requirements_in_the_verdict_junit_and_metrics_json(tmp_path: Path, capsys) -> None:
    traj = make({"psi": 0.0005}, [{"name": "tight", "stl": "always(abs(e_psi) <= 0.0001)"}],
                criteria=[{"metric": "max_error", "axis": "psi", "max": 0.001}])
    res = judge(traj)
    assert [v.passed for v in res.verdicts] == [True] and not res.passed  # the requirement fails the run
    props = dict(run_properties(res))
    assert props["requirement[tight]"] == repr(res.requirements[0].robustness)
    assert props["requirement[tight].pass"] == "false"
    path = tmp_path / "req.toml"
    path.write_text("\n".join([
        'kind = "trirotor.scenario"', 'name = "req"', "duration = 2.0", "Ts = 0.003",
        '[solver]', 'engine = "auto"', "[controller]", 'type = "smc_tde"',
        "[initial]", "phi = 0.1",
        "[[requirement]]", 'name = "settles"', 'stl = "always[1.5:2](abs(e_phi) <= 0.001)"',
        "[[requirement]]", 'name = "never_small"', 'stl = "always[0:0.01](abs(e_phi) <= 0.001)"',
        "[[criteria]]", 'metric = "max_error"', 'axis = "phi"', "max = 0.2"]), encoding="utf-8")
    assert main(["run", str(path), "-o", str(tmp_path / "out"), "--no-figures"]) == 1
    out = capsys.readouterr().out
    assert "settles" in out and "never_small" in out and "1 of 2 requirements met" in \
        (tmp_path / "out" / "req" / "report.md").read_text()
    m = json.loads((tmp_path / "out" / "req" / "metrics.json").read_text())
    assert m["requirements"]["settles"]["passed"] is True and m["requirements"]["settles"]["robustness"] > 0
    assert m["requirements"]["never_small"]["passed"] is False
    assert m["requirements"]["never_small"]["robustness"] == pytest.approx(0.001 - 0.1)
    assert m["criteria"][0]["robustness"] == m["criteria"][0]["margin"] == pytest.approx(0.2 - 0.1)


def test_a_sweep_row_names_a_failed_requirement() -> None:
    from trirotor.app.sweep_run import _outcome

    traj = make({"psi": 0.0005}, [{"name": "tight", "stl": "always(abs(e_psi) <= 0.0001)"},
                                  {"name": "loose", "stl": "always(abs(e_psi) <= 0.01)"}])
    row = _outcome(0, judge(traj), 0.0)
    assert row["passed"] is False and row["failed"] == ["requirement.tight"]

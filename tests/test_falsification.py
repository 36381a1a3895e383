"""trirotor falsify: the file's checks (exit 2 naming file and field), a search reproducible from its
seed, the outputs, the counterexample reproducing its robustness bit for bit with `trirotor run`,
and a problem without a violation reported as such."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from trirotor.app.cli import main
from trirotor.app.falsify import local_runner, search
from trirotor.sim.master import Simulator
from trirotor.spec.falsification import load_falsification
from trirotor.spec.scenario import ScenarioError

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "scenarios").glob("falsify_*.toml"))

BASE = """kind = "trirotor.scenario"
name = "fbase"
duration = 2.5
Ts = 0.003
[solver]
engine = "auto"
[reference.psi]
type = "sine"
amplitude = 0.52
frequency = 0.5
[controller]
type = "smc_tde"
[disturbance.h_psi]
type = "sine"
amplitude = 2.0
frequency = 1.0
[metrics]
start_time = 1.5
[[requirement]]
name = "yaw"
stl = "always[1.5:2.5](abs(e_psi) <= 0.001)"
[[criteria]]
metric = "max_error"
axis = "psi"
max = 0.001
"""


def problem(tmp_path: Path, **fields: str) -> Path:
    (tmp_path / "fbase.toml").write_text(BASE, encoding="utf-8")
    head = {"kind": '"trirotor.falsification"', "name": '"small"', "base": '"fbase.toml"',
            "objective": '"yaw"', "budget": "16", "seed": "3", "batch": "4"}
    head.update(fields)
    dims = ('\n[[dimension]]\npath = "disturbance.h_psi.amplitude"\nname = "A"\nuniform = { low = 0.0, high = 40.0 }\n'
            '\n[[dimension]]\npath = "disturbance.h_psi.frequency"\nuniform = { low = 0.0, high = 5.0 }\n')
    text = "\n".join(f"{k} = {v}" for k, v in head.items() if v is not None) + "\n" + dims
    path = tmp_path / "small.toml"
    path.write_text(text.replace("DIMS", ""), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def sim():
    with Simulator() as s:
        yield s


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_problems_load(path: Path) -> None:
    fal = load_falsification(path)
    assert fal.budget >= 100 and fal.objective_kind[0] in ("requirement", "criterion")


@pytest.mark.parametrize("fields, words", [
    ({"objective": '"yaww"'}, "small.toml: objective: 'yaww' is not a requirement or criterion of the base "
                              "scenario (did you mean 'yaw'?)"),
    ({"objective": '"max_error[phi]"'}, "objective: 'max_error[phi]'"),
    ({"budget": "0"}, "small.toml: budget:"),
    ({"optimizer": '"annealing"'}, "small.toml: optimizer:"),
    ({"base": '"nothere.toml"'}, "small.toml: base: scenario file 'nothere.toml' not found"),
    ({"seed": None}, "small.toml: seed: required field is missing"),
])
def test_bad_fields_are_bad_input(tmp_path: Path, fields: dict, words: str) -> None:
    with pytest.raises(ScenarioError) as err:
        load_falsification(problem(tmp_path, **fields))
    assert words in str(err.value)


def test_bad_dimensions_name_the_dimension(tmp_path: Path, capsys) -> None:
    path = problem(tmp_path)
    text = path.read_text()
    bad = {"disturbance.h_psi.frequency": "disturbance.h_psy.frequency"}
    path.write_text(text.replace(*bad.popitem()))
    assert main(["falsify", str(path), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "small.toml: dimension[1] (disturbance.h_psy.frequency)" in err and not (tmp_path / "out").exists()
    path.write_text(text.replace("uniform = { low = 0.0, high = 5.0 }", "values = [1.0, 2.0]"))
    with pytest.raises(ScenarioError, match=r"dimension\[1\] \(disturbance.h_psi.frequency\): a falsification "
                                            "dimension is a continuous range"):
        load_falsification(path)
    path.write_text(text.replace('name = "A"', 'name = "robustness"'))
    with pytest.raises(ScenarioError, match="dimension column name 'robustness' is taken"):
        load_falsification(path)
    path.write_text(text.replace("uniform = { low = 0.0, high = 5.0 }", "uniform = { low = -1.0, high = 5.0 }")
                    .replace("disturbance.h_psi.frequency", "plant.Ix"))
    with pytest.raises(ScenarioError, match=r"small.toml: dimension\[1\] \(plant.Ix = -1\): .*plant.Ix"):
        load_falsification(path)


def test_the_search_is_reproducible_from_its_seed(tmp_path: Path, sim) -> None:
    fal = load_falsification(problem(tmp_path, stop_at_violation="false"))
    runner = local_runner(sim, str(fal.base_path), fal.objective_kind)
    a, b = search(fal, runner), search(fal, runner)
    c = search(fal, runner, seed=4)
    key = [(e.point, e.robustness) for e in a.evaluations]
    assert len(key) == 16 and key == [(e.point, e.robustness) for e in b.evaluations]
    assert key != [(e.point, e.robustness) for e in c.evaluations]
    assert all(e.engine == "native" for e in a.evaluations)
    r = search(fal, runner, optimizer="random")
    assert r.optimizer == "random" and len(r.evaluations) == 16
    lows_highs = fal.bounds()
    assert all(lo <= x <= hi for e in a.evaluations + r.evaluations for x, (lo, hi) in zip(e.point, lows_highs))


def test_a_criterion_as_objective_uses_its_margin(tmp_path: Path, sim) -> None:
    fal = load_falsification(problem(tmp_path, objective='"max_error[psi]"', budget="4"))
    res = search(fal, local_runner(sim, str(fal.base_path), fal.objective_kind), optimizer="random")
    from trirotor.analysis.evaluate import evaluate

    e = res.evaluations[0]
    margin = evaluate(sim, fal.scenario(e.point)).verdicts[0].margin
    assert e.robustness == margin and e.violated == (margin < 0)


def test_falsify_writes_a_counterexample_that_run_reproduces_bit_for_bit(tmp_path: Path, capsys) -> None:
    path = problem(tmp_path, budget="40")
    out = tmp_path / "out"
    assert main(["falsify", str(path), "-o", str(out), "--workers", "1"]) == 1
    captured = capsys.readouterr()
    assert "FALSIFIED: 'yaw' is violated at A = " in captured.out and "best robustness" in captured.err
    folder = out / "small"
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["falsified"] is True and summary["best_robustness"] < 0 and summary["seed"] == 3
    assert summary["optimizer"] == "cma" and summary["optimizer_settings"]["popsize"] == 4
    rows = list(csv.DictReader((folder / "evaluations.csv").open()))
    assert len(rows) == summary["evaluations"] and rows[0].keys() >= {"A", "disturbance.h_psi.frequency", "robustness"}
    assert min(float(r["robustness"]) for r in rows) == summary["best_robustness"]
    assert (folder / "convergence.png").stat().st_size > 0 and "FALSIFIED" in (folder / "report.md").read_text()
    assert main(["run", str(folder / "counterexample.toml"), "-o", str(tmp_path / "again"), "--no-figures"]) == 1
    metrics = json.loads((tmp_path / "again" / "small_counterexample" / "metrics.json").read_text())
    assert metrics["requirements"]["yaw"]["robustness"] == summary["best_robustness"]  # bit for bit
    assert metrics["engine"] == "native"


def test_no_violation_says_so_plainly(tmp_path: Path, sim, capsys) -> None:
    path = problem(tmp_path, budget="8")
    path.write_text(path.read_text().replace("high = 40.0", "high = 2.0").replace("high = 5.0", "high = 0.5"))
    fal = load_falsification(path)
    res = search(fal, local_runner(sim, str(fal.base_path), fal.objective_kind))
    from trirotor.outputs.falsify_report import summary, verdict_text

    text = verdict_text(res)
    assert not res.falsified and text.startswith("NOT FALSIFIED: no violation of 'yaw' in 8 simulations; "
                                                 "the best robustness found is +")
    s = summary(res)
    assert s["falsified"] is False and s["best_robustness"] > 0 and s["first_violation"] is None


def test_a_run_that_ends_early_is_a_violation_of_undefined_robustness(tmp_path: Path, sim) -> None:
    from trirotor.app.falsify import evaluate_on

    fal = load_falsification(problem(tmp_path))
    data = fal.scenario_data([1.0, 1.0])
    data["initial"], data["bounds"] = {"psi": 0.1}, {"max_abs_angle": 0.05}
    r = evaluate_on(sim, data, str(fal.base_path), fal.objective_kind)
    assert r["status"] == "diverged" and r["violated"] and r["robustness"] is None
    data["bounds"] = {"max_abs_angle": -1.0}  # a point the schema refuses is never a violation
    r = evaluate_on(sim, data, str(fal.base_path), fal.objective_kind)
    assert r["status"] == "invalid" and not r["violated"] and "bounds.max_abs_angle" in r["message"]


def test_run_skips_falsification_files_with_a_note(capsys) -> None:
    assert main(["run", str(SHIPPED[0])]) == 2
    err = capsys.readouterr().err
    assert "is a falsification file, skipped (run it with `trirotor falsify" in err


def _without_wall(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_a_workers_share_of_a_batch_gives_each_points_result_alone(path: Path) -> None:
    """evaluate_points (a worker's share: the native points in one call into C) gives what
    evaluate_point gives for each point alone, wall time aside: the points of the box, a diverging
    one, one the schema refuses and one on the Python master among them."""
    import numpy as np
    from fmpy.util import sha256_checksum

    from trirotor.app.falsify import evaluate_point, evaluate_points
    from trirotor.fmi.fmu_build import ensure_fmu

    fmu = str(ensure_fmu())
    sha = sha256_checksum(fmu)
    fal = load_falsification(path)
    rng = np.random.default_rng(5)
    datas = [fal.scenario_data([lo + (hi - lo) * u for (lo, hi), u in zip(fal.bounds(), rng.random(len(fal.bounds())))])
             for _ in range(5)]
    datas[1]["initial"], datas[1]["bounds"] = {"psi": 0.1}, {"max_abs_angle": 0.05}  # diverges
    datas[2]["bounds"] = {"max_abs_angle": -1.0}  # refused
    datas[3].setdefault("solver", {})["engine"] = "python"
    base, objective = str(fal.base_path), fal.objective_kind
    together = evaluate_points(fmu, sha, datas, base, objective)
    alone = [evaluate_point(fmu, sha, d, base, objective) for d in datas]
    assert _without_wall(together) == _without_wall(alone)
    assert [r["status"] for r in together][1:3] == ["diverged", "invalid"]
    assert together[0]["engine"] == "native" and together[3]["engine"] == "python"


def test_a_native_batch_that_fails_as_a_whole_is_run_point_by_point(monkeypatch) -> None:
    """A batch that cannot run at all (a build error) leaves every point to evaluate_point alone:
    the same evaluations."""
    from fmpy.util import sha256_checksum

    from trirotor.app import sweep_run
    from trirotor.app.falsify import evaluate_point, evaluate_points
    from trirotor.fmi.fmu_build import ensure_fmu

    fmu = str(ensure_fmu())
    sha = sha256_checksum(fmu)
    fal = load_falsification(SHIPPED[0])
    datas = [fal.scenario_data([lo + 0.3 * (hi - lo) for lo, hi in fal.bounds()]) for _ in range(2)]
    base, objective = str(fal.base_path), fal.objective_kind
    alone = [evaluate_point(fmu, sha, d, base, objective) for d in datas]

    def broken(*args, **kwargs):
        raise OSError("no compiler")
        yield  # a generator, as native_judged is

    monkeypatch.setattr(sweep_run, "native_judged", broken)
    assert sweep_run.native_outcomes(None, [(0, None)], lambda k, r, w: r) == {}
    assert _without_wall(evaluate_points(fmu, sha, datas, base, objective)) == _without_wall(alone)

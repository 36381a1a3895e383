"""[solver] engine = python | native | auto: the choice, its record, refusals found before anything runs."""

from __future__ import annotations

import json
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

from trirotor.app.cli import main
from trirotor.errors import BadInput
from trirotor.analysis.evaluate import evaluate
from trirotor.sim.master import Simulator
from trirotor.spec.scenario import parse_scenario

ROOT = Path(__file__).resolve().parents[1]
TRACKING = ROOT / "scenarios" / "paper_tracking.toml"


@pytest.fixture(scope="module")
def sim():
    with Simulator() as s:
        yield s


def scenario(engine: str, **solver):
    d = tomllib.loads(TRACKING.read_text())
    d["solver"] = {"engine": engine, **solver}
    return parse_scenario(d, TRACKING)


def test_auto_runs_natively_where_it_can_with_the_same_columns(sim: Simulator) -> None:
    py, auto = evaluate(sim, scenario("python")), evaluate(sim, scenario("auto"))
    assert (py.engine, auto.engine) == ("python", "native")
    assert np.array_equal(py.data, auto.data, equal_nan=True) and py.metrics == auto.metrics


def test_auto_falls_back_and_native_refuses(sim: Simulator) -> None:
    assert evaluate(sim, scenario("auto", method="scipy")).engine == "python"
    with pytest.raises(BadInput, match="solver.engine = 'native' cannot run this scenario: solver.method = 'scipy'"):
        evaluate(sim, scenario("native", method="scipy"))


def test_the_cli_refuses_before_anything_runs_and_records_the_engine(tmp_path: Path, capsys) -> None:
    good = tmp_path / "good.toml"
    good.write_text(TRACKING.read_text().replace('name = "paper_tracking"', 'name = "good"').replace(
        "[reference.phi]", '[solver]\nengine = "native"\n\n[reference.phi]', 1))
    bad = tmp_path / "bad.toml"
    bad.write_text(textwrap.dedent("""
        kind = "trirotor.scenario"
        duration = 0.3
        Ts = 0.003
        [controller]
        type = "python"
        class = "trirotor_control.baselines:CascadedPid"
        [solver]
        engine = "native"
    """))
    assert main(["run", str(good), str(bad), "-o", str(tmp_path / "r"), "--no-figures"]) == 2
    assert "bad: solver.engine = 'native' cannot run this scenario" in capsys.readouterr().err
    assert not (tmp_path / "r" / "good").exists()
    assert main(["run", str(good), "-o", str(tmp_path / "r"), "--no-figures"]) == 0
    summary = json.loads((tmp_path / "r" / "good" / "metrics.json").read_text())
    assert summary["scenario_spec"]["solver"]["engine"] == "native"


@pytest.mark.slow  # two sweeps on Dask; fast sibling: tests/test_native.py::test_sweep_draws_equal_the_python_engine
def test_a_sweep_on_the_native_engine_writes_the_same_runs_csv(tmp_path: Path) -> None:
    """The same sweep through the Python master and through the native engine: runs.csv equal,
    less the wall times."""
    import csv

    base = tmp_path / "base.toml"
    base.write_text(textwrap.dedent("""
        kind = "trirotor.scenario"
        name = "tiny"
        duration = 0.3
        Ts = 0.003
        [initial]
        phi = 0.1
        [controller]
        type = "smc_tde"
        [disturbance.h_phi]
        type = "sine"
        amplitude = 2.0
        frequency = 1.0
        [[criteria]]
        metric = "max_error"
        axis = "phi"
        max = 0.2
    """))
    tables = {}
    for engine in ("python", "native"):
        sweep = tmp_path / f"{engine}.toml"
        sweep.write_text(textwrap.dedent(f"""
            kind = "trirotor.sweep"
            name = "{engine}"
            base = "base.toml"
            runs = 6
            seed = 3
            [override.solver]
            engine = "{engine}"
            [[dimension]]
            path = "plant.Ix"
            uniform = {{ low = 0.7, high = 1.3 }}
            relative = true
        """))
        assert main(["sweep", str(sweep), "-o", str(tmp_path / "r"), "--workers", "1", "--no-figures"]) == 0
        with open(tmp_path / "r" / engine / "runs.csv", newline="") as fh:
            rows = sorted(csv.DictReader(fh), key=lambda r: int(r["run_id"]))
            tables[engine] = [{k: v for k, v in row.items() if k != "wall_time"} for row in rows]
    assert len(tables["python"]) == 6 and tables["python"] == tables["native"]

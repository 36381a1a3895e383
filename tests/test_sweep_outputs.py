"""Sweep outputs (issue 14): figures coloured per criterion with units and bounds, heat maps of
two-axis grids, log axes for log-spaced grids, report.md and a self-contained report.html,
--export-run reproducing a run with `trirotor run`, and zip groups."""

from __future__ import annotations

import base64
import json
import re
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_sweep import TINY_BASE, write_sweep  # noqa: E402

from trirotor.app.cli import main  # noqa: E402
from trirotor.spec.scenario import ScenarioError, load_scenario  # noqa: E402
from trirotor.outputs.sweep_report import (  # noqa: E402
    RunsTable, RunsWriter, _pass_masks, dimension_unit, log_spaced, read_runs, run_row, scenario_toml,
    summarize, write_figures, write_report,
)
from trirotor.spec.sweep_spec import iter_runs, load_sweep, plan_runs  # noqa: E402

GRID_2D = """\
kind = "trirotor.sweep"
name = "grid2"
base = "base.toml"

[[dimension]]
path = "controller.K"
values = [0.5, 1.0, 2.0, 4.0]

[[dimension]]
path = "controller.lam"
values = [5.0, 10.0, 20.0]
"""


def synthetic(tmp_path: Path, text: str | None, results, base: str | None = None) -> tuple[object, RunsTable]:
    """A sweep with a runs.csv written from ``results(plan) -> result dict`` (no simulation)."""
    path = write_sweep(tmp_path, text)
    if base is not None:
        (tmp_path / "base.toml").write_text(base)
    sweep = load_sweep(path)
    w = RunsWriter(tmp_path / "runs.csv", sweep.columns)
    for plan in iter_runs(sweep):
        w.write(run_row(plan, results(plan)))
    w.close()
    return sweep, RunsTable.load(tmp_path / "runs.csv", sweep)


def result(max_error: float, settling: float, failed: list[str]) -> dict:
    return {"status": "ok", "passed": not failed, "failed": failed, "message": "", "wall_time": 0.1,
            "t_end": 0.3, "metrics": {a: {"max_error": max_error, "settling_time": settling, "rms_error": 0.01}
                                      for a in ("phi", "theta", "psi")}}


def test_a_point_is_coloured_by_its_own_criterion(tmp_path):
    base = TINY_BASE + '\n[[criteria]]\nmetric = "settling_time"\naxis = "phi"\nmax = 0.1\n'

    def res(plan):  # every run fails settling; only K = 4 fails max_error
        k = plan.drawn["controller.K"]
        failed = ["settling_time.phi"] + (["max_error.phi"] if k == 4.0 else [])
        return result(0.3 if k == 4.0 else 0.1, 0.2, failed)

    sweep, table = synthetic(tmp_path, GRID_2D, res, base)
    passed, failed = _pass_masks(sweep, table, "max_error", "phi")
    ks = [float(v) for v in table.text["controller.K"]]
    assert list(failed) == [k == 4.0 for k in ks]  # not red for failing settling
    assert not _pass_masks(sweep, table, "settling_time", "phi")[0].any()
    assert _pass_masks(sweep, table, "rms_error", "phi") is None  # no criterion: neutral colour


def test_figures_of_a_two_axis_grid_have_heat_maps_and_units(tmp_path):
    sweep, table = synthetic(tmp_path, GRID_2D, lambda p: result(0.1 * p.drawn["controller.K"], 0.5, []))
    names = write_figures(sweep, table, tmp_path)
    assert {"map_pass_rate.png", "map_max_error.png", "vs_controller.K.png", "hist_max_error.png"} <= set(names)
    assert all((tmp_path / n).stat().st_size > 2000 for n in names)
    assert dimension_unit(sweep, sweep.dimension[0]) == "rad/s^2"
    assert dimension_unit(sweep, sweep.dimension[1]) == "1/s"


def test_a_constant_metric_plots_without_offset_ticks(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trirotor.outputs.sweep_report import _histograms

    sweep, table = synthetic(tmp_path, GRID_2D, lambda p: result(0.258, 0.258, []))
    name = _histograms(sweep, table, table.status_ok(), "max_error", plt, tmp_path)
    assert name == "hist_max_error.png"
    fig = plt.figure()
    ax = fig.add_subplot()
    from trirotor.outputs.sweep_report import _tidy_axis

    ax.plot([0.258, 0.258], [0.258 + 1e-15, 0.258])
    _tidy_axis(ax.yaxis, np.array([0.258, 0.258]), [], ax.set_ylim)
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert ax.yaxis.get_offset_text().get_text() == ""
    assert all("e" not in s for s in labels) and ax.get_ylim()[1] - ax.get_ylim()[0] > 0.01
    plt.close("all")


def test_only_axes_with_data_are_drawn(tmp_path):
    from trirotor.outputs.sweep_report import _axes_with_data

    def res(plan):
        r = result(0.1, 0.2, [])
        r["metrics"]["psi"] = {}
        return r

    sweep, table = synthetic(tmp_path, GRID_2D, res)
    assert _axes_with_data(table, table.status_ok(), "max_error") == ["phi", "theta"]


def test_log_spaced_grids():
    assert log_spaced([0.5, 1.0, 2.0, 4.0, 8.0])
    assert log_spaced([1e-3, 1e-2, 1e-1])
    assert not log_spaced([1.0, 2.0, 3.0, 4.0])
    assert not log_spaced([1.0, 2.0])
    assert not log_spaced(["a", "b", "c"])


def test_the_html_report_is_self_contained(tmp_path):
    sweep, table = synthetic(tmp_path, GRID_2D, lambda p: result(0.1 * p.drawn["controller.K"], 0.5,
                                                                  ["max_error.phi"] if p.drawn["controller.K"] >= 2 else []))
    figures = write_figures(sweep, table, tmp_path)
    summary = summarize(sweep, table)
    assert write_report(sweep, summary, figures, tmp_path) == ["report.md", "report.html"]
    page = (tmp_path / "report.html").read_text()
    assert not re.search(r"""(src|href)\s*=\s*["'](?!data:)""", page)  # nothing outside the file
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    assert len(images) == len(figures) > 3
    assert all(base64.b64decode(i)[:8] == b"\x89PNG\r\n\x1a\n" for i in images)
    assert "6 of 12 runs passed" in page and "max_error.phi" in page and "Worst runs" in page
    md = (tmp_path / "report.md").read_text()
    assert "| max_error.phi | <= 0.2 rad | 50.0 % |" in md
    assert all(f"![{f}]({f})" in md for f in figures)


# --------------------------------------------------------------------------------------------
# zip groups
# --------------------------------------------------------------------------------------------

ZIP = """\
kind = "trirotor.sweep"
name = "zipped"
base = "base.toml"

[[dimension]]
path = "initial.phi"
values = [0.0, 0.1]

[[dimension]]
path = "controller.K"
values = [1.0, 2.0, 3.0]
zip = "gain"

[[dimension]]
path = "controller.lam"
values = [5.0, 10.0, 15.0]
zip = "gain"
"""


def test_zip_dimensions_step_together_inside_the_product(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, ZIP))
    assert sweep.n_runs == 6
    pairs = [(p.drawn["initial.phi"], p.drawn["controller.K"], p.drawn["controller.lam"]) for p in plan_runs(sweep)]
    assert pairs == [(0.0, 1.0, 5.0), (0.0, 2.0, 10.0), (0.0, 3.0, 15.0),
                     (0.1, 1.0, 5.0), (0.1, 2.0, 10.0), (0.1, 3.0, 15.0)]


@pytest.mark.parametrize("change,message", [
    (("values = [5.0, 10.0, 15.0]", "values = [5.0, 10.0]"), "need the same number of values"),
    (('zip = "gain"\n\n[[dimension]]\npath = "controller.lam"', 'zip = "other"\n\n[[dimension]]\npath = "controller.lam"'),
     "has only one dimension"),
    (("values = [5.0, 10.0, 15.0]", "uniform = { low = 5.0, high = 15.0 }"), "needs values"),
])
def test_bad_zip_groups_are_refused(tmp_path, change, message):
    text = ZIP.replace(*change)
    if "uniform" in text:
        text = text.replace('base = "base.toml"', 'base = "base.toml"\nseed = 1')
    with pytest.raises(ScenarioError, match=message):
        load_sweep(write_sweep(tmp_path, text))


# --------------------------------------------------------------------------------------------
# --export-run
# --------------------------------------------------------------------------------------------

def test_scenario_toml_round_trips_nested_tables_and_arrays():
    data = {"kind": "trirotor.scenario", "name": "a b", "duration": 1e-05, "x": float("inf"),
            "controller": {"type": "smc_tde", "lam": [1.0, 2.0, 3.0], "nominal": {"Ix": 0.1}},
            "disturbance": {"h_phi": {"type": "sum", "terms": [{"type": "constant", "value": 1.0},
                                                               {"type": "sine", "amplitude": 0.1, "frequency": 2}]}},
            "criteria": [{"metric": "max_error", "axis": "phi", "max": 0.1, "description": 'quote " and \\ é'}],
            "odd key": {"k.with.dots": True}}
    assert tomllib.loads(scenario_toml(data, "header\nline")) == data


@pytest.fixture(scope="module")
def fmu() -> Path:
    from trirotor.fmi.fmu_build import ensure_fmu

    return ensure_fmu()


TABLE_BASE = TINY_BASE.replace('''[disturbance.h_phi]
type = "sine"
amplitude = 1.0
frequency = 1.0''', '''[disturbance.h_phi]
type = "table"
file = "tables/gust.csv"''')


@pytest.mark.slow
def test_an_exported_run_reproduces_its_row(tmp_path, fmu, capsys):
    folder = tmp_path / "sweep"
    path = write_sweep(folder)
    (folder / "base.toml").write_text(TABLE_BASE)
    (folder / "tables").mkdir()
    (folder / "tables" / "gust.csv").write_text("time,value\n0,0\n0.1,1\n0.3,0\n")
    text = path.read_text().replace("disturbance.h_phi.amplitude", "disturbance.h_theta.std")
    path.write_text(text.replace("mean = 1.0, std = 0.5, low = 0.0, high = 2.0",
                                 "mean = 0.5, std = 0.1, low = 0.0, high = 1.0"))
    res = tmp_path / "res"
    assert main(["sweep", str(path), "-o", str(res), "--workers", "1", "--fmu", str(fmu),
                 "--no-figures"]) == 1
    rows = {int(r["run_id"]): r for r in read_runs(res / "tiny_sweep" / "runs.csv")}
    capsys.readouterr()
    assert main(["sweep", str(path), "-o", str(tmp_path / "exp"), "--export-run", "1"]) == 0
    exported = Path(capsys.readouterr().out.strip())
    assert exported == tmp_path / "exp" / "tiny_sweep" / "tiny_sweep-1.toml"
    data = tomllib.loads(exported.read_text())
    table_file = data["disturbance"]["h_phi"]["file"]
    assert Path(table_file).is_absolute() and Path(table_file).is_file()  # found from anywhere
    load_scenario(exported)
    assert main(["run", str(exported), "-o", str(tmp_path / "again"), "--no-figures", "--fmu", str(fmu)]) == 0
    metrics = json.loads((tmp_path / "again" / "tiny_sweep-1" / "metrics.json").read_text())["metrics"]
    row = rows[1]
    for axis, values in metrics.items():
        for m, v in values.items():
            assert row[f"{m}.{axis}"] == ("" if v is None else repr(v)), (m, axis)
    assert main(["sweep", str(path), "-o", str(tmp_path / "exp"), "--export-run", "6"]) == 2

"""A run's report: the summary line, the criteria with their margins, the parameters the verdict
depends on, figures that draw the criteria, the self-contained report.html, and the junitxml
properties of the pytest plugin."""

from __future__ import annotations

import json
import re
import textwrap
import xml.etree.ElementTree as ET
from pathlib import Path

import matplotlib
import pytest

from trirotor.outputs import report
from trirotor.analysis.evaluate import RunResult, evaluate
from trirotor.sim.master import Simulator
from trirotor.spec.scenario import parse_scenario

matplotlib.use("Agg")
pytest_plugins = ["pytester"]

STEP = """
kind = "trirotor.scenario"
name = "step_roll"
description = "A roll step at t = 0.3 s under a pitch disturbance."
duration = 1.5
Ts = 0.003
[plant]
Ix = 0.12
[controller]
type = "smc_tde"
lam = 10.0
K = [2.0, 2.5, 3.0]
[actuation]
f_min = -30.0
f_max = 30.0
[reference.phi]
type = "step"
final = 0.1
time = 0.3
[disturbance.h_theta]
type = "sine"
amplitude = 1.0
frequency = 0.5
[metrics]
start_time = 1.0
settling_band = 0.005
[[criteria]]
metric = "settling_time"
axis = "phi"
max = 0.8
description = "roll settles after the step"
[[criteria]]
metric = "max_error"
axis = "phi"
max = 0.004
[[criteria]]
metric = "peak_torque"
axis = "theta"
max = 0.01
description = "a bound no run meets"
[[criteria]]
metric = "rms_error"
axis = "psi"
max = 0.01
"""

TORQUE = """
kind = "trirotor.scenario"
name = "torque_mode"
duration = 0.3
Ts = 0.003
[initial]
phi = 0.05
[controller]
type = "smc_tde"
[actuation]
mode = "torque"
"""


def _load(text: str, tmp_path: Path, name: str):
    path = tmp_path / f"{name}.toml"
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    from trirotor.spec.scenario import load_scenario

    return load_scenario(path)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[RunResult, Path]]:
    base = tmp_path_factory.mktemp("report")
    out = {}
    with Simulator() as sim:
        for name, text in (("step_roll", STEP), ("torque_mode", TORQUE)):
            result = evaluate(sim, _load(text, base, name))
            out[name] = (result, report.write_outputs(result, base / "out" / name, fmu_path=sim.plant.fmu_path))
    return out


def test_summary_line_is_at_the_top_with_the_verdict_count_and_worst_margin(runs) -> None:
    result, d = runs["step_roll"]
    lines = (d / "report.md").read_text().splitlines()
    assert lines[0] == "# step_roll"
    summary = lines[2]
    assert summary.startswith("**FAIL: 3 of 4 criteria met;")
    assert "worst margin: peak_torque on theta, -" in summary  # the failed one, by how much it missed
    assert json.loads((d / "metrics.json").read_text())["summary"] == summary.strip("*")


def test_criteria_table_has_description_value_bound_margin_and_verdict(runs) -> None:
    result, d = runs["step_roll"]
    text = (d / "report.md").read_text()
    v = next(v for v in result.verdicts if v.metric == "settling_time")
    row = next(line for line in text.splitlines() if line.startswith("| settling_time | phi |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2] == "roll settles after the step"
    assert cells[3] == f"{v.value:.4g} s" and cells[4] == "<= 0.8 s"
    assert cells[5] == f"{0.8 - v.value:+.4g} s"
    assert cells[6] == f"{100 * (0.8 - v.value) / 0.8:+.3g} %" and cells[7] == "pass"
    failed = next(line for line in text.splitlines() if line.startswith("| peak_torque | theta |"))
    assert failed.rstrip().endswith("| FAIL |")
    crit = json.loads((d / "metrics.json").read_text())["criteria"]
    assert crit[0]["margin"] == pytest.approx(0.8 - v.value) and crit[0]["unit"] == "s"


def test_settling_is_counted_from_the_step(runs) -> None:
    result, d = runs["step_roll"]
    ts = result.metrics["phi"]["settling_time"]
    assert ts is not None and 0.0 < ts < 0.8  # from the step at ~0.3 s, not from t = 0
    summary = json.loads((d / "metrics.json").read_text())
    assert summary["settling_from"]["phi"] == pytest.approx(0.3, abs=0.0031)
    assert summary["settling_from"]["theta"] == 0.0


def test_report_states_the_parameters_the_verdict_depends_on(runs) -> None:
    result, d = runs["step_roll"]
    text = (d / "report.md").read_text()
    params = dict(re.findall(r"^\| ([^|]+?) \| (.+) \|$", text.split("## Conditions of the verdict")[1]
                             .split("## Metrics")[0], flags=re.M))
    assert "lam = (10, 10, 10) 1/s" in params["controller"] and "K = (2, 2.5, 3) rad/s^2" in params["controller"]
    assert "Ix = 0.111132 kg m^2" in params["nominal model (the controller's)"]
    assert "Ix = 0.12 kg m^2 (override; default 0.111132)" in params["plant"]
    assert "Iy = 0.13282 kg m^2" in params["plant"] and "override" not in params["plant"].split("Iy")[1]
    assert "f_min = -30 N" in params["actuation"] and "f_max = 30 N" in params["actuation"]
    assert "method = rk4" in params["solver"] and "rtol" not in params["solver"]
    assert params["Ts, duration"].startswith("Ts = 0.003 s, duration = 1.5 s")
    assert params["metrics start time"].startswith("1 s") and params["settling band"] == "0.005 rad"
    assert result.fmu_sha256 in params["plant FMU"] and ".fmu" in params["plant FMU"]
    from importlib import metadata

    import trirotor_control

    assert params["project version"] == (f"trirotor {metadata.version('trirotor')}, "
                                         f"trirotor_control {trirotor_control.__version__}")
    assert "nominal model differs from the plant (Ix)" in params["reaching-time bound (17)"]


def test_figures_thrusts_only_in_thrust_actuation(runs) -> None:
    _, d = runs["step_roll"]
    _, dt = runs["torque_mode"]
    names = ["disturbance", "angles", "tracking_error", "torques", "sliding_surface", "h_hat"]
    for n in names + ["thrusts"]:
        assert (d / f"{n}.png").stat().st_size > 5000
    assert {p.stem for p in dt.glob("*.png")} == set(names)
    assert "(thrusts.png)" in (d / "report.md").read_text()
    assert "(thrusts.png)" not in (dt / "report.md").read_text()


def _labels(fig) -> list[str]:
    out = []
    for ax in fig.axes:
        out += [lbl for a in ax.get_children() if isinstance(lbl := a.get_label(), str) and not lbl.startswith("_")]
        out += [t.get_text() for t in ax.texts] + [ax.get_ylabel(), ax.get_xlabel(), ax.get_title()]
    return out


def _draw(result: RunResult, name: str):
    import matplotlib.pyplot as plt

    return report._DRAW[name](plt, report._Run.of(result))


def test_error_and_angle_figures_draw_the_bounds_band_and_start(runs) -> None:
    result, _ = runs["step_roll"]
    fig = _draw(result, "tracking_error")
    labels = _labels(fig)
    assert any(lbl.startswith("max_error <= 0.004: pass") for lbl in labels)
    assert any(lbl.startswith("settling_time bound 0.8 s: pass") for lbl in labels)
    assert "settling band +-0.005 rad" in labels and "metrics start 1 s" in labels
    assert any(lbl.startswith("settling measured from 0.3") for lbl in labels)
    assert any(lbl.startswith("rms_error = ") and "(<= 0.01): pass" in lbl for lbl in labels)
    assert "e_phi [rad]" in labels and "time t [s]" in labels
    angles = _labels(_draw(result, "angles"))
    assert "phi_ref +- max_error bound 0.004" in angles and "metrics start 1 s" in angles
    torques = _labels(_draw(result, "torques"))
    assert any(lbl.startswith("peak_torque <= 0.01: FAIL") for lbl in torques)


def test_every_axis_has_a_unit(runs) -> None:
    import matplotlib.pyplot as plt

    for key in ("step_roll", "torque_mode"):
        result, _ = runs[key]
        for name in report.figure_names(result):
            fig = _draw(result, name)
            for ax in fig.axes:
                if ax.get_ylabel():
                    assert re.search(r"\[[^\]]+\]", ax.get_ylabel()), (name, ax.get_ylabel())
            assert all(ax.get_xlabel() == "time t [s]" for ax in fig.axes if ax.get_xlabel())
            plt.close(fig)


def test_sliding_surface_marks_the_reaching_bound_where_it_applies(tmp_path: Path) -> None:
    sc = _load("""
        kind = "trirotor.scenario"
        name = "reach"
        duration = 0.6
        Ts = 0.003
        [initial]
        phi = 0.1
        [controller]
        type = "smc_tde"
        [[criteria]]
        metric = "reaching_time"
        axis = "phi"
        max = 0.5
        """, tmp_path, "reach")
    with Simulator() as sim:
        result = evaluate(sim, sc)
    labels = _labels(_draw(result, "sliding_surface"))
    tb, tr = result.metrics["phi"]["reaching_bound"], result.metrics["phi"]["reaching_time"]
    assert tb is not None and f"bound (17) {tb:.4g} s" in labels
    assert f"reaching time {tr:.4g} s" in labels
    assert "reaching_time bound 0.5 s: pass" in labels
    runs_without = _labels(_draw(_torque_like(result), "sliding_surface"))
    assert not any(re.fullmatch(r"bound \(17\) [0-9.e+-]+ s", lbl) for lbl in runs_without)
    assert any(lbl.startswith("bound (17) not shown: an external torque") for lbl in runs_without)


def _torque_like(result: RunResult) -> RunResult:
    """The same trajectory judged as if the scenario had a tau_d input (bound (17) then not defined)."""
    from dataclasses import replace

    from trirotor.analysis.evaluate import judge

    spec = result.scenario.model_dump(mode="json", by_alias=True)
    spec["disturbance"] = {"tau_d_psi": {"type": "constant", "value": 0.0}}
    return judge(replace(result, scenario=parse_scenario(spec)))


def test_h_hat_figure_shows_h_total(runs) -> None:
    result, _ = runs["step_roll"]
    labels = _labels(_draw(result, "h_hat"))
    assert "h_total_phi" in labels and "h_hat_phi" in labels
    # the plant's Ix is 0.12, the nominal model's Table I's: h_total is more than the injected h
    assert "h_phi (injected part)" in labels
    result, _ = runs["torque_mode"]  # models agree, no tau_d: h_total is h, drawn once
    assert "h_phi (injected part)" not in _labels(_draw(result, "h_hat"))


def test_captions_cite_the_paper_only_on_section_iv_scenarios(runs) -> None:
    result, d = runs["step_roll"]
    assert "the paper" not in (d / "report.md").read_text().split("## Figures")[1]
    tracking = parse_scenario({"kind": "trirotor.scenario", "name": "paper_tracking", "duration": 1.0,
                               "Ts": 0.003, "controller": {"type": "smc_tde"}})
    assert report.caption(tracking, "tracking_error").endswith("(cf. the paper's Fig. 8)")
    assert report.caption(tracking, "angles").endswith("(cf. the paper's Fig. 7)")
    assert "paper" not in report.caption(tracking, "thrusts")
    stab = tracking.model_copy(update={"name": "paper_stabilization"})
    assert report.caption(stab, "angles").endswith("Fig. 5)") and "paper" not in report.caption(stab, "tracking_error")
    other = tracking.model_copy(update={"name": "paper_like_mine"})
    assert all("paper" not in report.caption(other, f) for f in report.FIGURES)


def test_html_is_self_contained_with_the_verdict_first(runs) -> None:
    result, d = runs["step_roll"]
    page = (d / "report.html").read_text()
    # Scripts only inline (uPlot and the data, outputs/interactive.py); the only URL is uPlot's home
    # in its licence comments, never a resource the page fetches.
    assert not re.search(r"<script[^>]*\ssrc=", page, flags=re.I) and "http://" not in page
    assert set(re.findall(r"https://[^\s\"')]+", page)) == {"https://github.com/leeoniya/uPlot"}
    assert re.findall(r"""(?:src|href)\s*=\s*["']([^"']{0,19})""", page) == ["data:image/png;base"] * 7
    body = page.split("<body>")[1]
    assert body.index('id="verdict"') < body.index("<table")
    assert 'class="verdict fail"' in body and "FAIL: 3 of 4 criteria met" in body
    assert body.count("<tr>") >= 5 and "<td class=\"fail\">FAIL</td>" in body


def test_junitxml_has_one_case_per_scenario_with_its_criteria(pytester: pytest.Pytester) -> None:
    pytester.makefile(".toml", good=textwrap.dedent("""
        kind = "trirotor.scenario"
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
        [[criteria]]
        metric = "max_error"
        axis = "phi"
        max = 1e-9
        """), empty=textwrap.dedent("""
        kind = "trirotor.scenario"
        duration = 0.3
        Ts = 0.003
        [controller]
        type = "none"
        """))
    result = pytester.runpytest("-p", "trirotor", "--junitxml=report.xml")
    result.assert_outcomes(passed=1, failed=1)
    cases = {c.get("name"): c for c in ET.parse(pytester.path / "report.xml").getroot().iter("testcase")}
    assert set(cases) == {"good", "empty"}
    props = {p.get("name"): p.get("value") for p in cases["good"].iter("property")}
    assert props["status"] == "ok" and props["verdict"] == "fail"
    assert props["summary"].startswith("FAIL: 1 of 2 criteria met")
    assert float(props["peak_torque[phi]"]) > 0 and props["peak_torque[phi].bound"] == "<= 100 N m"
    assert props["peak_torque[phi].pass"] == "true" and props["max_error[phi].pass"] == "false"
    assert float(props["max_error[phi].margin"]) < 0 and len(props["fmu_sha256"]) == 64
    assert cases["good"].find("failure") is not None
    empty = {p.get("name"): p.get("value") for p in cases["empty"].iter("property")}
    assert empty["verdict"] == "pass" and not any("[" in k for k in empty)


def test_timeseries_sidecar_describes_optional_columns() -> None:
    class Fake:
        columns = ("time", "alpha", "phi_meas", "gain_phi")

    cols = {c["name"]: c for c in report.timeseries_columns(Fake())["columns"]}
    assert cols["alpha"]["unit"] == "rad" and "tail tilt" in cols["alpha"]["description"]
    assert cols["phi_meas"]["unit"] == "rad" and "sensors" in cols["phi_meas"]["description"]
    assert cols["gain_phi"]["unit"] == "(the controller's)"


# --- figures keep their promises ----------------------------------------------------------------

def test_no_title_is_clipped_on_any_figure(runs) -> None:
    """Every title (the figure's and each panel's) lies inside the figure, on the paper's long
    captions too."""
    import matplotlib.pyplot as plt

    from trirotor.spec.scenario import load_scenario

    tracking, _ = runs["step_roll"]
    long_named = tracking.scenario.model_copy(update={"name": "paper_tracking"})  # the cited captions
    from dataclasses import replace

    for result in (tracking, replace(tracking, scenario=long_named), runs["torque_mode"][0]):
        for name in report.figure_names(result):
            fig = report.draw_figure(result, name)
            renderer = fig.canvas.get_renderer()
            for t in [*fig.texts, *(ax.title for ax in fig.axes)]:
                if not t.get_text():
                    continue
                box = t.get_window_extent(renderer)
                assert box.x0 >= -0.5 and box.x1 <= fig.bbox.x1 + 0.5, (name, t.get_text())
                assert box.y1 <= fig.bbox.y1 + 0.5, (name, t.get_text())
            plt.close(fig)
    del load_scenario


def _promises(caption: str) -> list[str]:
    return [m for m in ("max_error", "final_error", "settling_time", "peak_torque", "f_min", "f_max",
                        "bound (17)") if m in caption]


def test_every_bound_a_caption_promises_is_drawn_and_none_is_promised_that_is_not(runs) -> None:
    import matplotlib.pyplot as plt

    for key in ("step_roll", "torque_mode"):
        result, _ = runs[key]
        for name in report.figure_names(result):
            cap = report.caption(result.scenario, name)
            fig = report.draw_figure(result, name)
            labels = " | ".join(_labels(fig))
            for promised in _promises(cap.split(":", 1)[-1] if name == "sliding_surface" else cap):
                assert promised in labels, (key, name, promised, cap)
            plt.close(fig)
    torque_only, _ = runs["torque_mode"]  # no criteria: no bound promised
    assert all(not _promises(report.caption(torque_only.scenario, n)) or n == "sliding_surface"
               for n in report.figure_names(torque_only))
    assert "peak_torque" not in report.caption(torque_only.scenario, "torques")
    assert "thrust limits" not in " ".join(report.caption(runs["step_roll"][0].scenario, n) for n in report.FIGURES)


def test_negative_thrusts_are_marked_against_the_limits(runs, tmp_path: Path) -> None:
    import matplotlib.pyplot as plt
    import numpy as np

    result, _ = runs["step_roll"]  # f_min = -30 N: negative thrusts allowed, and shaded
    f = np.column_stack([result.column(n) for n in ("f1", "f2", "f3")])
    labels = _labels(report.draw_figure(result, "thrusts"))
    assert "f_min = -30 N" in labels and "f_max = 30 N" in labels
    if np.any(f < 0):
        share = 100 * np.mean(np.any(f < 0, axis=1))
        assert f"negative thrust: {share:.3g} % of the samples" in labels and "0 N" in labels
    plt.close("all")
    sc = _load(STEP.replace("f_min = -30.0\nf_max = 30.0\n", "").replace('name = "step_roll"', 'name = "free"'),
               tmp_path, "free")
    with Simulator() as sim:
        free = evaluate(sim, sc)
    labels = _labels(report.draw_figure(free, "thrusts"))
    assert "0 N (no f_min set)" in labels and any(lbl.startswith("negative thrust: ") for lbl in labels)
    assert "no thrust limits set" in report.caption(free.scenario, "thrusts")
    plt.close("all")


def test_small_errors_are_readable_on_a_log_panel(runs) -> None:
    import matplotlib.pyplot as plt

    result, _ = runs["step_roll"]
    fig = report.draw_figure(result, "tracking_error")
    logs = [ax for ax in fig.axes if ax.get_yscale() == "log"]
    assert len(logs) == 3 and logs[0].get_ylabel() == "|e_phi| [rad] (log)"
    labels = [ln.get_label() for ln in logs[0].get_lines()]
    assert "|e_phi|" in labels and "max_error <= 0.004: pass" in labels
    import numpy as np

    lo, hi = logs[0].get_ylim()
    t = result.column("time")
    e = np.abs(result.column("phi") - result.column("phi_ref"))[t >= result.scenario.metrics.start_time - 1e-12]
    assert lo <= float(np.median(e)) and hi >= 0.004  # the error at its own scale, under its bound
    plt.close(fig)


def test_report_html_embeds_uplot_and_every_sample(runs) -> None:
    import html as _html

    result, d = runs["step_roll"]
    text = (d / "report.html").read_text()
    assert text.count("<script") == 3 and 'src="http' not in text and "<link" not in text
    assert "Copyright (c) 2022 Leon Sorokin" in text and "var uPlot=" in text
    data = json.loads(_html.unescape(re.search(r'<script type="application/json" id="trirotor-data">(.*?)</script>',
                                               text, flags=re.S).group(1)).replace("<\\/", "</"))
    n = result.data.shape[0]
    assert len(data["time"]) == n and all(len(v) == n for v in data["columns"].values())
    assert [p["id"] for p in data["plots"]] == ["angles", "tracking_error", "torques", "thrusts", "sliding_surface"]
    err = data["columns"]["e_phi"]
    assert err[-1] == pytest.approx(float(result.column("phi")[-1] - result.column("phi_ref")[-1]), rel=1e-6, abs=1e-12)
    bounds = {ln["label"] for p in data["plots"] for ln in p["lines"]}
    assert "max_error <= 0.004 (phi)" in bounds and "peak_torque <= 0.01 (theta)" in bounds

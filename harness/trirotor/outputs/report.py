"""Writing a run's results: ``timeseries.csv`` (+ ``timeseries.json``), ``metrics.json``, figures
(PNG), ``report.md`` and a self-contained ``report.html`` (docs/reports.md describes them all).

The report answers "did it pass, by how much, under what conditions": a summary line (verdict,
criteria met, the worst margin), the criteria with their margins, the parameters the verdict
depends on, and figures that show each criterion's bound where it applies.
"""

from __future__ import annotations

import base64
import contextlib
import html
import json
import math
import platform
import textwrap
from dataclasses import asdict, dataclass
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

import numpy as np

import trirotor_control
from trirotor.errors import WriteError
from trirotor.outputs.lock import ResultsFolder  # the folder and its lock live in outputs/lock.py
from trirotor.analysis.evaluate import RunResult
from trirotor.outputs.interactive import plots_html
from trirotor.sim.master import COLUMN_INFO, OPTIONAL_COLUMN_INFO
from trirotor.analysis.metrics import (
    METRIC_UNITS, Verdict, bound_17_applicability, lumped_disturbance, settling_start, worst_verdict,
)
from trirotor.spec.scenario import AXES, DEFAULT_ALPHA, TABLE_I, Scenario

#: Figure name -> caption. Every figure of a run, in the order of the report. A caption names the
#: bounds it draws only where the scenario has them (:func:`caption`).
FIGURES = {
    "disturbance": "Disturbance inputs: the lumped disturbance h and the external torque tau_d",
    "angles": "Euler angles against their references",
    "tracking_error": ("Tracking error e = angle - reference with the settling band and the metrics start "
                       "time; middle: zoomed on the judged part; right: |e| on a log scale"),
    "torques": "Body torques applied to the plant",
    "thrusts": "Rotor thrusts f1, f2, f3 and the tail tilt alpha",
    "sliding_surface": "Sliding variables S_i of eq. (9) with the reaching time",
    "h_hat": "TDE estimate h_hat against the lumped disturbance h_total it estimates",
}

#: The paper's figures that a figure of section IV's scenarios reproduces. Only these scenarios'
#: captions cite the paper: a user's scenario never claims a paper figure (docs/reports.md).
PAPER_FIGURES = {
    "paper_stabilization": {"disturbance": "Fig. 4", "angles": "Fig. 5", "torques": "Fig. 6"},
    "paper_tracking": {"disturbance": "Fig. 4", "angles": "Fig. 7", "tracking_error": "Fig. 8",
                       "torques": "Fig. 9"},
}


def _criteria_metrics(scenario: Scenario) -> set[str]:
    return {c.metric for c in getattr(scenario, "criteria", [])}


def _promised(scenario: Scenario, figure: str) -> str:
    """What a figure of this scenario draws beyond its base caption (each item is drawn)."""
    have = _criteria_metrics(scenario)
    if figure == "angles" and "max_error" in have:
        return " (max_error bounds around the reference, dashed red)"
    if figure == "tracking_error":
        bounds = [m for m in ("max_error", "final_error", "settling_time") if m in have]
        return f" ({', '.join(bounds)} bounds dashed red)" if bounds else ""
    if figure == "torques" and "peak_torque" in have:
        return " (peak_torque bounds, dashed red)"
    if figure == "thrusts":
        act = scenario.actuation
        limits = [n for n in ("f_min", "f_max") if getattr(act, n, None) is not None]
        return (f" (limits {' and '.join(limits)} dashed red; shaded: samples at a limit, samples with a "
                "negative thrust)" if limits else " (no thrust limits set; shaded: samples with a negative thrust)")
    if figure == "sliding_surface":
        return " and bound (17)" if bound_17_applicability(scenario) is None else ""
    return ""


def caption(scenario: Scenario, figure: str) -> str:
    """The caption of ``figure`` for ``scenario``: the bounds it draws named only where the scenario
    has them, citing the paper only on section IV's scenarios."""
    text = FIGURES.get(figure, figure) + _promised(scenario, figure)
    cited = PAPER_FIGURES.get(scenario.name, {}).get(figure)
    return f"{text} (cf. the paper's {cited})" if cited else text


def versions() -> dict[str, str]:
    """Versions of the interpreter and the packages a result depends on."""
    out = {"python": platform.python_version()}
    for dist in ("trirotor", "trirotor-control", "fmpy", "numpy", "scipy", "pydantic", "matplotlib"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def criterion_summary(v: Verdict) -> dict[str, Any]:
    """One criterion as metrics.json holds it: the verdict plus its unit and margins."""
    return {**asdict(v), "unit": METRIC_UNITS.get(v.metric, ""), "margin": v.margin,
            "relative_margin": v.relative_margin, "robustness": v.margin}


def requirement_summaries(result: RunResult) -> dict[str, dict[str, Any]]:
    """The STL requirements as metrics.json holds them: NAME -> robustness (None = undefined), passed,
    the STL text and why the robustness is undefined or the verdict a fail ("" otherwise)."""
    return {r.name: {"robustness": r.robustness, "passed": r.passed, "stl": r.stl, "message": r.message}
            for r in getattr(result, "requirements", [])}


def result_summary(result: RunResult, fmu_path: Path | str | None = None) -> dict[str, Any]:
    """The JSON-serialisable summary of a run (what ``metrics.json`` holds)."""
    sc = result.scenario
    return {
        "scenario": sc.name,
        "status": result.status,
        "message": result.message,
        "passed": result.passed,
        "summary": summary_line(result),
        "t_end": result.t_end,
        "engine": result.engine,
        "wall_time_s": result.wall_time,
        "real_time_factor": (result.t_end / result.wall_time) if result.wall_time > 0 else None,
        "metrics": result.metrics,
        "metric_units": METRIC_UNITS,
        "settling_from": {a: settling_start(result, a) for a in AXES} if result.data.shape[0] else None,
        "reaching_bound_note": bound_17_applicability(sc) or "bound (17) applies",
        "criteria": [criterion_summary(v) for v in result.verdicts],
        "undefined": getattr(result, "undefined", {}),  # axis -> metric -> why it is undefined
        "provenance": result.provenance,  # the hashes of what made the result (definition_hash)
        "requirements": requirement_summaries(result),
        "scenario_spec": sc.model_dump(mode="json"),
        "fmu": None if fmu_path is None else str(fmu_path),
        "fmu_sha256": result.fmu_sha256,
        "versions": versions(),
    }


def write_timeseries(result: RunResult, path: Path) -> None:
    """One row per sample t_k; u_k (torques, thrusts) is what is applied on [t_k, t_k+Ts).

    Numbers are written in Python's shortest round-trip form (``repr``), so that they read back as
    the very same doubles and a run can be replayed sample by sample from the file; an empty cell
    means no data (a quantity the controller does not have). ``timeseries.json`` beside it gives
    every column's unit and description."""
    lines = [",".join(result.columns)]
    for row in result.data.tolist():
        lines.append(",".join("" if v != v else repr(v) for v in row))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    path.with_suffix(".json").write_text(json.dumps(timeseries_columns(result), indent=2) + "\n", encoding="utf-8")


def timeseries_columns(result: RunResult) -> dict[str, Any]:
    """The sidecar of timeseries.csv: format, and unit and description per column."""
    cols = []
    for name in result.columns:
        unit, what = COLUMN_INFO.get(name) or OPTIONAL_COLUMN_INFO.get(
            name, ("(the controller's)", "telemetry declared by the controller"))
        cols.append({"name": name, "unit": unit, "description": what})
    return {"file": "timeseries.csv", "rows": "one per sample t_k = k Ts",
            "numbers": "shortest round-trip decimal form: they read back as the same doubles",
            "empty cell": "no data", "columns": cols}



# --- figures ------------------------------------------------------------------------------------

_BOUND = dict(color="tab:red", linestyle="--", linewidth=0.9)
_MARK = dict(color="0.35", linestyle=":", linewidth=0.9)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _fmt(value: float | None, unit: str = "") -> str:
    if value is None:
        return "undefined"
    return f"{value:.4g}" + (f" {unit}" if unit else "")


def _verdicts_on(result: RunResult, axis: str, metrics: tuple[str, ...]) -> list[Verdict]:
    return [v for v in result.verdicts if v.axis == axis and v.metric in metrics]


def _criteria_note(ax, verdicts: list[Verdict]) -> None:
    """The criteria that are not a line on the plot, as text in its corner."""
    if not verdicts:
        return
    lines = [f"{v.metric} = {_fmt(v.value, METRIC_UNITS.get(v.metric, ''))} ({v.bound_text()}): "
             f"{v.outcome()}" for v in verdicts]
    ax.text(0.01, 0.03, "\n".join(lines), transform=ax.transAxes, fontsize=6.5, va="bottom",
            bbox=dict(facecolor="white", edgecolor="0.7", alpha=0.85, boxstyle="round,pad=0.2"))


def _level_bounds(ax, v: Verdict, t0: float, t1: float, label: str, symmetric: bool = True) -> None:
    """A bound on |y| as lines at +-bound on [t0, t1]."""
    for b in (v.max, v.min):
        if b is None:
            continue
        tag = f"{label} {'<=' if b is v.max else '>='} {b:g}: {'pass' if v.passed else 'FAIL'}"
        ax.hlines([b, -b] if symmetric else [b], t0, t1, label=tag, **_BOUND)


@dataclass
class _Run:
    """What every figure needs of a run, computed once."""

    result: RunResult
    t: np.ndarray
    start: float
    band: float
    settle_from: dict[str, float]

    @classmethod
    def of(cls, result: RunResult) -> "_Run":
        sc = result.scenario
        return cls(result, result.column("time"), sc.metrics.start_time, sc.metrics.settling_band,
                   {a: settling_start(result, a) for a in AXES})

    def col(self, name: str) -> np.ndarray:
        return self.result.column(name)

    def metric(self, axis: str, name: str) -> float | None:
        return self.result.metrics.get(axis, {}).get(name)

    def mark_start(self, ax) -> None:
        if self.start > 0:
            ax.axvline(self.start, label=f"metrics start {self.start:g} s", **_MARK)


def _title(sc: Scenario, text: str, fig=None, fontsize: float = 9.5) -> str:
    """``<scenario>: <text>``, wrapped to the characters a line of the figure holds."""
    width = 110 if fig is None else int(fig.get_figwidth() * 72 / (0.55 * fontsize))
    return textwrap.fill(f"{sc.name}: {text}", width=width)


def fit_titles(fig) -> None:
    """Re-wrap the figure's title (and the panels' titles) until each lies inside the figure: a
    title is never clipped, whatever the font's real widths."""
    renderer = fig.canvas.get_renderer()
    texts = [t for t in [*fig.texts, *(ax.title for ax in fig.axes)] if t.get_text()]
    fig_box = fig.bbox
    for t in texts:
        words = " ".join(t.get_text().split())
        width = max(20, len(max(t.get_text().splitlines(), key=len)))
        for _ in range(12):
            box = t.get_window_extent(renderer)
            if box.x0 >= fig_box.x0 - 0.5 and box.x1 <= fig_box.x1 + 0.5:
                break
            width = int(width * 0.9)
            t.set_text(textwrap.fill(words, width=width))
    fig.tight_layout()


def _three_axes(plt, run: _Run, title: str, ncols: int = 1, width: float = 7.5):
    fig, axes = plt.subplots(3, ncols, figsize=(width, 7.0), sharex="col", squeeze=False)
    for row in axes:
        for ax in row:
            ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time t [s]")
    fig.suptitle(_title(run.result.scenario, title, fig), fontsize=9.5)
    return fig, axes


def _legend(ax) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right", fontsize=6.5, framealpha=0.85)


def _fig_disturbance(plt, run: _Run):
    fig, axes = _three_axes(plt, run, caption(run.result.scenario, "disturbance"))
    for ax, a in zip(axes[:, 0], AXES):
        ax.plot(run.t, run.col(f"h_{a}"), "-", color="tab:blue", linewidth=1.0, label=f"h_{a}")
        ax.set_ylabel(f"h_{a} [rad/s^2]", color="tab:blue")
        tau_d = run.col(f"tau_d_{a}")
        right = ax.twinx()
        right.plot(run.t, tau_d, "--", color="tab:orange", linewidth=1.0, label=f"tau_d_{a}")
        right.set_ylabel(f"tau_d_{a} [N m]", color="tab:orange")
        if not np.any(tau_d):
            right.set_ylim(-1.0, 1.0)
        ax.legend(handles=ax.get_lines() + right.get_lines(), loc="upper right", fontsize=6.5)
    return fig


def _fig_angles(plt, run: _Run):
    fig, axes = _three_axes(plt, run, caption(run.result.scenario, "angles"))
    for ax, a in zip(axes[:, 0], AXES):
        ref = run.col(f"{a}_ref")
        ax.plot(run.t, run.col(a), "-", linewidth=1.0, label=a)
        ax.plot(run.t, ref, "--", linewidth=1.0, label=f"{a}_ref")
        sel = run.t >= run.start - 1e-12
        for v in _verdicts_on(run.result, a, ("max_error",)):
            if v.max is not None:
                ax.plot(run.t[sel], ref[sel] + v.max, label=f"{a}_ref +- max_error bound {v.max:g}", **_BOUND)
                ax.plot(run.t[sel], ref[sel] - v.max, **_BOUND)
        ax.fill_between(run.t, ref - run.band, ref + run.band, where=run.t >= run.settle_from[a],
                        color="tab:green", alpha=0.15, linewidth=0, label=f"settling band +-{run.band:g} rad")
        run.mark_start(ax)
        ax.set_ylabel(f"{a} [rad]")
        _legend(ax)
    return fig


def _error_panel(ax, run: _Run, a: str, e: np.ndarray) -> None:
    t, t_end = run.t, float(run.t[-1])
    ax.plot(t, e, "-", linewidth=1.0, label=f"e_{a}")
    t0 = run.settle_from[a]
    ax.axhspan(-run.band, run.band, xmin=0, xmax=1, color="tab:green", alpha=0.12,
               label=f"settling band +-{run.band:g} rad")
    if t0 > 0:
        ax.axvline(t0, label=f"settling measured from {t0:g} s", **_MARK)
    ts = run.metric(a, "settling_time")
    if ts is not None:
        ax.axvline(t0 + ts, color="tab:green", linestyle=":", linewidth=1.0, label=f"settled at {t0 + ts:.4g} s")
    run.mark_start(ax)
    for v in _verdicts_on(run.result, a, ("max_error",)):
        _level_bounds(ax, v, run.start, t_end, "max_error")
    for v in _verdicts_on(run.result, a, ("final_error",)):
        _level_bounds(ax, v, t_end - 0.05 * (t_end - float(t[0])), t_end, "final_error")
    for v in _verdicts_on(run.result, a, ("settling_time",)):
        for b in (v.max, v.min):
            if b is not None:
                ax.axvline(t0 + b, label=f"settling_time bound {b:g} s: {'pass' if v.passed else 'FAIL'}",
                           **_BOUND)


def _log_error_panel(ax, run: _Run, a: str, e: np.ndarray) -> None:
    """|e| on a log scale from the metrics start: errors of 1e-6 rad stay readable next to the
    bounds (a linear axis scaled to the settling band shows them as a flat line)."""
    sel = run.t >= run.start - 1e-12
    mag = np.abs(e[sel])
    floor = max(float(np.max(mag)) * 1e-6, 1e-15) if mag.size and np.max(mag) > 0 else 1e-15
    ax.semilogy(run.t[sel], np.maximum(mag, floor), "-", linewidth=0.8, label=f"|e_{a}|")
    ax.axhline(run.band, color="tab:green", linestyle="-", linewidth=0.8, alpha=0.6,
               label=f"settling band {run.band:g} rad")
    for v in _verdicts_on(run.result, a, ("max_error", "final_error")):
        if v.max is not None:
            ax.axhline(v.max, label=f"{v.metric} <= {v.max:g}: {'pass' if v.passed else 'FAIL'}", **_BOUND)
    for v in _verdicts_on(run.result, a, ("rms_error",)):
        if v.value is not None and v.value > 0:
            ax.axhline(v.value, color="tab:purple", linestyle=":", linewidth=0.9,
                       label=f"rms_error = {v.value:.3g} rad")
    ax.set_ylabel(f"|e_{a}| [rad] (log)")
    if np.any(sel):
        ax.set_xlim(run.start, float(run.t[-1]))
    _legend(ax)


def _fig_tracking_error(plt, run: _Run):
    fig, axes = _three_axes(plt, run, caption(run.result.scenario, "tracking_error"), ncols=3, width=15.0)
    for i, a in enumerate(AXES):
        e = run.col(a) - run.col(f"{a}_ref")
        full, zoom, log = axes[i]
        _log_error_panel(log, run, a, e)
        _error_panel(full, run, a, e)
        _error_panel(zoom, run, a, e)
        full.set_ylabel(f"e_{a} [rad]")
        zoom.set_ylabel(f"e_{a} [rad] (zoom)")
        # The zoom shows the judged part: from the metrics start, at the scale of the bounds.
        sel = run.t >= run.start - 1e-12
        levels = [run.band] + [b for v in _verdicts_on(run.result, a, ("max_error", "final_error"))
                               for b in (v.max, v.min) if b is not None]
        top = max([float(np.max(np.abs(e[sel]))) if np.any(sel) else 0.0] + levels)
        if math.isfinite(top) and top > 0:
            zoom.set_ylim(-1.3 * top, 1.3 * top)
        zoom.set_xlim(run.start, float(run.t[-1]))
        _criteria_note(full, _verdicts_on(run.result, a, ("rms_error", "iae", "itae")))
        _legend(zoom)
    return fig


def _fig_torques(plt, run: _Run):
    fig, axes = _three_axes(plt, run, caption(run.result.scenario, "torques"))
    for ax, a in zip(axes[:, 0], AXES):
        ax.plot(run.t, run.col(f"tau_{a}"), "-", linewidth=0.8, label=f"tau_{a}")
        for v in _verdicts_on(run.result, a, ("peak_torque",)):
            _level_bounds(ax, v, float(run.t[0]), float(run.t[-1]), "peak_torque")
        _criteria_note(ax, _verdicts_on(run.result, a, ("control_tv",)))
        ax.set_ylabel(f"tau_{a} [N m]")
        _legend(ax)
    return fig


def _fig_thrusts(plt, run: _Run):
    sc = run.result.scenario
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7.5, 5.5), sharex=True,
                                      gridspec_kw={"height_ratios": [2, 1]})
    for name in ("f1", "f2", "f3"):
        top.plot(run.t, run.col(name), "-", linewidth=0.8, label=name)
    _thrust_limits(top, run)
    top.set_ylabel("thrust [N]")
    if "alpha" in run.result.columns:
        bottom.plot(run.t, run.col("alpha"), "-", linewidth=1.0, label="alpha (commanded tail tilt)")
        for what in ("alpha_min", "alpha_max"):
            b = getattr(sc.actuation, what, None)
            if b is not None:
                bottom.axhline(b, label=f"{what} = {b:g} rad", **_BOUND)
    else:
        bottom.plot(run.t, np.full_like(run.t, sc.plant.alpha), "-", linewidth=1.0, label="alpha (plant)")
    nom = getattr(sc.controller, "nominal", None)
    if nom is not None and "alpha" not in run.result.columns and nom.alpha != sc.plant.alpha:
        bottom.axhline(nom.alpha, color="tab:orange", linestyle="--", label="alpha (controller's model)")
    bottom.set_ylabel("tail tilt alpha [rad]")
    bottom.set_xlabel("time t [s]")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
        _legend(ax)
    fig.suptitle(_title(sc, caption(sc, "thrusts"), fig), fontsize=9.5)
    return fig


def _thrust_limits(ax, run: _Run) -> None:
    """The limits as dashed lines, the samples where a rotor sits at a limit shaded; without a
    lower limit, the zero line and the samples with a negative thrust (a fixed-tilt allocation
    gives the attitude part only, which a real rotor cannot produce below zero)."""
    act = run.result.scenario.actuation
    f = np.column_stack([run.col(n) for n in ("f1", "f2", "f3")])
    lo, hi = act.f_min, act.f_max
    negative = np.any(f < 0.0, axis=1)
    marks = [("negative thrust", negative, "tab:orange")]
    if np.any(negative):
        ax.axhline(0.0, color="0.2", linewidth=0.8, label="0 N" + ("" if lo is not None else " (no f_min set)"))
    if lo is not None:
        ax.axhline(lo, label=f"f_min = {lo:g} N", **_BOUND)
        marks.append(("at f_min", np.any(f <= lo + 1e-12 * max(1.0, abs(lo)), axis=1), "tab:red"))
    if hi is not None:
        ax.axhline(hi, label=f"f_max = {hi:g} N", **_BOUND)
        marks.append(("at f_max", np.any(f >= hi - 1e-12 * max(1.0, abs(hi)), axis=1), "tab:purple"))
    for what, where, color in marks:
        if np.any(where):
            share = 100.0 * float(np.mean(where))
            ax.fill_between(run.t, 0, 1, where=where, transform=ax.get_xaxis_transform(), color=color,
                            alpha=0.10 if what == "negative thrust" else 0.2, linewidth=0, step="post",
                            label=f"{what}: {share:.3g} % of the samples")


def _fig_sliding_surface(plt, run: _Run):
    sc = run.result.scenario
    fig, axes = _three_axes(plt, run, caption(sc, "sliding_surface"))
    why_not = bound_17_applicability(sc)
    for ax, a in zip(axes[:, 0], AXES):
        ax.plot(run.t, run.col(f"S_{a}"), "-", linewidth=0.8, label=f"S_{a}")
        tr, tb = run.metric(a, "reaching_time"), run.metric(a, "reaching_bound")
        if tr is not None:
            ax.axvline(tr, color="tab:green", linestyle=":", linewidth=1.2, label=f"reaching time {tr:.4g} s")
        if tb is not None:
            ax.axvline(tb, color="tab:purple", linestyle="--", linewidth=1.0, label=f"bound (17) {tb:.4g} s")
        for v in _verdicts_on(run.result, a, ("reaching_time",)):
            for b in (v.max, v.min):
                if b is not None:
                    ax.axvline(b, label=f"reaching_time bound {b:g} s: {'pass' if v.passed else 'FAIL'}", **_BOUND)
        notes = _verdicts_on(run.result, a, ("reaching_margin",))
        _criteria_note(ax, notes)
        if why_not is not None and a == AXES[0]:
            ax.set_title(f"bound (17) not shown: {why_not}", fontsize=7)
        ax.set_ylabel(f"S_{a} [rad/s]")
        _legend(ax)
    return fig


def _fig_h_hat(plt, run: _Run):
    fig, axes = _three_axes(plt, run, caption(run.result.scenario, "h_hat"))
    h_total = lumped_disturbance(run.result)
    for i, (ax, a) in enumerate(zip(axes[:, 0], AXES)):
        h = run.col(f"h_{a}")
        ax.plot(run.t, h_total[:, i], "-", linewidth=1.0, label=f"h_total_{a}")
        ax.plot(run.t, run.col(f"h_hat_{a}"), "--", linewidth=0.8, label=f"h_hat_{a}")
        if not np.array_equal(h, h_total[:, i]):
            ax.plot(run.t, h, ":", color="0.4", linewidth=0.8, label=f"h_{a} (injected part)")
        run.mark_start(ax)
        _criteria_note(ax, _verdicts_on(run.result, a, ("h_error_rms",)))
        ax.set_ylabel(f"{a}: [rad/s^2]")
        _legend(ax)
    return fig


#: Figure name -> drawing function; ``thrusts`` only in thrust actuation.
_DRAW: dict[str, Callable[[Any, _Run], Any]] = {
    "disturbance": _fig_disturbance, "angles": _fig_angles, "tracking_error": _fig_tracking_error,
    "torques": _fig_torques, "thrusts": _fig_thrusts, "sliding_surface": _fig_sliding_surface,
    "h_hat": _fig_h_hat,
}


def figure_names(result: RunResult) -> list[str]:
    """The figures a run gets: all of :data:`FIGURES`, less the thrusts in torque actuation."""
    return [n for n in FIGURES if n != "thrusts" or result.scenario.actuation.mode == "thrust"]


def draw_figure(result: RunResult, name: str, run: "_Run | None" = None):
    """Figure ``name`` of a run, laid out with its titles fitted (the caller closes it)."""
    plt = _pyplot()
    with np.errstate(all="ignore"):
        fig = _DRAW[name](plt, run or _Run.of(result))
        fig.tight_layout()
        fit_titles(fig)
    return fig


def write_figures(result: RunResult, outdir: Path) -> list[Path]:
    """PNG figures in the spirit of the paper's Figs. 4-9 with each criterion's bound drawn where it
    applies, plus the thrusts, S and h_hat against h_total. Returns the files written."""
    plt = _pyplot()
    run = _Run.of(result)
    paths = []
    with np.errstate(all="ignore"):
        for name in figure_names(result):
            fig = draw_figure(result, name, run)
            p = outdir / f"{name}.png"
            try:
                fig.savefig(p, dpi=110)
            finally:
                plt.close(fig)
            paths.append(p)
    return paths


# --- report.md and report.html --------------------------------------------------------------------

#: Units of the scenario fields the parameter table shows.
_FIELD_UNITS = {
    "lam": "1/s", "K": "rad/s^2", "L": "s", "phi_b": "rad/s", "Ix": "kg m^2", "Iy": "kg m^2", "Iz": "kg m^2",
    "l1": "m", "l2": "m", "l3": "m", "alpha": "rad", "pitch_limit": "rad", "f_min": "N", "f_max": "N",
    "alpha_min": "rad", "alpha_max": "rad", "mass": "kg", "thrust": "N",
}


def _margin_text(v: Verdict) -> str:
    unit = METRIC_UNITS.get(v.metric, "")
    if v.margin is None:
        return "undefined"
    rel = "" if v.relative_margin is None else f" ({100 * v.relative_margin:+.3g} % of the bound)"
    return f"{v.margin:+.4g} {unit}{rel}"


def summary_line(result: RunResult) -> str:
    """One line: PASS/FAIL, how many criteria were met, the worst margin (and why a run ended)."""
    skipped = sum(v.skipped for v in result.verdicts)
    n, met = len(result.verdicts) - skipped, sum(v.passed and not v.skipped for v in result.verdicts)
    head = "PASS" if result.passed else "FAIL"
    parts = [f"{head}: {met} of {n} criteria met" if n else f"{head}: no criteria"]
    if skipped:
        parts[0] += f", {skipped} skipped (undefined, undefined = \"skip\")"
    reqs = getattr(result, "requirements", [])
    if reqs:
        parts[0] += f", {sum(r.passed for r in reqs)} of {len(reqs)} requirements met"
    expected = getattr(result.scenario, "expect_status", "ok")  # a negative control expects an ending
    if result.status != expected and expected == "ok":
        parts.append(f"the run ended early ({result.status}: {result.message})")
    elif result.status != expected:
        parts.append(f"the run was expected to end {expected}, it ended {result.status}"
                     + (f" ({result.message})" if result.message else ""))
    elif result.status != "ok":
        parts.append(f"the run ended {result.status} as expected ({result.message})")
    worst = worst_verdict(result.verdicts)
    if worst is not None:
        parts.append(f"worst margin: {worst.metric} on {worst.axis}, {_margin_text(worst)}")
    return "; ".join(parts)


def _criteria_rows(result: RunResult) -> list[list[str]]:
    rows = []
    for v in result.verdicts:
        unit = METRIC_UNITS.get(v.metric, "")
        rows.append([v.metric, v.axis, v.description or "-",
                     v.value_text() if v.value is None else _fmt(v.value, unit), f"{v.bound_text()} {unit}",
                     "undefined" if v.margin is None else f"{v.margin:+.4g} {unit}",
                     "-" if v.relative_margin is None else f"{100 * v.relative_margin:+.3g} %",
                     v.outcome()])
    for r in getattr(result, "requirements", []):  # STL: the robustness is the margin to 0
        rob = "undefined" if r.robustness is None else f"{r.robustness:+.4g}"
        what = f"{r.description} ({r.stl})" if r.description else r.stl
        rows.append([f"requirement {r.name}", "-", what + (f"; {r.message}" if r.message else ""),
                     f"robustness {rob}", "robustness >= 0", rob, "-", "pass" if r.passed else "FAIL"])
    return rows


def _values(model: Any, skip: tuple[str, ...] = ()) -> str:
    """A model's fields as ``name = value [unit]``, comma separated."""
    out = []
    for name, value in model.model_dump(mode="json", by_alias=True).items():
        if name in skip or value is None:
            continue
        if isinstance(value, list):
            value = "(" + ", ".join(f"{x:g}" if isinstance(x, float) else str(x) for x in value) + ")"
        elif isinstance(value, float):
            value = f"{value:.10g}"
        unit = _FIELD_UNITS.get(name)
        out.append(f"{name} = {value}" + (f" {unit}" if unit else ""))
    return ", ".join(out) or "-"


def _plant_text(sc: Scenario) -> str:
    """The plant's parameters, the ones that differ from Table I (and alpha = pi/6) marked."""
    defaults = {**TABLE_I, "alpha": DEFAULT_ALPHA}
    out = []
    for name, value in sc.plant.model_dump(mode="json").items():
        if value is None:
            continue
        shown = f"{value:.10g}" if isinstance(value, float) else str(value)
        text = f"{name} = {shown} {_FIELD_UNITS.get(name, '')}".rstrip()
        if name in defaults and value != defaults[name]:
            text += f" (override; default {defaults[name]:.10g})"
        out.append(text)
    return ", ".join(out)


def _unused_actuation_fields(sc: Scenario) -> tuple[str, ...]:
    """Actuation fields that do not act in this scenario (the hover mass outside the tail servo)."""
    return () if getattr(sc.actuation, "allocation", None) == "tail_servo" else ("mass", "thrust")


def _parameter_rows(result: RunResult, fmu_path: Path | str | None) -> list[list[str]]:
    """What the verdict depends on, as (parameter, value) rows."""
    sc = result.scenario
    ctrl = sc.controller
    rows = [["controller", _values(ctrl, skip=("nominal",))]]
    nom = getattr(ctrl, "nominal", None)
    if nom is not None:
        rows.append(["nominal model (the controller's)", _values(nom)])
    rows += [["plant", _plant_text(sc)],
             ["actuation", _values(sc.actuation, skip=_unused_actuation_fields(sc))],
             ["solver", _values(sc.solver, skip=() if sc.solver.method == "scipy" else ("rtol", "atol"))
              + f"; ran on the {result.engine} engine"],
             ["Ts, duration", f"Ts = {sc.Ts:g} s, duration = {sc.duration:g} s ({sc.n_samples} samples)"],
             ["initial state", _values(sc.initial)]]
    sensors = getattr(sc, "sensors", None)
    if sensors is not None and not getattr(sensors, "ideal", True):
        rows.append(["sensors", _values(sensors)])
    rows += [["metrics start time", f"{sc.metrics.start_time:g} s (error metrics from here on)"],
             ["settling band", f"{sc.metrics.settling_band:g} rad"]]
    if result.data.shape[0]:
        rows.append(["settling measured from", ", ".join(f"{a}: {settling_start(result, a):g} s" for a in AXES)
                     + " (the last reference jump, else t = 0)"])
    rows += [["reaching-time bound (17)", bound_17_applicability(sc) or "applies"],
             ["plant FMU", f"{fmu_path if fmu_path is not None else '(path not given)'}, "
                           f"sha256 {result.fmu_sha256}"],
             ["project version", f"trirotor {_version('trirotor')}, trirotor_control {trirotor_control.__version__}"],
             ["run", f"status {result.status}; simulated {result.t_end:g} s in {result.wall_time:.3f} s wall time"]]
    return rows


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def _metric_rows(result: RunResult) -> list[list[str]]:
    rows = []
    for name, unit in METRIC_UNITS.items():
        vals = [result.metrics.get(a, {}).get(name) for a in AXES]
        rows.append([name, unit] + ["-" if v is None else f"{v:.4g}" for v in vals])
    return rows


CRITERIA_HEADER = ["metric", "axis", "description", "value", "bound", "margin", "relative margin", "verdict"]


def _tables(result: RunResult, fmu_path: Path | str | None) -> list[tuple[str, list[str], list[list[str]]]]:
    """The report's tables (title, header, rows), shared by report.md and report.html."""
    return [("Criteria", CRITERIA_HEADER, _criteria_rows(result)),
            ("Conditions of the verdict", ["parameter", "value"], _parameter_rows(result, fmu_path)),
            ("Metrics", ["metric", "unit", *AXES], _metric_rows(result))]


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def write_report(result: RunResult, outdir: Path, figures: list[Path],
                 fmu_path: Path | str | None = None) -> Path:
    """``report.md`` (figures linked) and ``report.html`` beside it (the same content with the
    figures embedded: one self-contained file). Returns the path of report.md."""
    sc = result.scenario
    tables = _tables(result, fmu_path)
    lines = [f"# {sc.name}", "", f"**{summary_line(result)}**", "", sc.description.strip() or "(no description)", ""]
    if not result.verdicts:
        lines += ["This scenario states no criteria: its verdict only says that the run finished.", ""]
    for title, header, rows in tables:
        lines += [f"## {title}", ""]
        if rows:
            lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            lines += ["| " + " | ".join(_md_cell(c) for c in r) + " |" for r in rows]
        else:
            lines.append("(none)")
        lines.append("")
    lines += ["Margins: the signed distance from the value to its nearer bound (> 0: inside), and that "
              "distance relative to the bound.", "", "## Figures", ""]
    for p in figures:
        lines += [f"### {caption(sc, p.stem)}", "", f"![{p.stem}]({p.name})", ""]
    path = outdir / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    (outdir / "report.html").write_text(report_html(result, tables, figures), encoding="utf-8")
    return path


_CSS = ("body{font-family:sans-serif;margin:1.5em auto;max-width:80em;padding:0 1em;color:#222}"
        "table{border-collapse:collapse;margin-bottom:1.5em}td,th{border:1px solid #bbb;padding:3px 8px;"
        "font-size:90%;text-align:left;vertical-align:top}th{background:#eee}"
        ".verdict{font-size:130%;padding:.6em 1em;border-radius:4px;color:#fff}"
        ".verdict.pass{background:#1a7f37}.verdict.fail{background:#c62828}"
        "td.pass{color:#1a7f37;font-weight:bold}td.fail{color:#c62828;font-weight:bold}"
        "figure{margin:1.5em 0}img{max-width:100%;display:block;border:1px solid #ddd}"
        "figcaption{font-size:90%;color:#555;margin-top:.3em}")


def report_html(result: RunResult, tables: list[tuple[str, list[str], list[list[str]]]],
                figures: list[Path]) -> str:
    """The report as one HTML page: inline CSS, zoomable time-series plots drawn by the embedded
    uPlot (outputs/interactive.py), the figures as base64 PNG, no external resource: one file that
    works offline (without JavaScript, as in an e-mail client, the tables and figures still show)."""
    e = html.escape
    sc = result.scenario
    cls = "pass" if result.passed else "fail"
    parts = ["<!DOCTYPE html>", "<html lang=\"en\"><head><meta charset=\"utf-8\">",
             f"<title>{e(sc.name)}: {'PASS' if result.passed else 'FAIL'}</title>",
             f"<style>{_CSS}</style></head><body>",
             f"<h1>{e(sc.name)}</h1>",
             f"<p id=\"verdict\" class=\"verdict {cls}\"><b>{e(summary_line(result))}</b></p>",
             f"<p>{e(sc.description.strip() or '(no description)')}</p>"]
    for title, header, rows in tables:
        ident = title.split()[0].lower()
        parts.append(f"<h2>{e(title)}</h2>")
        if not rows:
            parts.append("<p>(none)</p>")
            continue
        parts.append(f"<table id=\"{ident}\"><tr>" + "".join(f"<th>{e(h)}</th>" for h in header) + "</tr>")
        for r in rows:
            cells = []
            for c in r:
                mark = f" class=\"{'pass' if c == 'pass' else 'fail'}\"" if c in ("pass", "FAIL") else ""
                cells.append(f"<td{mark}>{e(c)}</td>")
            parts.append("<tr>" + "".join(cells) + "</tr>")
        parts.append("</table>")
    parts.append(plots_html(result))
    if figures:
        parts.append("<h2>Figures</h2>")
    for p in figures:
        data = base64.b64encode(p.read_bytes()).decode("ascii")
        parts.append(f"<figure><img id=\"fig-{e(p.stem)}\" alt=\"{e(caption(sc, p.stem))}\" "
                     f"src=\"data:image/png;base64,{data}\"><figcaption>{e(caption(sc, p.stem))}</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def write_outputs(result: RunResult, outdir: Path, figures: bool = True,
                  folder: "ResultsFolder | None" = None, fmu_path: Path | str | None = None) -> Path:
    """Write everything for one run into ``outdir`` atomically (see :class:`ResultsFolder`): the
    files go to ``<outdir>.partial`` and the folder is renamed into place once complete. ``folder``:
    the ResultsFolder of ``outdir`` when the caller already holds its lock. ``fmu_path``: the plant
    FMU the run used (named in the report). Raises WriteError (exit 4) when the disk refuses,
    FolderBusy (exit 4) when another process holds the lock. Returns ``outdir``."""
    with contextlib.nullcontext(folder) if folder is not None else ResultsFolder(outdir) as folder:
        stage = folder.stage()
        try:
            write_timeseries(result, stage / "timeseries.csv")
            (stage / "metrics.json").write_text(json.dumps(result_summary(result, fmu_path), indent=2),
                                                encoding="utf-8")
            figs = write_figures(result, stage) if figures and result.data.shape[0] > 1 else []
            write_report(result, stage, figs, fmu_path)
        except OSError as exc:
            raise WriteError(f"cannot write the results of {result.scenario.name} to {stage}: {exc}") from None
        folder.commit()
    return outdir

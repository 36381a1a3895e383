"""Sweep results: runs.csv (one row per finished run, streamed), the summary, the figures, the
sweep report (report.md and a self-contained report.html) and the export of one run as a scenario.

Memory: runs.csv is written row by row and read back column by column (:class:`RunsTable`: one
float array per numeric column, short strings shared), so a sweep of 10^6 runs holds no list of
row dicts; resuming scans and copies the file line by line.
"""

from __future__ import annotations

import base64
import csv
import html
import json
import math
import os
import re
import textwrap
import tomllib
from array import array
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from trirotor.outputs import side_process
from trirotor.spec.scenario import AXES, METRIC_UNITS
from trirotor.spec.sweep_spec import (
    LOST, METRICS, Dimension, PlannedRun, Sweep, format_value, planned_run, run_name, table_dicts,
)

# --------------------------------------------------------------------------------------------
# runs.csv
# --------------------------------------------------------------------------------------------

def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "True" if v else "False"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, list):
        return json.dumps(v)
    return str(v).replace("\r", " ").replace("\n", " | ")


def run_row(plan: PlannedRun, res: dict) -> dict[str, str]:
    row: dict[str, Any] = {"run_id": plan.run_id, "grid_index": plan.grid_index, "repeat": plan.repeat}
    row.update(plan.drawn)
    row.update(plan.applied)
    row.update(status=res["status"], passed=res["passed"], failed=";".join(res.get("failed", [])),
               message=res.get("message", ""), wall_time=res.get("wall_time"), t_end=res.get("t_end"))
    metrics = res.get("metrics") or {}
    for m in METRICS:
        for a in AXES:
            row[f"{m}.{a}"] = (metrics.get(a) or {}).get(m)
    return {k: _cell(v) for k, v in row.items()}


def _complete_lines(fh) -> Iterator[str]:
    """The lines of a text file that end with a newline: a last line without its newline was cut
    by an interruption, whatever it looks like (cells never hold a newline: see _cell)."""
    for line in fh:
        if line.endswith("\n"):
            yield line


def _records(path: Path, columns: list[str] | None) -> Iterator[dict[str, str]]:
    """The complete rows of a runs.csv, one at a time (ValueError when the header is not
    ``columns``)."""
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.reader(_complete_lines(fh))
        header = next(reader, None)
        if header is None:
            return
        if columns is not None and header != columns:
            raise ValueError("its columns differ from this sweep's")
        for rec in reader:
            if len(rec) != len(header):
                continue
            row = dict(zip(header, rec))
            if not row["run_id"].isdigit() or row["status"] == "":
                continue
            yield row


def read_runs(path: Path, columns: list[str] | None = None) -> list[dict[str, str]]:
    """The complete rows of a runs.csv (a row cut short by an interruption is dropped)."""
    if not path.is_file():
        return []
    return list(_records(path, columns))


def scan_runs(path: Path, columns: list[str], n_runs: int) -> bytearray:
    """Read-only scan for --resume: ``done[i]`` is 1 when run i has a finished row to keep (the
    first row of each run id below ``n_runs``; rows of lost runs, ``worker-error``, are redone).
    ValueError when the columns are not this sweep's."""
    done = bytearray(n_runs)
    if path.is_file():
        for row in _records(path, columns):
            rid = int(row["run_id"])
            if rid < n_runs and row["status"] != LOST:
                done[rid] = 1
    return done


class RunsWriter:
    """runs.csv, one row per finished run, flushed as each arrives. With ``keep``, the rows of
    the runs marked in it are copied from ``keep_from`` first (streamed, once per run id)."""

    def __init__(self, path: Path, columns: list[str], keep: bytearray | None = None,
                 keep_from: Path | None = None):
        self.path = path
        self.columns = columns
        tmp = path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=columns)
            w.writeheader()
            if keep is not None and keep_from is not None and keep_from.is_file():
                copied = bytearray(len(keep))
                for row in _records(keep_from, columns):
                    rid = int(row["run_id"])
                    if rid < len(keep) and keep[rid] and not copied[rid] and row["status"] != LOST:
                        copied[rid] = 1
                        w.writerow(row)
        os.replace(tmp, path)
        self._fh = open(path, "a", newline="", encoding="utf-8")
        self._w = csv.DictWriter(self._fh, fieldnames=columns)

    def write(self, row: dict[str, str]) -> None:
        self._w.writerow(row)

    def write_text(self, text: str) -> None:
        """Rows already formatted as this file's CSV lines (a worker's batch: csv.DictWriter with
        these columns)."""
        self._fh.write(text)

    def flush(self) -> None:
        """Flush after each batch of rows: a crash loses at most the batches in flight."""
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()


def _num(s: str) -> float | None:
    if s == "":
        return None
    try:
        v = float(s)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


class RunsTable:
    """runs.csv by columns, sorted by run id: ``num[col]`` a float array (nan where empty or not
    a number) for every column but the text ones, ``text[col]`` a list of (shared) strings for
    status, failed, message, passed and the dimension columns."""

    TEXT = ("status", "passed", "failed", "message")

    def __init__(self, columns: list[str], num: dict[str, np.ndarray], text: dict[str, list[str]]):
        self.columns, self.num, self.text = columns, num, text
        self.n = len(text["status"])

    @classmethod
    def load(cls, path: Path, sweep: Sweep) -> "RunsTable":
        columns = sweep.columns
        text_cols = set(cls.TEXT) | {d.column for d in sweep.dimension}
        num_cols = [c for c in columns if c not in cls.TEXT]
        nums = {c: array("d") for c in num_cols}
        texts: dict[str, list[str]] = {c: [] for c in text_cols}
        shared: dict[str, str] = {}
        nan = math.nan
        if path.is_file():
            for row in _records(path, columns):
                for c in num_cols:
                    v = _num(row[c])
                    nums[c].append(nan if v is None else v)
                for c in text_cols:
                    s = row[c]
                    texts[c].append(shared.setdefault(s, s))
        order = np.argsort(np.frombuffer(nums["run_id"], dtype=float), kind="stable")
        num = {c: np.frombuffer(a, dtype=float)[order] for c, a in nums.items()}
        text = {c: [v[i] for i in order] for c, v in texts.items()}
        return cls(columns, num, text)

    def status_ok(self) -> np.ndarray:
        return np.array([s == "ok" for s in self.text["status"]], dtype=bool)

    def criterion_failed(self, label: str) -> np.ndarray:
        """True where the run's ``failed`` list names ``label`` (e.g. ``max_error.phi``)."""
        memo: dict[str, bool] = {}
        return np.array([memo.setdefault(f, label in f.split(";")) for f in self.text["failed"]],
                        dtype=bool)

    def row(self, i: int, cols: list[str]) -> dict[str, Any]:
        return {c: (self.text[c][i] if c in self.text else float(self.num[c][i])) for c in cols}


# --------------------------------------------------------------------------------------------
# Units
# --------------------------------------------------------------------------------------------

_GEOMETRY_UNITS = {"Ix": "kg m^2", "Iy": "kg m^2", "Iz": "kg m^2", "l1": "m", "l2": "m", "l3": "m",
                   "alpha": "rad", "pitch_limit": "rad"}
_SIGNAL_TIME = {"time", "start", "duration", "sample_time"}
_SIGNAL_VALUE = {"value", "initial", "final", "amplitude", "offset", "std", "mean", "stop"}


def _signal_unit(group: str, name: str) -> str:
    if group == "reference":
        return "rad"
    return "N m" if name.startswith("tau_d") else "rad/s^2"


def dimension_unit(sweep: Sweep, dim: Dimension) -> str:
    """The unit of a dimension's field ("" when dimensionless, "?" when not known here)."""
    toks = re.findall(r"[A-Za-z_][A-Za-z0-9_]*|\[\d+\]", dim.path)
    names = [t for t in toks if not t.startswith("[")]
    head, last = names[0], names[-1]
    if head in ("plant",) or names[:2] == ["controller", "nominal"]:
        return _GEOMETRY_UNITS.get(last, "?")
    if head in ("reference", "disturbance") and len(names) >= 2:
        if last in _SIGNAL_TIME:
            return "s"
        if last in ("frequency", "f0", "f1"):
            return "Hz"
        if last == "phase":
            return "rad"
        if last in ("seed", "duty"):
            return ""
        unit = _signal_unit(head, names[1])
        return unit + "/s" if last == "slope" else (unit if last in _SIGNAL_VALUE else "?")
    if head == "criteria":
        m = re.match(r"criteria\[(\d+)\]", dim.path)
        sc = sweep._base_scenario
        if m and sc is not None and int(m.group(1)) < len(sc.criteria):
            return METRIC_UNITS.get(sc.criteria[int(m.group(1))].metric, "?")
    table = {
        ("controller", "lam"): "1/s", ("controller", "K"): "rad/s^2", ("controller", "L"): "s",
        ("controller", "phi_b"): "rad/s", ("initial", "phi"): "rad", ("initial", "theta"): "rad",
        ("initial", "psi"): "rad", ("initial", "phi_dot"): "rad/s", ("initial", "theta_dot"): "rad/s",
        ("initial", "psi_dot"): "rad/s", ("bounds", "max_abs_angle"): "rad",
        ("bounds", "max_abs_rate"): "rad/s", ("metrics", "start_time"): "s",
        ("metrics", "settling_band"): "rad", ("actuation", "f_min"): "N", ("actuation", "f_max"): "N",
        ("solver", "substeps"): "", ("solver", "rtol"): "", ("solver", "atol"): "",
    }
    if len(names) == 1:
        return {"Ts": "s", "duration": "s"}.get(head, "?")
    return table.get((head, last), "?")


def _axis_label(sweep: Sweep, dim: Dimension) -> str:
    unit = dimension_unit(sweep, dim)
    if dim.relative:
        return f"{dim.column} (factor on the base value) [-]"
    return f"{dim.column} [{unit or '-'}]" if unit != "?" else f"{dim.column} (unit not known)"


def _metric_label(m: str) -> str:
    return f"{m} [{METRIC_UNITS.get(m, '-')}]"


# --------------------------------------------------------------------------------------------
# Summary
# --------------------------------------------------------------------------------------------

def _criteria(sweep: Sweep) -> list[tuple[str, str, float | None, float | None]]:
    sc = sweep._base_scenario
    return [(c.metric, c.axis, c.min, c.max) for c in sc.criteria] if sc is not None else []


def _bound_text(lo: float | None, hi: float | None) -> str:
    parts = ([f">= {lo:g}"] if lo is not None else []) + ([f"<= {hi:g}"] if hi is not None else [])
    return " and ".join(parts)


def _percentiles(values: np.ndarray) -> dict[str, Any]:
    """Count, mean and percentiles (0, 5, 25, 50, 75, 95, 100) of the finite values."""
    vals = values[np.isfinite(values)]
    if len(vals) == 0:
        return {"n": 0}
    q = np.percentile(vals, [0, 5, 25, 50, 75, 95, 100])
    return {"n": int(len(vals)), "mean": float(vals.mean()),
            **dict(zip(("min", "p5", "p25", "p50", "p75", "p95", "max"), map(float, q)))}


def summarize(sweep: Sweep, table: RunsTable, wall_time: float = 0.0, ran: int = 0,
              n_worst: int = 3, timing: dict[str, Any] | None = None) -> dict[str, Any]:
    """Pass rate, percentiles of each metric (runs that finished), the worst runs per criterion."""
    n = table.n
    status_counts: dict[str, int] = {}
    for s in table.text["status"]:
        status_counts[s] = status_counts.get(s, 0) + 1
    passed = sum(p == "True" for p in table.text["passed"])
    ok = table.status_ok()
    dims = [d.column for d in sweep.dimension]

    metrics = {f"{m}.{a}": _percentiles(table.num[f"{m}.{a}"][ok]) for m in METRICS for a in AXES}

    def brief(i: int, col: str | None = None) -> dict[str, Any]:
        out: dict[str, Any] = {"run_id": int(table.num["run_id"][i]), "status": table.text["status"][i]}
        if col is not None:
            v = table.num[col][i]
            out[col] = float(v) if math.isfinite(v) else None
        out.update({d: table.text[d][i] for d in dims})
        return out

    crit_out, worst = [], []
    crits = _criteria(sweep)
    ok_idx = np.flatnonzero(ok)
    for metric, axis, lo, hi in crits:
        col = f"{metric}.{axis}"
        n_pass = int(np.sum(ok & ~table.criterion_failed(col)))
        sign = 1.0 if hi is not None else -1.0  # worst = largest for an upper bound, else smallest
        vals = table.num[col][ok_idx]
        badness = np.where(np.isfinite(vals), sign * vals, math.inf)
        ranked = ok_idx[np.argsort(-badness, kind="stable")[:n_worst]]
        worst_val = float(vals[np.isfinite(vals)].max() if hi is not None else vals[np.isfinite(vals)].min()) \
            if np.isfinite(vals).any() else None
        margin = None
        if worst_val is not None:
            margin = (hi - worst_val) if hi is not None else (worst_val - lo)
        crit_out.append({"metric": metric, "axis": axis, "min": lo, "max": hi, "passed": n_pass,
                         "pass_rate": n_pass / n if n else None, "worst": worst_val,
                         "worst_margin": margin})
        worst.append({"criterion": f"{col} {'<= ' + format(hi, 'g') if hi is not None else '>= ' + format(lo, 'g')}",
                      "runs": [brief(int(i), col) for i in ranked]})
    if not crits:
        for a in AXES:
            col = f"rms_error.{a}"
            vals = table.num[col][ok_idx]
            ranked = ok_idx[np.argsort(-np.where(np.isfinite(vals), vals, -math.inf), kind="stable")[:n_worst]]
            worst.append({"criterion": f"largest {col}", "runs": [brief(int(i), col) for i in ranked]})
    not_ok = np.flatnonzero(~ok)
    unfinished = [dict(brief(int(i)), message=table.text["message"][i]) for i in not_ok[:50]]
    sim_wall = table.num["wall_time"][np.isfinite(table.num["wall_time"])]
    out = {
        "sweep": sweep.name,
        "hash": sweep.definition_hash(),
        "base": str(sweep.base_path),
        "runs_total": sweep.n_runs,
        "runs_recorded": n,
        "runs_this_session": ran,
        "passed": passed,
        "pass_rate": passed / n if n else None,
        "status_counts": status_counts,
        "criteria": crit_out,
        "metrics": metrics,
        "worst_runs": worst,
        "not_finished": unfinished,
        "not_finished_count": len(not_ok),
        "wall_time_s": wall_time,
        "throughput_runs_per_s": ran / wall_time if wall_time > 0 and ran else None,
        "mean_run_wall_time_s": float(np.mean(sim_wall)) if len(sim_wall) else None,
    }
    out.update(timing or {})
    return out


def format_summary(summary: dict[str, Any], outdir: Path | None = None) -> str:
    """The printed summary."""
    s = summary
    lines = [f"== sweep {s['sweep']}: {s['runs_recorded']}/{s['runs_total']} runs recorded, "
             f"{s['passed']} passed ({100 * (s['pass_rate'] or 0):.1f} %)"]
    lines.append("   status: " + ", ".join(f"{k} {v}" for k, v in sorted(s["status_counts"].items())))
    if s["throughput_runs_per_s"]:
        lines.append(f"   {s['runs_this_session']} runs in {s['wall_time_s']:.1f} s end to end "
                     f"({s['throughput_runs_per_s']:.2f} runs/s)")
        if s.get("running_s"):
            rest = s["wall_time_s"] - s["startup_s"] - s["running_s"]
            lines.append(f"   of which {s['startup_s']:.1f} s start-up and planning, "
                         f"{s['running_s']:.1f} s running ({s['running_runs_per_s']:.2f} runs/s, "
                         f"start-up excluded; {s['runs_per_task']:.1f} runs per task, workers busy "
                         f"{100 * s['worker_utilisation']:.0f} % of the time), {rest:.1f} s summary "
                         "and figures")
    if s["criteria"]:
        def label(c: dict[str, Any]) -> str:
            return f"{c['metric']}.{c['axis']} " + (f"<= {c['max']:g}" if c["max"] is not None else f">= {c['min']:g}")

        w = max(26, *(len(label(c)) for c in s["criteria"]))  # the columns line up, whatever the names
        lines.append(f"   {'criterion':<{w}} {'pass rate':>9} {'p5':>11} {'p50':>11} {'p95':>11} {'worst':>11}")
        for c in s["criteria"]:
            col = f"{c['metric']}.{c['axis']}"
            st = s["metrics"].get(col, {})
            worst = st.get("max") if c["max"] is not None else st.get("min")

            def g(x):
                return f"{x:11.4g}" if isinstance(x, float) else f"{'-':>11}"

            lines.append(f"   {label(c):<{w}} {100 * (c['pass_rate'] or 0):8.1f}% "
                         f"{g(st.get('p5'))} {g(st.get('p50'))} {g(st.get('p95'))} {g(worst)}")
    crit_rates = {f"{c['metric']}.{c['axis']}": c["pass_rate"] for c in s["criteria"]}
    for w in s["worst_runs"]:
        if not w["runs"]:
            continue
        col = w["criterion"].split()[0]
        if crit_rates.get(col, 0.0) == 1.0:
            continue  # every run met it; summary.json still lists its worst runs
        first, rest = w["runs"][0], w["runs"][1:]
        val = next((v for k, v in first.items() if k not in ("run_id", "status")), None)
        drawn = ", ".join(f"{k} = {format_value(_num(v) if _num(v) is not None else v)}"
                          for k, v in list(first.items())[3:])
        more = (", then " + ", ".join(f"#{r['run_id']}" for r in rest)) if rest else ""
        lines.append(f"   worst for {w['criterion']}: #{first['run_id']} "
                     f"({format_value(val) if val is not None else 'undefined'}; {drawn}){more}")
    if s["not_finished_count"]:
        lines.append(f"   {s['not_finished_count']} runs did not finish, e.g.:")
        for r in s["not_finished"][:5]:
            lines.append(f"     #{r['run_id']} {r['status']}: {r['message'][:110]}")
    if outdir is not None:
        lines.append(f"   results in {outdir}")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------------

PASS_COLOUR, FAIL_COLOUR, NEUTRAL_COLOUR, BOUND_COLOUR = "tab:green", "tab:red", "tab:blue", "black"


def _plot_metrics(sweep: Sweep) -> list[str]:
    if sweep.plot:
        return list(dict.fromkeys(sweep.plot))[:8]
    names = []
    for metric, _, _, _ in _criteria(sweep):
        if metric not in names:
            names.append(metric)
    if "rms_error" not in names:
        names.insert(0, "rms_error")
    return names[:6]


def _bounds_of(sweep: Sweep, metric: str, axis: str) -> list[tuple[str, float]]:
    """("min"|"max", bound) of the criteria on ``metric`` for ``axis``."""
    out = []
    for m, a, lo, hi in _criteria(sweep):
        if (m, a) == (metric, axis):
            out += ([("min", lo)] if lo is not None else []) + ([("max", hi)] if hi is not None else [])
    return out


def _has_criterion(sweep: Sweep, metric: str, axis: str) -> bool:
    return bool(_bounds_of(sweep, metric, axis))


def log_spaced(values: list[Any]) -> bool:
    """A grid of at least 3 positive numbers with a constant ratio (geometric) spanning at least a
    factor 4: plotted on a log axis."""
    xs = sorted(float(v) for v in values if isinstance(v, (int, float)) and not isinstance(v, bool))
    if len(xs) < 3 or len(xs) != len(values) or xs[0] <= 0 or xs[-1] / xs[0] < 4:
        return False
    r = np.diff(np.log(xs))
    return bool(np.all(r > 0) and np.ptp(r) <= 1e-6 * max(abs(r.mean()), 1e-300) + 1e-9)


def _tidy_axis(axis, vals: np.ndarray, bounds: list[float], setter) -> None:
    """Plain tick labels (no offset) and a visible range when the values are constant."""
    fmt = axis.get_major_formatter()
    if hasattr(fmt, "set_useOffset"):
        fmt.set_useOffset(False)
    pts = np.concatenate([vals, np.asarray(bounds, dtype=float)]) if len(vals) else np.asarray(bounds, float)
    if len(pts) and np.ptp(pts) <= 1e-12 * max(1.0, float(np.max(np.abs(pts)))):
        c = float(pts[0])
        pad = 0.05 * abs(c) if c != 0 else 1e-3
        setter(c - pad, c + pad)


def _log_grid_axis(ax, values: list[Any]) -> None:
    """A log x axis whose ticks are the grid values, written plainly."""
    from matplotlib.ticker import NullFormatter

    ax.set_xscale("log")
    ax.set_xticks([float(v) for v in values], [format_value(v) for v in values])
    ax.xaxis.set_minor_formatter(NullFormatter())


def _bound_lines(ax, bounds: list[tuple[str, float]], vertical: bool) -> None:
    for kind, b in bounds:
        draw = ax.axvline if vertical else ax.axhline
        draw(b, color=BOUND_COLOUR, linestyle="--", linewidth=1.0, label=f"criterion {kind} {b:g}")


def _axes_with_data(table: RunsTable, ok: np.ndarray, metric: str) -> list[str]:
    return [a for a in AXES if np.isfinite(table.num[f"{metric}.{a}"][ok]).any()]


def _pass_masks(sweep: Sweep, table: RunsTable, metric: str, axis: str):
    """(passed, failed) masks by THAT criterion, or None when no criterion is on (metric, axis)."""
    if not _has_criterion(sweep, metric, axis):
        return None
    failed = table.criterion_failed(f"{metric}.{axis}")
    return ~failed, failed


def _histogram_figure(plt, n: int, figures: dict[int, Any]):
    """The figure of ``n`` histogram panels, made once and drawn again for each metric (making a
    figure and its axes, and the first draw of each axis's ticks, were a third of a histogram's
    time): its panels emptied of the previous metric's bars, lines and legend."""
    if n not in figures:
        fig, axs = plt.subplots(1, n, figsize=(3.8 * n, 3.3), dpi=90, squeeze=False)
        fig.subplots_adjust(left=0.35 / n, right=0.98, bottom=0.15, top=0.84, wspace=0.3)
        for ax in axs[0]:
            ax.locator_params(axis="y", nbins=5)
            ax.set_ylabel("runs [-]")
        figures[n] = fig, axs[0]
        return figures[n]
    fig, axs = figures[n]
    for ax in axs:
        for artist in [*ax.patches, *ax.lines, ax.get_legend()]:
            artist.remove()
        ax.relim()
        ax.autoscale(True)
    return fig, axs


def _histograms(sweep: Sweep, table: RunsTable, ok: np.ndarray, metric: str, plt, outdir: Path,
                figures: dict[int, Any] | None = None) -> str | None:
    """hist_<metric>.png: one panel an axis, bars stacked passed/failed by that panel's criterion,
    its bounds dashed. ``figures``: the figures to draw it on, kept for the next metric (see
    :func:`_histogram_figure`; a figure of its own, closed, when None)."""
    axes = _axes_with_data(table, ok, metric)
    if not axes:
        return None
    # A fixed layout, one patch per bar series (stairs) and few ticks: constrained layout, a
    # rectangle per bar and dense ticks were most of a figure's time.
    own = figures is None
    fig, axs = _histogram_figure(plt, len(axes), {} if own else figures)
    for ax, a in zip(axs, axes):
        col = table.num[f"{metric}.{a}"]
        finite = ok & np.isfinite(col)
        vals = col[finite]
        bounds = _bounds_of(sweep, metric, a)
        lo, hi = float(vals.min()), float(vals.max())
        log = lo > 0 and hi / lo > 100 and hi - lo > 1e-12 * max(1.0, abs(hi))
        ax.set_xscale("log" if log else "linear")
        if hi - lo <= 1e-12 * max(1.0, abs(hi)):
            edges = np.array([lo - 0.5e-3 * max(abs(lo), 1e-9), lo + 0.5e-3 * max(abs(lo), 1e-9)])
        elif log:
            edges = np.geomspace(lo, hi, 31)
        else:
            edges = np.linspace(lo, hi, min(30, max(5, len(vals) // 3)) + 1)
        if not log:
            ax.locator_params(axis="x", nbins=5)
        masks = _pass_masks(sweep, table, metric, a)
        if masks is None:
            counts, _ = np.histogram(vals, bins=edges)
            ax.stairs(counts, edges, fill=True, color=NEUTRAL_COLOUR, alpha=0.85, label="runs (no criterion)")
        else:
            good, bad = col[finite & masks[0]], col[finite & masks[1]]
            n_good, _ = np.histogram(good, bins=edges)
            n_bad, _ = np.histogram(bad, bins=edges)
            ax.stairs(n_good, edges, fill=True, color=PASS_COLOUR, alpha=0.85,
                      label=f"passed {metric}.{a} ({len(good)})")
            ax.stairs(n_good + n_bad, edges, baseline=n_good, fill=True, color=FAIL_COLOUR, alpha=0.85,
                      label=f"failed ({len(bad)})")
        _bound_lines(ax, bounds, vertical=True)
        if not log:
            _tidy_axis(ax.xaxis, vals, [b for _, b in bounds], ax.set_xlim)
        ax.set_title(f"{metric} ({a})", fontsize=10, y=1.0)  # y given: no search for a place
        ax.set_xlabel(_metric_label(metric))
        ax.legend(fontsize=7, loc="upper right")
    fig.suptitle(f"{sweep.name}: {int(ok.sum())} finished runs", fontsize=10)
    name = f"hist_{metric}.png"
    fig.canvas.draw()
    _save_canvas(fig.canvas, outdir / name, 90)
    if own:
        plt.close(fig)
    return name


def _dimension_values(table: RunsTable, dim: Dimension) -> np.ndarray:
    return np.array([_num(v) if _num(v) is not None else math.nan for v in table.text[dim.column]])


def _scatter(sweep: Sweep, table: RunsTable, ok: np.ndarray, dim: Dimension, metrics: list[str], plt,
             outdir: Path) -> str | None:
    """The figure of the metrics against one drawn value (see :func:`_scatters`)."""
    names = _scatters(sweep, table, ok, [dim], metrics, plt, outdir)
    return names[0] if names else None


def _scatter_panels(sweep: Sweep, table: RunsTable, ok: np.ndarray, rows: list, axs, x0: np.ndarray):
    """The panels of the metric-vs-value figure (one metric a row, one axis a column) with the first
    dimension's points: (the lines and the runs each shows, the lowest visible panel of each column)."""
    points: list[tuple[Any, np.ndarray]] = []  # (line, the runs it shows)
    lowest: dict[int, Any] = {}
    for i, (m, axes) in enumerate(rows):
        for j, a in enumerate(AXES):
            ax = axs[i][j]
            if a not in axes:
                ax.set_visible(False)
                continue
            lowest[j] = ax
            ax.locator_params(axis="y", nbins=5)
            ys = table.num[f"{m}.{a}"]
            finite = ok & np.isfinite(ys)
            masks = _pass_masks(sweep, table, m, a)
            # markers of a line without a line: one path drawn many times (a scatter's collection
            # sizes and colours each point, several times slower at the same look)
            series = ([(finite, NEUTRAL_COLOUR, "o", "no criterion")] if masks is None else
                      [(finite & mask, colour, mk, lab) for mask, colour, mk, lab in
                       ((masks[0], PASS_COLOUR, "o", f"passed {m}.{a}"), (masks[1], FAIL_COLOUR, "x", f"failed {m}.{a}"))
                       if (finite & mask).any()])
            for sel, colour, mk, lab in series:
                line, = ax.plot(x0[sel], ys[sel], linestyle="none", marker=mk, markersize=3.5, color=colour, label=lab)
                points.append((line, sel))
            bounds = _bounds_of(sweep, m, a)
            _bound_lines(ax, bounds, vertical=False)
            _tidy_axis(ax.yaxis, ys[finite], [b for _, b in bounds], ax.set_ylim)
            ax.set_title(f"{m} ({a})", fontsize=9, y=1.0)
            ax.set_ylabel(_metric_label(m), fontsize=8)
            ax.legend(fontsize=6, loc="upper right")
    return points, lowest


def _fitted_label(text: str, label, width: float) -> str:
    """``text`` broken into lines at spaces where, drawn as the Text ``label``, it is wider than
    ``width`` pixels (the labels of neighbouring panels ran into each other, the last one off the
    figure)."""
    label.set_text(text)
    drawn = label.get_window_extent(label.figure.canvas.get_renderer()).width
    if drawn <= width:
        return text
    chars = max(12, int(len(text) * width / drawn))  # as many characters fit on a line
    head, paren, tail = text.partition(" (")  # "<column> (factor on the base value) [-]"
    if paren and len(head) <= chars and len(tail) + 1 <= chars:
        return f"{head}\n({tail}"
    return textwrap.fill(text, chars)


def _dimension_x_axes(sweep: Sweep, dim: Dimension, axes, plt) -> None:
    """The x axes of the lowest panels for ``dim``'s values (a log grid where the grid is log-spaced),
    labelled in lines no wider than the room under each panel."""
    logx = dim.is_grid and log_spaced(dim.values)
    axes = list(axes)
    centres = sorted((ax.bbox.x0 + ax.bbox.x1) / 2 for ax in axes)
    edges = [0.0] + [(a + b) / 2 for a, b in zip(centres, centres[1:])] + [axes[0].figure.bbox.width]
    room = 2 * min(min(c - lo, hi - c) for c, lo, hi in zip(centres, edges, edges[1:])) - 8
    axes[0].xaxis.label.set_fontsize(8)
    label = _fitted_label(_axis_label(sweep, dim), axes[0].xaxis.label, room)
    for ax in axes:
        if logx:
            _log_grid_axis(ax, dim.values)
        else:
            ax.set_xscale("linear")
            ax.xaxis.set_major_locator(plt.MaxNLocator(6))
            ax.xaxis.set_major_formatter(plt.ScalarFormatter())
        for panel in ax.get_shared_x_axes().get_siblings(ax):
            panel.relim()  # every panel of the column: its x limits are theirs (were the first value's)
        ax.autoscale_view(scalex=True, scaley=False)
        ax.set_xlabel(label, fontsize=8)


def _scatter_layout(fig, n_rows: int) -> None:
    """A fixed layout (constrained layout cost seconds a figure) whose columns lie a whole number
    of pixels apart, so that equal x axes in one row are equal pixels (see :func:`_draw_x_axes`)."""
    left, right, width = 0.07, 0.98, fig.get_figwidth() * fig.get_dpi()
    span = (right - left) * width
    pitch = round(span / 3.64 * 1.32)  # a panel and a gap of 0.32 panel, rounded to whole pixels
    panel = span - 2 * pitch
    fig.subplots_adjust(left=left, right=right, bottom=0.45 / n_rows, top=1 - 0.3 / n_rows,
                        wspace=(pitch - panel) / panel, hspace=0.32)


def _draw_x_axes(canvas, axes: list, background: np.ndarray) -> None:
    """Draw the x axes of ``axes`` (the lowest panels) on the canvas, whose pixels are
    ``background`` (rows from the top): an axis equal to one drawn already in the same row (the
    same limits, scale and label, a whole number of pixels to the side, clear of it, on the same
    background pixels) is that one's pixels pasted, the same pixels as drawing it (its tick labels
    and label drawn once: drawing text is most of a figure's time)."""
    height = background.shape[0]
    drawn: dict[tuple, tuple[Any, tuple[int, int, int, int], Any]] = {}
    for ax in axes:
        key = (round(ax.bbox.y0, 6), round(ax.bbox.width, 6), ax.get_xlim(), ax.get_xscale(), ax.get_xlabel())
        if key in drawn:
            src, (x0, top, x1, bottom), region = drawn[key]
            dx = ax.bbox.x0 - src.bbox.x0
            shift = round(dx)
            if (abs(dx - shift) < 1e-6 and x1 - x0 <= abs(shift) and 0 <= x0 + shift and x1 + shift <= background.shape[1]
                    and np.array_equal(background[top:bottom, x0:x1], background[top:bottom, x0 + shift:x1 + shift])):
                canvas.restore_region(region, xy=(x0 + shift, top))
                continue
        ax.draw_artist(ax.xaxis)
        if key not in drawn:
            # the tick marks (between the labels and the panel), the tick labels and the label
            tight = ax.xaxis.get_tightbbox(canvas.get_renderer())
            x0, x1 = math.floor(min(tight.x0, ax.bbox.x0)) - 1, math.ceil(max(tight.x1, ax.bbox.x1)) + 1
            top, bottom = height - math.ceil(ax.bbox.y0) - 1, height - math.floor(tight.y0) + 1
            box = type(tight).from_extents(x0, height - bottom, x1, height - top)
            drawn[key] = ax, (x0, top, x1, bottom), canvas.copy_from_bbox(box)


def _scatters(sweep: Sweep, table: RunsTable, ok: np.ndarray, dims: list[Dimension], metrics: list[str], plt,
              outdir: Path) -> list[str]:
    """For each dimension of ``dims`` with numeric values, a figure of each metric (rows) on each
    axis (columns) against that value, points coloured by the panel's criterion. The panels' y
    data, bounds and legends are the same in every such figure: one figure is made and only its x
    data, x axes and title change from one dimension to the next (most of a figure's time was
    making its axes and ticks); the panels of a column share x, ticked and labelled under the
    lowest."""
    dims = [d for d in dims if np.isfinite(_dimension_values(table, d)[ok]).all()]  # else non-numeric
    rows = [(m, _axes_with_data(table, ok, m)) for m in metrics]
    rows = [(m, axes) for m, axes in rows if axes]
    if not rows or not dims:
        return []
    # The panels of a column share the x axis, labelled under the lowest one.
    fig, axs = plt.subplots(len(rows), 3, figsize=(11, 2.5 * len(rows) + 0.4), dpi=80, squeeze=False,
                            sharex="col")
    _scatter_layout(fig, len(rows))
    points, lowest = _scatter_panels(sweep, table, ok, rows, axs, _dimension_values(table, dims[0]))
    for row in axs:
        for j, ax in enumerate(row):
            if ax.get_visible() and ax is not lowest.get(j):
                ax.tick_params(axis="x", bottom=False, labelbottom=False)  # the lowest panel's x axis says it
    skipped = table.n - int(ok.sum())
    names = []
    # What changes from one dimension to the next: the points, the x axes, the title. The rest is
    # drawn once (Agg), and each figure is that image with the changing parts drawn on it, the
    # legends' pixels pasted back over the points (a full draw puts the legend above the data).
    panels = [ax for row in axs for ax in row if ax.get_visible()]
    title = fig.suptitle("", fontsize=10)
    for ax in panels:
        ax.xaxis.set_visible(False)
    for line, _ in points:
        line.set_visible(False)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    background_pixels = np.asarray(background).copy()
    # the legends' pixels, pasted back over the points (a legend is drawn above the data)
    legends = [canvas.copy_from_bbox(ax.get_legend().get_window_extent().padded(1)) for ax in panels]
    for ax in lowest.values():
        ax.xaxis.set_visible(True)
    for line, _ in points:
        line.set_visible(True)
    for dim in dims:
        xs = _dimension_values(table, dim)
        for line, sel in points:
            line.set_xdata(xs[sel])
        _dimension_x_axes(sweep, dim, lowest.values(), plt)
        title.set_text(f"{sweep.name}: metrics against {dim.column}" +
                       (f" ({skipped} runs without metrics not shown)" if skipped else ""))
        canvas.restore_region(background)
        _draw_x_axes(canvas, list(lowest.values()), background_pixels)
        for line, _ in points:
            line.axes.draw_artist(line)
        for region in legends:
            canvas.restore_region(region)
        fig.draw_artist(title)
        name = f"vs_{re.sub(r'[^A-Za-z0-9_.-]+', '_', dim.column)}.png"
        _save_canvas(canvas, outdir / name, 80)
        names.append(name)
    plt.close(fig)
    return names


def _save_canvas(canvas, path: Path, dpi: int) -> None:
    """The Agg canvas as drawn, to a PNG file (what savefig writes, without drawing it again)."""
    from PIL import Image

    Image.fromarray(np.asarray(canvas.buffer_rgba())).save(path, format="png", dpi=(dpi, dpi), compress_level=1)


def _grid_cells(sweep: Sweep, table: RunsTable) -> tuple[list[Dimension], np.ndarray, np.ndarray] | None:
    """For a grid with exactly two axes: (the axes' first dimensions, the row and column index of
    each run's grid point)."""
    axes = sweep.grid_axes
    if len(axes) != 2:
        return None
    n1 = len(axes[1][0].values)
    g = table.num["grid_index"].astype(int)
    return [axes[0][0], axes[1][0]], g // n1, g % n1


def _heat_maps(sweep: Sweep, table: RunsTable, ok: np.ndarray, metrics: list[str], plt,
               outdir: Path) -> list[str]:
    cells = _grid_cells(sweep, table)
    if cells is None or table.n == 0:
        return []
    (dy, dx), iy, ix = cells
    ny, nx = len(dy.values), len(dx.values)
    written = []

    def frame(ax, title: str, grid: np.ndarray, unit_label: str, cmap: str, failed: np.ndarray | None):
        from matplotlib.colors import LogNorm, Normalize

        fin = grid[np.isfinite(grid)]
        wide = len(fin) and fin.min() > 0 and fin.max() / fin.min() > 100
        norm = LogNorm(fin.min(), fin.max()) if wide else Normalize(
            *((fin.min(), fin.max()) if len(fin) and np.ptp(fin) > 0 else (0.0, 1.0) if not len(fin)
              else (fin[0] - 0.5 * abs(fin[0] or 1), fin[0] + 0.5 * abs(fin[0] or 1))))
        im = ax.imshow(np.ma.masked_invalid(grid), origin="lower", cmap=cmap, aspect="auto", norm=norm)
        ax.set_xticks(range(nx), [format_value(v) for v in dx.values], fontsize=7)
        ax.set_yticks(range(ny), [format_value(v) for v in dy.values], fontsize=7)
        ax.set_xlabel(_axis_label(sweep, dx), fontsize=8)
        ax.set_ylabel(_axis_label(sweep, dy), fontsize=8)
        ax.set_title(title, fontsize=9)
        cb = plt.colorbar(im, ax=ax)
        cb.set_label(unit_label, fontsize=8)
        if hasattr(cb.formatter, "set_useOffset"):
            cb.formatter.set_useOffset(False)
        for r in range(ny):
            for c in range(nx):
                v = grid[r, c]
                dark = math.isfinite(v) and float(norm(v)) < 0.5 and cmap == "viridis"
                ax.text(c, r, "-" if not math.isfinite(v) else f"{v:.3g}", ha="center", va="center",
                        fontsize=6, color="white" if dark else "black")
                if failed is not None and failed[r, c]:
                    ax.add_patch(plt.Rectangle((c - 0.5, r - 0.5), 1, 1, fill=False,
                                               edgecolor=FAIL_COLOUR, linewidth=2))

    passed = np.array([p == "True" for p in table.text["passed"]])
    rate = np.full((ny, nx), np.nan)
    for r in range(ny):
        for c in range(nx):
            sel = (iy == r) & (ix == c)
            if sel.any():
                rate[r, c] = passed[sel].mean()
    fig, ax = plt.subplots(figsize=(5.5, 4.2), constrained_layout=True)
    frame(ax, f"{sweep.name}: fraction of runs that passed every criterion", rate,
          "pass rate [-]", "RdYlGn", None)
    fig.savefig(outdir / "map_pass_rate.png", dpi=90)
    plt.close(fig)
    written.append("map_pass_rate.png")
    for m in metrics:
        axes = _axes_with_data(table, ok, m)
        if not axes:
            continue
        fig, axs = plt.subplots(1, len(axes), figsize=(5.0 * len(axes), 4.0), squeeze=False,
                                constrained_layout=True)
        for ax, a in zip(axs[0], axes):
            col = table.num[f"{m}.{a}"]
            masks = _pass_masks(sweep, table, m, a)
            grid = np.full((ny, nx), np.nan)
            bad = np.zeros((ny, nx), dtype=bool)
            for r in range(ny):
                for c in range(nx):
                    sel = (iy == r) & (ix == c)
                    vals = col[sel & ok & np.isfinite(col)]
                    if len(vals):
                        grid[r, c] = float(np.median(vals))
                    if masks is not None:
                        bad[r, c] = bool((sel & masks[1]).any())
            note = " (red frame: the criterion failed)" if masks is not None else ""
            agg = "median over repeats, " if sweep.runs > 1 else ""
            frame(ax, f"{m} ({a}){note}", grid, f"{agg}{_metric_label(m)}", "viridis",
                  bad if masks is not None else None)
        name = f"map_{m}.png"
        fig.savefig(outdir / name, dpi=90)
        plt.close(fig)
        written.append(name)
    return written


def write_figures(sweep: Sweep, table: RunsTable, outdir: Path, processes: int = 2) -> list[str]:
    """Histograms of the plotted metrics, each metric against each drawn value, and heat maps
    for a two-axis grid; every axis with its unit, criteria bounds as dashed lines, points and
    bars coloured by the criterion of that panel. Returns the file names. With ``processes`` 2,
    the histograms are drawn in a forked child beside this process where that is possible
    (:mod:`trirotor.outputs.side_process`; the same files); 1: all in this process."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = table.status_ok()
    if not ok.any():
        return []
    metrics = _plot_metrics(sweep)
    hist = [m for m in metrics if _axes_with_data(table, ok, m)]

    def histograms() -> None:
        figures: dict[int, Any] = {}
        try:
            for m in hist:
                _histograms(sweep, table, ok, m, plt, outdir, figures)
        finally:
            for fig, _ in figures.values():
                plt.close(fig)

    child = side_process.start(histograms) if processes > 1 and hist and sweep.dimension else None
    try:
        rest = _scatters(sweep, table, ok, [d for d in sweep.dimension if not d.seeds], metrics, plt, outdir)
        rest += _heat_maps(sweep, table, ok, metrics, plt, outdir)
    except BaseException:
        if child is not None:
            side_process.stop(child)
        raise
    if child is None or not side_process.finish(child):
        histograms()
    return [f"hist_{m}.png" for m in hist] + rest


# --------------------------------------------------------------------------------------------
# The sweep report
# --------------------------------------------------------------------------------------------

def _dimension_text(d: Dimension) -> str:
    if d.values is not None:
        what = "grid " + ", ".join(format_value(v) for v in d.values)
    elif d.uniform is not None:
        what = f"uniform [{d.uniform.low:g}, {d.uniform.high:g})"
    elif d.normal is not None:
        n = d.normal
        what = f"normal(mean {n.mean:g}, std {n.std:g})" + (
            f" truncated to [{'-inf' if n.low is None else format(n.low, 'g')}, "
            f"{'inf' if n.high is None else format(n.high, 'g')}]" if n.low is not None or n.high is not None else "")
    else:
        what = "random seed"
    return what + (" (factor on the base value)" if d.relative else "") + (f", zip group {d.zip}" if d.zip else "")


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _report_tables(sweep: Sweep, summary: dict[str, Any], fmu_sha256: str | None) -> list[tuple[str, list[str], list[list[str]]]]:
    """The report's tables: (title, header, rows), shared by report.md and report.html."""
    s = summary
    info = [["base scenario", str(sweep.base_path)], ["sweep file", str(sweep.path)],
            ["runs", f"{sweep.n_runs} ({sweep.n_grid} grid points x {sweep.runs} repeats)"],
            ["seed", _fmt(sweep.seed)], ["definition hash", s["hash"][:16]],
            ["FMU sha256", (fmu_sha256 or "-")[:16]],
            ["wall time", f"{s['wall_time_s']:.1f} s" + (f" ({s['throughput_runs_per_s']:.2f} runs/s end to end)"
                                                          if s["throughput_runs_per_s"] else "")]]
    dims = [[d.column, d.path, _dimension_text(d), dimension_unit(sweep, d) or "-"] for d in sweep.dimension]
    crits = []
    for c in s["criteria"]:
        col = f"{c['metric']}.{c['axis']}"
        st = s["metrics"].get(col, {})
        crits.append([col, _bound_text(c["min"], c["max"]) + f" {METRIC_UNITS.get(c['metric'], '')}",
                      f"{100 * (c['pass_rate'] or 0):.1f} %", _fmt(st.get("p5")), _fmt(st.get("p50")),
                      _fmt(st.get("p95")), _fmt(c.get("worst")), _fmt(c.get("worst_margin"))])
    worst = []
    rates = {f"{c['metric']}.{c['axis']}": c["pass_rate"] for c in s["criteria"]}
    for w in s["worst_runs"]:
        met = rates.get(w["criterion"].split()[0]) == 1.0
        for r in w["runs"][:1] if met else w["runs"]:  # the closest run is enough when all passed
            vals = [v for k, v in r.items() if k not in ("run_id", "status")]
            drawn = ", ".join(f"{k} = {v}" for k, v in list(r.items())[3:])
            worst.append([w["criterion"], f"#{r['run_id']}", _fmt(vals[0] if vals else None), drawn])
    tables = [("Sweep", ["", ""], info),
              ("Dimensions", ["column", "path", "values", "unit"], dims)]
    if crits:
        tables.append(("Criteria", ["criterion", "bound", "pass rate", "p5", "p50", "p95", "worst",
                                    "margin of the worst"], crits))
    tables.append(("Worst runs", ["criterion", "run", "value", "drawn values"], worst))
    if s["not_finished_count"]:
        tables.append((f"Runs that did not finish ({s['not_finished_count']})", ["run", "status", "message"],
                       [[f"#{r['run_id']}", r["status"], r["message"][:200]] for r in s["not_finished"][:20]]))
    return tables


def _headline(s: dict[str, Any]) -> str:
    verdict = "PASS" if s["passed"] == s["runs_total"] else "FAIL"
    return (f"{verdict}: {s['passed']} of {s['runs_total']} runs passed every criterion "
            f"({100 * (s['pass_rate'] or 0):.1f} % of {s['runs_recorded']} recorded); status: "
            + ", ".join(f"{k} {v}" for k, v in sorted(s["status_counts"].items())))


def write_report(sweep: Sweep, summary: dict[str, Any], figures: list[str], outdir: Path,
                 fmu_sha256: str | None = None) -> list[str]:
    """report.md (figures linked) and report.html (figures embedded as base64 PNG: one file, no
    external resource). Returns the file names."""
    tables = _report_tables(sweep, summary, fmu_sha256)
    md = [f"# Sweep {sweep.name}", "", f"**{_headline(summary)}**", ""]
    if sweep.description.strip():
        md += [sweep.description.strip(), ""]
    for title, header, rows in tables:
        md += [f"## {title}", ""]
        if header[0]:
            md += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        else:
            md += ["| | |", "|---|---|"]
        md += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows] + [""]
    md += ["## Figures", ""] + [f"![{f}]({f})" for f in figures]
    _write_text(outdir / "report.md", "\n".join(md) + "\n")

    e = html.escape
    parts = ["<!DOCTYPE html>", "<html lang=\"en\"><head><meta charset=\"utf-8\">",
             f"<title>Sweep {e(sweep.name)}</title>",
             "<style>body{font-family:sans-serif;margin:2em;max-width:80em}"
             "table{border-collapse:collapse;margin-bottom:1.5em}td,th{border:1px solid #bbb;"
             "padding:3px 8px;font-size:90%}th{background:#eee}.pass{color:#1a7f1a}.fail{color:#c00}"
             "img{max-width:100%;display:block;margin:1em 0}</style></head><body>",
             f"<h1>Sweep {e(sweep.name)}</h1>",
             f"<p class=\"{'pass' if summary['passed'] == summary['runs_total'] else 'fail'}\">"
             f"<b>{e(_headline(summary))}</b></p>"]
    if sweep.description.strip():
        parts.append(f"<p>{e(sweep.description.strip())}</p>")
    for title, header, rows in tables:
        parts.append(f"<h2>{e(title)}</h2><table>")
        if header[0]:
            parts.append("<tr>" + "".join(f"<th>{e(h)}</th>" for h in header) + "</tr>")
        parts += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in rows]
        parts.append("</table>")
    parts.append("<h2>Figures</h2>")
    for f in figures:
        data = base64.b64encode((outdir / f).read_bytes()).decode("ascii")
        parts.append(f"<figure><img alt=\"{e(f)}\" src=\"data:image/png;base64,{data}\">"
                     f"<figcaption>{e(f)}</figcaption></figure>")
    parts.append("</body></html>")
    _write_text(outdir / "report.html", "\n".join(parts) + "\n")
    return ["report.md", "report.html"]


def _write_text(path: Path, text: str) -> None:
    """Write a file atomically (a temporary file next to it, then renamed)."""
    tmp = path.with_name(path.name + ".partial")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_summary(path: Path, summary: dict[str, Any]) -> None:
    _write_text(path, json.dumps(summary, indent=2, default=str) + "\n")


# --------------------------------------------------------------------------------------------
# One run as a standalone scenario file
# --------------------------------------------------------------------------------------------

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    if isinstance(v, str):
        return json.dumps(v)  # JSON's escapes are TOML basic-string escapes
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write a {type(v).__name__} in a scenario file")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def scenario_toml(data: dict[str, Any], header: str = "") -> str:
    """A scenario dict as TOML text (tables and arrays of tables; floats written to round-trip);
    checked by reading it back with tomllib."""
    out = [f"# {line}" if line else "#" for line in header.splitlines()]

    def emit(table: dict, prefix: list[str]) -> None:
        for k, v in table.items():
            if not isinstance(v, dict) and not _is_table_array(v):
                out.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in table.items():
            name = ".".join(_toml_key(p) for p in prefix + [k])
            if isinstance(v, dict):
                out.extend(["", f"[{name}]"])
                emit(v, prefix + [k])
            elif _is_table_array(v):
                for item in v:
                    out.extend(["", f"[[{name}]]"])
                    emit(item, prefix + [k])

    emit(data, [])
    text = "\n".join(out) + "\n"
    if tomllib.loads(text) != data:  # pragma: no cover - a bug in the writer, never bad input
        raise AssertionError("the exported scenario does not read back as the run's scenario")
    return text


def export_run(sweep: Sweep, run_id: int, dest: Path) -> tuple[Path, list[str]]:
    """Write run ``run_id`` as ``dest/<sweep>-<id>.toml``, a scenario that ``trirotor run``
    reproduces it with: table files made absolute. Returns the path and notes for the user."""
    plan = planned_run(sweep, run_id)
    data = plan.data
    assert data is not None
    folder = sweep.base_path.parent
    for t in table_dicts(data):
        p = Path(t["file"]).expanduser()
        if not p.is_absolute():
            t["file"] = str((folder / p).resolve())
    notes = []
    ctrl = data.get("controller", {})
    if isinstance(ctrl, dict) and ctrl.get("type") == "python" and isinstance(ctrl.get("class"), str):
        top = ctrl["class"].split(":")[0].split(".")[0]
        if (folder / f"{top}.py").is_file() or (folder / top).is_dir():
            notes.append(f"the controller module {top!r} is imported from {folder}: run the exported "
                         "file from a copy in that folder, or install the module")
    drawn = ", ".join(f"{k} = {format_value(v)}" for k, v in {**plan.drawn, **plan.applied}.items())
    data["description"] = (f"Run {run_id} of sweep {sweep.name} ({sweep.path}), grid point "
                           f"{plan.grid_index}, repeat {plan.repeat}: {drawn}.")
    header = (f"Run {run_id} of the sweep {sweep.path} (definition hash {sweep.definition_hash()[:12]}),\n"
              f"written by `trirotor sweep --export-run {run_id}`. Reproduce it with `trirotor run`.")
    dest.mkdir(parents=True, exist_ok=True)
    path = dest / f"{run_name(sweep, run_id)}.toml"
    _write_text(path, scenario_toml(data, header))
    return path, notes

"""Sweep results: runs.csv (one row per finished run, streamed), the summary and the figures."""

from __future__ import annotations

import csv
import json
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from trirotor.scenario import AXES
from trirotor.sweep_spec import METRICS, PlannedRun, Sweep, format_value

# --------------------------------------------------------------------------------------------
# The results folder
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


def read_runs(path: Path, columns: list[str] | None = None) -> list[dict[str, str]]:
    """The complete rows of a runs.csv (a row cut short by an interruption is dropped)."""
    if not path.is_file():
        return []
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None:
            return []
        if columns is not None and header != columns:
            raise ValueError("its columns differ from this sweep's")
        rows = []
        for rec in reader:
            if len(rec) != len(header):
                continue
            row = dict(zip(header, rec))
            if not row["run_id"].isdigit() or row["status"] == "":
                continue
            rows.append(row)
    return rows


class RunsWriter:
    """runs.csv, one row per finished run, flushed as each arrives."""

    def __init__(self, path: Path, columns: list[str], keep: list[dict[str, str]] | None = None):
        self.path = path
        self.columns = columns
        tmp = path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=columns)
            w.writeheader()
            for row in keep or []:
                w.writerow(row)
        os.replace(tmp, path)
        self._fh = open(path, "a", newline="", encoding="utf-8")
        self._w = csv.DictWriter(self._fh, fieldnames=columns)

    def write(self, row: dict[str, str]) -> None:
        self._w.writerow(row)
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()


# --------------------------------------------------------------------------------------------
# Summary and figures
# --------------------------------------------------------------------------------------------

def _num(s: str) -> float | None:
    if s == "":
        return None
    try:
        v = float(s)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def _criteria(sweep: Sweep) -> list[tuple[str, str, float | None, float | None]]:
    sc = sweep._base_scenario
    return [(c.metric, c.axis, c.min, c.max) for c in sc.criteria] if sc is not None else []


def summarize(sweep: Sweep, rows: list[dict[str, str]], wall_time: float = 0.0, ran: int = 0,
              n_worst: int = 3) -> dict[str, Any]:
    """Pass rate, percentiles of each metric (runs that finished), the worst runs per criterion."""
    n = len(rows)
    status_counts: dict[str, int] = {}
    for r in rows:
        status_counts[r["status"]] = status_counts.get(r["status"], 0) + 1
    passed = sum(r["passed"] == "True" for r in rows)
    ok_rows = [r for r in rows if r["status"] == "ok"]
    dims = [d.column for d in sweep.dimension]

    metrics: dict[str, Any] = {}
    for m in METRICS:
        for a in AXES:
            col = f"{m}.{a}"
            vals = np.array([v for v in (_num(r[col]) for r in ok_rows) if v is not None])
            if len(vals) == 0:
                metrics[col] = {"n": 0}
                continue
            q = np.percentile(vals, [0, 5, 25, 50, 75, 95, 100])
            metrics[col] = {"n": int(len(vals)), "mean": float(vals.mean()),
                            **dict(zip(("min", "p5", "p25", "p50", "p75", "p95", "max"), map(float, q)))}

    def brief(r: dict[str, str], col: str | None = None) -> dict[str, Any]:
        out: dict[str, Any] = {"run_id": int(r["run_id"]), "status": r["status"]}
        if col is not None:
            out[col] = _num(r[col])
        out.update({d: r[d] for d in dims})
        return out

    crit_out, worst = [], []
    crits = _criteria(sweep)
    for metric, axis, lo, hi in crits:
        col, label = f"{metric}.{axis}", f"{metric}.{axis}"
        n_pass = sum(1 for r in rows if r["status"] == "ok" and label not in r["failed"].split(";"))
        crit_out.append({"metric": metric, "axis": axis, "min": lo, "max": hi, "passed": n_pass,
                         "pass_rate": n_pass / n if n else None})
        sign = 1.0 if hi is not None else -1.0  # worst = largest for an upper bound, else smallest

        def badness(r: dict[str, str]) -> float:
            v = _num(r[col])
            return math.inf if v is None else sign * v

        ranked = sorted(ok_rows, key=badness, reverse=True)[:n_worst]
        worst.append({"criterion": f"{col} {'<= ' + format(hi, 'g') if hi is not None else '>= ' + format(lo, 'g')}",
                      "runs": [brief(r, col) for r in ranked]})
    if not crits:
        for a in AXES:
            col = f"rms_error.{a}"
            ranked = sorted(ok_rows, key=lambda r: -(_num(r[col]) or math.inf))[:n_worst]
            worst.append({"criterion": f"largest {col}", "runs": [brief(r, col) for r in ranked]})
    unfinished = [dict(brief(r), message=r["message"]) for r in rows if r["status"] != "ok"]
    sim_wall = [v for v in (_num(r["wall_time"]) for r in rows) if v is not None]
    return {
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
        "not_finished": unfinished[:50],
        "not_finished_count": len(unfinished),
        "wall_time_s": wall_time,
        "throughput_runs_per_s": ran / wall_time if wall_time > 0 and ran else None,
        "mean_run_wall_time_s": float(np.mean(sim_wall)) if sim_wall else None,
    }


def format_summary(summary: dict[str, Any], outdir: Path | None = None) -> str:
    """The printed summary."""
    s = summary
    lines = [f"== sweep {s['sweep']}: {s['runs_recorded']}/{s['runs_total']} runs recorded, "
             f"{s['passed']} passed ({100 * (s['pass_rate'] or 0):.1f} %)"]
    lines.append("   status: " + ", ".join(f"{k} {v}" for k, v in sorted(s["status_counts"].items())))
    if s["throughput_runs_per_s"]:
        lines.append(f"   {s['runs_this_session']} runs in {s['wall_time_s']:.1f} s "
                     f"({s['throughput_runs_per_s']:.2f} runs/s)")
    if s["criteria"]:
        lines.append(f"   {'criterion':<26} {'pass rate':>9} {'p5':>11} {'p50':>11} {'p95':>11} {'worst':>11}")
        for c in s["criteria"]:
            col = f"{c['metric']}.{c['axis']}"
            st = s["metrics"].get(col, {})
            bound = f"<= {c['max']:g}" if c["max"] is not None else f">= {c['min']:g}"
            worst = st.get("max") if c["max"] is not None else st.get("min")

            def g(x):
                return f"{x:11.4g}" if isinstance(x, float) else f"{'-':>11}"

            lines.append(f"   {col + ' ' + bound:<26} {100 * (c['pass_rate'] or 0):8.1f}% "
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


def write_figures(sweep: Sweep, rows: list[dict[str, str]], outdir: Path) -> list[str]:
    """Histograms of the criteria metrics (and rms_error) and each metric against each drawn value."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return []
    metrics = _plot_metrics(sweep)
    written: list[str] = []
    for m in metrics:
        fig, axs = plt.subplots(1, 3, figsize=(11, 3.2), constrained_layout=True)
        for ax, a in zip(axs, AXES):
            vals = [v for v in (_num(r[f"{m}.{a}"]) for r in ok) if v is not None]
            if vals:
                ax.hist(vals, bins=min(30, max(5, len(vals) // 3)), color="tab:blue", alpha=0.8)
            ax.set_title(f"{m} ({a})")
            ax.set_xlabel(m)
        axs[0].set_ylabel("runs")
        fig.suptitle(f"{sweep.name}: {len(ok)} finished runs")
        name = f"hist_{m}.png"
        fig.savefig(outdir / name, dpi=90)
        plt.close(fig)
        written.append(name)
    for d in sweep.dimension:
        if d.seeds:
            continue
        xs = [_num(r[d.column]) for r in ok]
        if any(x is None for x in xs):
            continue  # non-numeric grid values
        fig, axs = plt.subplots(len(metrics), 3, figsize=(11, 2.6 * len(metrics)), squeeze=False,
                                constrained_layout=True)
        for i, m in enumerate(metrics):
            for j, a in enumerate(AXES):
                ax = axs[i][j]
                for passed, color, mk in (("True", "tab:green", "o"), ("False", "tab:red", "x")):
                    pts = [(x, _num(r[f"{m}.{a}"])) for x, r in zip(xs, ok) if r["passed"] == passed]
                    pts = [p for p in pts if p[1] is not None]
                    if pts:
                        ax.scatter(*zip(*pts), s=12, c=color, marker=mk,
                                   label="passed" if passed == "True" else "failed")
                ax.set_title(f"{m} ({a})", fontsize=9)
                if i == len(metrics) - 1:
                    ax.set_xlabel(d.column + (" (factor)" if d.relative else ""))
        axs[0][0].legend(fontsize=8)
        safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", d.column)
        name = f"vs_{safe}.png"
        fig.savefig(outdir / name, dpi=80)
        plt.close(fig)
        written.append(name)
    return written

"""The outputs of ``trirotor falsify`` in ``<out>/<name>/``: ``counterexample.toml`` (the worst point
as a plain scenario: ``trirotor run`` of it gives the same robustness bit for bit),
``evaluations.csv`` (every point and its robustness, in evaluation order), ``summary.json``
(``best_robustness``, ``falsified``, ``evaluations``, ``seed``, the optimiser and its settings),
``convergence.png`` (the best robustness so far against the number of simulations) and
``report.md`` / ``report.html``.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from trirotor.errors import WriteError
from trirotor.outputs.report import versions
from trirotor.outputs.sweep_report import scenario_toml
from trirotor.spec.falsification import EVALUATION_COLUMNS, Falsification
from trirotor.spec.sweep_spec import table_dicts

#: What the optimiser is told for an evaluation whose robustness is undefined: below any real
#: robustness for a run that ended early (a violation), above any for a point without a run.
UNDEFINED_ROBUSTNESS = -1e9
NO_RUN_ROBUSTNESS = 1e9

__all__ = ["Evaluation", "Search", "UNDEFINED_ROBUSTNESS", "write_falsification", "verdict_text", "summary"]
@dataclass
class Evaluation:
    """One simulation of a search: its point (one value per dimension, as written in the file:
    factors for relative dimensions), the objective's robustness (None = undefined), whether the
    objective was violated, and the run's status."""

    index: int
    batch: int
    point: list[float]  # as written in the file (factors for relative dimensions)
    robustness: float | None
    violated: bool
    status: str
    message: str
    engine: str
    wall_time: float

    @property
    def value(self) -> float:
        """What the optimiser is told."""
        if self.robustness is not None:
            return self.robustness
        return UNDEFINED_ROBUSTNESS if self.violated else NO_RUN_ROBUSTNESS


@dataclass
class Search:
    """The outcome of a falsification: every evaluation in order, and the optimiser's settings."""

    falsification: Falsification
    optimizer: str
    seed: int
    evaluations: list[Evaluation] = field(default_factory=list)
    settings: dict[str, Any] = field(default_factory=dict)
    wall_time: float = 0.0

    @property
    def worst(self) -> Evaluation | None:
        """The evaluation of lowest robustness (a violation whose robustness is undefined first);
        None without an evaluation that ran."""
        ran = [e for e in self.evaluations if e.violated or e.robustness is not None]
        return min(ran, key=lambda e: (e.value, e.index), default=None)

    @property
    def falsified(self) -> bool:
        return any(e.violated for e in self.evaluations)

    @property
    def first_violation(self) -> int | None:
        """1-based number of the first violating simulation, None when there is none."""
        return next((e.index + 1 for e in self.evaluations if e.violated), None)

    def best_so_far(self) -> list[float | None]:
        best, out = math.inf, []
        for e in self.evaluations:
            if e.robustness is not None:
                best = min(best, e.robustness)
            out.append(None if math.isinf(best) else best)
        return out




# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------

def best_robustness(search: Search) -> float | None:
    """The robustness of the worst point (None when it is undefined: a run that ended early, or
    no evaluation ran)."""
    worst = search.worst
    return None if worst is None else worst.robustness


def verdict_text(search: Search) -> str:
    """The plain verdict: falsified (where, after how many simulations) or not, with the best robustness."""
    fal = search.falsification
    best = best_robustness(search)
    rob = f"{best:+.6g}" if best is not None else (
        f"undefined: {search.worst.message}" if search.worst is not None else "undefined: nothing ran")
    n = len(search.evaluations)
    worst = search.worst
    where = "" if worst is None else ", ".join(f"{c} = {v:.6g}" for c, v in zip(fal.columns, worst.point))
    problems = sum(e.status in ("invalid", "error") for e in search.evaluations)
    tail = f"; {problems} evaluations could not run (see evaluations.csv)" if problems else ""
    if search.falsified:
        return (f"FALSIFIED: {fal.objective!r} is violated at {where} (robustness {rob}); first violation at "
                f"simulation {search.first_violation} of {n}{tail}")
    return (f"NOT FALSIFIED: no violation of {fal.objective!r} in {n} simulations; the best robustness found is "
            f"{rob} at {where} (a search, not a proof){tail}")


def summary(search: Search) -> dict[str, Any]:
    """What summary.json holds."""
    fal = search.falsification
    worst = search.worst
    return {
        "falsification": fal.name, "file": str(fal.path), "base": str(fal.base_path), "objective": fal.objective,
        "objective_kind": fal.objective_kind[0], "falsified": search.falsified,
        "best_robustness": best_robustness(search), "evaluations": len(search.evaluations),
        "first_violation": search.first_violation, "budget": fal.budget, "seed": search.seed,
        "optimizer": search.optimizer, "optimizer_settings": search.settings, "batch": fal.batch,
        "stop_at_violation": fal.stop_at_violation, "engine": fal.engine,
        "engines_used": sorted({e.engine for e in search.evaluations if e.engine}),
        "worst_point": None if worst is None else dict(zip(fal.columns, worst.point)),
        "worst_status": None if worst is None else worst.status,
        "worst_applied": None if worst is None else fal.applied(worst.point),
        "dimensions": [{"column": d.column, "path": d.path, "low": d.uniform.low, "high": d.uniform.high,
                        "relative": d.relative} for d in fal.dimension],
        "not_run": sum(e.status in ("invalid", "error") for e in search.evaluations),
        "verdict": verdict_text(search), "wall_time_s": search.wall_time, "versions": versions(),
    }


def evaluations_csv(search: Search) -> str:
    """evaluations.csv: one row per simulation in order (robustness in round-trip form)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = list(EVALUATION_COLUMNS)
    w.writerow(cols[:2] + search.falsification.columns + cols[2:])
    for e in search.evaluations:
        w.writerow([e.index, e.batch, *map(repr, e.point), "" if e.robustness is None else repr(e.robustness),
                    str(e.violated).lower(), e.status, e.engine, f"{e.wall_time:.4f}", e.message])
    return buf.getvalue()


def counterexample_data(search: Search) -> dict[str, Any] | None:
    """The worst point as a plain scenario dict (table files made absolute), or None."""
    worst = search.worst
    if worst is None:
        return None
    fal = search.falsification
    data = fal.scenario_data(worst.point, name=f"{fal.name}_counterexample" if search.falsified
                             else f"{fal.name}_worst")
    folder = fal.base_path.parent
    for t in table_dicts(data):
        p = Path(t["file"]).expanduser()
        if not p.is_absolute():
            t["file"] = str((folder / p).resolve())
    where = ", ".join(f"{d.path} = {v!r}" for d, v in zip(fal.dimension, worst.point))
    what = "violates" if worst.violated else "comes closest to violating"
    rob = "undefined" if worst.robustness is None else repr(worst.robustness)
    data["description"] = (f"The point of {fal.path.name} that {what} {fal.objective!r} (robustness {rob}), "
                           f"found at simulation {worst.index + 1} by {search.optimizer} (seed {search.seed}): "
                           f"{where}.\n\n" + str(data.get("description", "")).strip())
    return data


def _convergence_figure(search: Search, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4))
    n = [e.index + 1 for e in search.evaluations]
    each = [e.robustness for e in search.evaluations]
    ax.plot([k for k, r in zip(n, each) if r is not None], [r for r in each if r is not None], ".",
            color="0.6", ms=4, label="each simulation")
    best = search.best_so_far()
    ax.step([k for k, b in zip(n, best) if b is not None], [b for b in best if b is not None], where="post",
            color="C0", lw=2, label="best so far")
    ax.axhline(0.0, color="C3", lw=1, ls="--", label="violation below 0")
    if search.first_violation is not None:
        ax.axvline(search.first_violation, color="C3", lw=1, ls=":", label="first violation")
    ax.set_xlabel("simulations")
    ax.set_ylabel(f"robustness of {search.falsification.objective}")
    ax.set_title(f"{search.falsification.name}: {search.optimizer}, seed {search.seed}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _report_md(search: Search, summ: dict[str, Any]) -> str:
    fal = search.falsification
    lines = [f"# Falsification {fal.name}", "", f"**{summ['verdict']}**", "", fal.description.strip(), "",
             "## Search", "", "| setting | value |", "|---|---|"]
    rows = [("objective", f"{fal.objective} ({fal.objective_kind[0]} of {fal.base_path.name})"),
            ("best robustness", "undefined" if summ["best_robustness"] is None else repr(summ["best_robustness"])),
            ("simulations", f"{summ['evaluations']} of a budget of {fal.budget}"),
            ("first violation", summ["first_violation"] or "none"),
            ("optimiser", f"{search.optimizer}: " + ", ".join(f"{k} = {v}" for k, v in search.settings.items())),
            ("seed", search.seed), ("batch", fal.batch), ("engine", ", ".join(summ["engines_used"]) or "-"),
            ("wall time", f"{search.wall_time:.1f} s")]
    lines += [f"| {k} | {v} |" for k, v in rows]
    lines += ["", "## The box and the worst point", "", "| dimension | path | low | high | worst point |",
              "|---|---|---|---|---|"]
    worst = summ["worst_point"] or {}
    for d in summ["dimensions"]:
        lines.append(f"| {d['column']} | {d['path']}{' (factor)' if d['relative'] else ''} | {d['low']:g} | "
                     f"{d['high']:g} | {worst.get(d['column'], float('nan')):.6g} |")
    lines += ["", "`counterexample.toml` is that point as a plain scenario: `trirotor run counterexample.toml` "
              "gives the same robustness bit for bit.", "", "## Convergence", "", "![convergence](convergence.png)", ""]
    return "\n".join(lines)


def _report_html(md: str, figure: Path, title: str) -> str:
    """report.md as one self-contained page: its tables as HTML tables, the figure embedded."""
    import base64
    import html

    e = html.escape
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">', f"<title>{e(title)}</title>",
             "<style>body{font-family:sans-serif;margin:2em;max-width:80em}table{border-collapse:collapse}"
             "td,th{border:1px solid #bbb;padding:3px 8px;font-size:90%;text-align:left}th{background:#eee}"
             "img{max-width:100%}</style></head><body>"]
    table: list[list[str]] = []

    def flush() -> None:
        if table:
            head, *body = table
            parts.append("<table><tr>" + "".join(f"<th>{e(c)}</th>" for c in head) + "</tr>"
                         + "".join("<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in body)
                         + "</table>")
            table.clear()

    for line in md.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if not all(set(c) <= {"-"} for c in cells):
                table.append(cells)
            continue
        flush()
        if line.startswith("!["):
            data = base64.b64encode(figure.read_bytes()).decode("ascii")
            parts.append(f'<img alt="convergence" src="data:image/png;base64,{data}">')
        elif line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            parts.append(f"<h{level}>{e(line.lstrip('#').strip())}</h{level}>")
        elif line.strip():
            parts.append(f"<p>{e(line.strip('*'))}</p>")
    flush()
    return "\n".join(parts + ["</body></html>"]) + "\n"


def write_falsification(search: Search, outdir: Path) -> list[Path]:
    """Write every output of a search into ``outdir`` (which exists). Raises WriteError."""
    summ = summary(search)
    files = {"evaluations.csv": evaluations_csv(search), "summary.json": json.dumps(summ, indent=2, default=str) + "\n"}
    data = counterexample_data(search)
    if data is not None:
        files["counterexample.toml"] = scenario_toml(data, f"Written by `trirotor falsify {search.falsification.path}`.")
    files["report.md"] = _report_md(search, summ)
    written = []
    try:
        _convergence_figure(search, outdir / "convergence.png")
        written.append(outdir / "convergence.png")
        files["report.html"] = _report_html(files["report.md"], outdir / "convergence.png", search.falsification.name)
        for name, text in files.items():
            (outdir / name).write_text(text, encoding="utf-8")
            written.append(outdir / name)
    except OSError as exc:
        raise WriteError(f"cannot write the results in {outdir}: {exc}") from None
    return written

"""``trirotor compare``: several controllers on the identical scenario, side by side.

Each controller runs the same scenario file (same plant, references, disturbances, seeds, solver,
criteria) with only ``[controller]`` replaced, through the one evaluation path, and writes its own
complete results (``<output>/<scenario>/compare/<label>/``, as ``trirotor run`` would) next to
``comparison.csv`` (one row per controller, axis and metric), ``comparison.md`` (the table and the
overlay figures) and the overlay PNGs of tracking errors, torques and thrusts.

Controllers are named on the command line (``--controller NAME[:param=value,...]``) or in the
scenario's ``[compare]`` table (``controllers = ["pid", "super_twisting:k1=3.0"]``); NAME is
``scenario`` (the scenario's own controller, with parameter overrides), a shipped baseline
(``smc_tde``, ``boundary_layer``, ``classical_smc``, ``pid``, ``super_twisting``) or any plugin
``package.module:Class``. The scenario's own controller always runs first. A shipped baseline gets
the scenario's nominal inertias (``[controller.nominal]`` Ix, Iy, Iz) unless its parameters say
otherwise, so that a model-mismatch scenario mismatches every controller alike.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import csv
import hashlib
import math
import os
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from trirotor.errors import EXIT_FAIL, EXIT_PASS, BadInput, WriteError
from trirotor.analysis.evaluate import RunResult, evaluate, prepare
from trirotor.sim.master import Simulator
from trirotor.fmi.plant import resolve_fmu
from trirotor.outputs.lock import FolderLock, ResultsFolder, check_folder_slot, remove
from trirotor.outputs.report import write_outputs
from trirotor.spec.scenario import AXES, METRIC_UNITS, SWEEP_KIND, ScenarioError, parse_scenario, read_toml
from trirotor.spec.schema import check_folder_name, did_you_mean
from trirotor.analysis.spectra import CHATTER_CUTOFF_HZ, rms_above

#: Short names of the shipped baselines (trirotor_control.baselines, docs/baselines.md).
BASELINES = {
    "smc_tde": "trirotor_control.baselines:SmcTde",
    "boundary_layer": "trirotor_control.baselines:SmcTdeBoundaryLayer",
    "classical_smc": "trirotor_control.baselines:ClassicalSmc",
    "pid": "trirotor_control.baselines:CascadedPid",
    "super_twisting": "trirotor_control.baselines:SuperTwistingTde",
}
#: The table's metrics, in order; hf_torque_rms is the frequency-domain chattering measure.
TABLE_METRICS = ("rms_error", "max_error", "settling_time", "reaching_time", "control_tv",
                 "hf_torque_rms", "peak_torque", "h_error_rms")
UNITS = {**METRIC_UNITS, "hf_torque_rms": "N m"}


@dataclass(frozen=True)
class Contender:
    """One controller of a comparison: its label, its ``[controller]`` table and its folder (the
    label as a folder name, made distinct from every other contender's by :func:`contenders`)."""

    label: str
    controller: dict[str, Any]
    folder_name: str = ""

    @property
    def folder(self) -> str:
        """The folder (and scenario) name of this contender's results."""
        return self.folder_name or label_folder(self.label)


#: Names in the comparison folder that a contender's folder must not take (its files, and the
#: .partial / .previous / .lock names a folder's writer uses beside it).
_RESERVED = ("comparison.csv", "comparison.md", "errors.png", "torques.png", "thrusts.png")
_AUX = (".partial", ".previous", ".lock")
_FOLDER_MAX = 100


def label_folder(label: str) -> str:
    """A label as a folder name: characters other than letters, digits, '_', '-', '.' become '_';
    a long one is cut and given a digest of the whole label, so that two long labels stay apart."""
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", label).strip(".") or "controller"
    if len(name) > _FOLDER_MAX:
        name = name[: _FOLDER_MAX - 13] + "-" + hashlib.sha256(label.encode()).hexdigest()[:12]
    return check_folder_name(name)


def distinct_folders(labels: list[str]) -> list[str]:
    """One folder per label, no two alike (compared case-insensitively, for file systems that fold
    case), none a reserved name or another's .partial/.previous/.lock: a label whose folder is
    taken gets ``-2``, ``-3``, ... (the comparison lists label and folder side by side)."""
    natural = [label_folder(x) for x in labels]
    taken: set[str] = set()
    out = []
    for name in natural:
        candidate, k = name, 1
        while (candidate.casefold() in taken or candidate in _RESERVED or candidate.endswith(_AUX)
               or any(candidate.casefold() == (other + aux).casefold() for other in natural for aux in _AUX)):
            k += 1
            candidate = f"{name}-{k}"
        taken.add(candidate.casefold())
        out.append(candidate)
    return out


def _value(text: str, where: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        raise BadInput(f"{where}: {text!r} is not a TOML value (a number, true/false, a \"string\" "
                       "or a [list])") from None


def parse_contender(spec: str, own: dict[str, Any]) -> Contender:
    """``NAME[:param=value,...]`` -> a Contender; ``own`` is the scenario's ``[controller]``."""
    head, _, rest = spec.partition(":")
    if head in BASELINES or head == "scenario" or not rest:
        name, params = head, rest
    else:  # a plugin reference package.module:Class, then its parameters
        cls, _, params = rest.partition(":")
        name = f"{head}:{cls}"
    overrides: dict[str, Any] = {}
    for item in filter(None, (p.strip() for p in _split_params(params))):
        key, eq, text = item.partition("=")
        if not eq or not key.strip():
            raise BadInput(f"--controller {spec}: {item!r} is not param=value")
        if key.strip() in overrides:  # the last one would win silently, under a label naming it
            raise BadInput(f"--controller {spec}: {key.strip()} is given twice")
        overrides[key.strip()] = _value(text.strip(), f"--controller {spec}: {key.strip()}")
    if name == "scenario":
        return Contender("scenario" + _suffix(overrides), {**copy.deepcopy(own), **overrides})
    ref = BASELINES.get(name, name)
    if ":" not in ref:
        raise BadInput(f"--controller {spec}: unknown controller {name!r}{did_you_mean(name, [*BASELINES, 'scenario'])}; "
                       f"expected scenario, {', '.join(BASELINES)} or package.module:Class")
    params = dict(overrides)
    if name in BASELINES:  # the same model as the scenario's controller: a fair comparison
        for k in ("Ix", "Iy", "Iz"):
            if k in own.get("nominal", {}):
                params.setdefault(k, own["nominal"][k])
    base = {"type": "python", "class": ref, "params": params}
    if "nominal" in own:
        base["nominal"] = copy.deepcopy(own["nominal"])
    return Contender(name.replace(":", ".") + _suffix(overrides), base)


def _split_params(text: str) -> list[str]:
    """Split ``a=1,b=[1, 2],c="x,y"`` at the commas outside brackets and quotes."""
    parts, depth, quote, cur = [], 0, "", ""
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
            continue
        cur += ch
    return parts + [cur]


def _suffix(overrides: dict[str, Any]) -> str:
    return "".join(f"_{k}={v}" for k, v in overrides.items()) if overrides else ""


def contenders(data: dict[str, Any], specs: list[str]) -> list[Contender]:
    """The scenario's own controller, then ``specs`` (or the file's ``[compare] controllers``)."""
    own = data.get("controller", {})
    specs = specs or list(data.get("compare", {}).get("controllers", []))
    out = [Contender("scenario", copy.deepcopy(own))] + [parse_contender(s, own) for s in specs]
    labels = [c.label for c in out]
    dup = sorted({x for x in labels if labels.count(x) > 1})
    if dup:
        raise BadInput(f"the comparison names the same controller twice: {', '.join(dup)}")
    folders = distinct_folders(labels)
    return [Contender(c.label, c.controller, f) for c, f in zip(out, folders)]


def scenario_for(data: dict[str, Any], path: Path, c: Contender):
    """The scenario with only its controller replaced (validated like any file)."""
    d = copy.deepcopy(data)
    d.pop("compare", None)
    d["controller"] = c.controller
    d["name"] = c.folder
    return parse_scenario(d, path)


def table_metrics(res: RunResult) -> dict[str, dict[str, float | None]]:
    """Per axis: the run's metrics plus hf_torque_rms of the applied torque from metrics.start_time."""
    out = {a: {k: res.metrics.get(a, {}).get(k) for k in TABLE_METRICS} for a in AXES}
    if res.data.shape[0]:
        t = res.column("time")
        sel = t >= res.scenario.metrics.start_time - 1e-12
        for a in AXES:
            out[a]["hf_torque_rms"] = rms_above(res.column(f"tau_{a}")[sel], res.scenario.Ts)
    return out


@contextlib.contextmanager
def _atomic(path: Path):
    """A text file written next to ``path`` and renamed over it once complete."""
    tmp = path.with_name(path.name + ".partial")
    with open(tmp, "w", newline="", encoding="utf-8") as fh:
        yield fh
    os.replace(tmp, path)


def criteria_count(res: RunResult) -> str:
    """``met/total`` and how many of the others are undefined (skipped ones are said apart)."""
    skipped = sum(v.skipped for v in res.verdicts)
    met = sum(v.passed and not v.skipped for v in res.verdicts)
    undefined = sum(v.value is None and not v.skipped for v in res.verdicts)
    extra = [f"{undefined} undefined"] * bool(undefined) + [f"{skipped} skipped"] * bool(skipped)
    return f"{met}/{len(res.verdicts) - skipped}" + (f" ({', '.join(extra)})" if extra else "")


def _fmt(v: float | None) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.4g}"


def display_name(c: Contender, res: RunResult) -> str:
    """The contender as figures and tables name it: the scenario's own controller says what it is
    (``scenario (smc_tde)``, ``scenario (pd_feedforward:PdFeedforward)``), never a bare "scenario"."""
    if not c.label.startswith("scenario"):
        return c.label
    ctrl = res.scenario.controller
    what = getattr(ctrl, "class_", None) or getattr(ctrl, "class_name", None) or getattr(ctrl, "type", "?")
    if what == "python":
        what = c.controller.get("class", "python")
    elif what == "fmu":
        what = f"fmu {Path(str(c.controller.get('path', 'SmcTdeController.fmu'))).name}"
    return f"{c.label} ({what})"


#: What the comparison ranks by, as comparison.md states it.
RANK_KEY = ("verdict (PASS first), then criteria met (more first), then the largest of the three "
            "axes' rms_error (smaller first)")


def _worst(res: RunResult, metric: str) -> float:
    m = table_metrics(res)
    vals = [m[a][metric] for a in AXES if m[a][metric] is not None and math.isfinite(m[a][metric])]
    return max(vals) if vals else math.inf


def ranked(results: list[tuple[Contender, RunResult]]) -> list[tuple[Contender, RunResult]]:
    """The contenders best first, by :data:`RANK_KEY` (ties keep the command line's order)."""
    def key(item: tuple[int, tuple[Contender, RunResult]]):
        i, (_, res) = item
        return (not res.passed, -sum(v.passed for v in res.verdicts), _worst(res, "rms_error"), i)

    return [cr for _, cr in sorted(enumerate(results), key=key)]


def write_table(results: list[tuple[Contender, RunResult]], outdir: Path) -> list[dict[str, Any]]:
    """comparison.csv (long form) and the rows it holds."""
    rows = []
    for c, res in results:
        m = table_metrics(res)
        for a in AXES:
            for k in TABLE_METRICS:
                rows.append({"controller": c.label, "axis": a, "metric": k, "unit": UNITS[k], "value": m[a][k],
                             "status": res.status, "passed": res.passed})
    with _atomic(outdir / "comparison.csv") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({**r, "value": "" if r["value"] is None else repr(float(r["value"]))})
    return rows


def write_figures(results: list[tuple[Contender, RunResult]], outdir: Path) -> list[str]:
    """Overlays of the tracking errors, applied torques and thrusts, one line per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plots = (("errors", "tracking error [rad]", lambda r, a: r.column(a) - r.column(f"{a}_ref")),
             ("torques", "applied torque [N m]", lambda r, a: r.column(f"tau_{a}")),
             ("thrusts", "thrust [N]", None))
    names = []
    for name, ylabel, get in plots:
        fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        for i, ax in enumerate(axes):
            for c, r in results:
                if r.data.shape[0] < 2:
                    continue
                y = get(r, AXES[i]) if get else r.column(f"f{i + 1}")
                ax.plot(r.column("time"), y, linewidth=0.9, label=display_name(c, r))
            ax.set_ylabel((AXES[i] if get else f"f{i + 1}") + f": {ylabel}", fontsize=8)
            ax.grid(True, alpha=0.3)
        axes[0].legend(fontsize=7, loc="upper right")
        axes[-1].set_xlabel("time [s]")
        fig.suptitle(f"{results[0][1].scenario.name}: {name} of each controller", fontsize=10)
        fig.tight_layout()
        fig.savefig(outdir / f"{name}.partial.png", dpi=100)
        os.replace(outdir / f"{name}.partial.png", outdir / f"{name}.png")
        plt.close(fig)
        names.append(f"{name}.png")
    return names


def write_report(scenario_name: str, results: list[tuple[Contender, RunResult]], outdir: Path,
                 figures: list[str]) -> None:
    """comparison.md: the verdicts, the table (phi / theta / psi per cell) and the figures."""
    lines = [f"# Comparison on {scenario_name}", "",
             f"Every controller ran the identical scenario (plant, references, disturbances, seeds, "
             f"solver, criteria); only `[controller]` differs. `hf_torque_rms` is the RMS of the applied "
             f"torque above {CHATTER_CUTOFF_HZ:g} Hz (chattering, docs/compare.md). Cells: phi / theta / psi.", "",
             f"Ranked by {RANK_KEY}; the best is marked **best**.", "",
             "| rank | controller | verdict | criteria met | " + " | ".join(f"{k} [{UNITS[k]}]" for k in TABLE_METRICS) + " |",
             "|---|---|---|---|" + "---|" * len(TABLE_METRICS)]
    for i, (c, res) in enumerate(ranked(results), start=1):
        m = table_metrics(res)
        verdict = ("PASS" if res.passed else "FAIL") + ("" if res.status == "ok" else f" ({res.status})")
        cells = [" / ".join(_fmt(m[a][k]) for a in AXES) for k in TABLE_METRICS]
        name = f"**{display_name(c, res)}** (best)" if i == 1 else display_name(c, res)
        lines.append(f"| {i} | {name} | {verdict} | {criteria_count(res)} | " + " | ".join(cells) + " |")
    undefined = [(c, v) for c, res in results for v in res.verdicts if v.value is None]
    lines += ["", "A criterion whose metric the controller does not define (reaching_margin without S and a "
              "stated law, h_error_rms without h_hat) counts as not met, unless it says undefined = \"skip\"."]
    if undefined:
        lines += [""] + [f"- {c.label}: {v.metric} on {v.axis}: {v.outcome()} ({v.value_text()})" for c, v in undefined]
    if any(c.folder != label_folder(c.label) for c, _ in results):
        lines += ["", "Labels whose folder names would coincide were given distinct folders: "
                  + ", ".join(f"{c.label} -> {c.folder}/" for c, _ in results)]
    lines += ["",
              "Each controller's own results (timeseries, metrics.json, report): "
              + ", ".join(f"[{c.label}]({res.scenario.name}/report.md)" for c, res in results), ""]
    for f in figures:
        lines += [f"![{f}]({f})", ""]
    with _atomic(outdir / "comparison.md") as fh:
        fh.write("\n".join(lines))


def run_comparison(path: Path, specs: list[str], output: Path, fmu: Path | None = None,
                   figures: bool = True) -> tuple[list[tuple[Contender, RunResult]], Path]:
    """Run every contender on the scenario at ``path``; write ``<output>/<scenario>/compare/``."""
    data = read_toml(path)
    base = parse_scenario(data, path)  # the scenario itself must be valid first
    cs = contenders(data, specs)
    scenarios = []
    for c in cs:
        try:
            scenarios.append((c, scenario_for(data, path, c)))
        except ScenarioError as exc:
            raise ScenarioError(path, [f"--controller {c.label}: {p}" for p in exc.problems]) from None
    outdir = output / base.name / "compare"
    fmu_path = resolve_fmu(fmu)
    # One writer: the scenario's folder (a run of it replaces the whole tree) and the comparison's.
    with FolderLock(output / base.name), ResultsFolder(outdir, keep=()) as folder, Simulator(fmu_path) as sim:
        for _, sc in scenarios:  # engines built (or refused, exit 2/3) before anything moves
            prepare(sim, sc)
        folder.retire()  # the old comparison is not current while this one runs (compare.previous)
        stage = folder.stage()
        results = []
        for c, sc in scenarios:
            print(f"== {base.name} with {c.label}", flush=True)
            res = evaluate(sim, sc)
            write_outputs(res, stage / sc.name, figures=False, fmu_path=sim.plant_for(sc).fmu_path)
            results.append((c, res))
            print(f"   {'PASS' if res.passed else 'FAIL'} ({res.status}; {res.wall_time:.2f} s)", flush=True)
        try:
            write_table(results, stage)
            figs = write_figures(results, stage) if figures else []
            write_report(base.name, results, stage, figs)
        except OSError as exc:
            raise WriteError(f"cannot write the comparison to {stage}: {exc}") from None
        folder.commit()
    return results, outdir


def run_sweep_comparison(path: Path, specs: list[str], output: Path, fmu: Path | None = None,
                         workers: int | None = None) -> tuple[list[tuple[Contender, dict]], Path]:
    """The sweep at ``path`` once per controller, with the same draws for every one (the same seed
    and dimensions: only ``[controller]`` differs, through the sweep's override), each into
    ``<output>/<sweep>/compare/<label>/``; then comparison.md with pass rates and percentiles."""
    from trirotor.app.sweep_run import run_sweep
    from trirotor.spec.sweep_spec import load_sweep, parse_sweep

    sweep = load_sweep(path)
    data = read_toml(path)
    own = read_toml(sweep.base_path).get("controller", {})
    cs = contenders({"controller": own, "compare": {}}, specs)
    sweeps = []
    for c in cs:
        d = copy.deepcopy(data)
        d.setdefault("override", {})["controller"] = c.controller
        d["name"] = c.folder
        try:
            sweeps.append((c, parse_sweep(d, path)))
        except ScenarioError as exc:
            raise ScenarioError(path, [f"--controller {c.label}: {p}" for p in exc.problems]) from None
    outdir = output / sweep.name / "compare"
    fmu_path = resolve_fmu(fmu)
    results = []
    with FolderLock(outdir):
        check_folder_slot(outdir, "comparison folder")
        for stale in ("comparison.md", "comparison.md.partial"):  # it would describe the old runs
            remove(outdir / stale)
        for c, sw in sweeps:
            print(f"== sweep {sweep.name} with {c.label}: {sw.n_runs} runs", flush=True)
            outcome = run_sweep(sw, outdir / sw.name, fmu_path, workers=workers, figures=False, progress=False)
            results.append((c, outcome.summary))
        try:
            _write_sweep_comparison(sweep.name, results, outdir)
        except OSError as exc:
            raise WriteError(f"cannot write the comparison to {outdir}: {exc}") from None
    return results, outdir


SWEEP_TABLE = ("max_error", "rms_error", "settling_time", "control_tv", "peak_torque")


def _write_sweep_comparison(name: str, results: list[tuple[Contender, dict]], outdir: Path) -> None:
    lines = [f"# Comparison on the sweep {name}", "",
             "Every controller ran the same draws (the sweep's seed and dimensions; only `[controller]` "
             "differs). Cells: the median and the 95th percentile over the finished runs of the largest of "
             "the three axes' values.", "",
             "Ranked by the pass rate (higher first), then the 95th percentile of max_error (smaller "
             "first); the best is marked **best**.", "",
             "| rank | controller | runs passed | " + " | ".join(f"{m} [{UNITS[m]}] p50 / p95" for m in SWEEP_TABLE) + " |",
             "|---|---|---|" + "---|" * len(SWEEP_TABLE)]

    def worst(s: dict, m: str, q: str) -> float | None:
        vals = [x.get(q) for x in (s["metrics"].get(f"{m}.{a}", {}) for a in AXES) if x.get("n")]
        vals = [v for v in vals if v is not None]
        return max(vals) if vals else None

    def key(item: tuple[int, tuple[Contender, dict]]):
        i, (_, s) = item
        p95 = worst(s, "max_error", "p95")
        return (-(s["pass_rate"] or 0.0), math.inf if p95 is None else p95, i)

    for rank, (_, (c, s)) in enumerate(sorted(enumerate(results), key=key), start=1):
        cells = [f"{_fmt(worst(s, m, 'p50'))} / {_fmt(worst(s, m, 'p95'))}" for m in SWEEP_TABLE]
        rate = s["pass_rate"]
        shown = f"**{c.label}** (best)" if rank == 1 else c.label
        lines.append(f"| {rank} | {shown} | {s['passed']}/{s['runs_recorded']} ({100 * (rate or 0):.0f} %) | "
                     + " | ".join(cells) + " |")
    lines += ["", "Each controller's runs: " + ", ".join(f"`{c.label}/runs.csv`" for c, _ in results), ""]
    with _atomic(outdir / "comparison.md") as fh:
        fh.write("\n".join(lines))


def add_compare_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``trirotor compare`` (the parser lives in trirotor.app.cli)."""
    p.add_argument("scenario", type=Path, metavar="SCENARIO_OR_SWEEP",
                   help="a scenario file, or a sweep file: the sweep per controller, with the same draws")
    p.add_argument("--controller", action="append", default=[], metavar="NAME[:param=value,...]",
                   help="a controller to compare (repeatable): scenario, " + ", ".join(BASELINES)
                        + " or package.module:Class")
    p.add_argument("-o", "--output", type=Path, default=Path("results"),
                   help="results folder (default: results); the comparison goes to <output>/<scenario>/compare/")
    p.add_argument("--no-figures", action="store_true", help="skip the overlay PNG figures")
    p.add_argument("--fmu", type=Path, default=None, help="use this FMU instead of building ours")
    p.add_argument("--workers", type=int, default=None, help="local Dask workers for a sweep (default: one per core)")


def cmd_compare(args: argparse.Namespace) -> int:
    """0 every controller passed the scenario's criteria, 1 some did not, 2 bad input, 3 FMU, 4 write."""
    if read_toml(args.scenario).get("kind") == SWEEP_KIND:
        sweeps, outdir = run_sweep_comparison(args.scenario, args.controller, args.output, args.fmu, args.workers)
        print((outdir / "comparison.md").read_text())
        return EXIT_PASS if all(s["pass_rate"] == 1.0 for _, s in sweeps) else EXIT_FAIL
    results, outdir = run_comparison(args.scenario, args.controller, args.output, args.fmu,
                                     figures=not args.no_figures)
    order = ranked(results)
    names = [display_name(c, r) + (" *" if i == 0 else "") for i, (c, r) in enumerate(order)]
    width = max(len("controller"), *(len(n) for n in names))
    print(f"\n{'controller':<{width}}  verdict  {'criteria met':<18}" + "  ".join(f"{k:>13}" for k in ("rms_error", "max_error", "hf_torque_rms")))
    for name, (c, res) in zip(names, order):
        m = table_metrics(res)
        worst = [max((m[a][k] for a in AXES if m[a][k] is not None), default=None)
                 for k in ("rms_error", "max_error", "hf_torque_rms")]
        print(f"{name:<{width}}  {'PASS' if res.passed else 'FAIL':<7}  {criteria_count(res):<18}"
              + "  ".join(f"{_fmt(v):>13}" for v in worst))
    print(f"(* best; ranked by {RANK_KEY}; values: the largest of the three axes; all metrics in "
          f"{outdir / 'comparison.md'})")
    return EXIT_PASS if all(r.passed for _, r in results) else EXIT_FAIL

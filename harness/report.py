"""Writing a run's results: ``timeseries.csv``, ``metrics.json``, figures (PNG) and ``report.md``."""

from __future__ import annotations

import json
import platform
from dataclasses import asdict
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from trirotor.evaluate import RunResult
from trirotor.metrics import METRIC_UNITS, bound_17_applicability, verdict_table
from trirotor.scenario import AXES

FIGURES = {
    "disturbance": "Applied disturbance on each axis (cf. the paper's Fig. 4)",
    "angles": "Euler angles against their references (cf. Figs. 5 and 7)",
    "tracking_error": "Tracking error (cf. Fig. 8)",
    "torques": "Control torques applied to the plant (cf. Figs. 6 and 9)",
    "sliding_surface": "Sliding surfaces S_i",
    "h_hat": "TDE estimate h_hat against the applied h",
}


def versions() -> dict[str, str]:
    """Versions of the interpreter and the packages a result depends on."""
    out = {"python": platform.python_version()}
    for dist in ("trirotor", "fmpy", "numpy", "scipy", "pydantic", "matplotlib"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def result_summary(result: RunResult) -> dict[str, Any]:
    """The JSON-serialisable summary of a run (what ``metrics.json`` holds)."""
    sc = result.scenario
    return {
        "scenario": sc.name,
        "status": result.status,
        "message": result.message,
        "passed": result.passed,
        "t_end": result.t_end,
        "wall_time_s": result.wall_time,
        "real_time_factor": (result.t_end / result.wall_time) if result.wall_time > 0 else None,
        "metrics": result.metrics,
        "metric_units": METRIC_UNITS,
        "reaching_bound_note": bound_17_applicability(sc) or "bound (17) applies",
        "criteria": [asdict(v) for v in result.verdicts],
        "scenario_spec": sc.model_dump(mode="json"),
        "fmu_sha256": result.fmu_sha256,
        "versions": versions(),
    }


def write_timeseries(result: RunResult, path: Path) -> None:
    """One row per sample t_k; u_k (torques, thrusts) is what is applied on [t_k, t_k+Ts)."""
    np.savetxt(path, result.data, delimiter=",", header=",".join(result.columns), comments="", fmt="%.10g")


def write_figures(result: RunResult, outdir: Path) -> list[Path]:
    """PNG figures in the spirit of the paper's Figs. 4-9, plus S and h_hat against h."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    col = result.column
    t = col("time")
    paths = []

    def three(name: str, series, ylabel: str, title: str) -> None:
        fig, axes = plt.subplots(3, 1, figsize=(7, 6.5), sharex=True)
        for i, (ax, axis) in enumerate(zip(axes, AXES)):
            for label, y, style in series(axis):
                ax.plot(t, y, style, label=label, linewidth=1.0)
            ax.set_ylabel(f"{axis}: {ylabel}")
            ax.grid(True, alpha=0.3)
            ax.legend(loc="upper right", fontsize=8)
        axes[-1].set_xlabel("time [s]")
        fig.suptitle(f"{result.scenario.name}: {title}", fontsize=10)
        fig.tight_layout()
        p = outdir / f"{name}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)

    three("disturbance", lambda a: [(f"h_{a} [rad/s^2]", col(f"h_{a}"), "-"),
                                    (f"tau_d_{a} [N m]", col(f"tau_d_{a}"), "--")],
          "disturbance", FIGURES["disturbance"])
    three("angles", lambda a: [(f"{a}", col(a), "-"), (f"{a}_ref", col(f"{a}_ref"), "--")],
          "[rad]", FIGURES["angles"])
    three("tracking_error", lambda a: [(f"e_{a}", col(a) - col(f"{a}_ref"), "-")],
          "error [rad]", FIGURES["tracking_error"])
    three("torques", lambda a: [(f"tau_{a}", col(f"tau_{a}"), "-")], "[N m]", FIGURES["torques"])
    three("sliding_surface", lambda a: [(f"S_{a}", col(f"S_{a}"), "-")], "S [rad/s]",
          FIGURES["sliding_surface"])
    three("h_hat", lambda a: [(f"h_{a}", col(f"h_{a}"), "-"), (f"h_hat_{a}", col(f"h_hat_{a}"), "--")],
          "[rad/s^2]", FIGURES["h_hat"])
    return paths


def write_report(result: RunResult, outdir: Path, figures: list[Path]) -> Path:
    """A Markdown report tying the numbers and the figures together."""
    sc = result.scenario
    lines = [f"# {sc.name}", "", sc.description.strip() or "(no description)", "",
             f"- status: **{result.status}**" + (f" ({result.message})" if result.message else ""),
             f"- verdict: **{'PASS' if result.passed else 'FAIL'}**",
             f"- simulated {result.t_end:g} s at Ts = {sc.Ts:g} s in {result.wall_time:.3f} s wall time",
             f"- FMU sha256: `{result.fmu_sha256}`",
             f"- reaching-time bound (17): {bound_17_applicability(sc) or 'applies'}",
             "", "## Criteria", "", "```",
             verdict_table(result.verdicts, result.status, result.message), "```", "", "## Metrics", "",
             "| metric | unit | " + " | ".join(AXES) + " |", "|---|---|" + "---|" * len(AXES)]
    for name, unit in METRIC_UNITS.items():
        vals = []
        for axis in AXES:
            v = result.metrics.get(axis, {}).get(name)
            vals.append("-" if v is None else f"{v:.4g}")
        lines.append(f"| {name} | {unit} | " + " | ".join(vals) + " |")
    lines += ["", "## Figures", ""]
    for p in figures:
        lines += [f"### {FIGURES.get(p.stem, p.stem)}", "", f"![{p.stem}]({p.name})", ""]
    path = outdir / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


def write_outputs(result: RunResult, outdir: Path, figures: bool = True) -> Path:
    """Write everything for one run into ``outdir`` (created); returns the folder."""
    outdir.mkdir(parents=True, exist_ok=True)
    write_timeseries(result, outdir / "timeseries.csv")
    (outdir / "metrics.json").write_text(json.dumps(result_summary(result), indent=2), encoding="utf-8")
    figs = write_figures(result, outdir) if figures and result.data.shape[0] > 1 else []
    write_report(result, outdir, figs)
    return outdir

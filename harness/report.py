"""Writing a run's results: ``timeseries.csv``, ``metrics.json``, figures (PNG) and ``report.md``."""

from __future__ import annotations

import contextlib
import json
import os
import platform
import shutil
import time
from dataclasses import asdict
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from trirotor.errors import BadInput, WriteError
from trirotor.evaluate import RunResult
from trirotor.master import COLUMN_INFO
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
        unit, what = COLUMN_INFO.get(name, ("(the controller's)", "telemetry declared by the controller"))
        cols.append({"name": name, "unit": unit, "description": what})
    return {"file": "timeseries.csv", "rows": "one per sample t_k = k Ts",
            "numbers": "shortest round-trip decimal form: they read back as the same doubles",
            "empty cell": "no data", "columns": cols}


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


def write_outputs(result: RunResult, outdir: Path, figures: bool = True,
                  folder: "ResultsFolder | None" = None) -> Path:
    """Write everything for one run into ``outdir`` atomically (see :class:`ResultsFolder`): the
    files go to ``<outdir>.partial`` and the folder is renamed into place once complete. ``folder``:
    the ResultsFolder of ``outdir`` when the caller already holds its lock. Raises WriteError
    (exit 4) when the disk refuses, BadInput when another process holds the lock. Returns ``outdir``."""
    with contextlib.nullcontext(folder) if folder is not None else ResultsFolder(outdir) as folder:
        stage = folder.stage()
        try:
            write_timeseries(result, stage / "timeseries.csv")
            (stage / "metrics.json").write_text(json.dumps(result_summary(result), indent=2), encoding="utf-8")
            figs = write_figures(result, stage) if figures and result.data.shape[0] > 1 else []
            write_report(result, stage, figs)
        except OSError as exc:
            raise WriteError(f"cannot write the results of {result.scenario.name} to {stage}: {exc}") from None
        folder.commit()
    return outdir


class ResultsFolder:
    """One run's results folder ``<parent>/<name>``, written so that it is never half done:

    - ``<name>.lock`` holds the writer's pid while it works: a second process refuses (BadInput)
      unless that pid is gone (a stale lock is taken over);
    - :meth:`retire` renames an existing ``<name>`` to ``<name>.previous`` before the run starts, so
      that an interrupted run never leaves the old result looking current;
    - the new files go to ``<name>.partial``; :meth:`commit` renames it to ``<name>`` and removes
      ``<name>.previous``. Interrupted: ``<name>.partial`` and ``<name>.previous`` stay, named as what
      they are.
    """

    def __init__(self, outdir: Path) -> None:
        self.outdir = Path(outdir)
        self.lock = self.outdir.with_name(self.outdir.name + ".lock")
        self.partial = self.outdir.with_name(self.outdir.name + ".partial")
        self.previous = self.outdir.with_name(self.outdir.name + ".previous")
        self._held = False

    def __enter__(self) -> "ResultsFolder":
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def acquire(self) -> None:
        """Take the lock (idempotent for this object)."""
        if self._held:
            return
        try:
            self.outdir.parent.mkdir(parents=True, exist_ok=True)
            self._create_lock()
        except FileExistsError:
            owner = _lock_owner(self.lock)
            if (owner is not None and _alive(owner)) or (owner is None and _young(self.lock)):
                raise BadInput(f"{self.outdir}: another trirotor process (pid {owner}) is writing these "
                               f"results ({self.lock} exists); wait for it or choose another -o") from None
            self.lock.unlink(missing_ok=True)  # stale: its owner is gone
            self._create_lock()
        except OSError as exc:
            raise WriteError(f"cannot write to {self.outdir.parent}: {exc}") from None
        self._held = True

    def _create_lock(self) -> None:
        fd = os.open(self.lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        with os.fdopen(fd, "w") as fh:
            fh.write(f"{os.getpid()}\n")

    def release(self) -> None:
        if self._held:
            self.lock.unlink(missing_ok=True)
            self._held = False

    def retire(self) -> None:
        """Mark an existing result as not current: ``<name>`` -> ``<name>.previous``."""
        if self.outdir.exists():
            try:
                _remove(self.previous)
                os.replace(self.outdir, self.previous)
            except OSError as exc:
                raise WriteError(f"cannot move the previous results {self.outdir} aside: {exc}") from None

    def stage(self) -> Path:
        """A fresh, empty ``<name>.partial`` to write into."""
        try:
            _remove(self.partial)
            self.partial.mkdir(parents=True)
        except OSError as exc:
            raise WriteError(f"cannot create {self.partial}: {exc}") from None
        return self.partial

    def commit(self) -> None:
        """``<name>.partial`` becomes ``<name>``; the previous result is removed."""
        try:
            self.retire()
            os.replace(self.partial, self.outdir)
            _remove(self.previous)
        except OSError as exc:
            raise WriteError(f"cannot move {self.partial} into place: {exc}") from None


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()


def _lock_owner(lock: Path) -> int | None:
    try:
        return int(lock.read_text().strip())
    except (OSError, ValueError):
        return None


def _young(lock: Path, seconds: float = 10.0) -> bool:
    """A lock file without a pid yet may be being written right now."""
    try:
        return time.time() - lock.stat().st_mtime < seconds
    except OSError:
        return False


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True

"""Sweeps on Dask: the worker side, the results folder, and the run of a whole sweep.

Execution: one task per run. Only paths, dicts and numbers cross process boundaries; each worker
process keeps one :class:`trirotor.master.Simulator` per FMU (path, sha256) and reuses it (the
Simulator resets the FMU instance at every run). Results stream to ``runs.csv`` as they arrive
(flushed per row), so an interrupted sweep loses nothing and ``--resume`` redoes only what is
missing; a worker killed mid-run is replaced by Dask and its task rescheduled.
"""

from __future__ import annotations

import argparse
import atexit
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from fmpy.util import sha256_checksum

from trirotor.errors import EXIT_BUILD, EXIT_FAIL, EXIT_PASS, EXIT_WRITE, BadInput, TrirotorError
from trirotor.plant import resolve_fmu
from trirotor.evaluate import evaluate
from trirotor.master import Simulator
from trirotor.scenario import parse_scenario
from trirotor.sweep_report import RunsWriter, format_summary, read_runs, run_row, summarize, write_figures
from trirotor.sweep_spec import LOST, PlannedRun, Sweep, load_sweep, plan_runs

# --------------------------------------------------------------------------------------------
# The worker side
# --------------------------------------------------------------------------------------------

_SIMULATORS: dict[tuple[str, str], Any] = {}


def _close_simulators() -> None:
    while _SIMULATORS:
        _, sim = _SIMULATORS.popitem()
        try:
            sim.close()
        except Exception:  # pragma: no cover - best effort at exit
            pass


def worker_simulator(fmu_path: str, fmu_sha: str):
    """This process's Simulator for an FMU (loaded once per process and FMU sha256)."""
    key = (fmu_path, fmu_sha)
    sim = _SIMULATORS.get(key)
    if sim is None:
        for old in [k for k in _SIMULATORS if k[0] == fmu_path]:  # the file was rebuilt
            _SIMULATORS.pop(old).close()
        if not _SIMULATORS:
            atexit.register(_close_simulators)
        sim = Simulator(Path(fmu_path))
        if sim.plant.sha256 != fmu_sha:
            sim.close()
            raise RuntimeError(f"the FMU at {fmu_path} on this worker (sha256 {sim.plant.sha256[:12]}) "
                               f"is not the client's ({fmu_sha[:12]}); workers need the same file")
        _SIMULATORS[key] = sim
    return sim


def worker_probe(fmu_path: str, fmu_sha: str) -> dict[str, Any]:
    """Run on every worker before a sweep: import the harness and load the FMU once."""
    worker_simulator(fmu_path, fmu_sha)
    return {"pid": os.getpid()}


def run_task(fmu_path: str, fmu_sha: str, scenario_data: dict, scenario_path: str, run_id: int) -> dict:
    """One run on a worker: parse the scenario dict, simulate, return plain numbers and strings.
    Never raises: an unexpected exception becomes status 'error' with its message."""
    t0 = time.perf_counter()
    try:
        sim = worker_simulator(fmu_path, fmu_sha)
        sc = parse_scenario(scenario_data, scenario_path)
        res = evaluate(sim, sc)
        failed = [f"{v.metric}.{v.axis}" for v in res.verdicts if not v.passed]
        return {"run_id": run_id, "status": res.status, "message": res.message,
                "passed": bool(res.passed), "failed": failed, "wall_time": res.wall_time,
                "t_end": res.t_end, "metrics": res.metrics, "pid": os.getpid()}
    except Exception as exc:  # noqa: BLE001 - recorded, never lost
        return {"run_id": run_id, "status": "error", "message": f"{type(exc).__name__}: {exc}",
                "passed": False, "failed": [], "wall_time": time.perf_counter() - t0, "t_end": 0.0,
                "metrics": {}, "pid": os.getpid()}


# --------------------------------------------------------------------------------------------
# Progress
# --------------------------------------------------------------------------------------------

class Progress:
    """``done / failed / remaining`` on stderr: a live line on a terminal, else about every 10 %."""

    def __init__(self, total: int, already: int = 0, stream=None, enabled: bool = True):
        self.total, self.done, self.failed = total, already, 0
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        self._next = already + max(1, total // 10)

    def update(self, ok: bool) -> None:
        self.done += 1
        self.failed += 0 if ok else 1
        if not self.enabled:
            return
        line = (f"runs: {self.done}/{self.total} done, {self.failed} failed, "
                f"{self.total - self.done} remaining ({time.perf_counter() - self.t0:.1f} s)")
        if self.tty:
            self.stream.write("\r" + line + ("\n" if self.done == self.total else ""))
            self.stream.flush()
        elif self.done >= self._next or self.done == self.total:
            self._next = self.done + max(1, self.total // 10)
            print(line, file=self.stream, flush=True)


# --------------------------------------------------------------------------------------------
# Running
# --------------------------------------------------------------------------------------------

@dataclass
class SweepOutcome:
    outdir: Path
    total: int
    rows: list[dict[str, str]]
    summary: dict[str, Any]
    ran: int = 0
    wall_time: float = 0.0

    @property
    def all_passed(self) -> bool:
        return len(self.rows) == self.total and all(r["passed"] == "True" for r in self.rows)


class SweepRefused(BadInput, ValueError):
    """The results folder holds something this sweep must not overwrite or continue."""


def _prepare_outdir(sweep: Sweep, outdir: Path, resume: bool, fmu_sha: str) -> list[dict[str, str]]:
    """Check/initialise the results folder; returns the rows already finished (for --resume)."""
    outdir.mkdir(parents=True, exist_ok=True)
    runs_csv, manifest = outdir / "runs.csv", outdir / "sweep.json"
    h = sweep.definition_hash()
    keep: list[dict[str, str]] = []
    if resume and runs_csv.exists():
        if not manifest.is_file():
            raise SweepRefused(f"{runs_csv}: cannot resume: {manifest.name} (the sweep's hash) is missing")
        try:
            old = json.loads(manifest.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise SweepRefused(f"{manifest}: unreadable ({exc})") from None
        if old.get("hash") != h:
            raise SweepRefused(
                f"{runs_csv}: cannot resume: it comes from a different sweep definition (hash "
                f"{str(old.get('hash'))[:12]}, this sweep {h[:12]}); the sweep file or its base "
                f"scenario changed. Remove {outdir} or write to another folder with -o.")
        try:
            rows = read_runs(runs_csv, sweep.columns)
        except ValueError as exc:
            raise SweepRefused(f"{runs_csv}: cannot resume: {exc}") from None
        seen: set[int] = set()
        for r in rows:
            rid = int(r["run_id"])
            if r["status"] != LOST and rid < sweep.n_runs and rid not in seen:
                seen.add(rid)
                keep.append(r)
        if old.get("fmu_sha256") not in (None, fmu_sha):
            print(f"warning: {outdir}: the FMU changed since the sweep started "
                  f"({str(old.get('fmu_sha256'))[:12]} -> {fmu_sha[:12]}); earlier runs used the old one",
                  file=sys.stderr)
    elif runs_csv.exists():
        prev = runs_csv.with_name("runs.prev.csv")
        os.replace(runs_csv, prev)
        print(f"note: {runs_csv} existed; moved to {prev.name} (use --resume to continue a sweep)",
              file=sys.stderr)
    manifest.write_text(json.dumps({
        "sweep": sweep.name, "hash": h, "sweep_file": str(sweep.path), "base": str(sweep.base_path),
        "runs": sweep.n_runs, "fmu_sha256": fmu_sha, "definition": sweep.model_dump(mode="json"),
    }, indent=2) + "\n")
    return keep


def _local_cluster(workers: int | None):
    import logging

    from distributed import LocalCluster

    n = workers if workers else (os.cpu_count() or 1)
    return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                        silence_logs=logging.ERROR)


def run_sweep(
    sweep: Sweep,
    outdir: Path,
    fmu: Path,
    *,
    client=None,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    task: Callable[..., dict] | None = None,
    figures: bool = True,
    progress: bool = True,
    plans: list[PlannedRun] | None = None,
) -> SweepOutcome:
    """Run a sweep and write ``outdir``: runs.csv (streamed), sweep.json, summary.json, figures.

    ``client``: an existing distributed.Client (kept open); else ``scheduler`` (an address) or a
    LocalCluster of ``workers`` processes (default: one per core) is started and closed here.
    ``task`` replaces :func:`run_task` (same signature; for tests). Raises SweepRefused and
    ScenarioError on bad input, RuntimeError when the workers cannot run the FMU.
    """
    fmu = Path(fmu).resolve()
    sha = sha256_checksum(fmu)
    plans = plans if plans is not None else plan_runs(sweep)
    keep = _prepare_outdir(sweep, outdir, resume, sha)
    done_ids = {int(r["run_id"]) for r in keep}
    todo = [p for p in plans if p.run_id not in done_ids]
    writer = RunsWriter(outdir / "runs.csv", sweep.columns, keep)
    if resume and keep:
        print(f"resuming: {len(keep)} of {sweep.n_runs} runs already done, {len(todo)} to go",
              file=sys.stderr)
    t0 = time.perf_counter()
    cluster = own_client = None
    try:
        if todo:
            if client is None:
                from distributed import Client

                if scheduler:
                    try:
                        own_client = Client(scheduler, timeout="20s")
                    except OSError as exc:
                        raise SweepRefused(f"cannot reach the Dask scheduler {scheduler}: {exc}") \
                            from None
                else:
                    cluster = _local_cluster(workers)
                    own_client = Client(cluster)
                client = own_client
            _check_workers(client, str(fmu), sha)
            _execute(client, sweep, todo, writer, str(fmu), sha, task or run_task,
                     Progress(sweep.n_runs, len(keep), enabled=progress))
    finally:
        writer.close()
        if own_client is not None:
            own_client.close()
        if cluster is not None:
            cluster.close()
    wall = time.perf_counter() - t0
    rows = sorted(read_runs(outdir / "runs.csv", sweep.columns), key=lambda r: int(r["run_id"]))
    summary = summarize(sweep, rows, wall_time=wall, ran=len(todo))
    (outdir / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    if figures:
        summary["figures"] = write_figures(sweep, rows, outdir)
        (outdir / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    return SweepOutcome(outdir, sweep.n_runs, rows, summary, len(todo), wall)


def _check_workers(client, fmu: str, sha: str) -> None:
    """Every worker must import the harness and load this FMU (a shared file system)."""
    try:
        client.wait_for_workers(1, timeout=60)
        client.run(worker_probe, fmu, sha)
    except Exception as exc:
        raise RuntimeError(f"the Dask workers cannot run the FMU: {type(exc).__name__}: {exc} "
                           "(each worker needs this project installed and the FMU file at the same "
                           "path; see docs/sweeps.md)") from None


def _execute(client, sweep: Sweep, todo: list[PlannedRun], writer: RunsWriter, fmu: str, sha: str,
             task: Callable[..., dict], progress: Progress) -> None:
    from distributed import as_completed

    by_key: dict[str, PlannedRun] = {}
    futures = []
    tag = sweep.definition_hash()[:10]
    base = str(sweep.base_path)
    for p in todo:
        key = f"trirotor-run-{tag}-{p.run_id}"
        by_key[key] = p
        futures.append(client.submit(task, fmu, sha, p.data, base, p.run_id, key=key, pure=False))
    try:
        for fut in as_completed(futures):
            plan = by_key[fut.key]
            try:
                res = fut.result()
            except Exception as exc:  # KilledWorker after Dask's allowed failures, a lost client...
                res = {"status": LOST, "message": f"{type(exc).__name__}: {exc}", "passed": False,
                       "failed": [], "wall_time": None, "t_end": None, "metrics": {}}
            writer.write(run_row(plan, res))
            progress.update(bool(res["passed"]))
            fut.release()
    except BaseException:
        client.cancel(futures)
        raise


# --------------------------------------------------------------------------------------------
# The command
# --------------------------------------------------------------------------------------------

def add_sweep_arguments(s: argparse.ArgumentParser) -> None:
    """The arguments of ``trirotor sweep`` (the parser lives in trirotor.cli)."""
    s.add_argument("sweep", type=Path, metavar="SWEEP")
    s.add_argument("-o", "--output", type=Path, default=Path("results"))
    s.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler (tcp://HOST:PORT)")
    s.add_argument("--workers", type=int, default=None, help="local workers (default: one per core)")
    s.add_argument("--resume", action="store_true", help="continue an interrupted sweep")
    s.add_argument("--fmu", type=Path, default=None, help="use this FMU instead of building ours")


def cmd_sweep(args: argparse.Namespace) -> int:
    """``trirotor sweep``: 0 all runs passed, 1 some failed, 2 bad input, 3 FMU problem."""
    sweep = load_sweep(args.sweep)
    plans = plan_runs(sweep)
    if args.workers is not None and args.workers < 1:
        raise TrirotorError("--workers must be >= 1")
    fmu = resolve_fmu(args.fmu)
    outdir = Path(args.output) / sweep.name
    where = args.scheduler or f"{args.workers or os.cpu_count()} local workers"
    print(f"== sweep {sweep.name}: {sweep.n_runs} runs of {sweep.base_path.name} on {where}", flush=True)
    try:
        outcome = run_sweep(sweep, outdir, fmu, scheduler=args.scheduler, workers=args.workers,
                            resume=args.resume, plans=plans)
    except RuntimeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BUILD
    except OSError as exc:  # the results folder cannot be written
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_WRITE
    except KeyboardInterrupt:
        print(f"\ninterrupted: finished runs are in {outdir / 'runs.csv'}; continue with --resume",
              file=sys.stderr)
        raise
    print(format_summary(outcome.summary, outdir))
    return EXIT_PASS if outcome.all_passed else EXIT_FAIL

"""Client and worker memory over a long native sweep, as run_sweep runs it and with Dask's default logs.

    .venv/bin/python benchmarks/bench_sweep_memory.py [--runs 20000] [--workers 2] [--batch-size N]
                                                      [--variant both|shipped|dask-default] [--samples 8]
                                                      [--tracemalloc]

A sweep of paper_tracking with plant.Ix drawn on the native engine (bench_sweep.TRACKING) runs
through trirotor.app.sweep_run.run_sweep on a LocalCluster (the scheduler lives in this, the client's,
process). At evenly spaced run counts it prints the client's RSS and its growth per 1,000 runs
since the last sample, the workers' RSS, and the state that could grow with the sweep: the
scheduler's tasks, task groups and prefixes, transition log and event topics, the client's futures,
and Dask's comm logs (BatchedSend.recent_message_log of the client's and the scheduler's streams):
their entries, the batches' update-graph and compute-task messages among them, and the bytes
those carry (the serialized graph, the pickled sweep in each task's arguments).

Variants, each in its own process (a second sweep in one process would grow into the first's
freed memory unseen): ``shipped`` runs sweep_run as it is, with Dask's low-level logs off while a
sweep runs (sweep_run.DASK_LOG_LENGTH = 0); ``dask-default`` sets sweep_run.DASK_LOG_LENGTH back to
Dask's default (1000 entries per log), as sweeps ran before. Growth is measured from the first
sample (start-up and the one-run first batches excluded) to the last. What it showed (2 cores,
distributed 2026.11.0): with Dask's default the client grows ~30 kB per task (~0.5 MiB per 1,000
runs at the Batcher's batch sizes) until each comm log holds 1000 messages, which a 10^5-run sweep
does not reach; with the logs off it is flat (tens of KiB per 1,000 runs, one allocator arena over
40,000 runs). Not a test: RSS depends on the machine, the allocator and the load.
"""

from __future__ import annotations

import argparse
import datetime
import gc
import os
import platform
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import psutil  # a dependency of distributed
from distributed.protocol.serialize import Serialized

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_sweep import TRACKING

MIB = 1 << 20

def _message_logs(client) -> list:
    """The BatchedSend logs in this process: client -> scheduler, scheduler -> each worker and client."""
    s = client.cluster.scheduler
    sends = [client.scheduler_comm] + list(s.stream_comms.values()) + list(s.client_comms.values())
    return [b.recent_message_log for b in sends if b is not None]


def _task_messages(logs: list) -> tuple[int, int]:
    """(messages, bytes) of the batches' update-graph and compute-task messages in the logs; the
    bytes are the serialized graph's frames and the bytes arguments of the tasks (the pickled
    sweep), a lower bound of what the logs keep alive."""
    n = nbytes = 0
    for log in logs:
        for entry in list(log):
            for msg in entry if isinstance(entry, list) else ():
                if not (isinstance(msg, dict) and msg.get("op") in ("update-graph", "compute-task")):
                    continue
                keys = msg.get("keys") or [msg.get("key")]
                if not any(isinstance(k, str) and k.startswith("trirotor-batch-") for k in keys):
                    continue
                n += 1
                if isinstance(msg.get("expr_ser"), Serialized):
                    nbytes += sum(len(f) for f in msg["expr_ser"].frames)
                spec = getattr(msg.get("run_spec"), "data", None)
                nbytes += sum(len(a) for a in getattr(spec, "args", ()) if isinstance(a, (bytes, bytearray)))
    return n, nbytes


class Sampler:
    """Records the process state at given run counts; called from the sweep's own loop."""

    def __init__(self, marks: list[int]):
        self.marks = marks
        self.rows: list[dict[str, Any]] = []
        self.client = None
        self.tasks = 0
        self.worker_pids: list[int] = []

    def sample(self, runs: int) -> None:
        c = self.client
        s = c.cluster.scheduler
        if not self.worker_pids:
            self.worker_pids = sorted(c.run(os.getpid).values())
        gc.collect()
        logs = _message_logs(c)
        task_msgs = _task_messages(logs)
        self.rows.append({
            "runs": runs, "tasks": self.tasks,
            "rss": psutil.Process().memory_info().rss,
            "traced": tracemalloc.get_traced_memory()[0] if tracemalloc.is_tracing() else None,
            "workers": [psutil.Process(p).memory_info().rss for p in self.worker_pids],
            "sched_tasks": len(s.tasks), "groups": len(s.task_groups), "prefixes": len(s.task_prefixes),
            "tlog": len(s.transition_log),
            "events": sum(len(t.events) for t in s._broker._topics.values()),
            "futures": len(c.futures),
            "log_entries": sum(len(lg) for lg in logs), "log_tasks": task_msgs[0], "log_bytes": task_msgs[1],
        })


@contextmanager
def instrumented(sampler: Sampler) -> Iterator[None]:
    """Hooks into sweep_run for one sweep (Progress, RunsWriter, _Connection), undone after."""
    import trirotor.app.sweep_run as sr

    saved = sr.Progress, sr.RunsWriter, sr._Connection

    class Connection(saved[2]):  # type: ignore[misc, valid-type]
        def __enter__(self):
            sampler.client = super().__enter__()
            return sampler.client

    class Writer(saved[1]):  # type: ignore[misc, valid-type]
        def flush(self) -> None:  # once per finished batch
            super().flush()
            sampler.tasks += 1

    class Progress(saved[0]):  # type: ignore[misc, valid-type]
        def record(self, n: int, failed: int) -> None:  # once per batch of rows written
            super().record(n, failed)
            while sampler.marks and self.done >= sampler.marks[0]:
                sampler.marks.pop(0)
                sampler.sample(self.done)

    sr.Progress, sr.RunsWriter, sr._Connection = Progress, Writer, Connection
    try:
        yield
    finally:
        sr.Progress, sr.RunsWriter, sr._Connection = saved


def run_variant(n_runs: int, workers: int, batch_size: int | None, shipped: bool, samples: int,
                tmp: Path) -> tuple[Sampler, float]:
    import dask

    from trirotor.app import sweep_run
    from trirotor.fmi.plant import resolve_fmu
    from trirotor.app.sweep_run import run_sweep
    from trirotor.spec.sweep_spec import load_sweep

    if not shipped:
        sweep_run.DASK_LOG_LENGTH = dask.config.get("distributed.admin.low-level-log-length")

    path = tmp / "tracking.toml"
    path.write_text(TRACKING.format(base=(ROOT / "scenarios" / "paper_tracking.toml").as_posix(), runs=n_runs))
    sweep = load_sweep(path)
    step = n_runs / samples
    sampler = Sampler(sorted({max(1, round(step * k)) for k in range(1, samples + 1)}))
    t0 = time.perf_counter()
    with instrumented(sampler):
        outcome = run_sweep(sweep, tmp / ("shipped" if shipped else "dask-default"), resolve_fmu(), workers=workers,
                            figures=False, progress=False, batch_size=batch_size)
    assert outcome.summary["runs_recorded"] == n_runs, outcome.summary["runs_recorded"]
    return sampler, time.perf_counter() - t0


def print_table(name: str, sampler: Sampler, wall: float) -> float:
    rows = sampler.rows
    traced = rows[0]["traced"] is not None
    print(f"\n{name}: {rows[-1]['runs']} runs in {wall:.0f} s, {rows[-1]['tasks']} tasks")
    head = (f"{'runs':>7} {'tasks':>6} {'client RSS':>11} {'dRSS/1k runs':>13} "
            + (f"{'traced':>8} " if traced else "")
            + f"{'worker RSS [MiB]':>17} {'sched tasks':>11} {'groups':>6} {'prefixes':>8} "
            f"{'trans log':>9} {'events':>6} {'futures':>7} {'comm log':>8} {'task msgs':>9} {'their bytes':>11}")
    print(head)
    prev = None
    for r in rows:
        d = "" if prev is None else f"{(r['rss'] - prev['rss']) / 1024 / ((r['runs'] - prev['runs']) / 1000):10.0f} KiB"
        print(f"{r['runs']:7d} {r['tasks']:6d} {r['rss'] / MIB:7.1f} MiB {d:>13} "
              + (f"{r['traced'] / MIB:4.1f} MiB " if traced else "")
              + f"{' '.join(f'{w / MIB:.0f}' for w in r['workers']):>17} {r['sched_tasks']:11d} {r['groups']:6d} "
              f"{r['prefixes']:8d} {r['tlog']:9d} {r['events']:6d} {r['futures']:7d} {r['log_entries']:8d} "
              f"{r['log_tasks']:9d} {r['log_bytes'] / MIB:7.1f} MiB")
        prev = r
    first, last = rows[0], rows[-1]
    per_k = (last["rss"] - first["rss"]) / 1024 / ((last["runs"] - first["runs"]) / 1000)
    wk = [(b - a) / 1024 / ((last["runs"] - first["runs"]) / 1000) for a, b in zip(first["workers"], last["workers"])]
    print(f"growth from {first['runs']} to {last['runs']} runs: client {per_k:.0f} KiB per 1,000 runs "
          f"({per_k * 1024 / 1000:.0f} B per run); workers {', '.join(f'{w:.0f}' for w in wk)} KiB per 1,000 runs")
    return per_k


GROWTH_TAG = "client-growth-kib-per-1000-runs:"


def _in_child(args: argparse.Namespace, variant: str) -> float:
    """Run one variant in a fresh process (a second sweep in this one would grow into the first's
    freed memory without RSS showing it); its table is printed here, its growth returned."""
    cmd = [sys.executable, __file__, "--variant", variant, "--runs", str(args.runs), "--workers",
           str(args.workers), "--samples", str(args.samples), "--child"]
    cmd += ["--batch-size", str(args.batch_size)] if args.batch_size else []
    cmd += ["--tracemalloc"] if args.tracemalloc else []
    out = subprocess.run(cmd, capture_output=True, text=True, check=False)
    growth = None
    for line in out.stdout.splitlines():
        if line.startswith(GROWTH_TAG):
            growth = float(line.split(":", 1)[1])
        else:
            print(line, flush=True)
    if out.returncode or growth is None:
        sys.exit(f"the {variant} run failed (exit {out.returncode}):\n{out.stderr[-3000:]}")
    return growth


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=20_000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--batch-size", type=int, default=None, help="runs per task (default: sweep_run's Batcher)")
    ap.add_argument("--variant", choices=("both", "shipped", "dask-default"), default="both",
                    help="both: each in its own process")
    ap.add_argument("--samples", type=int, default=8)
    ap.add_argument("--tracemalloc", action="store_true", help="also the Python heap traced (slower)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.runs < args.samples or args.samples < 2:
        ap.error("--runs must be >= --samples >= 2")
    import dask
    import distributed

    if not args.child:
        print(f"# bench_sweep_memory: {datetime.datetime.now().astimezone():%Y-%m-%d %H:%M %Z}; "
              f"{platform.platform()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
              f"dask/distributed {distributed.__version__}, {args.workers} local workers, batch size "
              f"{args.batch_size or 'auto'}; low-level-log-length default "
              f"{dask.config.get('distributed.admin.low-level-log-length')}", flush=True)
    names = {"shipped": "shipped (Dask's low-level logs off while the sweep runs)",
             "dask-default": f"Dask's default low-level-log-length "
                             f"({dask.config.get('distributed.admin.low-level-log-length')})"}
    if args.variant == "both":
        growth = {names[v]: _in_child(args, v) for v in ("dask-default", "shipped")}
        print("\nclient RSS growth per 1,000 runs: " + "; ".join(f"{k}: {v:.0f} KiB" for k, v in growth.items()))
        return 0
    if args.tracemalloc:
        tracemalloc.start()
    with tempfile.TemporaryDirectory(prefix="bench-sweep-memory-") as tmp:
        sampler, wall = run_variant(args.runs, args.workers, args.batch_size, args.variant == "shipped",
                                    args.samples, Path(tmp))
    per_k = print_table(names[args.variant], sampler, wall)
    if args.child:
        print(f"{GROWTH_TAG} {per_k}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

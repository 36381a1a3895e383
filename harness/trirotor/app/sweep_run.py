"""Sweeps on Dask: the worker side, the results folder, and the run of a whole sweep.

Order of a sweep: everything that can fail before the first run is checked first (the sweep file
and every draw, the scheduler's address and that it speaks Dask, the workers loading the FMU, a
--resume's sweep.json and runs.csv), and only then is the results folder touched; a rerun that
fails early leaves the folder as it was.

Execution: a Dask task runs a batch of runs (about :data:`TARGET_TASK_S` of work, sized from the
measured run times, so that scheduling stays a small fraction of the work), and at most a few tasks
per worker thread are in flight, so the client's memory does not grow with the sweep. A task carries
the sweep (pickled once by the client) and its run ids; the worker derives each run's scenario and
makes its runs.csv row, so that the client's work per run is writing that row (on a machine where
the client shares the cores with the workers, its time is theirs). Otherwise only paths, dicts and
numbers cross process boundaries; each worker process keeps one :class:`trirotor.sim.master.Simulator`
per FMU (path, sha256) and reuses it. Rows stream to ``runs.csv`` as each batch finishes (flushed
per batch), so a crash loses at most the batches in flight and ``--resume`` redoes only what is
missing; a worker killed mid-batch is replaced by Dask and the batch rescheduled. Dask's
low-level logs are off while a sweep runs (:data:`DASK_LOG_LENGTH`), so that memory stays flat.
"""

from __future__ import annotations

import argparse
import asyncio
import atexit
import contextlib
import csv
import functools
import hashlib
import io
import json
import multiprocessing.util
import os
import pickle
import shutil
import sys
import threading
import time
import weakref
from dataclasses import dataclass
from itertools import islice
from pathlib import Path
from typing import Any, Callable, Iterator

from fmpy.util import sha256_checksum

from trirotor.errors import EXIT_BUILD, EXIT_FAIL, EXIT_PASS, EXIT_WRITE, BadInput, TrirotorError, WriteError
from trirotor.analysis.evaluate import RunResult, evaluate, judge_batch
from trirotor.analysis import metrics
from trirotor.sim.master import Simulator, Trajectory
from trirotor.sim.native_engine import NativeEngine, unsupported
from trirotor.fmi.plant import resolve_fmu
from trirotor.spec.scenario import Scenario, parse_scenario
from trirotor.outputs.sweep_report import (
    RunsTable, RunsWriter, export_run, format_summary, run_row, scan_runs, summarize, write_figures,
    write_report, write_summary,
)
from trirotor.spec import sweep_spec
from trirotor.spec.sweep_spec import LOST, Chunk, Sweep, check_runs, load_sweep, planned_run, validate_runs
from trirotor.outputs.lock import FolderLock, check_folder_slot
from trirotor.outputs.report import versions
from trirotor.sim.controllers import c_library_sha256

#: Seconds of work a task aims at (a batch of runs): Dask's cost per task is a few ms.
TARGET_TASK_S = 0.5
#: Tasks in flight per worker thread: enough to keep workers busy while results travel back.
TASKS_PER_THREAD = 2
#: Seconds to reach a scheduler and hear it answer as one.
SCHEDULER_TIMEOUT_S = 20.0
#: Seconds between progress lines when stderr is not a terminal (CI logs).
PROGRESS_INTERVAL_S = 5.0
#: A sweep of this many runs or more whose draws were not validated at load (`trirotor sweep` loads
#: without, sweep_spec.PLAN_AT_LOAD) has them validated on the workers, in chunks (two a worker
#: thread, at most sweep_spec.PLAN_CHUNK runs), before anything is written: on one client core 2,000
#: draws take ~0.7 s and 10^6 minutes, on 2 workers half that, once the cluster is up (~1 s on 2
#: cores). The client checks the first draws itself while a local cluster starts; a smaller sweep
#: is validated on the client alone, while the cluster starts.
PLAN_ON_WORKERS_MIN = 1_000
#: Runs the client checks at a time while a local cluster starts (~0.4 ms each): it looks again
#: whether the cluster is up after each such chunk.
PLAN_LOCAL_CHUNK = 100
#: Dask's low-level logs while a sweep runs (distributed.admin.low-level-log-length, default
#: 1000 entries each): every comm's recent messages, the scheduler's transitions and events, the
#: workers' stories. A comm log keeps each message under 1 MB whole, and a task's messages carry
#: its arguments (the pickled sweep, ~10 kB): in the client process, which runs a LocalCluster's
#: scheduler, they held ~30 kB per task until 1000 messages per comm (benchmarks/bench_sweep_memory.py).
DASK_LOG_LENGTH = 0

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
            # a worker from the fork server ends in os._exit (no atexit): multiprocessing's finalizers run
            multiprocessing.util.Finalize(None, _close_simulators, exitpriority=10)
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


#: Runs of a worker's batch that go into C in one call at most (their rows are one block); the
#: metrics follow on the same block. A call holds as many runs as the metrics compute at once
#: (metrics.BATCH_SAMPLES samples: 4 runs of paper_tracking, 3.3 MB), so that they read rows still in
#: the cache: a worker's run of paper_tracking took 3.8-4.0 ms so against 4.1-4.2 with 16 runs a
#: call (13 MB) and 4.3-4.6 with 1 or 8 (alternated runs of one process, 2-core VM).
NATIVE_BATCH = 16


def native_batch_size(sc: Scenario) -> int:
    """Runs like ``sc`` a worker hands to C in one call (see :data:`NATIVE_BATCH`)."""
    return max(1, min(NATIVE_BATCH, metrics.BATCH_SAMPLES // (sc.n_samples + 1)))

_NATIVE: "weakref.WeakKeyDictionary[Any, NativeEngine]" = weakref.WeakKeyDictionary()


def _outcome(run_id: int, res: RunResult, wall_time: float) -> dict:
    """What a run gives runs.csv: plain numbers and strings."""
    failed = [f"{v.metric}.{v.axis}" for v in res.verdicts if not v.passed]
    failed += [f"requirement.{r.name}" for r in res.requirements if not r.passed]  # STL requirements
    return {"run_id": run_id, "status": res.status, "message": res.message, "passed": bool(res.passed),
            "failed": failed, "wall_time": wall_time, "t_end": res.t_end, "metrics": res.metrics, "pid": os.getpid()}


def _error(run_id: int, exc: BaseException, wall_time: float) -> dict:
    return {"run_id": run_id, "status": "error", "message": f"{type(exc).__name__}: {exc}", "passed": False,
            "failed": [], "wall_time": wall_time, "t_end": 0.0, "metrics": {}, "pid": os.getpid()}


def native_judged(sim: Simulator, scenarios: list, schedules: dict | None = None) -> Iterator[tuple[RunResult, float]]:
    """(result, wall time [s]) of each of ``scenarios`` (one plant, the native engine supports
    each) in order, in batches of :func:`native_batch_size`: each batch one call into C
    (NativeEngine.run_batch) and its metrics computed together (evaluate.judge_batch); every
    result as evaluate() gives it alone. A run's wall time is its batch's shared equally. A
    result's rows are valid until the next batch is asked for (its block is reused); its metrics,
    verdicts and requirements stay. ``schedules``: NativeEngine.run_batch's, shared by the batches
    of one sweep."""
    plant = sim.plant_for(scenarios[0])
    engine = _NATIVE.get(plant)
    if engine is None:
        engine = _NATIVE[plant] = NativeEngine(plant)
    step = native_batch_size(scenarios[0])
    for j in range(0, len(scenarios), step):
        t0 = time.perf_counter()
        part = scenarios[j:j + step]
        runs = engine.run_batch(part, schedules, reuse=True)  # the rows are done with before the next batch
        wall = (time.perf_counter() - t0) / len(part)
        trajectories = [Trajectory(sc, status, message, float(data[-1, 0]) if len(data) else 0.0, data, plant.sha256,
                                   wall, columns, engine="native") for sc, (data, status, message, columns) in zip(part, runs)]
        results = judge_batch(trajectories)
        wall = (time.perf_counter() - t0) / len(part)
        yield from ((res, wall) for res in results)


def batchable(sim: Simulator, sc: Scenario) -> bool:
    """``sc`` runs in :func:`native_judged`'s batches: the native engine (``auto`` or ``native``)
    on the worker's default plant, which supports it."""
    return sc.solver.engine != "python" and sim.plant_for(sc) is sim.plant and unsupported(sc, sim.plant) is None


def native_outcomes(sim: Simulator, native: list[tuple[Any, Scenario]], outcome: Callable[[Any, RunResult, float], Any],
                    schedules: dict | None = None) -> dict[Any, Any]:
    """``{key: outcome(key, result, wall time)}`` of :func:`native_judged`'s results for the
    ``(key, scenario)`` pairs of ``native`` (each made as the batch goes: a result's rows do not
    outlive its batch); empty when the batch fails as a whole (a build error), so that the caller
    runs each alone and says why."""
    out: dict[Any, Any] = {}
    if not native:
        return out
    try:
        for (key, _), (res, wall) in zip(native, native_judged(sim, [sc for _, sc in native], schedules)):
            out[key] = outcome(key, res, wall)
    except Exception:  # noqa: BLE001 - one by one says why
        return {}
    return out


def _batched_results(fmu_path: str, fmu_sha: str, datas: list[dict], scenario_path: str,
                     run_ids: list[int], schedules: dict | None = None) -> list[dict]:
    """The outcomes of the runs ``run_ids`` (scenario dicts ``datas``): those the native engine runs
    on the default plant in batches (:func:`native_outcomes`), any other (the Python master, another
    plant, a scenario that fails to parse) alone with :func:`run_task`. Never raises."""
    out: dict[int, dict] = {}
    native: list[tuple[int, Any]] = []
    alone: list[tuple[int, Any]] = []
    try:
        sim = worker_simulator(fmu_path, fmu_sha)
    except Exception:  # noqa: BLE001 - run_task records it for every run
        sim = None
    for data, rid in zip(datas, run_ids):
        if sim is None:
            break
        t0 = time.perf_counter()
        try:
            sc = parse_scenario(data, scenario_path, check_buildable=False)
        except Exception as exc:  # noqa: BLE001 - recorded, never lost
            out[rid] = _error(rid, exc, time.perf_counter() - t0)
            continue
        (native if batchable(sim, sc) else alone).append((rid, sc))
    out.update(native_outcomes(sim, native, _outcome, schedules))
    for rid, sc in alone:  # parsed once: no second parse in run_task
        out[rid] = _run_parsed(sim, sc, rid, time.perf_counter())
    return [out.get(rid) or run_task(fmu_path, fmu_sha, data, scenario_path, rid) for data, rid in zip(datas, run_ids)]


def run_task(fmu_path: str, fmu_sha: str, scenario_data: dict, scenario_path: str, run_id: int) -> dict:
    """One run on a worker: parse the scenario dict, simulate, return plain numbers and strings.
    Never raises: an unexpected exception becomes status 'error' with its message."""
    t0 = time.perf_counter()
    try:
        sim = worker_simulator(fmu_path, fmu_sha)
        # The client validated this very dict while planning: no second build of every signal.
        sc = parse_scenario(scenario_data, scenario_path, check_buildable=False)
    except Exception as exc:  # noqa: BLE001 - recorded, never lost
        return _error(run_id, exc, time.perf_counter() - t0)
    return _run_parsed(sim, sc, run_id, t0)


def _run_parsed(sim: Simulator, sc: Scenario, run_id: int, t0: float) -> dict:
    """run_task's outcome of a parsed scenario (``t0``: when the task began, perf_counter).
    Never raises."""
    try:
        res = evaluate(sim, sc)
        return _outcome(run_id, res, res.wall_time)
    except Exception as exc:  # noqa: BLE001 - recorded, never lost
        return _error(run_id, exc, time.perf_counter() - t0)


def check_chunk(sweep_blob: bytes, start: int, stop: int) -> list[str]:
    """A Dask task of planning: the problems of runs start..stop-1 (sweep_spec.check_runs)."""
    return check_runs(pickle.loads(sweep_blob), start, stop)


def run_batch(fmu_path: str, fmu_sha: str, sweep_blob: bytes, run_ids: list[int], scenario_path: str,
              task: Callable[..., dict] | None = None) -> dict[str, Any]:
    """A Dask task: the runs ``run_ids`` of the sweep (``sweep_blob``: the client's Sweep,
    pickled), one after the other. Each run's scenario is derived here (planned_run: the client
    validated every draw while planning), and its runs.csv row is made here too, so that the
    client only writes rows. Returns the rows, whether each run passed, and the seconds the batch
    took."""
    t0 = time.perf_counter()
    sweep: Sweep = _sweep(sweep_blob)
    plans = [planned_run(sweep, rid) for rid in run_ids]
    if task is None:
        results = _batched_results(fmu_path, fmu_sha, [p.data for p in plans], scenario_path, run_ids,
                                   _LAST_SWEEP[2])
    else:
        results = [task(fmu_path, fmu_sha, p.data, scenario_path, p.run_id) for p in plans]
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=sweep.columns)
    for plan, res in zip(plans, results):
        writer.writerow(run_row(plan, res))
    return {"csv": text.getvalue(), "passed": [bool(r["passed"]) for r in results], "busy_s": time.perf_counter() - t0}


# (blob, Sweep, input schedules): a worker's tasks of one sweep carry the same blob; its native
# batches share the input schedules of runs with the same inputs (NativeEngine.run_batch)
_LAST_SWEEP: list = [None, None, {}]


def _sweep(blob: bytes) -> Sweep:
    if _LAST_SWEEP[0] != blob:
        _LAST_SWEEP[:] = [blob, pickle.loads(blob), {}]
    return _LAST_SWEEP[1]


# --------------------------------------------------------------------------------------------
# Progress
# --------------------------------------------------------------------------------------------

def _duration(s: float) -> str:
    s = max(0.0, s)
    if s < 120:
        return f"{s:.0f} s"
    return f"{s / 60:.0f} min" if s < 7200 else f"{s / 3600:.1f} h"


class Progress:
    """Progress lines on stderr: a live line on a terminal (at most 5 per second), else a line
    every ``interval`` seconds (CI logs), always the last one. ``what`` names the unit counted."""

    def __init__(self, total: int, already: int = 0, stream=None, enabled: bool = True,
                 interval: float = PROGRESS_INTERVAL_S, label: str = "runs", clock=time.monotonic):
        self.total, self.done, self.failed, self.already = total, already, 0, already
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.interval = 0.2 if self.tty else interval
        self.label = label
        self.clock = clock
        self.t0 = clock()
        self._last = self.t0

    def update(self, ok: bool = True, n: int = 1) -> None:
        self.record(n, 0 if ok else n)

    def record(self, n: int, failed: int) -> None:
        """``n`` more runs done, ``failed`` of them failed."""
        self.done += n
        self.failed += failed
        self.tick()

    def tick(self, force: bool = False) -> None:
        now = self.clock()
        last = self.done >= self.total
        if not self.enabled or not (force or last or now - self._last >= self.interval):
            return
        self._last = now
        line = self.line(now)
        if self.tty:
            self.stream.write("\r" + line + ("\n" if last else ""))
            self.stream.flush()
        else:
            print(line, file=self.stream, flush=True)

    def line(self, now: float) -> str:
        elapsed = now - self.t0
        new = self.done - self.already
        rate = new / elapsed if elapsed > 0 else 0.0
        eta = f", ETA {_duration((self.total - self.done) / rate)}" if rate > 0 and self.done < self.total else ""
        failed = f", {self.failed} failed" if self.label == "runs" else ""
        return (f"{self.label}: {self.done}/{self.total} done{failed}, {self.total - self.done} remaining "
                f"({elapsed:.1f} s, {rate:.1f} {self.label}/s{eta})")


class _PlanProgress:
    """validate_runs' callback: the Progress of planning (validating every draw)."""

    def __init__(self, total: int, enabled: bool):
        self.p = Progress(total, enabled=enabled and total > 1000, label="planning: runs validated")

    def __call__(self, done: int, total: int) -> None:
        self.p.done = done
        self.p.tick()


# --------------------------------------------------------------------------------------------
# Before the first run: the scheduler, the workers, the results folder (read only)
# --------------------------------------------------------------------------------------------

@dataclass
class SweepOutcome:
    outdir: Path
    total: int
    summary: dict[str, Any]
    ran: int = 0
    wall_time: float = 0.0
    columns: list[str] | None = None

    @property
    def rows(self) -> list[dict[str, str]]:
        """The rows of runs.csv in run order (read on demand: a large sweep's rows are many)."""
        from trirotor.outputs.sweep_report import read_runs

        return sorted(read_runs(self.outdir / "runs.csv", self.columns), key=lambda r: int(r["run_id"]))

    @property
    def all_passed(self) -> bool:
        return self.summary["runs_recorded"] == self.total and self.summary["passed"] == self.total


class SweepRefused(BadInput, ValueError):
    """The results folder holds something this sweep must not overwrite or continue, or the
    scheduler cannot be used."""


_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")


def check_scheduler_address(address: str) -> str:
    """A scheduler address as Dask takes it (``tcp://HOST:PORT``, ``tls://...``; ``HOST:PORT`` is
    tcp); SweepRefused naming what is wrong."""
    from distributed.comm.addressing import parse_address, parse_host_port

    where = f"--scheduler {address!r}"
    if "://" in address and address.split("://")[0] not in _SCHEMES:
        raise SweepRefused(f"{where}: unknown protocol {address.split('://')[0]!r}; a Dask scheduler "
                           f"address is {'|'.join(_SCHEMES)}://HOST:PORT, e.g. tcp://10.0.0.5:8786")
    try:
        _, loc = parse_address(address)
        host, port = parse_host_port(loc)
    except (ValueError, TypeError) as exc:
        raise SweepRefused(f"{where}: not an address of the form tcp://HOST:PORT ({exc})") from None
    if not host or not 0 < int(port) < 65536:
        raise SweepRefused(f"{where}: needs a host and a port in 1..65535 (tcp://HOST:PORT)")
    return address


#: A plain TCP connect to the scheduler first: a refused connection (nothing listens there) is
#: reported at once, where distributed's connect would retry it until its full timeout.
TCP_CONNECT_TIMEOUT_S = 5.0


def _tcp_reachable(address: str, timeout: float) -> None:
    """SweepRefused at once when a tcp:// (or bare HOST:PORT) address refuses the connection or
    its host does not resolve; other protocols are left to distributed."""
    import socket

    from distributed.comm.addressing import parse_address, parse_host_port

    scheme, loc = parse_address(address)
    if scheme != "tcp":
        return
    host, port = parse_host_port(loc)
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except socket.timeout:
        raise SweepRefused(f"cannot reach the Dask scheduler {address}: no TCP connection within "
                           f"{timeout:g} s (is the host up, and the port open?)") from None
    except OSError as exc:  # ConnectionRefusedError, an unknown host, no route
        raise SweepRefused(f"cannot reach the Dask scheduler {address}: {exc.strerror or exc} "
                           "(is the scheduler running, and is the address right?)") from None


def probe_scheduler(address: str, timeout: float | None = None) -> None:
    """Connect, ask for the scheduler's identity and check the answer within ``timeout`` s: an
    address where nothing listens, or where something that is not a Dask scheduler (an HTTP
    server) accepts the connection and never answers, is SweepRefused instead of a hang."""
    from distributed.comm import connect

    timeout = SCHEDULER_TIMEOUT_S if timeout is None else timeout
    _tcp_reachable(address, min(timeout, TCP_CONNECT_TIMEOUT_S))

    async def ask() -> Any:
        comm = await connect(address, timeout=timeout)
        try:
            await comm.write({"op": "identity"})
            return await comm.read()
        finally:
            await comm.close()

    try:
        reply = asyncio.run(asyncio.wait_for(ask(), timeout))
    except (TimeoutError, asyncio.TimeoutError):
        raise SweepRefused(f"cannot reach the Dask scheduler {address}: no Dask answer within "
                           f"{timeout:g} s (is it a Dask scheduler, and is the port right?)") from None
    except Exception as exc:  # noqa: BLE001 - OSError, CommClosedError, a protocol error
        raise SweepRefused(f"cannot reach the Dask scheduler {address}: {type(exc).__name__}: {exc}") from None
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        raise SweepRefused(f"{address} answered, but not as a Dask scheduler")


#: Tries at starting the local cluster: a worker killed while it starts ("Nanny failed to start")
#: fails the whole LocalCluster, which then closes what it started; a fresh one is started instead.
CLUSTER_START_TRIES = 3


#: Ways the local workers may start (TRIROTOR_WORKER_START). Not ``fork``: the client has
#: threads (Dask's loop, the cluster's start), and a process forked from it hung once in a
#: benchmark (a worker that never reported to its nanny), as Python warns it may.
WORKER_START_METHODS = ("forkserver", "spawn")


#: Dask's default distributed.nanny.pre-spawn-environ (used before distributed is imported).
PRE_SPAWN_ENVIRON = {"MALLOC_TRIM_THRESHOLD_": 65536, "OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1,
                     "OPENBLAS_NUM_THREADS": 1}
#: Left out of the local workers' environment (set it in yours to have it): MALLOC_TRIM_THRESHOLD_,
#: which Dask sets so that freed memory goes back to the system at once, also fixes glibc's mmap
#: threshold at 128 KiB, so every numpy array of the metrics above that size is mapped and faulted
#: in afresh: a worker's batch of paper_tracking took 6.6-7.0 ms a run with it, 4.3-4.4 without
#: (alternated runs, 2-core VM). The workers reuse their blocks: their memory stays flat without it
#: (benchmarks/bench_sweep_memory.py).
NOT_IN_WORKER_ENVIRON = ("MALLOC_TRIM_THRESHOLD_",)


def worker_environ() -> dict[str, str]:
    """The environment the local workers start in: Dask's pre-spawn environment (OMP_NUM_THREADS=1
    and the like) less :data:`NOT_IN_WORKER_ENVIRON`."""
    import dask

    env = dask.config.get("distributed.nanny.pre-spawn-environ", None)
    env = PRE_SPAWN_ENVIRON if env is None else env  # (an empty dict is the user's: nothing set)
    return {k: str(v) for k, v in env.items() if v is not None and k not in NOT_IN_WORKER_ENVIRON}


def worker_start_method() -> str:
    """How the local cluster's worker processes start: ``forkserver`` where the platform has it
    (each worker forked from one single-threaded server that imported the harness once, started
    beside the client's own work: on 2 cores the cluster is up and checked in ~0.8-1.0 s against
    ~1.1-1.3 s for two fresh interpreters), else ``spawn`` (Dask's default). The environment
    variable TRIROTOR_WORKER_START (``forkserver`` or ``spawn``) chooses."""
    import multiprocessing

    methods = [m for m in WORKER_START_METHODS if m in multiprocessing.get_all_start_methods()]
    asked = os.environ.get("TRIROTOR_WORKER_START", "").strip().lower()
    if asked:
        if asked not in methods:
            raise SweepRefused(f"TRIROTOR_WORKER_START = {asked!r}: the local workers can start with "
                               f"{' or '.join(methods)}")
        return asked
    return "forkserver" if sys.platform.startswith("linux") and "forkserver" in methods else "spawn"


def start_fork_server() -> None:
    """Start multiprocessing's fork server with the harness imported, in :func:`worker_environ`
    (its children inherit the server's environment, not the nanny's). Returns at once; a running
    server is kept (its children still get the client's current folder and sys.path:
    multiprocessing sends them with each start)."""
    import multiprocessing
    import multiprocessing.forkserver

    env = worker_environ()  # (dask, not distributed: 0.4 s of import that the server does meanwhile)
    multiprocessing.get_context("forkserver").set_forkserver_preload(["dask", "distributed", __name__])
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        multiprocessing.forkserver.ensure_running()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _local_cluster(workers: int | None):
    import logging

    import dask
    import distributed

    n = workers if workers else (os.cpu_count() or 1)
    last: BaseException | None = None
    method = worker_start_method()
    if method == "forkserver":
        start_fork_server()
    for attempt in range(1, CLUSTER_START_TRIES + 1):
        try:
            # (a worker the nanny restarts later starts with Dask's default, spawn: the same runs)
            with dask.config.set({"distributed.worker.multiprocessing-method": method,
                                  "distributed.nanny.pre-spawn-environ": worker_environ()}):
                return distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                dashboard_address=":0", silence_logs=logging.ERROR)
        except Exception as exc:  # noqa: BLE001 - a worker process died while the cluster started
            last = exc
            if attempt < CLUSTER_START_TRIES:
                print(f"note: the local Dask cluster did not start ({type(exc).__name__}: {exc}); "
                      f"starting it again ({attempt + 1} of {CLUSTER_START_TRIES})", file=sys.stderr)
                time.sleep(0.5 * attempt)
    raise RuntimeError(f"the local Dask cluster could not start in {CLUSTER_START_TRIES} tries: "
                       f"{type(last).__name__}: {last}")


def _check_workers(client, fmu: str, sha: str) -> None:
    """Every worker must import the harness and load this FMU (a shared file system). A worker
    that dies meanwhile (killed, its connection gone) is not a verdict on the others: the check
    goes on with those that answer, and waits for a restarted one when none did (3 tries)."""
    def refuse(exc: BaseException) -> RuntimeError:
        return RuntimeError(f"the Dask workers cannot run the FMU: {type(exc).__name__}: {exc} "
                            "(each worker needs this project installed and the FMU file at the same "
                            "path; see docs/sweeps.md)")

    last: BaseException | None = None
    for _ in range(3):
        try:
            client.wait_for_workers(1, timeout=60)
            answers = client.run(worker_probe, fmu, sha, on_error="return")
        except OSError as exc:  # the scheduler lost a worker while broadcasting: ask again
            last = exc
            continue
        except Exception as exc:
            raise refuse(exc) from None
        failed = [a for a in answers.values() if isinstance(a, BaseException) and not isinstance(a, OSError)]
        if failed:  # the probe itself raised on a worker: that worker cannot run the sweep
            raise refuse(failed[0])
        if any(not isinstance(a, BaseException) for a in answers.values()):
            return
        last = next(iter(answers.values()), None) or last  # every worker gone: wait for a restarted one
        time.sleep(0.5)
    raise refuse(last if last is not None else RuntimeError("no worker answered"))


_MANIFEST_KEYS = {"sweep": str, "hash": str, "runs": int}


def _read_manifest(manifest: Path) -> dict[str, Any]:
    try:
        old = json.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SweepRefused(f"{manifest}: cannot resume: unreadable ({exc})") from None
    if not isinstance(old, dict):
        raise SweepRefused(f"{manifest}: cannot resume: not a sweep manifest (a JSON "
                           f"{type(old).__name__}, not an object)")
    bad = [k for k, t in _MANIFEST_KEYS.items() if not isinstance(old.get(k), t)]
    if bad:
        raise SweepRefused(f"{manifest}: cannot resume: not a sweep manifest (missing or wrong "
                           f"{', '.join(bad)})")
    return old


def _uses_c(sweep: Sweep) -> bool:
    """The runs may run compiled C of ours (the C controller, the native engine)."""
    data = sweep.base_data
    ctrl, solver = data.get("controller", {}), data.get("solver", {})
    paths = {d.path for d in sweep.dimension}
    return (isinstance(ctrl, dict) and ctrl.get("implementation") == "c") or \
        (isinstance(solver, dict) and solver.get("engine") in ("native", "auto")) or \
        bool(paths & {"controller.implementation", "solver.engine"})


def sweep_provenance(sweep: Sweep, fmu_sha: str) -> dict[str, Any]:
    """What the sweep's rows depend on: the definition's parts (Sweep.definition_parts), the plant
    FMU's sha256 and, where the runs use it, the C library's; ``hash`` covers them all."""
    parts: dict[str, Any] = {"definition": sweep.definition_parts(), "plant_fmu_sha256": fmu_sha}
    if _uses_c(sweep):
        parts["c_library_sha256"] = c_library_sha256()
    text = json.dumps(parts, sort_keys=True, separators=(",", ":"))
    return {"hash": hashlib.sha256(text.encode()).hexdigest(), "parts": parts}


def _what_changed(old: Any, new: dict[str, Any]) -> str:
    """The parts of the definition that differ between a manifest's provenance and this sweep's."""
    if not isinstance(old, dict) or not isinstance(old.get("parts"), dict):
        return "the sweep file, its base scenario or a file they read changed"
    o, n = old["parts"], new["parts"]
    od, nd = o.get("definition", {}) if isinstance(o.get("definition"), dict) else {}, n["definition"]
    said = []
    if od.get("format") != nd["format"]:
        said.append("the hash format (an older trirotor wrote the manifest)")
    if od.get("sweep") != nd["sweep"]:
        said.append("the sweep file changed")
    if od.get("base_scenario") != nd["base_scenario"]:
        said.append("the base scenario changed")
    of, nf = od.get("files", {}) if isinstance(od.get("files"), dict) else {}, nd["files"]
    for name in sorted(set(of) | set(nf)):
        if of.get(name) != nf.get(name):
            how = "is new" if name not in of else "is gone" if name not in nf else "changed"
            said.append(f"the file {name} {how}")
    if o.get("plant_fmu_sha256") != n["plant_fmu_sha256"]:
        said.append(f"the plant FMU changed ({str(o.get('plant_fmu_sha256'))[:12]} -> {n['plant_fmu_sha256'][:12]})")
    if o.get("c_library_sha256") != n.get("c_library_sha256"):
        said.append("the C library's sources changed")
    return "; ".join(said) or "the sweep definition changed"


def _resume_state(sweep: Sweep, outdir: Path, fmu_sha: str) -> bytearray | None:
    """For --resume, read only: the runs already done (None when there is nothing to resume)."""
    runs_csv, manifest = outdir / "runs.csv", outdir / "sweep.json"
    if not runs_csv.exists():
        return None
    if not manifest.is_file():
        raise SweepRefused(f"{runs_csv}: cannot resume: {manifest.name} (the sweep's hash) is missing")
    old = _read_manifest(manifest)
    prov, old_prov = sweep_provenance(sweep, fmu_sha), old.get("provenance")
    same = old["hash"] == sweep.definition_hash() and (  # a manifest of an older version has no provenance
        not isinstance(old_prov, dict) or old_prov.get("hash") == prov["hash"])
    if not same:
        raise SweepRefused(
            f"{runs_csv}: cannot resume: it comes from a different sweep definition (hash "
            f"{old['hash'][:12]}, this sweep {sweep.definition_hash()[:12]}): {_what_changed(old_prov, prov)}. "
            f"Remove {outdir} or write to another folder with -o.")
    try:
        done = scan_runs(runs_csv, sweep.columns, sweep.n_runs)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise SweepRefused(f"{runs_csv}: cannot resume: {exc}") from None
    if old.get("fmu_sha256") not in (None, fmu_sha):
        print(f"warning: {outdir}: the FMU changed since the sweep started "
              f"({str(old.get('fmu_sha256'))[:12]} -> {fmu_sha[:12]}); earlier runs used the old one",
              file=sys.stderr)
    return done


# --------------------------------------------------------------------------------------------
# The results folder (written only after every check passed)
# --------------------------------------------------------------------------------------------

_RESULT_FILES = ("runs.csv", "runs.prev.csv", "sweep.json", "summary.json", "report.md", "report.html")
_FIGURE_GLOBS = ("hist_*.png", "vs_*.png", "map_*.png")


def _outputs_in(outdir: Path, names: tuple[str, ...]) -> list[Path]:
    found = [outdir / n for n in names if (outdir / n).exists()]
    for g in _FIGURE_GLOBS:
        found += sorted(outdir.glob(g))
    return found


def _start_outdir(sweep: Sweep, outdir: Path, resume: bool, fmu_sha: str) -> None:
    """Make the folder ready for new rows. A fresh sweep moves an earlier sweep's files into
    ``previous/`` (replacing what was there); a resume removes the summary, report and figures
    (they are made again at the end), so that an unfinished sweep never sits next to a complete-
    looking summary.json. Then sweep.json is written."""
    outdir.mkdir(parents=True, exist_ok=True)
    if not resume:
        old = _outputs_in(outdir, _RESULT_FILES)
        if old:
            prev = outdir / "previous"
            if prev.is_dir() and not prev.is_symlink():
                shutil.rmtree(prev)
            elif prev.exists() or prev.is_symlink():
                prev.unlink()
            prev.mkdir()
            for f in old:
                os.replace(f, prev / f.name)
            print(f"note: {outdir} held an earlier sweep; its files were moved to {prev} "
                  "(use --resume to continue a sweep)", file=sys.stderr)
    else:
        for f in _outputs_in(outdir, ("summary.json", "report.md", "report.html")):
            f.unlink()
    tmp = outdir / "sweep.json.partial"
    prov = sweep_provenance(sweep, fmu_sha)
    tmp.write_text(json.dumps({
        "sweep": sweep.name, "hash": sweep.definition_hash(), "provenance": prov, "versions": versions(),
        "sweep_file": str(sweep.path),
        "base": str(sweep.base_path), "runs": sweep.n_runs, "fmu_sha256": fmu_sha,
        "files_read": {k: str(v) for k, v in sweep.files_read().items()},
        "definition": sweep.model_dump(mode="json"),
    }, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, outdir / "sweep.json")


# --------------------------------------------------------------------------------------------
# Running
# --------------------------------------------------------------------------------------------

class _Connection:
    """The client of a sweep: the one given, or one to ``scheduler``, or a LocalCluster's. A local
    cluster may be started early (:meth:`start_local`), in a thread, so that its worker processes
    start while the client checks the sweep; :meth:`abandon` closes it when no run is needed."""

    def __init__(self, client=None, scheduler: str | None = None, workers: int | None = None):
        self.client, self.scheduler, self.workers = client, scheduler, workers
        self._own = self._cluster = self._starting = None

    def start_local(self) -> None:
        if self.client is None and not self.scheduler and self._starting is None:
            from concurrent.futures import ThreadPoolExecutor

            pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="trirotor-cluster")
            self._starting = pool.submit(_local_cluster, self.workers)
            pool.shutdown(wait=False)

    def starting(self) -> bool:
        """A local cluster started early is still starting."""
        return self._starting is not None and not self._starting.done()

    def abandon(self) -> None:
        """Close a cluster started early (after its start finished: a half-started cluster cannot
        be stopped cleanly)."""
        starting, self._starting = self._starting, None
        if starting is not None:
            try:
                starting.result().close()
            except Exception:  # noqa: BLE001 - it failed to start: nothing to close
                pass

    def __enter__(self):
        if self.client is not None:
            return self.client
        from distributed import Client

        if self.scheduler:
            probe_scheduler(self.scheduler)
            try:
                self._own = Client(self.scheduler, timeout=f"{SCHEDULER_TIMEOUT_S:g}s")
            except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError from distributed
                raise SweepRefused(f"cannot reach the Dask scheduler {self.scheduler}: {exc}") from None
        else:
            starting, self._starting = self._starting, None
            self._cluster = starting.result() if starting is not None else _local_cluster(self.workers)
            self._own = Client(self._cluster)
        return self._own

    def __exit__(self, *exc) -> None:
        if self._own is not None:
            self._own.close()
        if self._cluster is not None:
            self._cluster.close()


class Batcher:
    """Batch sizes: one run per task until run times are known, then about ``target_s`` of work
    per task, capped so that the last tasks still spread over every worker."""

    def __init__(self, todo: int, threads: int, target_s: float = TARGET_TASK_S, fixed: int | None = None):
        self.left, self.threads, self.target_s, self.fixed = todo, max(1, threads), target_s, fixed
        self.runs = 0
        self.busy = 0.0

    def observe(self, n_runs: int, busy_s: float) -> None:
        self.runs += n_runs
        self.busy += busy_s

    def next_size(self) -> int:
        if self.fixed:
            size = self.fixed
        elif not self.runs:
            size = 1
        else:
            per_run = max(self.busy / self.runs, 1e-4)
            size = int(self.target_s / per_run) or 1
            size = min(size, max(1, self.left // (2 * self.threads)), 10_000)
        size = min(size, self.left)
        self.left -= size
        return size


@dataclass
class _Stats:
    tasks: int = 0
    busy_s: float = 0.0
    first_submit: float = 0.0
    last_result: float = 0.0


def _execute(client, sweep: Sweep, sweep_blob: bytes, todo: Iterator[int], n_todo: int, writer: RunsWriter,
             fmu: str, sha: str, task: Callable[..., dict] | None, progress: Progress,
             batch_size: int | None) -> _Stats:
    """Submit batches through a bounded window and write their rows as each batch finishes
    (``sweep_blob``: the sweep pickled, as run_batch takes it)."""
    from distributed import as_completed

    threads = max(1, sum(client.nthreads().values()))
    batcher = Batcher(n_todo, threads, fixed=batch_size)
    window = TASKS_PER_THREAD * threads
    tag = sweep.definition_hash()[:10]
    base = str(sweep.base_path)
    in_flight: dict[str, list[int]] = {}
    futures: dict[str, Any] = {}
    stats = _Stats(first_submit=time.perf_counter())
    pending = as_completed()

    def submit() -> bool:
        ids = list(islice(todo, batcher.next_size()))
        if not ids:
            return False
        key = f"trirotor-batch-{tag}-{ids[0]}-{len(ids)}"
        fut = client.submit(run_batch, fmu, sha, sweep_blob, ids, base, task, key=key, pure=False)
        in_flight[fut.key] = ids
        futures[fut.key] = fut
        pending.add(fut)
        return True

    try:
        for _ in range(window):
            if not submit():
                break
        for fut in pending:
            ids = in_flight.pop(fut.key)
            futures.pop(fut.key, None)
            try:
                out = fut.result()
                text, passed = out["csv"], out["passed"]
                batcher.observe(len(ids), out["busy_s"])
                stats.busy_s += out["busy_s"]
            except Exception as exc:  # KilledWorker after Dask's allowed failures, a lost client...
                text, passed = None, [False] * len(ids)
                rows = _lost_rows(sweep, ids, f"{type(exc).__name__}: {exc}")
            fut.release()
            submit()  # keep the window full before writing
            if text is None:
                for row in rows:
                    writer.write(row)
            else:
                writer.write_text(text)
            progress.record(len(passed), passed.count(False))
            writer.flush()
            stats.tasks += 1
            stats.last_result = time.perf_counter()
    except BaseException:
        client.cancel(list(futures.values()))
        raise
    return stats


def _checks_on(client, blob: bytes) -> Callable[[list[Chunk]], Iterator[tuple[Chunk, list[str]]]]:
    """validate_runs' ``map_chunks`` on the cluster (``blob``: the sweep pickled): every chunk a
    task, yielded as they finish."""
    from distributed import as_completed

    def map_chunks(chunks: list[Chunk]) -> Iterator[tuple[Chunk, list[str]]]:
        futures = {client.submit(check_chunk, blob, a, b, pure=False): (a, b) for a, b in chunks}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        finally:
            client.cancel(list(futures))

    return map_chunks


def _check_while_starting(sweep: Sweep, conn: "_Connection", progress: Callable[[int, int], None]
                          ) -> tuple[int, list[str]]:
    """The first draws checked here while the local cluster starts (this process is idle then,
    waiting for it: on 2 cores ~1,000-2,000 draws a second start-up), in chunks of
    PLAN_LOCAL_CHUNK until it is up: (runs checked, their problems). The cluster's start runs in
    this process's other thread, so the interpreter switches threads every 0.1 ms meanwhile (5 ms
    by default) lest the checks hold it up."""
    checked, problems = 0, []
    if sweep.validated:  # (at load)
        return checked, problems
    with _fast_thread_switch():
        while checked < sweep.n_runs and conn.starting() and len(problems) < sweep_spec.MAX_PROBLEMS:
            stop = min(checked + PLAN_LOCAL_CHUNK, sweep.n_runs)
            problems += check_runs(sweep, checked, stop)
            checked = stop
            progress(checked, sweep.n_runs)
    return checked, problems


#: [holders, the interval before the first]: sweeps started from several threads at once share
#: the lowered switch interval, and the last to finish restores it.
_SWITCH = [0, 0.0]
_SWITCH_LOCK = threading.Lock()


@contextlib.contextmanager
def _fast_thread_switch() -> Iterator[None]:
    """The interpreter switches threads every 0.1 ms inside (5 ms by default)."""
    with _SWITCH_LOCK:
        if _SWITCH[0] == 0:
            _SWITCH[1] = sys.getswitchinterval()
            sys.setswitchinterval(1e-4)
        _SWITCH[0] += 1
    try:
        yield
    finally:
        with _SWITCH_LOCK:
            _SWITCH[0] -= 1
            if _SWITCH[0] == 0:
                sys.setswitchinterval(_SWITCH[1])


def _lost_rows(sweep: Sweep, ids: list[int], message: str) -> list[dict[str, str]]:
    """The rows of a batch whose task was lost (its draws derived here, the outcome LOST)."""
    res = {"status": LOST, "message": message, "passed": False, "failed": [], "wall_time": None,
           "t_end": None, "metrics": {}}
    return [run_row(planned_run(sweep, rid), res) for rid in ids]


def _dask_logs_off(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Run ``fn`` with Dask's low-level logs at :data:`DASK_LOG_LENGTH`: from the local cluster's
    start (in a thread; dask.config is global) to its close. The worker processes inherit the
    setting from their nannies; a scheduler or client given from outside keeps its own."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        if kwargs.get("client") is None and not kwargs.get("scheduler") and not kwargs.get("resume") \
                and worker_start_method() == "forkserver":
            start_fork_server()  # a local cluster's: its server imports while this process does
        import dask
        import distributed  # noqa: F401 - its defaults first, or set() would undo them on exit

        with dask.config.set({"distributed.admin.low-level-log-length": DASK_LOG_LENGTH}):
            return fn(*args, **kwargs)

    return wrapper


@_dask_logs_off
def run_sweep(sweep: Sweep, outdir: Path, fmu: Path, **kwargs: Any) -> SweepOutcome:
    """:func:`run_unlocked` (its arguments) holding the folder's lock: a second sweep, run or
    compare writing ``outdir`` refuses at once (FolderBusy, exit 4, with this process's pid)."""
    outdir = Path(outdir)
    with FolderLock(outdir):
        check_folder_slot(outdir, "sweep folder")
        if outdir.is_symlink():  # dangling (check_folder_slot refuses any other): holds no result
            outdir.unlink()
        if (outdir / "metrics.json").is_file() and not (outdir / "sweep.json").is_file():
            raise WriteError(f"{outdir}: holds the results of a run (metrics.json); the sweep would mix its files "
                             "with them: give the sweep another name or choose another -o")
        return run_unlocked(sweep, outdir, fmu, **kwargs)


def run_unlocked(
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
    plans: Any = None,
    batch_size: int | None = None,
    started: float | None = None,
) -> SweepOutcome:
    """Run a sweep and write ``outdir``: runs.csv (streamed), sweep.json, then figures, report.md,
    report.html and, last, summary.json.

    ``client``: an existing distributed.Client (kept open); else ``scheduler`` (an address) or a
    LocalCluster of ``workers`` processes (default: one per core) is started and closed here.
    ``task`` replaces :func:`run_task` (same signature; for tests). ``batch_size`` fixes the runs
    per task (default: sized to about TARGET_TASK_S of work). ``started``: the perf_counter time
    the command started (for the end-to-end wall time). ``plans`` is ignored (runs are derived as
    they are submitted). Raises SweepRefused and ScenarioError on bad input, RuntimeError when the
    workers cannot run the FMU; the folder is untouched until all of these passed.
    """
    t_start = time.perf_counter() if started is None else started
    if scheduler and client is None:
        check_scheduler_address(scheduler)
    fmu = Path(fmu).resolve()
    conn = _Connection(client, scheduler, workers)
    if not resume:  # (a resume may find nothing left to run: no cluster for it)
        conn.start_local()  # the local workers start while the checks below run
    try:
        sha = sha256_checksum(fmu)
        if client is None and not scheduler:
            Simulator(fmu).close()  # local workers load this file: FmuUnavailable (exit 3) now, not later
        on_workers = sweep.n_runs >= PLAN_ON_WORKERS_MIN  # (validate_runs knows a sweep validated at load)
        plan_progress = _PlanProgress(sweep.n_runs, progress)
        if not on_workers:
            validate_runs(sweep, plan_progress)
        done = _resume_state(sweep, outdir, sha) if resume else None
        checked, found = _check_while_starting(sweep, conn, plan_progress) if on_workers else (0, [])
    except BaseException:
        conn.abandon()
        raise
    n_done = sum(done) if done is not None else 0
    n_todo = sweep.n_runs - n_done
    if not n_todo:
        conn.abandon()
    stats = _Stats()
    with (conn if n_todo else _NoConnection()) as cl:
        if n_todo:
            _check_workers(cl, str(fmu), sha)
            # Tasks carry the sweep (pickled once, ~10 kB, opaque to Dask) and run ids: a scenario
            # dict per run would cost the client its derivation and Dask's walk through every
            # argument. Not scattered: a scattered value dies with its worker, and a replaced
            # worker must go on.
            blob = pickle.dumps(sweep, protocol=pickle.HIGHEST_PROTOCOL)
            if on_workers:
                threads = max(1, sum(cl.nthreads().values()))
                chunk = min(sweep_spec.PLAN_CHUNK, max(50, -(-sweep.n_runs // (2 * threads))))
                validate_runs(sweep, plan_progress, map_chunks=_checks_on(cl, blob), chunk=chunk, start=checked,
                              found=found)
        _start_outdir(sweep, outdir, resume, sha)  # every check passed: now the folder changes
        writer = RunsWriter(outdir / "runs.csv", sweep.columns, keep=done, keep_from=outdir / "runs.csv")
        if done is not None and n_done:
            print(f"resuming: {n_done} of {sweep.n_runs} runs already done, {n_todo} to go", file=sys.stderr)
        try:
            if n_todo:
                todo = (i for i in range(sweep.n_runs) if done is None or not done[i])
                prog = Progress(sweep.n_runs, n_done, enabled=progress)
                stats = _execute(cl, sweep, blob, todo, n_todo, writer, str(fmu), sha, task, prog, batch_size)
        finally:
            writer.close()
        threads = max(1, sum(cl.nthreads().values())) if n_todo else 1
    return _finish(sweep, outdir, sha, n_todo, t_start, stats, threads, figures)


class _NoConnection:
    def __enter__(self):
        return None

    def __exit__(self, *exc) -> None:
        return None


def _finish(sweep: Sweep, outdir: Path, sha: str, ran: int, t_start: float, stats: _Stats,
            threads: int, figures: bool) -> SweepOutcome:
    """Summary, figures and report from runs.csv; summary.json is written last (atomically)."""
    table = RunsTable.load(outdir / "runs.csv", sweep)
    written = write_figures(sweep, table, outdir) if figures else []
    wall = time.perf_counter() - t_start  # end to end: start-up, planning, runs and figures
    timing: dict[str, Any] = {}
    if stats.tasks:
        running = max(stats.last_result - stats.first_submit, 1e-9)
        timing = {"startup_s": stats.first_submit - t_start, "running_s": running,
                  "running_runs_per_s": ran / running, "tasks": stats.tasks,
                  "runs_per_task": ran / stats.tasks, "worker_busy_s": stats.busy_s,
                  "worker_threads": threads, "worker_utilisation": stats.busy_s / (threads * running)}
    summary = summarize(sweep, table, wall_time=wall, ran=ran, timing=timing)
    summary["figures"] = written
    summary["report"] = write_report(sweep, summary, written, outdir, sha)
    write_summary(outdir / "summary.json", summary)
    return SweepOutcome(outdir, sweep.n_runs, summary, ran, wall, sweep.columns)


# --------------------------------------------------------------------------------------------
# The command
# --------------------------------------------------------------------------------------------

def add_sweep_arguments(s: argparse.ArgumentParser) -> None:
    """The arguments of ``trirotor sweep`` (the parser lives in trirotor.app.cli)."""
    s.add_argument("sweep", type=Path, metavar="SWEEP",
                   help="a sweep file (kind = \"trirotor.sweep\"): a base scenario and the dimensions to vary")
    s.add_argument("-o", "--output", type=Path, default=Path("results"),
                   help="results folder (default: results); the sweep writes <output>/<name>/ (name: the sweep's)")
    s.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler (tcp://HOST:PORT)")
    s.add_argument("--workers", type=int, default=None, help="local workers (default: one per core)")
    s.add_argument("--resume", action="store_true", help="continue an interrupted sweep")
    s.add_argument("--fmu", type=Path, default=None, help="use this FMU instead of building ours")
    s.add_argument("--batch-size", type=int, default=None, metavar="N",
                   help=f"runs per Dask task (default: sized to about {TARGET_TASK_S:g} s of work)")
    s.add_argument("--export-run", type=int, default=None, metavar="N",
                   help="write run N as a scenario file <output>/<name>/<name>-<N>.toml and exit (name: the "
                        "sweep's name field, N zero-padded to the largest run id, e.g. inertia_mismatch-017.toml)")
    s.add_argument("--no-figures", action="store_true", help="skip the PNG figures")


def _export(sweep: Sweep, args: argparse.Namespace) -> int:
    if not 0 <= args.export_run < sweep.n_runs:
        raise TrirotorError(f"--export-run {args.export_run}: the sweep has runs 0..{sweep.n_runs - 1}")
    path, notes = export_run(sweep, args.export_run, Path(args.output) / sweep.name)
    for n in notes:
        print(f"note: {n}", file=sys.stderr)
    print(path)
    return EXIT_PASS


def cmd_sweep(args: argparse.Namespace) -> int:
    """``trirotor sweep``: 0 all runs passed, 1 some failed, 2 bad input, 3 FMU problem, 4 write."""
    started = time.perf_counter()
    for opt in ("workers", "batch_size"):
        if getattr(args, opt, None) is not None and getattr(args, opt) < 1:
            raise TrirotorError(f"--{opt.replace('_', '-')} must be >= 1")
    if args.scheduler:
        check_scheduler_address(args.scheduler)
    sweep = load_sweep(args.sweep, validate=False)  # the draws: in run_sweep, beside the cluster's start
    if getattr(args, "export_run", None) is not None:
        validate_runs(sweep)
        return _export(sweep, args)
    fmu = resolve_fmu(args.fmu)
    outdir = Path(args.output) / sweep.name
    where = args.scheduler or f"{args.workers or os.cpu_count()} local workers"
    print(f"== sweep {sweep.name}: {sweep.n_runs} runs of {sweep.base_path.name} on {where}", flush=True)
    try:
        outcome = run_sweep(sweep, outdir, fmu, scheduler=args.scheduler, workers=args.workers,
                            resume=args.resume, figures=not getattr(args, "no_figures", False),
                            batch_size=getattr(args, "batch_size", None), started=started)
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

"""``trirotor falsify FILE``: search a box of scenario fields for a violation of a requirement.

The optimiser (CMA-ES from the ``cma`` package, or uniform random sampling) proposes a batch of
points of the box, scaled to [0, 1] per dimension; the batch runs on the sweep's Dask workers (a
local cluster, or ``--scheduler``), each point one closed-loop simulation on the engine the file
names (``auto``: the compiled closed loop where the scenario allows), judged as ``trirotor run``
judges it; the objective's robustness goes back to the optimiser, and the next batch is asked for.
The search stops at the budget, or after the batch holding the first violation with
``stop_at_violation``. Every batch is complete before the optimiser sees it, so the evaluations
depend on the seed alone, not on the number of workers or their speed.

An evaluation whose objective is undefined because the run ended early (diverged, a controller or
FMU error) or a metric has no value is a violation: the optimiser is told a robustness below any
real one. A point the schema refuses, or an error of ours, is not: it is recorded with its message,
and the optimiser is told a robustness above any real one.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Protocol

import numpy as np

from trirotor.analysis.evaluate import RunResult, evaluate
from trirotor.errors import EXIT_FAIL, EXIT_PASS, TrirotorError, WriteError
from trirotor.fmi.plant import resolve_fmu
from trirotor.outputs.falsify_report import UNDEFINED_ROBUSTNESS, Evaluation, Search, verdict_text, write_falsification
from trirotor.spec.falsification import Falsification, load_falsification
from trirotor.spec.scenario import Scenario, ScenarioError, parse_scenario
from trirotor.app.sweep_run import DASK_LOG_LENGTH, _check_workers, _Connection, batchable, check_scheduler_address, \
    native_outcomes, worker_simulator

# --------------------------------------------------------------------------------------------
# One evaluation (on a worker)
# --------------------------------------------------------------------------------------------

def evaluate_point(fmu_path: str, fmu_sha: str, scenario_data: dict, scenario_path: str,
                   objective: tuple[str, int]) -> dict[str, Any]:
    """One simulation of the search on a worker: the objective's robustness (None = undefined),
    whether it is violated, the run's status and engine. Never raises."""
    t0 = time.perf_counter()
    try:
        return evaluate_on(worker_simulator(fmu_path, fmu_sha), scenario_data, scenario_path, objective)
    except Exception as exc:  # noqa: BLE001 - recorded, never lost
        return _failed("error", f"{type(exc).__name__}: {exc}", t0)


def _failed(status: str, message: str, t0: float) -> dict[str, Any]:
    """An evaluation without a run to judge: never a violation (a point the schema refuses, or an
    error of ours, is not a counterexample); the optimiser is steered away from it."""
    return {"robustness": None, "violated": False, "status": status, "message": message, "engine": "",
            "wall_time": time.perf_counter() - t0}


def evaluate_on(sim, scenario_data: dict, scenario_path: str, objective: tuple[str, int]) -> dict[str, Any]:
    """:func:`evaluate_point` on a given Simulator. Never raises."""
    t0 = time.perf_counter()
    try:
        sc = parse_scenario(scenario_data, scenario_path)  # a point inside the box may still be refused
    except ScenarioError as exc:
        return _failed("invalid", "; ".join(exc.problems), t0)
    return _evaluate_parsed(sim, sc, objective, t0)


def _evaluate_parsed(sim, sc: Scenario, objective: tuple[str, int], t0: float) -> dict[str, Any]:
    """:func:`evaluate_on` of a parsed scenario (``t0``: when the evaluation began). Never raises."""
    try:
        return _judged(evaluate(sim, sc), objective, time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - recorded, never lost
        return _failed("error", f"{type(exc).__name__}: {exc}", t0)


def _judged(res: RunResult, objective: tuple[str, int], wall_time: float) -> dict[str, Any]:
    """An evaluation's dict from its run's result: the objective's robustness and verdict."""
    kind, i = objective
    if kind == "requirement":
        r = res.requirements[i]
        rob, ok, why = r.robustness, r.passed, r.message
    else:
        v = res.verdicts[i]
        rob, ok, why = v.margin, v.passed, "" if v.margin is not None else "the metric is undefined"
    if res.status != "ok":  # a robustness on the samples before the end would pass for a real one
        rob, why = None, f"the run ended early ({res.status}): a violation"
    return {"robustness": rob, "violated": not ok, "status": res.status,
            "message": res.message or why, "engine": res.engine, "wall_time": wall_time}


def evaluate_points(fmu_path: str, fmu_sha: str, datas: list[dict], scenario_path: str,
                    objective: tuple[str, int]) -> list[dict[str, Any]]:
    """:func:`evaluate_point` of each of ``datas`` (a Dask task: a share of a batch), in order:
    the points the native engine runs on the default plant in one call into C with their metrics
    together (sweep_run.native_outcomes), any other alone; every dict as evaluate_point gives it
    alone but the wall time (a native batch's, shared equally). Never raises."""
    t0 = time.perf_counter()
    try:
        sim = worker_simulator(fmu_path, fmu_sha)
    except Exception:  # noqa: BLE001 - evaluate_point records it for every point
        return [evaluate_point(fmu_path, fmu_sha, d, scenario_path, objective) for d in datas]
    out: list[dict[str, Any] | None] = [None] * len(datas)
    native: list[tuple[int, Any]] = []
    alone: list[tuple[int, Any]] = []
    for i, data in enumerate(datas):
        try:
            sc = parse_scenario(data, scenario_path)
        except ScenarioError as exc:
            out[i] = _failed("invalid", "; ".join(exc.problems), t0)
            continue
        except Exception:  # noqa: BLE001 - evaluate_point words it
            continue
        (native if batchable(sim, sc) else alone).append((i, sc))
    for i, judged in native_outcomes(sim, native, lambda i, res, wall: _judged(res, objective, wall)).items():
        out[i] = judged
    for i, sc in alone:  # parsed once: no second parse in evaluate_point
        out[i] = _evaluate_parsed(sim, sc, objective, time.perf_counter())
    return [o if o is not None else evaluate_point(fmu_path, fmu_sha, d, scenario_path, objective)
            for o, d in zip(out, datas)]


# --------------------------------------------------------------------------------------------
# Optimisers: ask for a batch of points in [0, 1]^d, tell their robustness
# --------------------------------------------------------------------------------------------

class Searcher(Protocol):
    name: str

    def ask(self, n: int) -> list[list[float]]: ...

    def tell(self, points: list[list[float]], values: list[float]) -> None: ...

    def settings(self) -> dict[str, Any]: ...


class RandomSearch:
    """Uniform random sampling of the box (the ARCH-COMP baseline), from numpy's PCG64."""

    name = "random"

    def __init__(self, dim: int, seed: int) -> None:
        self.dim, self.seed = dim, seed
        self.rng = np.random.default_rng(seed)

    def ask(self, n: int) -> list[list[float]]:
        return self.rng.random((n, self.dim)).tolist()

    def tell(self, points: list[list[float]], values: list[float]) -> None:
        pass

    def settings(self) -> dict[str, Any]:
        return {"sampler": "numpy.random.default_rng(seed).random", "seed": self.seed}


#: CMA-ES stops (and restarts) when its steps are below this fraction of every range: finer than
#: that, a search has settled in its basin, and the budget is better spent elsewhere.
TOLX = 1e-3
#: ... and when its best has not improved (by 0.1 % of its magnitude) for this many generations: the
#: robustness of a chattering loop is rugged at small scales, where CMA-ES's step need not shrink.
STALL_GENERATIONS = 5


class CmaSearch:
    """CMA-ES (Hansen's ``cma`` package) on [0, 1]^d, started at the box's centre with step
    ``sigma0`` (a fraction of every range), the population the batch size; bounds by cma's
    BoundTransform, so that every point asked for lies in the box. A converged or stalled CMA-ES
    restarts with a doubled population (IPOP) from a fresh random point, so the budget is spent
    (:data:`TOLX`, :data:`STALL_GENERATIONS`)."""

    name = "cma"

    def __init__(self, dim: int, seed: int, popsize: int, sigma0: float) -> None:
        self.dim, self.seed, self.popsize, self.sigma0 = dim, seed, popsize, sigma0
        self.restarts = 0
        self.rng = np.random.default_rng(seed)
        self._start([0.5] * dim, popsize)

    def _start(self, x0: list[float], popsize: int) -> None:
        import cma

        opts = {"bounds": [[0.0] * self.dim, [1.0] * self.dim], "popsize": popsize,
                "seed": int(self.rng.integers(1, 2**31 - 1)), "verbose": -9, "verb_log": 0, "verb_disp": 0,
                "tolfun": 1e-12, "tolx": TOLX}
        self.es = cma.CMAEvolutionStrategy(x0, self.sigma0, opts)
        self.current_popsize = popsize
        self.best, self.stalled = math.inf, 0

    def ask(self, n: int) -> list[list[float]]:
        if self.es.stop() or self.stalled >= STALL_GENERATIONS:
            self.restarts += 1
            self._start(self.rng.random(self.dim).tolist(), self.current_popsize * 2)
        self._asked = self.es.ask()
        return [list(map(float, np.clip(x, 0.0, 1.0))) for x in self._asked]

    def tell(self, points: list[list[float]], values: list[float]) -> None:
        if len(values) == len(self._asked):  # the budget's last, cut batch ends the search anyway
            self.es.tell(self._asked, values)
        best = min(values)
        if not math.isfinite(self.best) or best < self.best - 1e-3 * abs(self.best):
            self.best, self.stalled = best, 0
        else:
            self.stalled += 1

    def settings(self) -> dict[str, Any]:
        import cma

        return {"library": f"cma {cma.__version__}", "popsize": self.popsize, "sigma0": self.sigma0,
                "x0": "centre of the box", "bounds": "BoundTransform on [0, 1]^d", "restarts": "IPOP",
                "tolx": TOLX, "stall_generations": STALL_GENERATIONS,
                "restarts_done": self.restarts, "seed": self.seed}


def make_searcher(fal: Falsification, seed: int | None = None, optimizer: str | None = None) -> Searcher:
    """The optimiser a falsification file names (``optimizer``/``seed`` override it)."""
    seed = fal.seed if seed is None else seed
    which = optimizer or fal.optimizer
    if which == "random":
        return RandomSearch(len(fal.dimension), seed)
    return CmaSearch(len(fal.dimension), seed, fal.batch, fal.sigma0)


# --------------------------------------------------------------------------------------------
# The search (on the client)
# --------------------------------------------------------------------------------------------

Runner = Callable[[list[dict]], list[dict]]


def search(fal: Falsification, run_batch: Runner, *, seed: int | None = None, optimizer: str | None = None,
           budget: int | None = None, stop_at_violation: bool | None = None,
           progress: Callable[[Search], None] | None = None, searcher: Searcher | None = None) -> Search:
    """Minimise the objective's robustness over the box: ``run_batch(scenario dicts)`` returns
    :func:`evaluate_point`'s dicts in order. ``seed``, ``optimizer``, ``budget`` and
    ``stop_at_violation`` override the file's; ``searcher``, another optimiser (on [0, 1]^d)."""
    t0 = time.perf_counter()
    searcher = searcher or make_searcher(fal, seed, optimizer)
    budget = fal.budget if budget is None else budget
    stop = fal.stop_at_violation if stop_at_violation is None else stop_at_violation
    out = Search(fal, searcher.name, fal.seed if seed is None else seed)
    lows = np.array([lo for lo, _ in fal.bounds()])
    spans = np.array([hi - lo for lo, hi in fal.bounds()])
    batch = 0
    while len(out.evaluations) < budget:
        unit = searcher.ask(fal.batch)[: budget - len(out.evaluations)]
        points = [(lows + spans * np.asarray(u)).tolist() for u in unit]
        results = run_batch([fal.scenario_data(p) for p in points])
        for p, r in zip(points, results):
            out.evaluations.append(Evaluation(len(out.evaluations), batch, p, r["robustness"], bool(r["violated"]),
                                              r["status"], r["message"], r["engine"], r["wall_time"]))
        searcher.tell(unit, [e.value for e in out.evaluations[-len(points):]])
        batch += 1
        if progress is not None:
            progress(out)
        if stop and out.falsified:
            break
    out.settings = searcher.settings()
    out.wall_time = time.perf_counter() - t0
    return out


def dask_runner(client, fmu: str, sha: str, base_path: str, objective: tuple[str, int]) -> Runner:
    """Each batch's simulations as Dask tasks, one share of the points per worker thread
    (:func:`evaluate_points`: a worker runs its native points in one call into C), results in the
    points' order."""
    def run(datas: list[dict]) -> list[dict]:
        threads = max(1, sum(client.nthreads().values()))
        size = -(-len(datas) // threads)
        shares = [datas[i:i + size] for i in range(0, len(datas), size)]
        futures = [client.submit(evaluate_points, fmu, sha, part, base_path, objective, pure=False) for part in shares]
        return [r for part in client.gather(futures) for r in part]

    return run


def local_runner(sim, base_path: str, objective: tuple[str, int]) -> Runner:
    """Each batch in this process, on ``sim`` (for tests and scripts without a cluster)."""
    def run(datas: list[dict]) -> list[dict]:
        return [evaluate_on(sim, d, base_path, objective) for d in datas]

    return run


# --------------------------------------------------------------------------------------------
# The command
# --------------------------------------------------------------------------------------------

def add_falsify_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments of ``trirotor falsify`` (the parser lives in trirotor.app.cli)."""
    p.add_argument("file", type=Path, metavar="FILE", help="a falsification file (kind = \"trirotor.falsification\")")
    p.add_argument("-o", "--output", type=Path, default=Path("results"),
                   help="results folder (default: results); the search writes <output>/<name>/")
    p.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler (tcp://HOST:PORT)")
    p.add_argument("--workers", type=int, default=None, help="local workers (default: one per core)")
    p.add_argument("--fmu", type=Path, default=None, help="use this FMU instead of building ours")
    p.add_argument("--seed", type=int, default=None, help="override the file's seed")
    p.add_argument("--budget", type=int, default=None, help="override the file's budget")


def _progress_line(stream) -> Callable[[Search], None]:
    def show(s: Search) -> None:
        best = s.best_so_far()[-1]
        worst = s.worst
        where = ", ".join(f"{c} = {v:.6g}" for c, v in zip(s.falsification.columns, worst.point)) if worst else ""
        text = "undefined" if best is None else f"{best:+.6g}"
        flag = "  FALSIFIED" if s.falsified else ""
        stream.write(f"  {len(s.evaluations):>5} simulations, best robustness {text} ({where}){flag}\n")
        stream.flush()

    return show


@contextlib.contextmanager
def dask_runners(fmu: Path, *, scheduler: str | None = None, workers: int | None = None,
                 client=None) -> Iterator[Callable[[Falsification], Runner]]:
    """A Dask client (``client``, one to ``scheduler``, or a LocalCluster of ``workers`` processes,
    as ``trirotor sweep`` makes it) whose workers have loaded ``fmu``; yields ``runner_for(fal)``,
    the batch runner of one falsification on it. Dask's low-level logs are off meanwhile."""
    import dask
    import distributed  # noqa: F401 - its defaults first, or set() would undo them on exit
    from fmpy.util import sha256_checksum

    sha = sha256_checksum(str(fmu))
    with dask.config.set({"distributed.admin.low-level-log-length": DASK_LOG_LENGTH}):
        with _Connection(client, scheduler, workers) as c:
            _check_workers(c, str(fmu), sha)
            yield lambda fal: dask_runner(c, str(fmu), sha, str(fal.base_path), fal.objective_kind)


def run_falsification(fal: Falsification, outdir: Path, fmu: Path, *, scheduler: str | None = None,
                      workers: int | None = None, seed: int | None = None, budget: int | None = None,
                      client=None, stream=None) -> Search:
    """Run the search on Dask and write its outputs to ``outdir`` (created)."""
    stream = stream or sys.stderr
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise WriteError(f"cannot create {outdir}: {exc}") from None
    with dask_runners(fmu, scheduler=scheduler, workers=workers, client=client) as runner_for:
        result = search(fal, runner_for(fal), seed=seed, budget=budget, progress=_progress_line(stream))
    write_falsification(result, outdir)
    return result


def cmd_falsify(args: argparse.Namespace) -> int:
    """``trirotor falsify``: 0 not falsified, 1 falsified (a counterexample written), 2 bad input."""
    fal = load_falsification(args.file)
    if fal.engine == "native":  # found before anything runs, as `trirotor run` finds it
        from trirotor.sim.native_engine import unsupported

        why = unsupported(fal.base_scenario)
        if why is not None:
            raise TrirotorError(f"{fal.path}: engine: 'native' cannot run the base scenario: {why}")
    if args.scheduler:
        check_scheduler_address(args.scheduler)
    for name in ("seed", "budget"):
        v = getattr(args, name)
        if v is not None and v < (0 if name == "seed" else 1):
            raise TrirotorError(f"--{name} {v}: must be >= {0 if name == 'seed' else 1}")
    fmu = resolve_fmu(args.fmu)
    outdir = Path(args.output) / fal.name
    where = args.scheduler or f"{args.workers or os.cpu_count()} local workers"
    budget = args.budget or fal.budget
    print(f"== falsify {fal.name}: minimise the robustness of {fal.objective!r} over {len(fal.dimension)} "
          f"dimensions, {budget} simulations at most, {fal.optimizer} (seed "
          f"{fal.seed if args.seed is None else args.seed}), on {where}", flush=True)
    result = run_falsification(fal, outdir, fmu, scheduler=args.scheduler, workers=args.workers,
                               seed=args.seed, budget=args.budget)
    print(verdict_text(result))
    print(f"results in {outdir}")
    return EXIT_FAIL if result.falsified else EXIT_PASS

"""Speed of the co-simulation master, side by side with fmpy.simulate_fmu, and of sweeps on Dask.

    .venv/bin/python benchmarks/bench_master.py [--repeats 5] [--sweep-runs 24] [--no-sweep]
                                                [--baseline REV [--rounds 3]] [--fmu PATH] [--no-write]

Measured in one run on one machine:

1. our master (trirotor.sim.master.Simulator) on scenarios/paper_tracking.toml (10 s simulated at
   Ts = 3 ms, recording on): best of ``repeats``; the real-time factor is simulated time over wall
   time (the run loop as Trajectory.wall_time reports it, and evaluate() end to end with the
   metrics). With ``--baseline REV`` the same measurement of the master at git revision REV, on
   the same FMU file, in alternation with ours (each in a fresh process), for a before/after table
   with the wall times, the CPU time (steadier where other processes share the cores) and the ratio;
2. the same FMU and the same controller (trirotor_control.SmcTdeController) driven through
   ``fmpy.simulate_fmu`` with a ``step_finished`` callback, as a user would first write it: read
   the states in the callback, step the controller, set the thrust inputs; disturbances as fmpy
   ``input=`` signals (sampled on the master's RK4 stage grid, interpolated by fmpy). The instance,
   the model description and the extracted folder are reused across repeats (fmpy's
   efficient_loops pattern), so only the simulation itself is timed. Solvers: CVode (fmpy's
   default; its tolerance comes from the FMU's default experiment) and Euler with step_size = Ts;
3. the cost of one sample broken down, each piece being the master's own part timed alone: the
   plant I/O closures (PlantFMU.derivative_function, real_setter, real_getter) called in the
   loop's pattern, the integrator (integrators.Rk4.advance) with a stub in place of the FMU, the
   controller in the loop (controllers.make_controller: step and allocation), the input schedule
   (schedule.build_schedule, per run, per sample), the recording of a row; and, outside the timed
   loop, the metrics (evaluate.judge);
4. sweep throughput (runs per second) on a small sweep of paper_tracking with 1 and with 2 local
   Dask workers (cluster start-up excluded, the FMU already loaded on each worker).

Prints a table with the date and the machine, and writes it to docs/benchmarks.md (--no-write to
skip). Not a test: the numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import datetime
import gc
import io
import json
import math
import os
import platform
import statistics
import struct
import subprocess
import sys
import tarfile
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from trirotor.sim.controllers import make_controller  # noqa: E402
from trirotor.analysis.evaluate import evaluate, judge  # noqa: E402
from trirotor.sim.integrators import Rk4  # noqa: E402
from trirotor.sim.master import Simulator, _table, configure_plant  # noqa: E402
from trirotor.fmi.plant import STATES, THRUSTS, TORQUES, resolve_fmu  # noqa: E402
from trirotor.spec.scenario import AXES, parse_scenario, read_toml  # noqa: E402
from trirotor.sim.schedule import build_schedule  # noqa: E402
from trirotor.spec.signals import BuildContext  # noqa: E402

SCENARIO = ROOT / "scenarios" / "paper_tracking.toml"
TARGET_RTF = 160.0  # issue 25: the Python master back to at least 160x real time on paper_tracking
TARGET_VS_FMPY = 8.0
TARGET_SCALING = 1.7


def best_of(fn, repeats: int) -> tuple[float, object]:
    best, out = math.inf, None
    for _ in range(repeats):
        gc.collect()
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


# --------------------------------------------------------------------------------------------
# 1. our master
# --------------------------------------------------------------------------------------------

def bench_master(sim: Simulator, sc, repeats: int) -> dict:
    loops, totals, res = [], [], None
    for _ in range(repeats):
        gc.collect()
        t0 = time.perf_counter()
        res = evaluate(sim, sc)
        totals.append(time.perf_counter() - t0)
        loops.append(res.wall_time)
    assert res.status == "ok", res.message
    return {"loop": min(loops), "total": min(totals), "result": res}


# --------------------------------------------------------------------------------------------
# 2. fmpy.simulate_fmu with a step_finished callback
# --------------------------------------------------------------------------------------------

class FmpyPath:
    """The same FMU and controller through fmpy.simulate_fmu (instance and folder reused)."""

    def __init__(self, fmu_path: Path, sc):
        from fmpy import extract, instantiate_fmu, read_model_description

        self.sc = sc
        self.tmp = tempfile.mkdtemp(prefix="bench-fmpy-")
        self.unzipdir = extract(str(fmu_path), unzipdir=self.tmp)
        self.md = read_model_description(fmu_path)
        self.fmu = instantiate_fmu(self.unzipdir, self.md, fmi_type="ModelExchange")
        ctx = BuildContext(base_dir=sc.base_dir, duration=sc.duration + sc.Ts)
        self.ref = {a: sc.reference[a].build(ctx) for a in AXES if a in sc.reference}
        # Disturbances as an fmpy input signal on a Ts / 4 grid (linearly interpolated by fmpy).
        t = np.arange(sc.n_samples * 4 + 1) * (sc.Ts / 4)
        names = list(sc.disturbance)
        sig = np.zeros(len(t), dtype=[("time", np.float64)] + [(n, np.float64) for n in names])
        sig["time"] = t
        for n in names:
            sig[n] = sc.disturbance[n].build(ctx).sample(t)
        self.input = sig
        exp = self.md.defaultExperiment
        self.tolerance = float(exp.tolerance) if exp is not None and exp.tolerance else 1e-5

    def run(self, solver: str, per_sample: int = 1):
        """One run; ``per_sample`` > 1 (Euler only): that many steps (and callbacks) per Ts, the
        controller stepping on every ``per_sample``-th callback."""
        from fmpy import simulate_fmu

        sc, fmu = self.sc, self.fmu
        Ts = sc.Ts
        ctrl = make_controller(sc)
        refs = [self.ref.get(a) for a in AXES]
        zero = (0.0, 0.0, 0.0)

        def reference(t):
            d = [r.derivs(t) if r is not None else zero for r in refs]
            return tuple(x[0] for x in d), tuple(x[1] for x in d), tuple(x[2] for x in d)

        vr = {v.name: v.valueReference for v in self.md.modelVariables}
        state_vr = [vr[n] for n in STATES]
        thrust_vr = [vr[n] for n in THRUSTS]
        rows = []
        # The command for [0, Ts) from the initial state, as start values of the thrust inputs.
        x0 = sc.initial.as_tuple()
        tau = ctrl.step(0.0, x0[:3], x0[3:], *reference(0.0))
        f = ctrl.allocate(tau)
        rows.append((0.0, *x0, *tau, *f))
        p = sc.plant
        start = {"Ix": p.Ix, "Iy": p.Iy, "Iz": p.Iz, "l1": p.l1, "l2": p.l2, "l3": p.l3,
                 "alpha": p.alpha, "f1": f[0], "f2": f[1], "f3": f[2]}
        start.update(dict(zip(("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot"), x0)))
        calls = [0]

        def step_finished(time_, recorder):
            calls[0] += 1
            if calls[0] % per_sample:
                return True
            x = fmu.getReal(state_vr)
            t = calls[0] // per_sample * Ts
            x1d, x2d, x2dd = reference(t)
            tau = ctrl.step(t, x[:3], x[3:], x1d, x2d, x2dd)
            f = ctrl.allocate(tau)
            fmu.setReal(thrust_vr, list(f))
            rows.append((t, *x, *tau, *f))
            return True

        fmu.reset()
        h = Ts / per_sample
        kwargs = dict(step_size=h) if solver == "Euler" else {}
        with contextlib.redirect_stdout(io.StringIO()):  # "missing input" notes for f1..f3, alpha
            result = simulate_fmu(
                self.unzipdir, start_time=0.0, stop_time=sc.n_samples * Ts, solver=solver,
                output_interval=h, start_values=start, input=self.input,
                output=["phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot"],
                step_finished=step_finished, model_description=self.md, fmu_instance=fmu,
                record_events=False, **kwargs)
        return result[::per_sample], rows

    def close(self) -> None:
        import shutil

        self.fmu.freeInstance()
        shutil.rmtree(self.tmp, ignore_errors=True)


def max_tracking_error(sc, t: np.ndarray, angles: np.ndarray, t_from: float) -> float:
    ctx = BuildContext(base_dir=sc.base_dir, duration=sc.duration + sc.Ts)
    sel = t >= t_from - 1e-9
    err = 0.0
    for i, a in enumerate(AXES):
        ref = sc.reference[a].build(ctx).sample(t) if a in sc.reference else np.zeros_like(t)
        err = max(err, float(np.max(np.abs(angles[sel, i] - ref[sel]))))
    return err


# --------------------------------------------------------------------------------------------
# 3. one sample broken down
# --------------------------------------------------------------------------------------------

def _per_sample(fn, n: int, repeats: int) -> float:
    best, _ = best_of(fn, repeats)
    return best / n * 1e6


def breakdown(sim: Simulator, sc, res, repeats: int) -> dict[str, float]:
    """Microseconds per sample of each part of the master's loop, each the master's own code timed alone."""
    N, m = sc.n_samples, sc.solver.substeps
    h = sc.Ts / m
    plant = sim.plant
    out: dict[str, float] = {}
    schedule = build_schedule(sc, m)

    # (a) the plant I/O closures in the loop's pattern: thrusts set and torques read once a sample,
    # then per RK4 step four derivative calls (k1 and k3 without setting time or disturbances).
    configure_plant(plant, sc, schedule.constant)
    derivs = plant.derivative_function(schedule.varying)
    set_f, get_tau = plant.real_setter(THRUSTS), plant.real_getter(TORQUES)
    stages = schedule.stage_values or [None] * (2 * m * N + 1)
    state = plant.states()  # the attitude, then any actuator states the FMU has
    f = (0.1, 0.2, 0.3)

    def plant_io():
        for k in range(N):
            t = k * sc.Ts
            set_f(t, f)
            get_tau()
            for j in range(m):
                t0, i0 = t + j * h, 2 * (m * k + j)
                derivs(t0, state, stages[i0], True)
                derivs(t0 + h / 2, state, stages[i0 + 1])
                derivs(t0 + h / 2, state, stages[i0 + 1], True)
                derivs(t0 + h, state, stages[i0 + 2])

    n_calls = 2 + m * (10 + (2 if schedule.varying else 0))
    out[f"plant I/O: FMU calls through PlantFMU's closures ({n_calls} a sample)"] = _per_sample(plant_io, N, repeats)

    # (b) the integrator's own arithmetic and glue: integrators.Rk4 with the FMU stubbed out (a stub
    # with the scalar-state entry points the plant's derivative function has: derivs.at, derivs.same).
    const = tuple(([0.1, -0.2, 0.3, 0.01, 0.02, -0.03] + [0.0] * plant.nx)[: plant.nx])

    def stub(t, x, v, same=False):
        return const

    stub.at = lambda t, v, *x: const
    stub.same = lambda t, *x: const
    advance = Rk4(stub, sc.Ts, m, schedule, nx=plant.nx).advance

    def rk4():
        x = state[:]
        for k in range(N):
            x = advance(k, k * sc.Ts, x)

    out[f"integrator: Rk4.advance over {plant.nx} states, FMU stubbed"] = _per_sample(rk4, N, repeats)

    # (c) the controller in the loop (step + allocation), fed the recorded trajectory.
    X = [tuple(r) for r in np.column_stack([res.column(n) for n in STATES]).tolist()]
    ctrl = make_controller(sc)

    def controller():
        ctrl.impl.reset()
        step, allocate = ctrl.step, ctrl.allocate
        for k in range(N + 1):
            allocate(step(k * sc.Ts, X[k][:3], X[k][3:], schedule.x1d[k], schedule.x2d[k], schedule.x2d_dot[k]))
            ctrl.telemetry()

    out["controller: step + allocation + telemetry (controllers.LoopController)"] = \
        _per_sample(controller, N + 1, repeats)

    # (d) the input schedule, built once per run: per sample.
    out["input schedule: schedule.build_schedule (per run, per sample)"] = \
        _per_sample(lambda: build_schedule(sc, m), N + 1, repeats)

    # (e) recording: the loop's row of 19 values (what only the run knows), packed as doubles, and
    # the final array with the schedule's references and disturbances beside them (master._table).
    row_src = [tuple(r) for r in res.data.tolist()]
    pack = struct.Struct("19d").pack

    def recording():
        rows = bytearray()
        extend = rows.extend
        for k in range(N + 1):
            tau = f3 = (0.1, 0.2, 0.3)
            extend(pack(row_src[k][0], *X[k], *tau, *f3, *row_src[k][22:28]))
        _table(rows, schedule.sampled, len(res.columns))

    out["recording (rows packed + final array)"] = _per_sample(recording, N + 1, repeats)
    out["metrics + criteria: evaluate.judge (after the loop; not in the RTF)"] = \
        _per_sample(lambda: judge(res), N + 1, repeats)
    return out


# --------------------------------------------------------------------------------------------
# 1b. the master at another revision, side by side
# --------------------------------------------------------------------------------------------

_DRIVER = textwrap.dedent("""
    import gc, json, sys, time
    try:
        from trirotor.sim.master import Simulator
        from trirotor.spec.scenario import load_scenario
    except ImportError:  # before the layout by layer (trirotor.master, trirotor.scenario)
        from trirotor.master import Simulator
        from trirotor.scenario import load_scenario
    try:
        from trirotor.analysis.evaluate import evaluate
    except ImportError:
        try:
            from trirotor.evaluate import evaluate
        except ImportError:  # before the restructure, Simulator.run computed the metrics itself
            def evaluate(sim, sc):
                return sim.run(sc)
    fmu, scenario, repeats = sys.argv[1], sys.argv[2], int(sys.argv[3])
    with Simulator(fmu) as sim:
        sc = load_scenario(scenario)
        loops, totals, cpus = [], [], []
        for _ in range(repeats):
            gc.collect()
            t0, c0 = time.perf_counter(), time.process_time()
            res = evaluate(sim, sc)
            totals.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
            loops.append(res.wall_time)
        assert res.status == "ok", res.message
    print(json.dumps({"loop": min(loops), "total": min(totals), "cpu": min(cpus),
                      "file": Simulator.__module__ and sys.modules[Simulator.__module__].__file__}))
""")


def _tree_at(rev: str, dest: Path) -> Path:
    """The harness and controller of git revision ``rev`` under ``dest``, importable as trirotor and
    trirotor_control (symlinks in ``dest/path``; before the rename they were harness and controller)."""
    data = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "harness", "controller"],
                          check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tf:
        tf.extractall(dest / "src", filter="data")
    shim = dest / "path"
    shim.mkdir()
    src = dest / "src"
    if (src / "harness" / "trirotor").is_dir():  # the layout where each import name is its folder
        links = (("trirotor", "harness/trirotor"), ("trirotor_control", "controller/trirotor_control"))
    else:
        links = (("trirotor", "harness"), ("trirotor_control", "controller"), ("harness", "harness"),
                 ("controller", "controller"))
    for name, folder in links:
        (shim / name).symlink_to(src / folder)
    return shim


def bench_revisions(fmu: Path, rev: str, repeats: int, rounds: int = 3) -> dict[str, dict]:
    """Our master and the one at ``rev``, each in a fresh process, alternated ``rounds`` times:
    for each measure the best over the rounds, and under ``median`` the median over the rounds of
    each process's best (the spread that other load on the machine adds)."""
    best: dict[str, dict] = {}
    seen: dict[str, dict[str, list[float]]] = {}
    with tempfile.TemporaryDirectory(prefix="bench-rev-") as tmp:
        paths = {"this tree": None, rev: _tree_at(rev, Path(tmp))}
        for _ in range(rounds):
            for label, shim in paths.items():
                env = dict(os.environ)
                if shim is not None:
                    env["PYTHONPATH"] = str(shim)  # PathFinder comes before the editable finder
                r = subprocess.run([sys.executable, "-c", _DRIVER, str(fmu), str(SCENARIO), str(repeats)],
                                   env=env, capture_output=True, text=True, check=True)
                got = json.loads(r.stdout.strip().splitlines()[-1])
                got.setdefault("cpu", got["total"])
                if shim is not None and not got["file"].startswith(tmp):
                    raise RuntimeError(f"the baseline imported {got['file']}, not revision {rev}")
                if label not in best:
                    best[label] = got
                for key in ("loop", "total", "cpu"):  # the best of each measure over the rounds
                    best[label][key] = min(best[label][key], got[key])
                    seen.setdefault(label, {}).setdefault(key, []).append(got[key])
    for label, v in best.items():
        v["median"] = {key: statistics.median(vals) for key, vals in seen[label].items()}
    return best


# --------------------------------------------------------------------------------------------
# 4. sweep throughput
# --------------------------------------------------------------------------------------------

SWEEP = """\
kind = "trirotor.sweep"
name = "bench_sweep"
base = "{base}"
runs = {runs}
seed = 1
[[dimension]]
path = "plant.Ix"
uniform = {{ low = 0.7, high = 1.3 }}
relative = true
"""


def bench_sweep(fmu: Path, runs: int, repeats: int = 2) -> dict[int, dict]:
    """Runs per second with 1 and with 2 local workers: both clusters started (and the FMU loaded
    on every worker) first, then the sweep run alternately on each, best of ``repeats``."""
    from distributed import Client

    from fmpy.util import sha256_checksum as sha256_of

    from trirotor.app.sweep_run import _local_cluster, run_sweep, worker_probe
    from trirotor.spec.sweep_spec import load_sweep, plan_runs

    import logging

    logging.getLogger("distributed").setLevel(logging.ERROR)
    out: dict[int, dict] = {}
    clusters, clients = {}, {}
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        path = Path(tmp) / "bench_sweep.toml"
        path.write_text(SWEEP.format(base=SCENARIO.as_posix(), runs=runs))
        sweep = load_sweep(path)
        plans = plan_runs(sweep)
        try:
            for n in (1, 2):
                clusters[n] = _local_cluster(n)
                clients[n] = Client(clusters[n])
                clients[n].run(worker_probe, str(fmu), sha256_of(fmu))
            for rep in range(repeats):
                for n in (1, 2):
                    o = run_sweep(sweep, Path(tmp) / f"w{n}-{rep}", fmu, client=clients[n],
                                  figures=False, progress=False, plans=plans)
                    assert len(o.rows) == runs and all(r["status"] == "ok" for r in o.rows)
                    if n not in out or o.wall_time < out[n]["wall"]:
                        out[n] = {"wall": o.wall_time, "rate": runs / o.wall_time,
                                  "mean_run": o.summary["mean_run_wall_time_s"]}
        finally:
            for n in clients:
                clients[n].close()
                clusters[n].close()
    return out


# --------------------------------------------------------------------------------------------

def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = "load average %.2f %.2f %.2f" % os.getloadavg()
    except OSError:
        load = "load average unknown"
    return (f"{platform.platform()}, {cpu}, {os.cpu_count()} CPUs, Python "
            f"{platform.python_version()}; {load} at the start")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fmpy-repeats", type=int, default=2)
    ap.add_argument("--sweep-runs", type=int, default=24)
    ap.add_argument("--no-sweep", action="store_true")
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--baseline", default=None, metavar="REV",
                    help="also measure the master at this git revision (before/after table)")
    ap.add_argument("--rounds", type=int, default=3, help="before/after: alternations of the two revisions")
    ap.add_argument("--fmu", type=Path, default=None, help="plant FMU (default: build ours)")
    args = ap.parse_args(argv)

    fmu = resolve_fmu(args.fmu)
    data = read_toml(SCENARIO)
    sc = parse_scenario(data, SCENARIO)
    lines: list[str] = []

    def emit(s: str = "") -> None:
        print(s, flush=True)
        lines.append(s)

    now = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    emit(f"# bench_master: {now}")
    emit(f"machine: {machine()}")
    emit(f"scenario: {SCENARIO.relative_to(ROOT)}: {sc.duration:g} s at Ts = {sc.Ts:g} s "
         f"({sc.n_samples} samples), RK4 with {sc.solver.substeps} substeps, recording on")
    emit()

    with Simulator(fmu) as sim:
        m = bench_master(sim, sc, args.repeats)
        res = m["result"]
        t_sim = sc.n_samples * sc.Ts
        rtf_loop = t_sim / m["loop"]
        rtf_total = t_sim / m["total"]
        # Reference solution for the integration error: the master with scipy's DOP853.
        d = copy.deepcopy(data)
        d["solver"] = {"method": "scipy", "rtol": 1e-10, "atol": 1e-12}
        ref = sim.run(parse_scenario(d, SCENARIO))
        assert ref.status == "ok", ref.message
        A = ref.data[:, 1:4]

        def state_error(angles: np.ndarray) -> float:
            n = min(len(angles), len(A))
            return float(np.max(np.abs(angles[:n] - A[:n])))

        rows_out = [("our master, run loop (Trajectory.wall_time), best of %d" % args.repeats,
                     m["loop"], res.data[:, 1:4], res.column("time")),
                    ("our master, evaluate() end to end (with metrics)", m["total"], None, None)]
        fp = FmpyPath(fmu, sc)
        fm = {}
        try:
            for solver, n, label in (
                    ("CVode", 1, f"fmpy.simulate_fmu + step_finished, CVode (rtol {fp.tolerance:g})"),
                    ("Euler", 1, "fmpy.simulate_fmu + step_finished, Euler (h = Ts)"),
                    ("Euler", 10, "  the same, Euler with h = Ts/10 (10 callbacks a sample)")):
                wall, (r, _) = best_of(lambda: fp.run(solver, n), args.fmpy_repeats)
                ang = np.column_stack([r[a] for a in AXES])
                fm[(solver, n)] = wall
                rows_out.append((label, wall, ang, r["time"]))
        finally:
            fp.close()

        parts = breakdown(sim, sc, res, args.repeats)

    per_sample = m["loop"] / (sc.n_samples + 1) * 1e6
    w = 72
    emit(f"{'path (10 s simulated)':<{w}} {'wall [s]':>8} {'x real time':>11} {'max|e| [rad]':>12} "
         f"{'int. err [rad]':>14}")
    for label, wall, ang, tt in rows_out:
        if ang is None:
            emit(f"{label:<{w}} {wall:8.3f} {t_sim / wall:11.1f}")
            continue
        e = max_tracking_error(sc, tt[: len(ang)], ang, sc.metrics.start_time)
        emit(f"{label:<{w}} {wall:8.3f} {t_sim / wall:11.1f} {e:12.3g} {state_error(ang):14.2g}")
    emit("  max|e|: largest tracking error from metrics.start_time on; int. err: largest angle "
         "difference from a DOP853 (rtol 1e-10) solution of the same closed loop")
    emit()
    emit(f"one sample of our master broken down [us], each piece timed alone "
         f"(measured: {per_sample:.1f} us/sample)")
    total_parts = 0.0
    for k, v in parts.items():
        emit(f"  {k:<{w}} {v:8.2f}")
        if not k.startswith("metrics"):
            total_parts += v
    emit(f"  {'sum of the loop pieces':<{w}} {total_parts:8.2f}")
    emit()

    fresh_loop = None
    if args.baseline:
        revs = bench_revisions(fmu, args.baseline, args.repeats, args.rounds)
        fresh_loop = next(iter(revs.values()))["loop"]  # this tree's, best over the rounds
        emit(f"before/after: the master of this tree and of revision {args.baseline}, same FMU, each in "
             f"fresh processes, alternated {args.rounds} times, best of {args.repeats} runs each")
        emit(f"  {'revision':<24} {'loop [s]':>9} {'x real time':>11} {'end to end [s]':>15} {'x real time':>11} "
             f"{'CPU [s]':>8} {'x real time':>11}")
        for label, v in revs.items():
            for kind, w in (("best", v), ("median", v["median"])):
                emit(f"  {label + ', ' + kind:<24} {w['loop']:9.3f} {t_sim / w['loop']:11.1f} {w['total']:15.3f} "
                     f"{t_sim / w['total']:11.1f} {w['cpu']:8.3f} {t_sim / w['cpu']:11.1f}")
        (a, va), (b, vb) = revs.items()
        ma, mb = va["median"], vb["median"]
        emit(f"  {a} / {b}: {vb['loop'] / va['loop']:.2f}x the speed of the loop, {vb['cpu'] / va['cpu']:.2f}x in "
             "CPU time (the end-to-end process time of evaluate(): on a loaded machine the steadier measure); "
             f"medians {mb['loop'] / ma['loop']:.2f}x and {mb['cpu'] / ma['cpu']:.2f}x")
        try:
            emit("  load average %.2f %.2f %.2f at the end" % os.getloadavg())
        except OSError:
            pass
        emit()

    sw = None
    if not args.no_sweep:
        sw = bench_sweep(fmu, args.sweep_runs)
        emit(f"sweep throughput: {args.sweep_runs} runs of {SCENARIO.name} (plant.Ix drawn), "
             "local Dask workers, start-up excluded")
        for n, v in sw.items():
            emit(f"  {n} worker{'s' if n > 1 else ' '}: {v['wall']:7.2f} s  {v['rate']:6.2f} runs/s  "
                 f"(mean run {v['mean_run']:.3f} s)")
        if sw[2]["mean_run"] > 1.3 * sw[1]["mean_run"]:
            emit("  note: with 2 workers a run took %.1fx as long as with 1: the two worker processes "
                 "did not get a core each (other load on the machine)" % (sw[2]["mean_run"] / sw[1]["mean_run"]))
        emit()

    emit("targets")
    cv = fm[("CVode", 1)] / m["loop"]
    eu = fm[("Euler", 1)] / m["loop"]
    eu10 = fm[("Euler", 10)] / m["loop"]

    def verdict(ok: bool) -> str:
        return "met" if ok else "MISSED"

    # In fresh processes when the before/after ran (this process's first runs are slow on a shared VM)
    rtf_target = t_sim / fresh_loop if fresh_loop else rtf_loop
    emit(f"  master >= {TARGET_RTF:g}x real time: {rtf_target:.1f}x "
         + ("(fresh processes, best; " if fresh_loop else "(")
         + f"in this process {rtf_loop:.1f}x, end to end {rtf_total:.1f}x) -> {verdict(rtf_target >= TARGET_RTF)}")
    emit(f"  master >= {TARGET_VS_FMPY:g}x faster than simulate_fmu: {cv:.1f}x vs CVode "
         f"-> {verdict(cv >= TARGET_VS_FMPY)}; {eu:.1f}x vs Euler h = Ts -> "
         f"{verdict(eu >= TARGET_VS_FMPY)} ({eu10:.1f}x vs Euler h = Ts/10)")
    if sw:
        sc_ = sw[2]["rate"] / sw[1]["rate"]
        emit(f"  2 workers >= {TARGET_SCALING:g}x the throughput of 1: {sc_:.2f}x -> "
             f"{verdict(sc_ >= TARGET_SCALING)}")

    if not args.no_write:
        doc = ROOT / "docs" / "benchmarks.md"
        text = doc.read_text() if doc.exists() else ""
        marker = "<!-- latest bench_master table -->"
        table = marker + "\n```\n" + "\n".join(lines) + "\n```\n" + marker.replace("latest", "end")
        if marker in text and marker.replace("latest", "end") in text:
            head = text.split(marker)[0]
            tail = text.split(marker.replace("latest", "end"), 1)[1]
            doc.write_text(head + table + tail)
        else:
            doc.write_text(text + ("\n" if text else "") + table + "\n")
        print(f"\n(written to {doc.relative_to(ROOT)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

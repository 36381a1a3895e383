"""Sweep throughput next to the machine's limit, every figure measured side by side in one run.

    .venv/bin/python benchmarks/bench_sweep.py [--runs 20000] [--baseline-runs 2000] [--workers 2]

1. The C limit: the bare C closed loop of paper_tracking (loop.c, the C SMC+TDE law, RK4, our
   checks; the FMU's model.c called directly, no FMI wrapper and no Python between runs: the run
   struct and the controller reset in place) run over and over in ``workers`` processes at the same
   time for ``--limit-s`` seconds: runs/s on that many cores. Beside it, the same loop through the
   FMU's own fmi2 functions with the instance restarted in C between runs (NativeEngine.run_batch
   of 64 identical runs: trn_run_batch and the batch's preparation, no metrics, no Dask): the limit
   of the native engine's batches.
2. Sweeps of paper_tracking with plant.Ix drawn (+-30 %), native engine, ``workers`` local Dask
   workers, figures off: ``--runs`` draws as `trirotor sweep` runs them now (the draws batched into
   C, the metrics of a batch together) and ``--baseline-runs`` draws one run at a time as before
   (sweep_run.run_task per run: the previous worker path), each end to end (start-up, planning,
   runs, summary), its running phase (first task submitted to last result) and its start-up;
   every rate as a fraction of the C limit.
3. The shipped 200-run sweep (scenarios/sweep_inertia_mismatch.toml): end to end, and its figures
   (sweep_report.write_figures on its runs.csv, best of 3), wall and CPU time.
Also the machine's load average before and after. Prints a markdown table. Not a test: the numbers
depend on the machine and its load (on a shared machine, compare the rows of one run only).
"""

from __future__ import annotations

import argparse
import ctypes
import datetime
import multiprocessing as mp
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

TRACKING = """\
kind = "trirotor.sweep"
name = "bench_tracking"
base = "{base}"
runs = {runs}
seed = 1
[override.solver]
engine = "native"
[[dimension]]
path = "plant.Ix"
uniform = {{ low = 0.7, high = 1.3 }}
relative = true
"""


# -- 1. the C limit ----------------------------------------------------------------------------------

def _c_loop(args: tuple[str, float, float, str]) -> tuple[int, float]:
    """In a worker process: paper_tracking's C loop run again and again from ``start_at`` (a
    time.time()) for ``seconds``; (runs, seconds). ``kind``: "direct" (the model called directly)
    or "fmu" (through the FMU, restarted in C between runs)."""
    build, start_at, seconds, kind = args
    import numpy as np

    import bench_native as bn
    from trirotor.sim import native_engine as ne
    from trirotor.sim.master import COLUMNS, Simulator
    from trirotor.spec.scenario import load_scenario

    sc = load_scenario(ROOT / "scenarios" / "paper_tracking.toml")
    with Simulator() as sim:
        engine = ne.NativeEngine(sim.plant)
        if kind == "direct":
            lib = bn.direct_library(sim.plant.fmu_path, Path(build), stub=False)
            bn.direct_run(lib, engine, sc)  # checks the rows once; leaves the struct prepared
            r = engine._run
            rows = np.empty((sc.n_samples + 1, len(COLUMNS)))
            lib_c = engine._prepare(sc, rows)
            x0 = list(r.x)
            params = ne.c_params(ne.smc_tde_params(sc))
            mem = ctypes.c_void_p(r.controller)
            model = (ctypes.c_double * -(-lib.direct_sizeof() // 8))()
            lib.direct_start(model)
            vr, p = engine.plant.value_reference, sc.plant
            for name, v in {"Ix": p.Ix, "Iy": p.Iy, "Iz": p.Iz, "l1": p.l1, "l2": p.l2, "l3": p.l3,
                            "alpha": p.alpha, **engine._sched.constant}.items():
                lib.direct_set_real(model, (ctypes.c_uint * 1)(vr(name)), ctypes.c_size_t(1), (ctypes.c_double * 1)(v))
            addr = lambda name: ctypes.cast(getattr(lib, name), ctypes.c_void_p).value  # noqa: E731
            r.plant = ne._Plant(ctypes.addressof(model), addr("direct_set_real"), addr("direct_get_real"),
                                addr("direct_set_time"), addr("direct_set_states"), addr("direct_get_derivatives"))
            lib.smc_tde_init.argtypes = (ctypes.c_void_p, ctypes.c_void_p, ctypes.c_double)

            def one() -> None:
                r.x[:] = x0
                r.k, r.fresh = 0, 0
                lib_c.smc_tde_init(mem, ctypes.byref(params), 1e-3)
                assert lib.trn_run_samples(ctypes.byref(r), sc.n_samples + 1) == 0
        else:
            scs = [sc] * 64

            def one() -> None:  # 64 runs a call: trn_run_batch, no Python between runs
                out = engine.run_batch(scs, schedules)
                assert out[-1][1] == "ok"
            schedules: dict = {}
        one()
        while time.time() < start_at:
            time.sleep(0.01)
        t0, n = time.perf_counter(), 0
        while time.perf_counter() - t0 < seconds:
            one()
            n += 1 if kind == "direct" else 64
        return n, time.perf_counter() - t0


def c_limit(workers: int, seconds: float, kind: str, build: Path) -> float:
    """Runs/s of the C loop on ``workers`` cores at once (the sum of the processes' rates)."""
    ctx = mp.get_context("spawn")
    with ctx.Pool(workers) as pool:
        start_at = time.time() + 6.0  # after every process has imported and built
        res = pool.map(_c_loop, [(str(build), start_at, seconds, kind)] * workers)
    return sum(n / dt for n, dt in res)


# -- 2. and 3. sweeps --------------------------------------------------------------------------------

def sweep(path: Path, out: Path, workers: int, task=None, figures: bool = False) -> dict:
    from trirotor.app.sweep_run import run_sweep
    from trirotor.fmi.plant import resolve_fmu
    from trirotor.spec.sweep_spec import load_sweep

    t0 = time.perf_counter()
    sw = load_sweep(path, validate=False)  # as `trirotor sweep` loads it: the draws validated in run_sweep
    outcome = run_sweep(sw, out, resolve_fmu(), workers=workers, figures=figures, progress=False, started=t0,
                        task=task)
    wall = time.perf_counter() - t0
    s = outcome.summary
    assert s["runs_recorded"] == sw.n_runs, s
    return {"n": sw.n_runs, "wall": wall, "end_to_end": sw.n_runs / wall, "running": s["running_runs_per_s"],
            "startup": s["startup_s"], "passed": s["passed"]}


def figures_time(path: Path, out: Path) -> tuple[float, float]:
    """Best of 3 (wall, CPU) seconds of write_figures on a finished sweep's runs.csv."""
    from bench_sweep_figures import cpu_s
    from trirotor.outputs.sweep_report import RunsTable, write_figures
    from trirotor.spec.sweep_spec import load_sweep

    sw = load_sweep(path)
    table = RunsTable.load(out / "runs.csv", sw)
    best = (1e9, 1e9)
    for i in range(3):
        dest = out / f"fig{i}"
        dest.mkdir()
        w0, c0 = time.perf_counter(), cpu_s()  # with the forked child that draws the histograms
        names = write_figures(sw, table, dest)
        best = min(best, (time.perf_counter() - w0, cpu_s() - c0))
    assert len(names) >= 10, names
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=20_000, help="draws of the batched sweep")
    ap.add_argument("--baseline-runs", type=int, default=2_000, help="draws run one at a time (0: skip)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--limit-s", type=float, default=5.0, help="seconds each C limit is measured")
    args = ap.parse_args(argv)
    from trirotor.app.sweep_run import run_task

    load0 = os.getloadavg()
    print(f"# bench_sweep: {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC; {platform.platform()}, "
          f"{os.cpu_count()} CPUs, Python {platform.python_version()}, {args.workers} workers; "
          f"load average {load0[0]:.1f} {load0[1]:.1f} {load0[2]:.1f} at the start")
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        tmp = Path(tmp)
        lim = c_limit(args.workers, args.limit_s, "direct", tmp / "build")
        lim_fmu = c_limit(args.workers, args.limit_s, "fmu", tmp / "build")
        track = tmp / "tracking.toml"
        base = (ROOT / "scenarios" / "paper_tracking.toml").as_posix()
        track.write_text(TRACKING.format(base=base, runs=args.runs))
        new = sweep(track, tmp / "new", args.workers)
        old = None
        if args.baseline_runs:
            track_old = tmp / "tracking_old.toml"
            track_old.write_text(TRACKING.format(base=base, runs=args.baseline_runs))
            old = sweep(track_old, tmp / "old", args.workers, task=run_task)
        shipped = sweep(ROOT / "scenarios" / "sweep_inertia_mismatch.toml", tmp / "shipped", args.workers)
        fig_wall, fig_cpu = figures_time(ROOT / "scenarios" / "sweep_inertia_mismatch.toml", tmp / "shipped")
        lim_end = c_limit(args.workers, args.limit_s, "direct", tmp / "build")  # again: did the load move?
    load1 = os.getloadavg()
    lim_start, lim = lim, 0.5 * (lim + lim_end)  # the fractions are of the mean: the load may move

    def pct(v: float) -> str:
        return f"{100 * v / lim:.0f} %"

    print(f"\nC limit (bare C closed loop of paper_tracking, model called directly), {args.workers} cores: "
          f"**{lim:,.0f} runs/s** ({1e3 * args.workers / lim:.2f} ms a run a core), the mean of "
          f"{lim_start:,.0f} runs/s at the start and {lim_end:,.0f} at the end; every fraction below is of the mean")
    print(f"C loop through the FMU, restarted in C between runs (NativeEngine.run_batch of 64 runs, no metrics): "
          f"{lim_fmu:,.0f} runs/s ({pct(lim_fmu)} of the C limit)\n")
    print("| paper_tracking, plant.Ix drawn, native | runs | end to end [runs/s] | of the C limit | "
          "running phase [runs/s] | of the C limit | start-up [s] | wall [s] |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    rows = [("batched into C (now)", new)] + ([("one run at a time (before)", old)] if old else [])
    for label, r in rows:
        print(f"| {label} | {r['n']:,} | {r['end_to_end']:,.0f} | {pct(r['end_to_end'])} | {r['running']:,.0f} | "
              f"{pct(r['running'])} | {r['startup']:.2f} | {r['wall']:.1f} |")
    print(f"| shipped sweep_inertia_mismatch (6 dimensions drawn), figures off | {shipped['n']} | "
          f"{shipped['end_to_end']:,.0f} | {pct(shipped['end_to_end'])} | {shipped['running']:,.0f} | "
          f"{pct(shipped['running'])} | {shipped['startup']:.2f} | {shipped['wall']:.1f} |")
    print(f"\n10^5 runs at the batched sweep's end-to-end rate: {1e5 / new['end_to_end']:.0f} s"
          + (f" (one at a time: {1e5 / old['end_to_end']:.0f} s)" if old else "")
          + f"; at the C limit: {1e5 / lim:.0f} s")
    print(f"Figures of the 200-run shipped sweep (write_figures, 10 PNG), best of 3: {fig_wall:.2f} s wall, "
          f"{fig_cpu:.2f} s CPU")
    print(f"Load average at the end: {load1[0]:.1f} {load1[1]:.1f} {load1[2]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

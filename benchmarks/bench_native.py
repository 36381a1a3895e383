"""Speed, equality and memory of the native engine (trirotor.sim.native_engine) next to the Python master.

    .venv/bin/python benchmarks/bench_native.py [--repeats 20] [--memory-runs 2000] [--fmu PATH]

Measured in one run on one machine, on the same FMU instance:

1. scenarios/paper_tracking.toml (10 s simulated at Ts = 3 ms) end to end, best (and median) of
   ``repeats`` runs of each, alternated so that both engines see the same load:
   the native engine (NativeEngine.run: schedule, FMU configuration, the C loop, the rows) and the
   Python master (Simulator.run), each also with the metrics (evaluate.judge) as evaluate() runs
   them; the real-time factor is simulated time over wall time, and the ratio native / Python;
2. the native run broken down: the input schedule, the FMU configuration, the whole Python
   preparation of a run (NativeEngine._prepare: schedule, configuration, controller, struct), and
   the C loop alone (per sample); and the pure-C limit of the same loop (the same loop.c and smc_tde.c) with
   (a) the tri-rotor model called directly (the FMU's own sources/model.c, compiled here, with
   plain C adapters instead of the FMI wrapper) and (b) a stub plant (dx = 0, no model at all);
3. every shipped scenario: the largest relative difference of any recorded column, native against
   Python (0 means bit for bit; the columns must be the same), both engines' times and the
   preparation's;
4. memory: the process's resident set size over ``memory-runs`` native runs of paper_tracking
   (growth after the first 100 runs, which warm the allocator and the caches).

Prints markdown tables with the date and the machine. Not a test: the numbers depend on the machine
and its load.
"""

from __future__ import annotations

import argparse
import ctypes
import datetime
import gc
import os
import platform
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from trirotor_control.cbuild import CBuildError, build_shared_library  # noqa: E402
from trirotor.fmi.fmu_build import one_translation_unit  # noqa: E402
from trirotor.sim import native_engine as ne  # noqa: E402
from trirotor.analysis.evaluate import judge  # noqa: E402
from trirotor.sim.master import COLUMNS, Simulator, Trajectory, configure_plant  # noqa: E402
from trirotor.sim.schedule import sample_inputs  # noqa: E402
from trirotor.spec.scenario import is_scenario_file, load_scenario  # noqa: E402

# Plain C adapters with the fmi2 signatures of loop.h on top of the model core (model.h), for the
# pure-C limit: the same loop, no FMI wrapper in between. DIRECT_STUB: no model at all (dx = 0).
ADAPTER_C = r"""
#include <stddef.h>
#ifndef DIRECT_STUB
#include "model.h"
static int st(ModelStatus s) { return s == MODEL_OK ? 0 : 3; }
/* SLOTS: the stored variables' places in the model struct by value reference (made from the FMU's
 * model description by direct_slots(); a variable that is not stored is an error here) */
static double *slot(TriRotorModel *m, unsigned int vr) { switch (vr) { SLOTS default: return NULL; } }
int direct_set_real(void *c, const unsigned int vr[], size_t n, const double v[])
{ size_t i; for (i = 0; i < n; i++) { double *s = slot((TriRotorModel *)c, vr[i]); if (!s) return 3; *s = v[i]; } return 0; }
/* TORQUE(vr): the body torque output (0, 1, 2 for tau_phi, tau_theta, tau_psi) or -1 */
static int torque(unsigned int vr) { switch (vr) { TORQUES default: return -1; } }
int direct_get_real(void *c, const unsigned int vr[], size_t n, double v[])
{
    size_t i;
    int have_tau = 0;
    double tau[3];
    for (i = 0; i < n; i++) {
        double *s = slot((TriRotorModel *)c, vr[i]);
        int k = torque(vr[i]);
        if (k >= 0) {
            if (!have_tau) { model_torques((const TriRotorModel *)c, tau); have_tau = 1; }
            v[i] = tau[k];
            continue;
        }
        if (!s) return 3;
        v[i] = *s;
    }
    return 0;
}
int direct_set_states(void *c, const double x[], size_t n) { (void)n; model_set_states((TriRotorModel *)c, x); return 0; }
int direct_get_derivatives(void *c, double dx[], size_t n) { (void)n; return st(model_derivatives((const TriRotorModel *)c, dx)); }
unsigned long direct_sizeof(void) { return (unsigned long)sizeof(TriRotorModel); }
void direct_start(void *c) { model_set_start_values((TriRotorModel *)c); }
#else
int direct_set_real(void *c, const unsigned int vr[], size_t n, const double v[]) { (void)c; (void)vr; (void)n; (void)v; return 0; }
int direct_get_real(void *c, const unsigned int vr[], size_t n, double v[]) { size_t i; (void)c; (void)vr; for (i = 0; i < n; i++) v[i] = 0.0; return 0; }
int direct_set_states(void *c, const double x[], size_t n) { (void)c; (void)x; (void)n; return 0; }
int direct_get_derivatives(void *c, double dx[], size_t n) { size_t i; (void)c; for (i = 0; i < n; i++) dx[i] = 0.0; return 0; }
unsigned long direct_sizeof(void) { return 8; }
void direct_start(void *c) { (void)c; }
#endif
int direct_set_time(void *c, double t) { (void)c; (void)t; return 0; }
"""


def best(fn, repeats: int) -> float:
    """Best wall time [s] of ``repeats`` calls."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


def rss_bytes() -> int:
    """Resident set size of this process [bytes] (Linux /proc; 0 elsewhere)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        return 0


def max_rel(got: np.ndarray, want: np.ndarray) -> float:
    if got.shape != want.shape:
        return float("inf")
    nan = np.isnan(want)
    if not np.array_equal(np.isnan(got), nan):
        return float("inf")
    equal = nan | (got == want)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        rel = np.where(equal, 0.0, np.abs(got - want) / np.abs(np.where(equal, 1.0, want)))
    return float(rel.max()) if rel.size else 0.0


def direct_slots(fmu: Path) -> tuple[str, str]:
    """``case VR: return &m->field;`` for every stored variable of the plant FMU (model.h's struct:
    states x[], inputs f[], alpha, tau_d[], h[], the parameters, the initial state x0[]), and
    ``case VR: return k;`` for the torque outputs tau_phi, tau_theta, tau_psi (model_torques)."""
    from fmpy import read_model_description

    axes, states = ("phi", "theta", "psi"), ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot",
                                             "f1_motor", "f2_motor", "f3_motor", "alpha_servo")
    fields = {name: f"x[{i}]" for i, name in enumerate(states)}
    fields.update({f"f{i + 1}": f"f[{i}]" for i in range(3)})
    fields.update({f"tau_d_{a}": f"tau_d[{i}]" for i, a in enumerate(axes)})
    fields.update({f"h_{a}": f"h[{i}]" for i, a in enumerate(axes)})
    fields.update({f"{s}_0": f"x0[{i}]" for i, s in enumerate(states[:6])})
    fields.update({n: n for n in ("alpha", "Ix", "Iy", "Iz", "l1", "l2", "l3", "pitch_limit", "cs_max_step", "f_min",
                                  "f_max", "tau_motor", "alpha_min", "alpha_max", "alpha_rate_max", "tau_servo")})
    md = read_model_description(str(fmu))
    torques = {f"tau_{a}": i for i, a in enumerate(axes)}
    return (" ".join(f"case {v.valueReference}u: return &m->{fields[v.name]};"
                     for v in md.modelVariables if v.name in fields),
            " ".join(f"case {v.valueReference}u: return {torques[v.name]};"
                     for v in md.modelVariables if v.name in torques))


def direct_library(fmu: Path, build_dir: Path, stub: bool) -> ctypes.CDLL:
    """loop.c, smc_tde.c, thrust_allocation.c + the adapters (+ the FMU's model.c unless ``stub``),
    built and loaded."""
    loop_h, loop_c, smc_h, smc_c, alloc_h, alloc_c = ne.native_sources()
    src = build_dir / ("direct-stub" if stub else "direct-model")
    src.mkdir(parents=True, exist_ok=True)
    slots, torques = direct_slots(fmu)
    (src / "direct_plant.c").write_text(ADAPTER_C.replace("SLOTS", slots).replace("TORQUES", torques))
    sources = [loop_c, smc_c, alloc_c, src / "direct_plant.c"]
    depends = [loop_h, smc_h, alloc_h]
    if not stub:
        with zipfile.ZipFile(fmu) as z:
            names = [n for n in z.namelist() if n.startswith("sources/")]
            for n in names:
                (src / Path(n).name).write_bytes(z.read(n))
        model = [src / Path(n).name for n in names if Path(n).name in ("model.c", "trig.c")]
        # the plant side as one translation unit, as the FMU is built (fmu_build.one_translation_unit)
        sources[-1:] = [one_translation_unit([src / "direct_plant.c", *model], src, "direct_plant_all.c")]
        depends += [src / "direct_plant.c", *model, *(src / Path(n).name for n in names if n.endswith(".h"))]
    defines = ("DIRECT_STUB",) if stub else ()
    lib = ctypes.CDLL(str(build_shared_library("trirotor_native_direct", sources, depends=depends,
                                               build_dir=build_dir, defines=defines)))
    lib.trn_run_samples.argtypes = (ctypes.c_void_p, ctypes.c_longlong)
    lib.direct_sizeof.restype = ctypes.c_ulong
    return lib


def direct_run(lib: ctypes.CDLL, engine: ne.NativeEngine, sc) -> tuple[float, np.ndarray]:
    """The engine's run of ``sc`` with the direct plant in place of the FMU: (seconds of the C
    loop, rows). The run struct and the controller are the engine's (same loop.h, smc_tde.h)."""
    rows = np.empty((sc.n_samples + 1, len(COLUMNS)))
    engine._prepare(sc, rows)
    r, vr, p = engine._run, engine.plant.value_reference, sc.plant
    model = (ctypes.c_double * -(-lib.direct_sizeof() // 8))()
    lib.direct_start(model)
    values = {"Ix": p.Ix, "Iy": p.Iy, "Iz": p.Iz, "l1": p.l1, "l2": p.l2, "l3": p.l3, "alpha": p.alpha,
              **engine._sched.constant}
    for name, v in values.items():
        assert lib.direct_set_real(model, (ctypes.c_uint * 1)(vr(name)), ctypes.c_size_t(1),
                                   (ctypes.c_double * 1)(v)) == 0, name
    addr = lambda name: ctypes.cast(getattr(lib, name), ctypes.c_void_p).value  # noqa: E731
    saved = ne._Plant.from_buffer_copy(r.plant)
    r.plant = ne._Plant(ctypes.addressof(model), addr("direct_set_real"), addr("direct_get_real"),
                        addr("direct_set_time"), addr("direct_set_states"), addr("direct_get_derivatives"))
    try:
        t0 = time.perf_counter()
        st = lib.trn_run_samples(ctypes.byref(r), sc.n_samples + 1)
        dt = time.perf_counter() - t0
    finally:
        r.plant = saved
    assert st == 0, st
    return dt, rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--memory-runs", type=int, default=2000)
    ap.add_argument("--fmu", type=Path, default=None)
    args = ap.parse_args()

    sc = load_scenario(ROOT / "scenarios" / "paper_tracking.toml")
    T = sc.n_samples * sc.Ts
    with Simulator(args.fmu) as sim:
        plant = sim.plant
        engine = ne.NativeEngine(plant)
        native_data, status, _ = engine.run(sc)
        assert status == "ok"

        def native_judged():
            data, st, msg = engine.run(sc)
            judge(Trajectory(sc, st, msg, float(data[-1, 0]), data, plant.sha256, 0.0))

        # Alternated, so that both engines see the same load of the machine.
        times: dict[str, list[float]] = {"native": [], "native_m": [], "py": [], "py_m": []}
        jobs = {"native": lambda: engine.run(sc), "native_m": native_judged,
                "py": lambda: sim.run(sc), "py_m": lambda: judge(sim.run(sc))}
        for _ in range(args.repeats):
            for key, job in jobs.items():
                times[key].append(best(job, 1))
        t_native, t_native_m, t_py, t_py_m = (min(times[k]) for k in ("native", "native_m", "py", "py_m"))
        med = {k: float(np.median(v)) for k, v in times.items()}

        # Breakdown of the native run.
        m = sc.solver.substeps
        t_sched = best(lambda: sample_inputs(sc, m), args.repeats)
        sched = sample_inputs(sc, m)
        t_conf = best(lambda: configure_plant(plant, sc, sched.constant), args.repeats)
        prep_rows = np.empty((sc.n_samples + 1, len(COLUMNS)))
        t_prep = best(lambda: engine._prepare(sc, prep_rows), args.repeats)
        loop_times = []
        for _ in range(args.repeats):
            rows = np.empty((sc.n_samples + 1, len(COLUMNS)))
            lib = engine._prepare(sc, rows)
            t0 = time.perf_counter()
            st = lib.trn_run_samples(ctypes.byref(engine._run), sc.n_samples + 1)
            loop_times.append(time.perf_counter() - t0)
            assert st == 0 and np.array_equal(rows, native_data, equal_nan=True)
        t_loop = min(loop_times)

        limits = {}
        with tempfile.TemporaryDirectory() as tmp:
            for label, stub in (("model called directly (no FMI wrapper)", False), ("stub plant (dx = 0)", True)):
                try:
                    dlib = direct_library(plant.fmu_path, Path(tmp), stub)
                except (CBuildError, OSError, KeyError) as exc:
                    limits[label] = (None, f"n/a: {str(exc).splitlines()[0]}")
                    continue
                runs = [direct_run(dlib, engine, sc) for _ in range(args.repeats)]
                same = "" if stub else (" (rows bit-identical to the FMU run)" if np.array_equal(
                    runs[0][1], native_data, equal_nan=True) else " (rows differ from the FMU run!)")
                limits[label] = (min(t for t, _ in runs), same)

        # Every shipped scenario: equality and times.
        table = []
        for path in sorted((ROOT / "scenarios").glob("*.toml")):
            if not is_scenario_file(path):
                continue
            s = load_scenario(path)
            if ne.unsupported(s) is not None:
                table.append((path.stem, "Python engine only", None, None, s.n_samples * s.Ts, None, None, None))
                continue
            data, st, _ = engine.run(s)
            ref = sim.run(s)
            same_columns = engine.columns == ref.columns
            tn = best(lambda: engine.run(s), max(5, args.repeats // 2))
            tp = best(lambda: sim.run(s), max(2, args.repeats // 8))
            rows = np.empty((s.n_samples + 1, len(ne.native_columns(s))))
            tprep = best(lambda: engine._prepare(s, rows), max(5, args.repeats // 2))
            table.append((path.stem, st, max_rel(data, ref.data) if same_columns else float("inf"),
                          same_columns and bool(np.array_equal(data, ref.data, equal_nan=True)),
                          s.n_samples * s.Ts, tn, tp, tprep))

        # Memory over many runs.
        gc.collect()
        marks = {}
        checkpoints = sorted({min(100, args.memory_runs), args.memory_runs // 2, args.memory_runs})
        for i in range(1, args.memory_runs + 1):
            engine.run(sc)
            if i in checkpoints:
                gc.collect()
                marks[i] = rss_bytes()

    N = sc.n_samples + 1
    print(f"# Native engine benchmark, {datetime.date.today()}, {platform.machine()} {platform.processor() or ''} "
          f"{os.cpu_count()} CPUs, Python {platform.python_version()}, {platform.system()}")
    print(f"\nFMU: {plant.fmu_path.name} (sha256 {plant.sha256[:12]}); paper_tracking: {T:g} s simulated, {N} samples\n")
    print("| paper_tracking end to end | wall [ms] | x real time | native / Python |")
    print("|---|---:|---:|---:|")
    print(f"| native engine (NativeEngine.run) | {1e3 * t_native:.2f} | {T / t_native:,.0f} | {t_py / t_native:.1f} |")
    print(f"| native engine + metrics (judge) | {1e3 * t_native_m:.2f} | {T / t_native_m:,.0f} | {t_py_m / t_native_m:.1f} |")
    print(f"| Python master (Simulator.run) | {1e3 * t_py:.1f} | {T / t_py:,.0f} | 1 |")
    print(f"| Python master + metrics (evaluate) | {1e3 * t_py_m:.1f} | {T / t_py_m:,.0f} | 1 |")
    print(f"\nMedians (the same alternated runs): native {1e3 * med['native']:.2f} ms, Python {1e3 * med['py']:.1f} ms, "
          f"ratio {med['py'] / med['native']:.1f}; with metrics {1e3 * med['native_m']:.2f} and {1e3 * med['py_m']:.1f} ms.")
    print("\n| native run broken down | wall [ms] | per sample [ns] |")
    print("|---|---:|---:|")
    print(f"| input schedule (vectorised) | {1e3 * t_sched:.3f} | {1e9 * t_sched / N:.0f} |")
    print(f"| FMU configuration (reset, parameters, initialize) | {1e3 * t_conf:.3f} | {1e9 * t_conf / N:.0f} |")
    print(f"| the whole Python preparation (_prepare: the two above, controller, struct) | {1e3 * t_prep:.3f} | "
          f"{1e9 * t_prep / N:.0f} |")
    print(f"| C loop through the FMU's fmi2 functions | {1e3 * t_loop:.3f} | {1e9 * t_loop / N:.0f} |")
    for label, (t, note) in limits.items():
        if t is None:
            print(f"| pure-C limit, {label} | {note} | |")
        else:
            print(f"| pure-C limit, {label}{note} | {1e3 * t:.3f} | {1e9 * t / N:.0f} |")
    print("\n| scenario | status | max rel. difference | bit-identical | native [ms] | of it _prepare [ms] | "
          "Python [ms] | x real time native | ratio |")
    print("|---|---|---:|---|---:|---:|---:|---:|---:|")
    for name, st, rel, same, dur, tn, tp, tprep in table:
        if rel is None:
            print(f"| {name} | {st} | | | | | | | |")
            continue
        print(f"| {name} | {st} | {rel:.3g} | {'yes' if same else 'NO'} | {1e3 * tn:.2f} | {1e3 * tprep:.3f} | "
              f"{1e3 * tp:.1f} | {dur / tn:,.0f} | {tp / tn:.1f} |")
    print("\n| native runs of paper_tracking | RSS [MiB] |")
    print("|---:|---:|")
    for i, b in marks.items():
        print(f"| {i} | {b / 2**20:.1f} |")
    first, last = marks[min(marks)], marks[max(marks)]
    per_run = (last - first) / max(1, max(marks) - min(marks))
    print(f"\nRSS growth from run {min(marks)} to run {max(marks)}: {(last - first) / 2**20:+.2f} MiB "
          f"({per_run:+.0f} bytes per run)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

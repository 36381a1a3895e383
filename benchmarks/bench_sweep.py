"""Sweep throughput with the Python master and with the native engine, side by side in one run.

    .venv/bin/python benchmarks/bench_sweep.py [--runs-tracking 10000] [--workers 2]

1. scenarios/sweep_inertia_mismatch.toml (200 runs) with `override.solver.engine = "python"` (the
   Python master) and as shipped, `engine = "auto"` (native where it can: every run here), on the same local Dask
   workers: runs/s end to end (as `trirotor sweep` prints it: start-up, planning, runs, summary;
   figures off) and with start-up excluded (from the first task submitted to the last result: the
   issue's "9.5 s of runs, 21 runs/s").
2. The same sweep with --runs-long draws (default 2,000), both engines, end to end: the fixed
   start-up (about a second: the cluster, the workers' imports and FMU) weighs on 200 native runs,
   which take well under a second of work, and not on a study of thousands.
3. A sweep of paper_tracking with plant.Ix drawn, on the native engine, of --runs-tracking runs: its
   rate, and the time 10^5 runs take at that rate.
Prints a table. Not a test: the numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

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


def shipped(engine: str, tmp: Path, runs: int | None = None) -> Path:
    """The shipped inertia sweep, with the engine overridden (and ``runs`` draws, if given)."""
    text = (ROOT / "scenarios" / "sweep_inertia_mismatch.toml").read_text()
    if runs is not None:
        text = text.replace("runs = 200\n", f"runs = {runs}\n")
    text = text.replace('base = "paper_tracking.toml"', f'base = "{(ROOT / "scenarios" / "paper_tracking.toml").as_posix()}"')
    assert '[override.solver]\nengine = "auto"\n' in text, "the shipped sweep's engine line moved"
    text = text.replace('[override.solver]\nengine = "auto"\n', f'[override.solver]\nengine = "{engine}"\n')
    path = tmp / f"inertia_{engine}_{runs or 200}.toml"
    path.write_text(text)
    return path


def run(path: Path, out: Path, workers: int) -> dict:
    from trirotor.fmi.plant import resolve_fmu
    from trirotor.app.sweep_run import run_sweep
    from trirotor.spec.sweep_spec import load_sweep

    t0 = time.perf_counter()
    sweep = load_sweep(path)
    outcome = run_sweep(sweep, out, resolve_fmu(), workers=workers, figures=False, progress=False, started=t0)
    s = outcome.summary
    rows = outcome.rows
    assert all(r["status"] in ("ok", "diverged") for r in rows), {r["status"] for r in rows}
    return {"n": sweep.n_runs, "end_to_end": sweep.n_runs / (time.perf_counter() - t0),
            "running": s.get("running_runs_per_s") or s["throughput_runs_per_s"], "wall": time.perf_counter() - t0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs-tracking", type=int, default=10_000)
    ap.add_argument("--runs-long", type=int, default=2_000, help="draws of the long inertia sweep (0: skip)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    print(f"# bench_sweep: {datetime.datetime.now().astimezone():%Y-%m-%d %H:%M %Z}; {platform.platform()}, "
          f"{os.cpu_count()} CPUs, Python {platform.python_version()}, {args.workers} local workers")
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        tmp = Path(tmp)
        res = {e: run(shipped(e, tmp), tmp / e, args.workers) for e in ("python", "auto")}
        print(f"\n{'sweep_inertia_mismatch (200 runs)':<40} {'end to end [runs/s]':>20} {'start-up excluded [runs/s]':>27}")
        for e, r in res.items():
            print(f"{'engine = ' + e:<40} {r['end_to_end']:20.1f} {r['running']:27.1f}")
        print(f"{'ratio native / python':<40} {res['auto']['end_to_end'] / res['python']['end_to_end']:20.1f} "
              f"{res['auto']['running'] / res['python']['running']:27.1f}")
        if args.runs_long:
            long = {e: run(shipped(e, tmp, args.runs_long), tmp / f"long_{e}", args.workers) for e in ("python", "auto")}
            print(f"\n{f'the same sweep, {args.runs_long} runs':<40} {'end to end [runs/s]':>20} {'start-up excluded [runs/s]':>27}")
            for e, r in long.items():
                print(f"{'engine = ' + e:<40} {r['end_to_end']:20.1f} {r['running']:27.1f}")
            print(f"{'ratio native / python':<40} {long['auto']['end_to_end'] / long['python']['end_to_end']:20.1f} "
                  f"{long['auto']['running'] / long['python']['running']:27.1f}")
        track = tmp / "tracking.toml"
        track.write_text(TRACKING.format(base=(ROOT / "scenarios" / "paper_tracking.toml").as_posix(), runs=args.runs_tracking))
        r = run(track, tmp / "tracking", args.workers)
        print(f"\npaper_tracking, plant.Ix drawn, engine = native: {r['n']} runs in {r['wall']:.1f} s end to end "
              f"({r['end_to_end']:.0f} runs/s; {r['running']:.0f} runs/s start-up excluded)")
        print(f"  10^5 runs at that rate: {1e5 / r['end_to_end'] / 60:.1f} min end to end")
    return 0


if __name__ == "__main__":
    sys.exit(main())

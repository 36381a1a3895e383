"""Sweep throughput with the Python master and with the native engine, side by side in one run.

    .venv/bin/python benchmarks/bench_sweep.py [--runs-tracking 10000] [--workers 2]

1. scenarios/sweep_inertia_mismatch.toml (200 runs) as shipped (engine = python) and with
   `override.solver.engine = "auto"` (native where it can: every run here), on the same local Dask
   workers: runs/s end to end (as `trirotor sweep` prints it: start-up, planning, runs, summary;
   figures off) and with start-up excluded.
2. A sweep of paper_tracking with plant.Ix drawn, on the native engine, of --runs-tracking runs: its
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


def shipped(engine: str, tmp: Path) -> Path:
    """The shipped inertia sweep, with the engine overridden."""
    text = (ROOT / "scenarios" / "sweep_inertia_mismatch.toml").read_text()
    text = text.replace('base = "paper_tracking.toml"', f'base = "{(ROOT / "scenarios" / "paper_tracking.toml").as_posix()}"')
    if engine != "python":
        text += f'\n[override.solver]\nengine = "{engine}"\n'
    path = tmp / f"inertia_{engine}.toml"
    path.write_text(text)
    return path


def run(path: Path, out: Path, workers: int) -> dict:
    from trirotor.plant import resolve_fmu
    from trirotor.sweep_run import run_sweep
    from trirotor.sweep_spec import load_sweep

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
        track = tmp / "tracking.toml"
        track.write_text(TRACKING.format(base=(ROOT / "scenarios" / "paper_tracking.toml").as_posix(), runs=args.runs_tracking))
        r = run(track, tmp / "tracking", args.workers)
        print(f"\npaper_tracking, plant.Ix drawn, engine = native: {r['n']} runs in {r['wall']:.1f} s end to end "
              f"({r['end_to_end']:.0f} runs/s; {r['running']:.0f} runs/s start-up excluded)")
        print(f"  10^5 runs at that rate: {1e5 / r['end_to_end'] / 60:.1f} min end to end")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The speed figures the README and docs quote, measured in one command, with the machine and date.

    .venv/bin/python benchmarks/speed_table.py [--repeats 5] [--quick] [--only NAME ...] [--json FILE]

Rows (each the best and the median of ``repeats``, on this machine, now):

- ``python_master``: scenarios/paper_tracking.toml (10 s simulated, Ts = 3 ms) on the Python
  master (``[solver] engine = "python"``), x real time as ``trirotor run`` prints it (simulated
  time over evaluate()'s wall time: the run loop, without the metrics);
- ``native_engine``: the same scenario on the compiled engine (``engine = "native"``), the same
  measure;
- ``controller_python``: one SmcTdeController.step, us per step, a Python loop over the tracking
  trajectory of benchmarks/bench_controller.py (the loop's own overhead, ~0.1-0.2 us, included);
- ``controller_c``: one smc_tde_step of the C library, ns per step, from a C loop (the driver of
  benchmarks/bench_controller_c.py, compiled with the library's flags);
- ``sweep``: ``trirotor sweep scenarios/sweep_inertia_mismatch.toml`` as shipped (200 runs,
  ``engine = "auto"``, local workers, figures on), in a fresh process into a temporary folder:
  runs/s end to end (start-up, planning, summary and figures included: what the command prints
  first) and runs/s with start-up excluded (its second line); best and median of
  ``max(1, repeats // 2)`` sweeps;
- ``readme_run``: the README's first command without the install, ``trirotor run
  scenarios/paper_stabilization.toml scenarios/paper_tracking.toml`` (figures and reports
  written), wall seconds in a fresh process, the FMU already built.

Not a test: the numbers depend on the machine and its load, which the header states (load average
at the start and at the end). Run it on a quiet machine for numbers to quote; a loaded one shows
what a user on a busy machine will see. ``--quick`` runs each row once with small counts (a smoke
run, not numbers to quote).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

ROWS = ("python_master", "native_engine", "controller_python", "controller_c", "sweep", "readme_run")


def machine() -> dict[str, str]:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, timeout=10).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        commit = "unknown"
    return {"date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "machine": f"{platform.machine()}, {cpu}, {os.cpu_count()} CPUs",
            "os": platform.platform(), "python": platform.python_version(), "commit": commit,
            "load_start": _load()}


def _load() -> str:
    try:
        return "%.2f %.2f %.2f" % os.getloadavg()
    except OSError:
        return "unknown"


def _stats(values: list[float], higher_is_better: bool) -> tuple[float, float]:
    best = max(values) if higher_is_better else min(values)
    return best, statistics.median(values)


def _scenario(engine: str):
    from trirotor.spec.scenario import parse_scenario, read_toml

    path = ROOT / "scenarios" / "paper_tracking.toml"
    data = read_toml(path)
    data.setdefault("solver", {})["engine"] = engine
    return parse_scenario(data, path)


def bench_engine(engine: str, repeats: int) -> list[float]:
    """x real time of paper_tracking, as `trirotor run` prints it, one value per repeat."""
    from trirotor.analysis.evaluate import evaluate
    from trirotor.sim.master import Simulator

    sc = _scenario(engine)
    out = []
    with Simulator() as sim:
        evaluate(sim, sc)  # warm: the FMU loaded, the native library built and loaded
        for _ in range(repeats):
            res = evaluate(sim, sc)
            assert res.status == "ok" and res.engine == engine, (res.status, res.engine)
            out.append(res.t_end / res.wall_time)
    return out


def bench_controller_python(repeats: int, steps: int) -> list[float]:
    """us per SmcTdeController.step, one value per repeat."""
    from bench_controller_c import make_inputs, time_python_loop

    from trirotor_control import SmcTdeController, SmcTdeParams

    p = SmcTdeParams()
    inputs = make_inputs(p, steps)
    return [time_python_loop(lambda: SmcTdeController(p), inputs) / 1000.0 for _ in range(repeats)]


def bench_controller_c(repeats: int, steps: int) -> list[float]:
    """ns per smc_tde_step from a C loop: (best, median) of the driver's repeats, as a list."""
    from bench_controller_c import build_c_driver, time_c_loop

    from trirotor_control import SmcTdeParams

    with tempfile.TemporaryDirectory(prefix="trirotor-bench-") as tmp:
        exe = build_c_driver(Path(tmp))
        best, median = time_c_loop(exe, SmcTdeParams(), steps, max(3, repeats))
    return [best, median]


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "trirotor", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=1800)


def bench_sweep(repeats: int, sweep: Path) -> dict[str, list[float]]:
    """runs/s end to end and with start-up excluded, from each sweep's summary.json."""
    end, running = [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix="trirotor-bench-") as tmp:
            done = _cli("sweep", str(sweep), "-o", tmp, cwd=ROOT)
            if done.returncode not in (0, 1):
                raise RuntimeError(f"trirotor sweep failed ({done.returncode}): {done.stderr[-800:]}")
            summary = json.loads(next(Path(tmp).glob("*/summary.json")).read_text())
            end.append(summary["throughput_runs_per_s"])
            running.append(summary.get("running_runs_per_s") or float("nan"))
    return {"end_to_end": end, "start_up_excluded": running, "runs": [summary["runs_recorded"]]}


def bench_readme_run(repeats: int) -> list[float]:
    """Wall seconds of the README's first command (install excluded), in a fresh process."""
    out = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix="trirotor-bench-") as tmp:
            t0 = time.perf_counter()
            done = _cli("run", "scenarios/paper_stabilization.toml", "scenarios/paper_tracking.toml", "-o", tmp,
                        cwd=ROOT)
            out.append(time.perf_counter() - t0)
            if done.returncode != 0:
                raise RuntimeError(f"trirotor run failed ({done.returncode}): {done.stderr[-800:]}")
    return out


def measure(rows: tuple[str, ...], repeats: int, quick: bool) -> dict[str, Any]:
    """Every row asked for: {row: {"values": [...], "best": x, "median": y, "unit": ...}}."""
    steps, c_steps = (2000, 20000) if quick else (20000, 400000)
    plan: dict[str, tuple[Callable[[], Any], str, bool]] = {
        "python_master": (lambda: bench_engine("python", repeats), "x real time", True),
        "native_engine": (lambda: bench_engine("native", repeats), "x real time", True),
        "controller_python": (lambda: bench_controller_python(repeats, steps), "us per step", False),
        "controller_c": (lambda: bench_controller_c(repeats, c_steps), "ns per step", False),
        "sweep": (lambda: bench_sweep(1 if quick else max(1, repeats // 2),
                                      ROOT / "scenarios" / "sweep_inertia_mismatch.toml"), "runs/s", True),
        "readme_run": (lambda: bench_readme_run(1 if quick else max(1, repeats // 2)), "s wall", False),
    }
    out: dict[str, Any] = {}
    for name in rows:
        fn, unit, higher = plan[name]
        print(f"measuring {name} ...", file=sys.stderr, flush=True)
        values = fn()
        if isinstance(values, dict):
            out[name] = {k: {"values": v, "best": _stats(v, higher)[0], "median": _stats(v, higher)[1]}
                         for k, v in values.items() if k != "runs"}
            out[name]["unit"] = unit
            out[name]["runs"] = values["runs"][0]
        else:
            best, median = (values[0], values[1]) if name == "controller_c" else _stats(values, higher)
            out[name] = {"values": values, "best": best, "median": median, "unit": unit}
    return out


def _g(x: float) -> str:
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.3g}"


def table(info: dict[str, str], res: dict[str, Any], repeats: int) -> str:
    """The markdown table the README's and docs' speed sentences quote."""
    lines = [f"Speed on {info['machine']} ({info['os']}, Python {info['python']}), {info['date']}, "
             f"commit {info['commit']}; load average {info['load_start']} at the start, "
             f"{info.get('load_end', '?')} at the end; best / median of {repeats} "
             "(`python benchmarks/speed_table.py`).", "",
             "| what | best | median | unit | measured as |", "|---|---|---|---|---|"]
    how = {"python_master": "paper_tracking, `engine = \"python\"`, what `trirotor run` prints",
           "native_engine": "paper_tracking, `engine = \"native\"`, what `trirotor run` prints",
           "controller_python": "SmcTdeController.step in a Python loop (loop overhead included)",
           "controller_c": "smc_tde_step in a C loop",
           "readme_run": "`trirotor run scenarios/paper_stabilization.toml scenarios/paper_tracking.toml`, "
                         "fresh process, FMU built, install excluded"}
    for name in ROWS:
        if name not in res:
            continue
        r = res[name]
        if name == "sweep":
            for k, what in (("end_to_end", "end to end (start-up, planning, summary, figures)"),
                            ("start_up_excluded", "start-up excluded")):
                lines.append(f"| shipped sweep, {what} | {_g(r[k]['best'])} | {_g(r[k]['median'])} | runs/s | "
                             f"`trirotor sweep scenarios/sweep_inertia_mismatch.toml`, {r['runs']} runs, "
                             f"{os.cpu_count()} local workers |")
            continue
        label = {"python_master": "Python master", "native_engine": "native engine",
                 "controller_python": "controller step, Python", "controller_c": "controller step, C",
                 "readme_run": "README's first command (runs only)"}[name]
        lines.append(f"| {label} | {_g(r['best'])} | {_g(r['median'])} | {r['unit']} | {how[name]} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="repeats per row (the sweep and the README "
                                                             "command: half as many, at least 1)")
    ap.add_argument("--quick", action="store_true", help="one repeat with small counts: a smoke run")
    ap.add_argument("--only", nargs="+", choices=ROWS, default=None, metavar="ROW",
                    help=f"measure only these rows ({', '.join(ROWS)})")
    ap.add_argument("--json", type=Path, default=None, metavar="FILE", help="also write the numbers as JSON")
    args = ap.parse_args(argv)
    repeats = 1 if args.quick else max(1, args.repeats)
    info = machine()
    res = measure(tuple(args.only or ROWS), repeats, args.quick)
    info["load_end"] = _load()
    print(table(info, res, repeats))
    if args.json is not None:
        args.json.write_text(json.dumps({"info": info, "results": res}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

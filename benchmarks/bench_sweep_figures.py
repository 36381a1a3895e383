"""The figures of the shipped 200-run sweep, this tree against another git revision, side by side.

    .venv/bin/python benchmarks/bench_sweep_figures.py [--baseline main] [--repeats 7] [--runs-csv PATH]

Runs scenarios/sweep_inertia_mismatch.toml once with figures off (or reads ``--runs-csv``), loads
its runs.csv, then calls ``write_figures`` of this tree and of ``--baseline`` (its
harness/trirotor/outputs/sweep_report.py, read with ``git show`` into a temporary module that
imports the rest from this tree) one after the other, ``--repeats`` times each, alternating, in
one process, each call into a fresh folder: the best and the median wall and CPU seconds of each,
and the load average before and after every call; this tree both as it runs (the histograms
in a forked child, ``processes=2``) and in one process (``processes=1``). CPU seconds include
the forked child's. A first call of each (fonts, caches) is made
before the timed ones and reported apart. Also, with ``--cold``, each in a fresh Python process
(``matplotlib`` imported in it, as a `trirotor sweep` does once): wall from the import to the
last file. Prints the files each wrote (count, total bytes). Not a test: the numbers depend on the
machine and its load; compare the rows of one run only.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "scenarios" / "sweep_inertia_mismatch.toml"
MODULE = "harness/trirotor/outputs/sweep_report.py"

COLD = """\
import sys, time
from pathlib import Path
import os
def cpu():
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system
w0, c0 = time.perf_counter(), cpu()
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot
w1 = time.perf_counter()
import importlib.util
spec = importlib.util.spec_from_file_location("sr_cold", sys.argv[1])
mod = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mod)
from trirotor.spec.sweep_spec import load_sweep
sw = load_sweep(Path(sys.argv[2]))
table = mod.RunsTable.load(Path(sys.argv[3]), sw)
w2 = time.perf_counter()
names = mod.write_figures(sw, table, Path(sys.argv[4]))
w3, c3 = time.perf_counter(), cpu()
print(len(names), w1 - w0, w3 - w2, w3 - w0, c3 - c0)
"""


def load_revision(rev: str, dest: Path):
    """The sweep_report module of git revision ``rev``, as a module of its own."""
    text = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{MODULE}"], check=True,
                          capture_output=True, text=True).stdout
    path = dest / "sweep_report_baseline.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location("sweep_report_baseline", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod, path


def runs_csv(tmp: Path) -> Path:
    """A finished 200-run sweep's runs.csv (the shipped sweep, figures off)."""
    out = tmp / "sweep"
    subprocess.run([sys.executable, "-m", "trirotor", "sweep", str(SWEEP), "-o", str(out), "--no-figures"],
                   check=True, capture_output=True)
    return out / "inertia_mismatch" / "runs.csv"


def cpu_s() -> float:
    """CPU seconds of this process and of its children that have ended (a forked figure child)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def timed(mod, kwargs: dict, sweep, table, dest: Path) -> tuple[float, float, int, int]:
    """(wall, CPU, files, bytes) of one write_figures call into a fresh folder."""
    dest.mkdir(parents=True)
    w0, c0 = time.perf_counter(), cpu_s()
    names = mod.write_figures(sweep, table, dest, **kwargs)
    wall, cpu = time.perf_counter() - w0, cpu_s() - c0
    return wall, cpu, len(names), sum((dest / n).stat().st_size for n in names)


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def cold(path: Path, csv: Path, dest: Path) -> list[float]:
    """One write_figures in a fresh process: [files, import s, figures s, import+figures s, CPU s]."""
    dest.mkdir(parents=True)
    out = subprocess.run([sys.executable, "-c", COLD, str(path), str(SWEEP), str(csv), str(dest)],
                         check=True, capture_output=True, text=True).stdout
    return [float(x) for x in out.split()]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", default="main", help="git revision to compare with (default main)")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--runs-csv", type=Path, help="a runs.csv of the shipped sweep (else it is run once)")
    ap.add_argument("--cold", type=int, default=0, help="also this many fresh-process calls of each")
    args = ap.parse_args(argv)
    from trirotor.outputs import sweep_report as new
    from trirotor.spec.sweep_spec import load_sweep

    print(f"# bench_sweep_figures: {time.strftime('%Y-%m-%d %H:%M:%S %Z')}; {platform.platform()}, "
          f"{os.cpu_count()} CPUs, Python {platform.python_version()}; load average {load()} at the start")
    with tempfile.TemporaryDirectory(prefix="bench-figs-") as tmp:
        tmp = Path(tmp)
        old, old_path = load_revision(args.baseline, tmp)
        csv = args.runs_csv or runs_csv(tmp)
        sweep = load_sweep(SWEEP)
        table = new.RunsTable.load(csv, sweep)
        impls = {"this tree": (new, {}), "this tree, 1 process": (new, {"processes": 1}),
                 args.baseline: (old, {})}
        times: dict[str, list[tuple[float, float]]] = {k: [] for k in impls}
        for label, (mod, kw) in impls.items():
            w, c, n, b = timed(mod, kw, sweep, table, tmp / f"first-{label}".replace(" ", "_"))
            print(f"first call, {label}: {w:.3f} s wall, {c:.3f} s CPU, {n} files, {b:,} bytes")
        for i in range(args.repeats):
            for label, (mod, kw) in (impls.items() if i % 2 == 0 else reversed(impls.items())):
                before = load()
                w, c, n, b = timed(mod, kw, sweep, table, tmp / f"{label}-{i}".replace("/", "_").replace(" ", "_"))
                times[label].append((w, c))
                print(f"  {label:>20}: {w:.3f} s wall, {c:.3f} s CPU, {n} files, {b:,} bytes; "
                      f"load {before} -> {load()}")
        print(f"\n| write_figures, 200 runs, 10 PNG | best wall [s] | best CPU [s] | median wall [s] | median CPU [s] |")
        print("|---|---:|---:|---:|---:|")
        for label, ts in times.items():
            print(f"| {label} | {min(t[0] for t in ts):.3f} | {min(t[1] for t in ts):.3f} | "
                  f"{statistics.median(t[0] for t in ts):.3f} | {statistics.median(t[1] for t in ts):.3f} |")
        for i in range(args.cold):
            for label, path in (("this tree", Path(new.__file__)), (args.baseline, old_path)):
                n, imp, figs, total, cpu = cold(path, csv, tmp / f"cold-{label}-{i}".replace("/", "_"))
                print(f"fresh process, {label}: import matplotlib {imp:.3f} s, figures {figs:.3f} s, "
                      f"both {total:.3f} s wall ({cpu:.3f} s CPU), {int(n)} files")
    print(f"load average {load()} at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

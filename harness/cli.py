"""The ``trirotor`` command line: run and check scenario files, build the FMU, run sweeps.

Exit codes: 0 all criteria passed, 1 some criteria failed (or a run ended early), 2 bad input
(an invalid scenario or sweep file, a bad argument), 3 the FMU could not be built or loaded.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

EXIT_PASS, EXIT_FAIL, EXIT_BAD_INPUT, EXIT_BUILD = 0, 1, 2, 3


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse exits 2 too; keep its message short
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="trirotor", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="co-simulate scenario files and check their criteria")
    r.add_argument("scenarios", nargs="+", type=Path, metavar="SCENARIO")
    r.add_argument("-o", "--output", type=Path, default=Path("results"),
                   help="results folder (default: results); each scenario writes <output>/<name>/")
    r.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    r.add_argument("--fmu", type=Path, default=None, help="use this FMU instead of building ours")
    c = sub.add_parser("check", help="validate scenario (or sweep) files without running them")
    c.add_argument("files", nargs="+", type=Path, metavar="FILE")
    b = sub.add_parser("build-fmu", help="build build/TriRotorAttitude.fmu from fmu_src/")
    b.add_argument("--force", action="store_true", help="rebuild even when the sources are unchanged")
    b.add_argument("-o", "--output-dir", type=Path, default=None, help="build folder (default: build)")
    s = sub.add_parser("sweep", help="run a Monte Carlo / parameter sweep on Dask")
    s.add_argument("sweep", type=Path, metavar="SWEEP")
    s.add_argument("-o", "--output", type=Path, default=Path("results"))
    s.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler (tcp://HOST:PORT)")
    s.add_argument("--workers", type=int, default=None, help="local workers (default: one per core)")
    s.add_argument("--resume", action="store_true", help="continue an interrupted sweep")
    s.add_argument("--fmu", type=Path, default=None, help="use this FMU instead of building ours")
    return p


def _progress(name: str):
    if not sys.stderr.isatty():
        return None
    width = 30

    def show(frac: float) -> None:
        done = int(width * frac)
        sys.stderr.write(f"\r  {name:<28} [{'#' * done}{'.' * (width - done)}] {100 * frac:5.1f}%")
        if frac >= 1.0:
            sys.stderr.write("\r" + " " * (width + 48) + "\r")
        sys.stderr.flush()

    return show


def _fmu_path(arg: Path | None) -> Path:
    if arg is not None:
        if not arg.is_file():
            raise FileNotFoundError(f"--fmu {arg}: no such file")
        return arg
    from trirotor.fmu_build import ensure_fmu

    return ensure_fmu()


def cmd_check(files: Sequence[Path]) -> int:
    from trirotor.scenario import ScenarioError, load_any

    bad = 0
    for f in files:
        try:
            kind, obj = load_any(f)
            print(f"{f}: ok ({kind} '{obj.name}')")
        except ScenarioError as exc:
            print(str(exc), file=sys.stderr)
            bad += 1
    return EXIT_BAD_INPUT if bad else EXIT_PASS


def cmd_run(args: argparse.Namespace) -> int:
    from trirotor.scenario import ScenarioError, load_scenario

    scenarios, errors = [], []
    for f in args.scenarios:
        try:
            scenarios.append(load_scenario(f))
        except ScenarioError as exc:
            errors.append(str(exc))
    if errors:
        print("\n".join(errors), file=sys.stderr)
        return EXIT_BAD_INPUT
    names = [s.name for s in scenarios]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        print(f"error: several scenarios are named {', '.join(dup)}; their results would overwrite "
              "each other (give each a distinct 'name')", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        fmu = _fmu_path(args.fmu)
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # FmuBuildError and compiler problems
        print(f"error: could not build the FMU: {exc}", file=sys.stderr)
        return EXIT_BUILD

    from trirotor.master import Simulator
    from trirotor.metrics import verdict_table
    from trirotor.report import write_outputs

    try:  # before any simulation: a bad -o is bad input, found at once
        for sc in scenarios:
            (args.output / sc.name).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"error: -o {args.output}: cannot create the results folder: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT

    all_passed, write_failed = True, False
    with Simulator(fmu) as sim:
        for sc in scenarios:
            print(f"== {sc.name}: {sc.duration:g} s at Ts = {sc.Ts:g} s", flush=True)
            result = sim.run(sc, progress=_progress(sc.name))
            try:
                outdir = write_outputs(result, args.output / sc.name, figures=not args.no_figures)
            except OSError as exc:
                print(f"error: writing the results of {sc.name}: {exc}", file=sys.stderr)
                outdir, write_failed = Path("(not written)"), True
            print(verdict_table(result.verdicts, result.status, result.message))
            rtf = result.t_end / result.wall_time if result.wall_time > 0 else float("inf")
            print(f"-> {'PASS' if result.passed else 'FAIL'}  ({result.wall_time:.2f} s wall, "
                  f"{rtf:.0f}x real time; results in {outdir})\n", flush=True)
            all_passed &= result.passed
    if write_failed:
        return EXIT_BAD_INPUT
    return EXIT_PASS if all_passed else EXIT_FAIL


def cmd_build(args: argparse.Namespace) -> int:
    from trirotor.fmu_build import build_fmu

    try:
        path = build_fmu(args.output_dir, force=args.force)
    except Exception as exc:
        print(f"error: could not build the FMU: {exc}", file=sys.stderr)
        return EXIT_BUILD
    print(path)
    return EXIT_PASS


def cmd_sweep(args: argparse.Namespace) -> int:
    from trirotor.sweep import main_sweep

    return main_sweep(args)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``trirotor`` console script; returns the exit code."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "run":
            return cmd_run(args)
        if args.command == "check":
            return cmd_check(args.files)
        if args.command == "build-fmu":
            return cmd_build(args)
        if args.command == "sweep":
            return cmd_sweep(args)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return EXIT_BAD_INPUT


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

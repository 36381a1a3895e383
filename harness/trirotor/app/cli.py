"""The ``trirotor`` command line: run and check scenario files, build the FMU, run sweeps.

Exit codes (trirotor.errors): 0 all criteria passed, 1 some criteria failed (or a run ended early),
2 bad input (an invalid scenario or sweep file, a bad argument), 3 the FMU could not be built or
loaded, 4 results could not be written, 70 internal error, 130 interrupted.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Sequence

from trirotor.errors import (
    EXIT_BAD_INPUT, EXIT_BUILD, EXIT_FAIL, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_PASS, EXIT_WRITE, TrirotorError,
    WriteError,
)

# Kept importable from here for scripts written against earlier versions.
__all__ = ["EXIT_BAD_INPUT", "EXIT_BUILD", "EXIT_FAIL", "EXIT_PASS", "EXIT_WRITE", "main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse exits 2 too; keep its message short
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="trirotor", description=__doc__.split("\n")[0])
    p.add_argument("--version", action="version", version=_version())
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="co-simulate scenario files and check their criteria")
    r.add_argument("scenarios", nargs="+", type=Path, metavar="SCENARIO")
    r.add_argument("-o", "--output", type=Path, default=Path("results"),
                   help="results folder (default: results); each scenario writes <output>/<name>/")
    r.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    r.add_argument("--fmu", type=Path, default=None, help="use this FMU instead of building ours")
    c = sub.add_parser("check", help="validate scenario (or sweep) files without running them")
    c.add_argument("files", nargs="+", type=Path, metavar="FILE")
    ls = sub.add_parser("list", help="what a scenario can name: metrics, signals or controllers")
    ls.add_argument("what", choices=("metrics", "signals", "controllers"))
    b = sub.add_parser("build-fmu", help="build the plant FMUs (FMI 2.0 and 3.0) from their C sources")
    b.add_argument("names", nargs="*", metavar="NAME", help="fmi2 and/or fmi3 (default: both)")
    b.add_argument("--force", action="store_true", help="rebuild even when the sources are unchanged")
    b.add_argument("-o", "--output-dir", type=Path, default=None,
                   help="build folder (default: the checkout's build/, or the per-user cache)")
    b.add_argument("--cross-check", type=Path, default=None, metavar="DIR",
                   help="also write every FMU in the FMI Cross-Check layout under DIR")
    from trirotor.app.compare import add_compare_arguments
    from trirotor.app.sweep_run import add_sweep_arguments

    add_compare_arguments(sub.add_parser("compare", help="several controllers on the identical scenario"))

    add_sweep_arguments(sub.add_parser("sweep", help="run a Monte Carlo / parameter sweep on Dask"))
    from trirotor.app.falsify import add_falsify_arguments

    add_falsify_arguments(sub.add_parser("falsify", help="search a box of scenario fields for a requirement's violation"))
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


class _FileErrors(TrirotorError):
    """Several files' ScenarioErrors at once (each line names its file)."""

    prefix = ""


def _version() -> str:
    from importlib import metadata

    def v(dist: str) -> str:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return "not installed"

    return (f"trirotor {v('trirotor')} (trirotor-control {v('trirotor-control')}, fmpy {v('fmpy')}, "
            f"Python {sys.version.split()[0]})")


def cmd_list(what: str) -> int:
    """One line per metric (unit, meaning), signal type or controller type."""
    from trirotor.spec.scenario import METRIC_INFO, ControllerSpec, models_in
    from trirotor.spec.signals import SignalSpec

    if what == "metrics":
        for name, (unit, text) in METRIC_INFO.items():
            print(f"{name:<16} [{unit}] {text}")
        return EXIT_PASS
    union = SignalSpec if what == "signals" else ControllerSpec
    for model in dict.fromkeys(models_in(union)):
        tag = model.model_fields["type"].annotation.__args__[0]
        paragraph = (model.__doc__ or "").strip().split("\n\n")[0]
        print(f"{tag:<10} {' '.join(line.strip() for line in paragraph.splitlines())}")
    if what == "controllers":
        print("           shipped plugin classes (type = \"python\"): trirotor_control.baselines:"
              "SmcTde, SmcTdeBoundaryLayer, ClassicalSmc, CascadedPid, SuperTwistingTde")
    return EXIT_PASS


def _error(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)


def cmd_check(files: Sequence[Path]) -> int:
    from trirotor.spec.scenario import ScenarioError, declares_kind
    from trirotor.spec.sweep_spec import load_any

    from trirotor.spec.falsification import FALSIFICATION_KIND, load_falsification

    bad = 0
    for f in files:
        try:
            kind, obj = (("falsification", load_falsification(f)) if declares_kind(f, FALSIFICATION_KIND)
                         else load_any(f))
            print(f"{f}: ok ({kind} '{obj.name}')")
        except ScenarioError as exc:
            print(str(exc), file=sys.stderr)
            bad += 1
    return EXIT_BAD_INPUT if bad else EXIT_PASS


def _load_scenarios(paths: Sequence[Path]) -> list:
    from trirotor.spec.scenario import SWEEP_KIND, ScenarioError, declares_kind, load_scenario

    scenarios, errors = [], []
    for f in paths:
        if declares_kind(f, SWEEP_KIND):  # `trirotor run scenarios/*.toml` runs the scenarios
            print(f"note: {f} is a sweep file, skipped (run it with `trirotor sweep {f}`)", file=sys.stderr)
            continue
        if declares_kind(f, "trirotor.falsification"):
            print(f"note: {f} is a falsification file, skipped (run it with `trirotor falsify {f}`)",
                  file=sys.stderr)
            continue
        try:
            scenarios.append(load_scenario(f))
        except ScenarioError as exc:
            errors.append(str(exc))
    if errors:
        raise _FileErrors("\n".join(errors))
    if not scenarios:
        raise TrirotorError("no scenario file among the arguments")
    from trirotor.sim.native_engine import unsupported

    refused = [f"{sc.name}: solver.engine = 'native' cannot run this scenario: {why}"
               for sc in scenarios if sc.solver.engine == "native" and (why := unsupported(sc)) is not None]
    if refused:  # found before anything runs
        raise TrirotorError("\n".join(refused))
    names = [s.name for s in scenarios]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise TrirotorError(f"several scenarios are named {', '.join(dup)}; their results would "
                            "overwrite each other (give each a distinct 'name')")
    return scenarios


def _results_root(output: Path) -> None:
    """The folder given with -o exists (created) and is a folder: found before anything runs."""
    if output.exists() and not output.is_dir():
        raise TrirotorError(f"-o {output}: cannot create the results folder: it is a file")
    try:
        output.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise WriteError(f"-o {output}: cannot create the results folder: {exc}") from None


def cmd_run(args: argparse.Namespace) -> int:
    from trirotor.analysis.evaluate import evaluate
    from trirotor.sim.master import Simulator
    from trirotor.analysis.metrics import verdict_table
    from trirotor.fmi.plant import resolve_fmu
    from trirotor.outputs.report import ResultsFolder, write_outputs

    scenarios = _load_scenarios(args.scenarios)
    fmu = resolve_fmu(args.fmu)
    _results_root(args.output)
    folders = [ResultsFolder(args.output / sc.name) for sc in scenarios]
    errors = 0
    outcomes: list[int] = []
    try:
        for folder in folders:  # a second process on the same results refuses before anything runs
            folder.acquire()
        with Simulator(fmu) as sim:
            for sc, folder in zip(scenarios, folders):
                print(f"== {sc.name}: {sc.duration:g} s at Ts = {sc.Ts:g} s", flush=True)
                folder.retire()  # while this run is on, the old result does not look current
                result = evaluate(sim, sc, progress=_progress(sc.name))
                code = EXIT_PASS if result.passed else EXIT_FAIL
                try:
                    outdir = write_outputs(result, folder.outdir, figures=not args.no_figures, folder=folder,
                                           fmu_path=sim.plant_for(sc).fmu_path)
                except WriteError as exc:
                    _error(str(exc))
                    outdir, code = Path("(not written)"), EXIT_WRITE
                print(verdict_table(result.verdicts, result.status, result.message))
                if result.requirements:
                    from trirotor.analysis.requirements import requirement_table

                    print(requirement_table(result.requirements))
                if sc.expect_status != "ok":
                    print(f"expected status: {sc.expect_status} (a negative control); got {result.status}")
                rtf = result.t_end / result.wall_time if result.wall_time > 0 else float("inf")
                print(f"-> {'PASS' if result.passed else 'FAIL'}  ({result.wall_time:.2f} s wall, "
                      f"{rtf:.0f}x real time; results in {outdir})\n", flush=True)
                outcomes.append(code)
                errors += result.status not in ("ok", sc.expect_status)
    finally:
        for folder in folders:
            folder.release()
    passed = outcomes.count(EXIT_PASS)
    print(f"{len(outcomes)} scenarios: {passed} passed, {len(outcomes) - passed - errors} failed, "
          f"{errors} errors (runs that ended early)" + (", results not written for some" if EXIT_WRITE in outcomes else ""))
    return max(outcomes)


def cmd_build(args: argparse.Namespace) -> int:
    from trirotor.fmi.fmu_build import VARIANTS, build_all

    unknown = [n for n in args.names if n not in VARIANTS]
    if unknown:
        raise TrirotorError(f"unknown FMU {', '.join(unknown)}; known: {', '.join(VARIANTS)}")
    try:
        paths = build_all(args.output_dir, force=args.force, names=args.names or None)
    except Exception as exc:  # noqa: BLE001 - FmuBuildError, a missing compiler, an unwritable folder
        _error(f"could not build the FMU: {exc}")
        return EXIT_BUILD
    for path in paths:
        print(path)
    if args.cross_check is not None:
        from trirotor.fmi.cross_check import write_cross_check

        try:
            for folder in write_cross_check(args.cross_check):
                print(folder)
        except OSError as exc:
            raise WriteError(f"--cross-check {args.cross_check}: {exc}") from None
    return EXIT_PASS


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``trirotor`` console script; returns the exit code."""
    args = _parser().parse_args(argv)
    from trirotor.app.compare import cmd_compare
    from trirotor.app.falsify import cmd_falsify
    from trirotor.app.sweep_run import cmd_sweep

    commands = {"run": cmd_run, "check": lambda a: cmd_check(a.files), "build-fmu": cmd_build,
                "sweep": cmd_sweep, "list": lambda a: cmd_list(a.what), "compare": cmd_compare,
                "falsify": cmd_falsify}
    try:
        return commands[args.command](args)
    except TrirotorError as exc:  # every error that carries its exit code; the message says it all
        print(f"{exc.prefix}{exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # `trirotor list metrics | head`: the reader left, nothing is wrong
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_PASS
    except Exception as exc:  # noqa: BLE001 - a bug of ours: said briefly, the traceback on demand
        if os.environ.get("TRIROTOR_DEBUG"):
            raise
        print(f"internal error: {type(exc).__name__}: {exc}\n(a bug in trirotor, not in your input; "
              "TRIROTOR_DEBUG=1 shows the traceback)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())

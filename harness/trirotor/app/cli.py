"""The trirotor command line: run and check scenario files, build the FMU, run sweeps.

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


_TOP_EXAMPLES = """\
examples:
  trirotor new my_case                          write my_case.toml, a commented scenario to edit
  trirotor check my_case.toml                   validate it (file, field and what is wrong)
  trirotor run scenarios/paper_tracking.toml    co-simulate, judge, write results/paper_tracking/
  trirotor run scenarios/ -k "paper" -x         every scenario under a folder whose name has 'paper'
  trirotor compare scenarios/paper_tracking.toml --controller pid --controller boundary_layer
  trirotor sweep scenarios/sweep_inertia_mismatch.toml
  trirotor list metrics                         what a criterion can judge, with units

exit codes: 0 all criteria passed, 1 some failed (or a run ended early), 2 bad input,
3 the FMU could not be built or loaded, 4 results could not be written, 70 internal error,
130 interrupted. `trirotor COMMAND --help` describes each command."""

#: Per subcommand: (one-line description, examples). The one line is also the command's entry in
#: the top-level help; the examples close its own --help.
_COMMANDS = {
    "run": ("co-simulate scenario files (or every scenario under folders) and check their criteria",
            ["trirotor run scenarios/paper_tracking.toml",
             "trirotor run scenarios/ -k \"paper and not stabilization\" -o out",
             "trirotor run scenarios/ -x --junitxml report.xml --json results.json"]),
    "check": ("validate scenario or sweep files without running them",
              ["trirotor check scenarios/*.toml"]),
    "new": ("write a commented scenario file to start from (it passes check and runs)",
            ["trirotor new my_case", "trirotor new hover_test --template stabilization -d scenarios"]),
    "list": ("what a scenario can name: metrics, signals (with fields and units) or controllers",
             ["trirotor list metrics", "trirotor list signals", "trirotor list controllers"]),
    "build-fmu": ("build the plant FMUs (FMI 2.0 and 3.0) or the controller FMUs from their C sources",
                  ["trirotor build-fmu", "trirotor build-fmu fmi3 -o build/ --cross-check xc/",
                   "trirotor build-fmu controller"]),
    "falsify": ("search a box of scenario fields for the point that breaks a requirement (STL robustness)",
                ["trirotor falsify scenarios/falsify_tde_rate.toml",
                 "trirotor falsify FILE --scheduler tcp://10.0.0.5:8786 -o out"]),
    "export-ssp": ("write a scenario as one SSP 1.0 file: plant, controller and signal-source FMUs, every "
                   "value bound",
                   ["trirotor export-ssp scenarios/paper_tracking.toml -o paper_tracking.ssp",
                    "trirotor export-ssp scenarios/paper_tracking.toml -o pt3.ssp --fmi-version 3.0"]),
    "compare": ("several controllers on the identical scenario (or sweep), side by side",
                ["trirotor compare scenarios/paper_tracking.toml --controller pid --controller boundary_layer",
                 "trirotor compare scenarios/paper_tracking.toml --controller \"scenario:K=4.0\" --no-figures"]),
    "sweep": ("run a Monte Carlo / parameter sweep on Dask",
              ["trirotor sweep scenarios/sweep_inertia_mismatch.toml",
               "trirotor sweep scenarios/sweep_inertia_mismatch.toml --scheduler tcp://10.0.0.5:8786 --resume",
               "trirotor sweep scenarios/sweep_inertia_mismatch.toml --export-run 17"]),
}


def _sub(sub, name: str):
    """A subcommand parser with its one-line description and its examples."""
    line, examples = _COMMANDS[name]
    return sub.add_parser(name, help=line, description=line[0].upper() + line[1:] + ".",
                          epilog="examples:\n" + "\n".join(f"  {e}" for e in examples),
                          formatter_class=argparse.RawDescriptionHelpFormatter)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="trirotor", description=__doc__.split("\n")[0],
                epilog=_TOP_EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=_version(),
                   help="print the versions of trirotor, trirotor-control, fmpy and Python, and exit")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND",
                           title="commands")
    r = _sub(sub, "run")
    r.add_argument("scenarios", nargs="+", type=Path, metavar="PATH",
                   help="scenario files, or folders: every *.toml declaring kind = \"trirotor.scenario\" "
                        "under them, recursively (as pytest collects them; sweep files are skipped)")
    r.add_argument("-o", "--output", type=Path, default=Path("results"),
                   help="results folder (default: results); each scenario writes <output>/<name>/")
    r.add_argument("-k", dest="keyword", default=None, metavar="EXPR",
                   help="run only the scenarios whose name or file path matches EXPR: substrings joined "
                        "by and, or, not and parentheses, as pytest -k (e.g. \"tracking and not paper\")")
    r.add_argument("-x", "--exitfirst", action="store_true",
                   help="stop at the first scenario that fails or ends early")
    r.add_argument("--junitxml", type=Path, default=None, metavar="FILE",
                   help="write a JUnit XML report (one test case per scenario, criteria as properties)")
    r.add_argument("--json", type=Path, default=None, metavar="FILE",
                   help="write the verdicts, criteria and margins of every scenario as one JSON file")
    r.add_argument("--no-figures", action="store_true", help="skip the PNG figures (faster)")
    r.add_argument("--fmu", type=Path, default=None, help="use this FMU instead of building ours")
    c = _sub(sub, "check")
    c.add_argument("files", nargs="+", type=Path, metavar="FILE", help="scenario or sweep files (.toml)")
    c.add_argument("--strict", action="store_true", help="warnings (implausible values) are errors (exit 2)")
    n = _sub(sub, "new")
    from trirotor.app.new_scenario import TEMPLATES

    n.add_argument("name", metavar="NAME", help="the scenario's name; the file is NAME.toml")
    n.add_argument("--template", choices=tuple(TEMPLATES), default="tracking",
                   help="; ".join(f"{k}: {v[0]}" for k, v in TEMPLATES.items()))
    n.add_argument("-d", "--directory", type=Path, default=Path("."),
                   help="folder to write NAME.toml into (default: the current folder)")
    n.add_argument("--force", action="store_true", help="overwrite NAME.toml if it exists")
    ls = _sub(sub, "list")
    ls.add_argument("what", choices=("metrics", "signals", "controllers"),
                    help="metrics: name, unit, meaning; signals: each type with its fields and units; "
                         "controllers: each type, and the names compare --controller accepts")
    b = _sub(sub, "build-fmu")
    b.add_argument("names", nargs="*", metavar="NAME",
                   help="fmi2, fmi3 (the plant; default: both), controller (both controller FMUs), "
                        "controller-fmi2, controller-fmi3")
    b.add_argument("--force", action="store_true", help="rebuild even when the sources are unchanged")
    b.add_argument("-o", "--output-dir", type=Path, default=None,
                   help="build folder (default: the checkout's build/, or the per-user cache)")
    b.add_argument("--cross-check", type=Path, default=None, metavar="DIR",
                   help="also write every FMU in the FMI Cross-Check layout under DIR")
    from trirotor.app.compare import add_compare_arguments
    from trirotor.app.sweep_run import add_sweep_arguments

    add_compare_arguments(_sub(sub, "compare"))
    add_sweep_arguments(_sub(sub, "sweep"))
    from trirotor.app.export_ssp import add_export_arguments

    add_export_arguments(_sub(sub, "export-ssp"))
    from trirotor.app.falsify import add_falsify_arguments

    add_falsify_arguments(_sub(sub, "falsify"))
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
    """Metrics (unit, meaning); signal types with each field, its default and unit; controller
    types, then the names ``compare --controller`` accepts."""
    from trirotor.spec.scenario import METRIC_INFO, ControllerSpec, models_in
    from trirotor.spec.signals import SignalSpec

    if what == "metrics":
        for name, (unit, text) in METRIC_INFO.items():
            print(f"{name:<16} [{unit}] {text}")
        return EXIT_PASS
    union = SignalSpec if what == "signals" else ControllerSpec
    if what == "signals":
        print(f"Signal types for [reference.<axis>] and [disturbance.<input>] (type = \"...\"); under each, its "
              f"fields.\n[u] is the signal's unit: {_SIGNAL_UNIT}.\n")
    for model in dict.fromkeys(models_in(union)):
        tag = model.model_fields["type"].annotation.__args__[0]
        paragraph = (model.__doc__ or "").strip().split("\n\n")[0].replace("``", "")
        print(f"{tag:<10} {' '.join(line.strip() for line in paragraph.splitlines())}")
        if what == "signals":
            for line in _field_lines(model):
                print(f"{'':<12}{line}")
    if what == "controllers":
        _list_compare_names()
    return EXIT_PASS


_SIGNAL_UNIT = "rad for attitude references, the FMU input's unit for disturbances"


def _field_lines(model) -> list[str]:
    """One line per field of a signal model but ``type``: name, required or its default, and the
    field's description (which carries the unit)."""
    from pydantic_core import PydanticUndefined

    out = []
    for name, info in model.model_fields.items():
        if name == "type":
            continue
        key = info.alias or name
        if info.is_required():
            default = "required"
        elif info.default is None or info.default is PydanticUndefined:
            default = "optional"
        else:
            default = f"default {info.default!r}"
        desc = " ".join((info.description or "").split()).replace("``", "").replace("`", "")
        desc = desc.replace(f"in the signal's unit ({_SIGNAL_UNIT})", "[u]")
        out.append(f"{key:<16} {default:<16} {desc}".rstrip())
    return out


def _list_compare_names() -> None:
    from trirotor.app.compare import BASELINES

    print("\nnames `trirotor compare --controller NAME[:param=value,...]` accepts "
          "(and [compare] controllers = [...]):")
    print(f"  {'scenario':<16} the scenario's own [controller], with parameter overrides")
    for short, ref in BASELINES.items():
        print(f"  {short:<16} {ref}")
    print(f"  {'package.module:Class':<16} any plugin class (type = \"python\" in a scenario)")


def _error(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)


def cmd_check(files: Sequence[Path], strict: bool = False) -> int:
    """Each file checked, whatever the one before did: 0 all valid, 2 some invalid (or, with
    ``strict``, warned about), 70 when checking one hit a bug of ours (the others are still checked)."""
    from trirotor.spec.falsification import FALSIFICATION_KIND, load_falsification
    from trirotor.spec.scenario import ScenarioError, declares_kind
    from trirotor.spec.sweep_spec import load_any

    bad = internal = 0
    for f in files:
        try:
            kind, obj = (("falsification", load_falsification(f)) if declares_kind(f, FALSIFICATION_KIND)
                         else load_any(f))
        except ScenarioError as exc:
            print(str(exc), file=sys.stderr)
            bad += 1
            continue
        except TrirotorError as exc:
            print(f"{f}: {exc}", file=sys.stderr)
            bad += 1
            continue
        except Exception as exc:  # noqa: BLE001 - a bug of ours: said, and the next file is checked
            if os.environ.get("TRIROTOR_DEBUG"):
                raise
            print(f"{f}: internal error: {type(exc).__name__}: {exc} (a bug in trirotor, not in your "
                  "file; TRIROTOR_DEBUG=1 shows the traceback)", file=sys.stderr)
            internal += 1
            continue
        warnings = list(getattr(obj, "warnings", []))
        for w in warnings:
            print(f"{f}: {'error' if strict else 'warning'}: {w}", file=sys.stderr)
        if strict and warnings:
            bad += 1
            continue
        note = f"; {len(warnings)} warning{'s' * (len(warnings) > 1)}" if warnings else ""
        print(f"{f}: ok ({kind} '{obj.name}'{note})")
    return EXIT_INTERNAL if internal else EXIT_BAD_INPUT if bad else EXIT_PASS


def _load_scenarios(paths: Sequence[Path], keyword: str | None = None) -> list:
    """The scenarios to run, as (file, Scenario) pairs: files and folders expanded
    (app.run_select.scenario_files), every file validated, then ``-k`` applied; problems found
    before anything runs."""
    from trirotor.app.run_select import KeywordExpression, scenario_files
    from trirotor.spec.scenario import SWEEP_KIND, ScenarioError, declares_kind, load_scenario

    expr = KeywordExpression(keyword) if keyword is not None else None
    files, errors = scenario_files(paths)
    scenarios = []
    for f in files:
        if declares_kind(f, SWEEP_KIND):  # `trirotor run scenarios/*.toml` runs the scenarios
            print(f"note: {f} is a sweep file, skipped (run it with `trirotor sweep {f}`)", file=sys.stderr)
            continue
        if declares_kind(f, "trirotor.falsification"):
            print(f"note: {f} is a falsification file, skipped (run it with `trirotor falsify {f}`)",
                  file=sys.stderr)
            continue
        try:
            scenarios.append((f, load_scenario(f)))
        except ScenarioError as exc:
            errors.append(str(exc))
            continue
        for w in scenarios[-1][1].warnings:
            print(f"warning: {f}: {w}", file=sys.stderr)
    if errors:
        raise _FileErrors("\n".join(errors))
    if not scenarios:
        where = ", ".join(str(p) for p in paths)
        raise TrirotorError(f"no scenario file among the arguments ({where}; a scenario file is a .toml "
                            "that declares kind = \"trirotor.scenario\")")
    if expr is not None:
        total = len(scenarios)
        scenarios = [(f, sc) for f, sc in scenarios if expr.matches(sc.name, f.as_posix())]
        print(f"-k {keyword!r}: {_plural(len(scenarios), 'scenario')} of {total} selected", flush=True)
        if not scenarios:
            raise TrirotorError(f"-k {keyword!r} selects none of the {_plural(total, 'scenario')}")
    from trirotor.sim.native_engine import unsupported

    refused = [f"{sc.name}: solver.engine = 'native' cannot run this scenario: {why}"
               for _, sc in scenarios if sc.solver.engine == "native" and (why := unsupported(sc)) is not None]
    if refused:  # found before anything runs
        raise TrirotorError("\n".join(refused))
    names = [sc.name for _, sc in scenarios]
    folded = [n.casefold() for n in names]  # a file system that folds case makes 'A' and 'a' one folder
    dup = sorted({n for n in names if folded.count(n.casefold()) > 1})
    if dup:
        raise TrirotorError(f"several scenarios are named {', '.join(dup)}; their results would "
                            "overwrite each other (give each a distinct 'name')")
    aux = sorted(n for n in names for m in names for x in (".partial", ".previous", ".lock") if n == m + x)
    if aux:
        raise TrirotorError(f"scenario name {aux[0]!r} is the name of another scenario's working folder; "
                            "give it a distinct 'name'")
    return scenarios


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def _wall(seconds: float) -> str:
    """A wall time that stays readable below 10 ms (a native run takes a few)."""
    return f"{seconds * 1000:.3g} ms" if seconds < 0.1 else f"{seconds:.2f} s"


def _results_root(output: Path) -> None:
    """The folder given with -o exists (created) and is a folder: found before anything runs."""
    if output.exists() and not output.is_dir():
        raise WriteError(f"-o {output}: cannot create the results folder: a file of that name is in the way")
    try:
        output.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise WriteError(f"-o {output}: cannot create the results folder: {exc}") from None


def cmd_run(args: argparse.Namespace) -> int:
    import time

    from trirotor.analysis.evaluate import evaluate, prepare
    from trirotor.analysis.metrics import verdict_table
    from trirotor.app.run_select import Outcome, outcome_of, write_json, write_junit
    from trirotor.fmi.plant import resolve_fmu
    from trirotor.outputs.report import ResultsFolder, write_outputs
    from trirotor.sim.master import Simulator

    started = time.perf_counter()
    chosen = _load_scenarios(args.scenarios, getattr(args, "keyword", None))
    fmu = resolve_fmu(args.fmu)
    _results_root(args.output)
    folders = [ResultsFolder(args.output / sc.name) for _, sc in chosen]
    _report_files_apart(args, [f.outdir for f in folders])
    outcomes: list[Outcome] = []
    codes: list[int] = []
    try:
        for folder in folders:  # a second process on the same results refuses before anything runs
            folder.acquire()
        with Simulator(fmu) as sim:
            for _, sc in chosen:  # every engine built (or refused, exit 2/3) before anything runs or moves
                prepare(sim, sc)
            for (path, sc), folder in zip(chosen, folders):
                if codes and getattr(args, "exitfirst", False) and max(codes) != EXIT_PASS:
                    outcomes.append(Outcome(sc.name, str(path), "not run"))
                    continue
                print(f"== {sc.name}: {sc.duration:g} s at Ts = {sc.Ts:g} s", flush=True)
                folder.retire()  # while this run is on, the old result does not look current
                result = evaluate(sim, sc, progress=_progress(sc.name))
                code = EXIT_PASS if result.passed else EXIT_FAIL
                try:
                    outdir = write_outputs(result, folder.outdir, figures=not args.no_figures, folder=folder,
                                           fmu_path=sim.plant_for(sc).fmu_path)
                except WriteError as exc:
                    _error(str(exc))
                    outdir, code = None, EXIT_WRITE
                table = verdict_table(result.verdicts, result.status, result.message)
                print(table)
                if result.requirements:
                    from trirotor.analysis.requirements import requirement_table

                    print(requirement_table(result.requirements))
                if sc.expect_status != "ok":
                    print(f"expected status: {sc.expect_status} (a negative control); got {result.status}")
                rtf = result.t_end / result.wall_time if result.wall_time > 0 else float("inf")
                print(f"-> {'PASS' if result.passed else 'FAIL'}  ({_wall(result.wall_time)} wall, "
                      f"{rtf:,.0f}x real time; results in {outdir or '(not written)'})\n", flush=True)
                codes.append(code)
                outcomes.append(outcome_of(result, path, outdir, table,
                                           error=result.status not in ("ok", sc.expect_status)))
    finally:
        for folder in folders:
            folder.release()
    _run_files(args, outcomes, started, write_json, write_junit)
    print(_run_summary(outcomes, EXIT_WRITE in codes))
    return max(codes)


def _report_files_apart(args: argparse.Namespace, outdirs: list[Path]) -> None:
    """--json and --junitxml name two files, neither inside a scenario's results folder (where it
    would replace a result file, or be moved away with the folder): found before anything runs."""
    given = [(opt, Path(p)) for opt in ("json", "junitxml") if (p := getattr(args, opt, None)) is not None]
    if len(given) == 2 and given[0][1].resolve() == given[1][1].resolve():
        raise TrirotorError(f"--json and --junitxml name the same file ({given[0][1]}); give each its own")
    for opt, p in given:
        target = p.resolve()
        for d in outdirs:
            d = d.resolve()
            for folder in (d, d.with_name(d.name + ".partial"), d.with_name(d.name + ".previous")):
                if target == folder or folder in target.parents:
                    raise TrirotorError(f"--{opt} {p}: inside the results folder {folder}, which the run "
                                        "writes (and replaces); choose a file outside it")


def _run_files(args: argparse.Namespace, outcomes: list, started: float, write_json, write_junit) -> None:
    """--json and --junitxml, written after the runs (each names its option when it cannot)."""
    if getattr(args, "json", None) is not None:
        write_json(args.json, outcomes, started)
    if getattr(args, "junitxml", None) is not None:
        write_junit(args.junitxml, outcomes, started)


def _run_summary(outcomes: list, unwritten: bool) -> str:
    count = {k: sum(o.verdict == k for o in outcomes) for k in ("pass", "fail", "error", "not run")}
    line = (f"{_plural(len(outcomes), 'scenario')}: {count['pass']} passed, {count['fail']} failed, "
            f"{_plural(count['error'], 'error')} (runs that ended early)")
    if count["not run"]:
        line += f", {count['not run']} not run (-x stopped at the first failure)"
    return line + (", results not written for some" if unwritten else "")


def cmd_new(args: argparse.Namespace) -> int:
    """``trirotor new NAME``: write the template, say how to check and run it."""
    from trirotor.app.new_scenario import new_scenario

    path = new_scenario(args.name, args.template, args.directory, force=args.force)
    print(f"wrote {path} (template {args.template}); check it with `trirotor check {path}`, "
          f"run it with `trirotor run {path}`")
    return EXIT_PASS


def cmd_build(args: argparse.Namespace) -> int:
    from trirotor.app.export_ssp import CONTROLLER_FMU_NAMES, build_controller_fmus
    from trirotor.fmi.fmu_build import VARIANTS, build_all

    unknown = [n for n in args.names if n not in VARIANTS and n not in CONTROLLER_FMU_NAMES]
    if unknown:
        raise TrirotorError(f"unknown FMU {', '.join(unknown)}; known: {', '.join([*VARIANTS, *CONTROLLER_FMU_NAMES])}")
    plants = [n for n in args.names if n in VARIANTS]
    controllers = [n for n in args.names if n in CONTROLLER_FMU_NAMES]
    try:
        paths = build_all(args.output_dir, force=args.force, names=plants or None) if plants or not controllers else []
        paths += build_controller_fmus(controllers, args.output_dir, force=args.force)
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


#: The arguments that name where results (or the FMU) are: made absolute before any plugin code
#: runs, so that a plugin that changes the working directory cannot move them.
_PATH_ARGS = ("output", "fmu", "output_dir", "cross_check")


def _absolute_paths(args: argparse.Namespace) -> None:
    for name in _PATH_ARGS:
        value = getattr(args, name, None)
        if isinstance(value, Path):
            setattr(args, name, Path(os.path.abspath(value)))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``trirotor`` console script; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if "" in argv:  # `-o ""` reads as Path("") == the current folder: results where nobody chose
        i = argv.index("")
        _parser().error(f"an empty argument{f' after {argv[i - 1]}' if i else ''}: give a name or a path")
    args = _parser().parse_args(argv)
    _absolute_paths(args)
    from trirotor.app.compare import cmd_compare
    from trirotor.app.export_ssp import cmd_export_ssp
    from trirotor.app.falsify import cmd_falsify
    from trirotor.app.sweep_run import cmd_sweep

    commands = {"run": cmd_run, "check": lambda a: cmd_check(a.files, a.strict), "build-fmu": cmd_build,
                "new": cmd_new, "sweep": cmd_sweep, "list": lambda a: cmd_list(a.what), "compare": cmd_compare,
                "export-ssp": cmd_export_ssp, "falsify": cmd_falsify}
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

"""pytest plugin (entry point ``pytest11``): every scenario file is a test.

``pytest scenarios/`` collects each ``*.toml`` that declares ``kind = "trirotor.scenario"`` (any other
TOML, such as ``pyproject.toml``, is left alone), co-simulates it and fails with the criteria table when
a criterion fails. Options: ``--trirotor-results DIR`` writes each run's outputs (CSV, JSON, figures,
report) to DIR/<folder>/<scenario>/, where <folder> is the scenario file's folder relative to the
folder all collected scenarios share (empty when they are all in one folder: DIR/<scenario>/), so
that ``a/x.toml`` and ``b/x.toml`` keep both results; two scenarios that would still write one
folder both fail, naming each other. ``--trirotor-fmu PATH`` uses a given FMU instead of building ours.

With ``pytest --junitxml=report.xml``, each scenario is one test case whose ``<properties>`` hold
the run and its criteria (docs/reports.md): ``status``, ``verdict``, ``summary``, ``fmu_sha256``,
then per criterion ``<metric>[<axis>]`` = its value (``undefined`` when not defined) and
``<metric>[<axis>].bound``, ``.margin``, ``.pass`` (``true``/``false``), in the scenario's order;
then per STL requirement ``requirement[<name>]`` = its robustness, ``.stl`` and ``.pass``.
"""

from __future__ import annotations

from pathlib import Path

import pytest


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("trirotor", "tri-rotor scenario files")
    group.addoption("--trirotor-results", default=None, metavar="DIR",
                    help="write each scenario's results to DIR/<scenario>/")
    group.addoption("--trirotor-fmu", default=None, metavar="PATH",
                    help="plant FMU to use (default: build fmu_src/ when needed)")


def pytest_configure(config: pytest.Config) -> None:
    """--trirotor-results is checked (a folder, or a name a folder can be made at) and made
    absolute before any scenario (or plugin code) runs: a one-line usage error, not a traceback."""
    import os

    value = config.getoption("trirotor_results", None)
    if not value:
        return
    path = Path(os.path.abspath(value))
    if path.is_symlink() and not path.exists():
        raise pytest.UsageError(f"--trirotor-results {value}: a dangling symbolic link; remove it or choose another folder")
    if path.exists() and not path.is_dir():
        raise pytest.UsageError(f"--trirotor-results {value}: is a file, not a folder")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise pytest.UsageError(f"--trirotor-results {value}: {parent} is a file, not a folder")
            break
    config.option.trirotor_results = str(path)


def pytest_collection_modifyitems(session: pytest.Session, config: pytest.Config, items: list) -> None:
    """Each scenario's results folder: DIR/<its file's folder relative to the shared one>/<name>."""
    import os

    scenario_items = [i for i in items if isinstance(i, ScenarioItem)]
    if not scenario_items:
        return
    folders = [str(i.path.resolve().parent) for i in scenario_items]
    common = Path(os.path.commonpath(folders))
    targets: dict[tuple[str, ...], list[ScenarioItem]] = {}
    for item in scenario_items:
        item.results_subdir = item.path.resolve().parent.relative_to(common)
        parts = tuple(p.casefold() for p in (item.results_subdir / _declared_name(item.path)).parts)
        targets.setdefault(parts, []).append(item)
    for parts, same in targets.items():
        # One folder for two scenarios, or one scenario's folder inside another's (a rerun of the
        # outer one replaces its whole folder): either way a result would be lost.
        inner = [o for key, group in targets.items() if key[: len(parts)] == parts and key != parts for o in group]
        outer = [o for key, group in targets.items() if parts[: len(key)] == key and key != parts for o in group]
        for item in same:
            others = [o for o in same if o is not item]
            if others or inner or outer:
                where = ("the same folder as those of " + ", ".join(str(o.path) for o in others) if others else
                         "a folder that holds those of " + ", ".join(str(o.path) for o in inner) if inner else
                         "a folder inside that of " + ", ".join(str(o.path) for o in outer))
                item.clash = (f"{item.path}: its results would go to {where}; give the scenarios distinct "
                              "names (one result would be lost)")


def _declared_name(path: Path) -> str:
    """The name a scenario file's results folder gets: its ``name``, else its file's stem."""
    from trirotor.spec.scenario import ScenarioError, read_toml

    try:
        name = read_toml(path).get("name")
    except ScenarioError:
        name = None
    return name if isinstance(name, str) and name else path.stem


def pytest_collect_file(parent: pytest.Collector, file_path: Path):
    from trirotor.spec.scenario import is_scenario_file, scenario_file_problem

    if file_path.suffix != ".toml":
        return None
    if is_scenario_file(file_path):
        return ScenarioFile.from_parent(parent, path=file_path)
    problem = scenario_file_problem(file_path)
    if problem is not None and problem.startswith("cannot read"):
        # It may well be a scenario: a silent skip would be a false green.
        return UnreadableFile.from_parent(parent, path=file_path, problem=problem)
    return None


class _Shared:
    """One Simulator per test session (the FMU is loaded once, reset between scenarios)."""

    sim = None

    @classmethod
    def get(cls, config: pytest.Config):
        if cls.sim is None:
            from trirotor.sim.master import Simulator

            fmu = config.getoption("trirotor_fmu")
            cls.sim = Simulator(Path(fmu) if fmu else None)
            config.add_cleanup(cls.close)
        return cls.sim

    @classmethod
    def close(cls) -> None:
        if cls.sim is not None:
            cls.sim.close()
            cls.sim = None


class ScenarioFile(pytest.File):
    def collect(self):
        yield ScenarioItem.from_parent(self, name=self.path.stem)


class UnreadableFile(pytest.File):
    def __init__(self, *, problem: str, **kwargs) -> None:
        super().__init__(**kwargs)
        self.problem = problem

    def collect(self):
        yield UnreadableItem.from_parent(self, name=self.path.stem, problem=self.problem)


class UnreadableItem(pytest.Item):
    def __init__(self, *, problem: str, **kwargs) -> None:
        super().__init__(**kwargs)
        self.problem = problem

    def runtest(self) -> None:
        raise ScenarioFailed(f"{self.path}: {self.problem}; a scenario file cannot be checked unread")

    def repr_failure(self, excinfo, style=None):
        return str(excinfo.value)

    def reportinfo(self):
        return self.path, 0, f"unreadable .toml: {self.path.name}"


class ScenarioFailed(Exception):
    """A scenario ran but did not meet its criteria (or ended early)."""


def run_properties(result) -> list[tuple[str, str]]:
    """The junitxml properties of one scenario's test case (see the module docstring)."""
    from trirotor.analysis.metrics import METRIC_UNITS
    from trirotor.outputs.report import summary_line

    props = [("status", result.status), ("verdict", "pass" if result.passed else "fail"),
             ("summary", summary_line(result)), ("fmu_sha256", result.fmu_sha256)]
    for v in result.verdicts:
        name, unit = f"{v.metric}[{v.axis}]", METRIC_UNITS.get(v.metric, "")
        props += [(name, v.value_text() if v.value is None else repr(v.value)),
                  (f"{name}.bound", f"{v.bound_text()} {unit}".rstrip()),
                  (f"{name}.margin", "undefined" if v.margin is None else repr(v.margin)),
                  (f"{name}.pass", "true" if v.passed else "false")]
        if v.skipped:
            props.append((f"{name}.skipped", "true"))
    for r in getattr(result, "requirements", []):  # STL requirements: requirement[<name>].*
        name = f"requirement[{r.name}]"
        props += [(name, "undefined" if r.robustness is None else repr(r.robustness)),
                  (f"{name}.stl", r.stl), (f"{name}.pass", "true" if r.passed else "false")]
    return props


class ScenarioItem(pytest.Item):
    results_subdir = Path()  # set at collection (pytest_collection_modifyitems)
    clash = ""               # set when another collected scenario would write the same folder

    def _results_folder(self, root: str, name: str) -> Path:
        return Path(root) / self.results_subdir / name

    def runtest(self) -> None:
        if self.clash and self.config.getoption("trirotor_results"):
            raise ScenarioFailed(self.clash)
        from trirotor.analysis.metrics import verdict_table
        from trirotor.spec.scenario import ScenarioError, load_scenario

        try:
            scenario = load_scenario(self.path)
        except ScenarioError as exc:
            raise ScenarioFailed(f"invalid scenario file:\n{exc}") from None
        from trirotor.analysis.evaluate import evaluate

        sim = _Shared.get(self.config)
        result = evaluate(sim, scenario)
        self.user_properties.extend(run_properties(result))
        outdir = self.config.getoption("trirotor_results")
        if outdir:
            from trirotor.errors import TrirotorError
            from trirotor.outputs.report import write_outputs

            try:
                write_outputs(result, self._results_folder(outdir, scenario.name), fmu_path=sim.plant.fmu_path)
            except TrirotorError as exc:  # a lock held, a file in the way, a full disk: one line
                raise ScenarioFailed(f"results not written: {exc}") from None
        if not result.passed:
            from trirotor.analysis.requirements import requirement_table

            raise ScenarioFailed("\n".join(filter(None, [verdict_table(result.verdicts, result.status, result.message),
                                                         requirement_table(result.requirements)])))

    def repr_failure(self, excinfo, style=None):
        if isinstance(excinfo.value, ScenarioFailed):
            return f"scenario {self.path.name} failed:\n{excinfo.value}"
        return super().repr_failure(excinfo, style=style)

    def reportinfo(self):
        return self.path, 0, f"scenario: {self.path.name}"

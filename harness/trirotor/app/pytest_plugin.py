"""pytest plugin (entry point ``pytest11``): every scenario file is a test.

``pytest scenarios/`` collects each ``*.toml`` that declares ``kind = "trirotor.scenario"`` (any other
TOML, such as ``pyproject.toml``, is left alone), co-simulates it and fails with the criteria table when
a criterion fails. Options: ``--trirotor-results DIR`` writes each run's outputs (CSV, JSON, figures,
report) to DIR/<scenario>/; ``--trirotor-fmu PATH`` uses a given FMU instead of building ours.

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
        props += [(name, "undefined" if v.value is None else repr(v.value)),
                  (f"{name}.bound", f"{v.bound_text()} {unit}".rstrip()),
                  (f"{name}.margin", "undefined" if v.margin is None else repr(v.margin)),
                  (f"{name}.pass", "true" if v.passed else "false")]
    for r in getattr(result, "requirements", []):  # STL requirements: requirement[<name>].*
        name = f"requirement[{r.name}]"
        props += [(name, "undefined" if r.robustness is None else repr(r.robustness)),
                  (f"{name}.stl", r.stl), (f"{name}.pass", "true" if r.passed else "false")]
    return props


class ScenarioItem(pytest.Item):
    def runtest(self) -> None:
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
            from trirotor.outputs.report import write_outputs

            write_outputs(result, Path(outdir) / scenario.name, fmu_path=sim.plant.fmu_path)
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

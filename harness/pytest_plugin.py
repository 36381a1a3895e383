"""pytest plugin (entry point ``pytest11``): every scenario file is a test.

``pytest scenarios/`` collects each ``*.toml`` that declares ``kind = "trirotor.scenario"`` (any other
TOML, such as ``pyproject.toml``, is left alone), co-simulates it and fails with the criteria table when
a criterion fails. Options: ``--trirotor-results DIR`` writes each run's outputs (CSV, JSON, figures,
report) to DIR/<scenario>/; ``--trirotor-fmu PATH`` uses a given FMU instead of building ours.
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
    from trirotor.scenario import is_scenario_file, scenario_file_problem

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
            from trirotor.master import Simulator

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


class ScenarioItem(pytest.Item):
    def runtest(self) -> None:
        from trirotor.metrics import verdict_table
        from trirotor.scenario import ScenarioError, load_scenario

        try:
            scenario = load_scenario(self.path)
        except ScenarioError as exc:
            raise ScenarioFailed(f"invalid scenario file:\n{exc}") from None
        from trirotor.evaluate import evaluate

        result = evaluate(_Shared.get(self.config), scenario)
        outdir = self.config.getoption("trirotor_results")
        if outdir:
            from trirotor.report import write_outputs

            write_outputs(result, Path(outdir) / scenario.name)
        self.user_properties.append(("status", result.status))
        if not result.passed:
            raise ScenarioFailed(verdict_table(result.verdicts, result.status, result.message))

    def repr_failure(self, excinfo, style=None):
        if isinstance(excinfo.value, ScenarioFailed):
            return f"scenario {self.path.name} failed:\n{excinfo.value}"
        return super().repr_failure(excinfo, style=style)

    def reportinfo(self):
        return self.path, 0, f"scenario: {self.path.name}"

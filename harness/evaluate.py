"""The one evaluation path of a scenario: simulate, compute the metrics, judge the criteria.

The command line, the pytest plugin and the sweep workers all call :func:`evaluate`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Callable

import numpy as np

from trirotor.master import Simulator, Trajectory
from trirotor.metrics import Verdict, compute_metrics, evaluate_criteria
from trirotor.scenario import Scenario


@dataclass
class RunResult(Trajectory):
    """A trajectory with its metrics (per axis, None = undefined) and the criteria's verdicts."""

    metrics: dict[str, Any] = field(default_factory=dict)
    verdicts: list[Verdict] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """True when the run ended with the scenario's expected status (``ok`` unless the scenario is
        a negative control) and every criterion passed."""
        return self.status == self.scenario.expect_status and all(v.passed for v in self.verdicts)


def judge(trajectory: Trajectory) -> RunResult:
    """The metrics and verdicts of a finished (or ended) run."""
    with np.errstate(all="ignore"):  # undefined metrics are None, not RuntimeWarnings
        metrics = compute_metrics(trajectory)
    verdicts = evaluate_criteria(trajectory.scenario, metrics, trajectory.status)
    base = {f.name: getattr(trajectory, f.name) for f in fields(Trajectory)}
    return RunResult(**base, metrics=metrics, verdicts=verdicts)


def evaluate(sim: Simulator, scenario: Scenario, progress: Callable[[float], None] | None = None) -> RunResult:
    """Simulate ``scenario`` on ``sim`` and judge it against its criteria."""
    return judge(sim.run(scenario, progress=progress))

"""The one evaluation path of a scenario: simulate, compute the metrics, judge the criteria.

The command line, the pytest plugin and the sweep workers all call :func:`evaluate`.
"""

from __future__ import annotations

import time
import weakref
from dataclasses import dataclass, field, fields
from typing import Any, Callable

import numpy as np

from trirotor_control._build import CBuildError
from trirotor.sim.controllers import ControllerBuildFailed
from trirotor.errors import BadInput
from trirotor.sim.master import Simulator, Trajectory
from trirotor.sim.native_engine import NativeEngine, unsupported
from trirotor.fmi.plant import PlantFMU
from trirotor.analysis.metrics import Verdict, compute_metrics, compute_metrics_batch, evaluate_criteria
from trirotor.spec.scenario import Scenario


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


def judge_batch(trajectories: list[Trajectory]) -> list[RunResult]:
    """:func:`judge` of every trajectory, the metrics computed together (metrics.compute_metrics_batch:
    the same values as one at a time)."""
    with np.errstate(all="ignore"):
        metrics = compute_metrics_batch(trajectories)
    out = []
    for tr, m in zip(trajectories, metrics):
        base = {f.name: getattr(tr, f.name) for f in fields(Trajectory)}
        out.append(RunResult(**base, metrics=m, verdicts=evaluate_criteria(tr.scenario, m, tr.status)))
    return out


_ENGINES: "weakref.WeakKeyDictionary[PlantFMU, NativeEngine]" = weakref.WeakKeyDictionary()


def simulate(sim: Simulator, sc: Scenario, progress: Callable[[float], None] | None = None) -> Trajectory:
    """One run on the engine ``solver.engine`` names: the master's Python loop, or the compiled
    closed loop (native; one per FMU instance, built once) where it supports the scenario."""
    if sc.solver.engine == "python":
        return sim.run(sc, progress=progress)
    plant = sim.plant_for(sc)
    why = unsupported(sc, plant)
    if why is not None:
        if sc.solver.engine == "native":
            raise BadInput(f"{sc.name}: solver.engine = 'native' cannot run this scenario: {why}")
        return sim.run(sc, progress=progress)
    engine = _ENGINES.get(plant)
    if engine is None:
        try:
            engine = _ENGINES[plant] = NativeEngine(plant)
        except CBuildError as exc:
            raise ControllerBuildFailed(f"could not build the native engine: {exc}") from None
    wall0 = time.perf_counter()
    data, status, message = engine.run(sc, progress=progress)
    t_end = float(data[-1, 0]) if len(data) else 0.0
    return Trajectory(sc, status, message, t_end, data, plant.sha256, time.perf_counter() - wall0,
                      engine.columns, engine="native")


def evaluate(sim: Simulator, scenario: Scenario, progress: Callable[[float], None] | None = None) -> RunResult:
    """Simulate ``scenario`` on ``sim`` (its engine) and judge it against its criteria."""
    return judge(simulate(sim, scenario, progress=progress))

"""The one evaluation path of a scenario: simulate, compute the metrics, judge the criteria.

The command line, the pytest plugin and the sweep workers all call :func:`evaluate`.
"""

from __future__ import annotations

import sys
import time
import weakref
from dataclasses import dataclass, field, fields
from typing import Any, Callable

import numpy as np

from trirotor_control.cbuild import CBuildError
from trirotor.sim.controllers import ControllerBuildFailed, run_provenance, sliding_law
from trirotor.errors import BadInput
from trirotor.sim.master import Simulator, Trajectory
from trirotor.sim.native_engine import NativeEngine, unsupported
from trirotor.fmi.plant import PlantFMU
from trirotor.analysis.metrics import Verdict, compute_metrics_batch, evaluate_criteria, undefined_reasons
from trirotor.analysis.requirements import RequirementVerdict, evaluate_requirements
from trirotor.spec.scenario import Scenario


@dataclass
class RunResult(Trajectory):
    """A trajectory with its metrics (per axis, None = undefined), why each undefined one is
    (``undefined``: axis -> metric -> reason), the criteria's verdicts, the STL requirements' robustness
    and verdicts, and what made the result (``provenance``: :func:`trirotor.sim.controllers.run_provenance`)."""

    metrics: dict[str, Any] = field(default_factory=dict)
    verdicts: list[Verdict] = field(default_factory=list)
    undefined: dict[str, dict[str, str]] = field(default_factory=dict)
    requirements: list[RequirementVerdict] = field(default_factory=list)

    @property
    def provenance(self) -> dict[str, Any]:
        """The hashes of what made this result (computed when asked: a sweep's rows need none)."""
        return run_provenance(self.scenario, self.fmu_sha256)

    @property
    def passed(self) -> bool:
        """True when the run ended with the scenario's expected status (``ok`` unless the scenario is
        a negative control) and every criterion and requirement passed. Criteria that were all
        skipped (undefined, ``undefined = "skip"``) with no requirement judged nothing: not a pass."""
        judged_nothing = bool(self.verdicts) and all(v.skipped for v in self.verdicts) and not self.requirements
        return (self.status == self.scenario.expect_status and not judged_nothing
                and all(v.passed for v in self.verdicts) and all(r.passed for r in self.requirements))


def judge(trajectory: Trajectory) -> RunResult:
    """The metrics and verdicts of a finished (or ended) run."""
    return judge_batch([trajectory])[0]


def judge_batch(trajectories: list[Trajectory]) -> list[RunResult]:
    """:func:`judge` of every trajectory, the metrics computed together (metrics.compute_metrics_batch:
    the same values as one at a time); each run's bound (17) from its controller's own law."""
    laws = [sliding_law(tr.scenario) for tr in trajectories]  # smc_tde, a plugin's or an FMU's
    with np.errstate(all="ignore"):  # undefined metrics are None, not RuntimeWarnings
        metrics = compute_metrics_batch(trajectories, laws)
    out = []
    for tr, m, law in zip(trajectories, metrics, laws):
        with np.errstate(all="ignore"):
            reasons = undefined_reasons(tr, m, law)
        verdicts = evaluate_criteria(tr.scenario, m, tr.status, reasons)
        requirements = evaluate_requirements(tr) if tr.scenario.requirement else []
        base = {f.name: getattr(tr, f.name) for f in fields(Trajectory)}
        out.append(RunResult(**base, metrics=m, verdicts=verdicts, undefined=reasons, requirements=requirements))
    return out


_ENGINES: "weakref.WeakKeyDictionary[PlantFMU, NativeEngine]" = weakref.WeakKeyDictionary()


def _notice(message: str) -> None:
    """A note on stderr, once per process and message (a fallback is said, not repeated per run)."""
    if message not in _NOTED:
        _NOTED.add(message)
        print(f"note: {message}", file=sys.stderr)


_NOTED: set[str] = set()


def prepare(sim: Simulator, sc: Scenario) -> NativeEngine | None:
    """The native engine ``sc`` runs on (built once per FMU instance), or None for the Python
    master: ``engine = "python"``, a scenario the native engine does not support under ``"auto"``,
    or, under ``"auto"``, a native engine that cannot be built (no C compiler): then the Python
    master runs, with a note, to the same results. Under ``"native"`` an unsupported scenario is
    BadInput (exit 2) and an engine that cannot be built ControllerBuildFailed (exit 3). Call it
    before anything moves: the error comes before the results folder changes."""
    if sc.solver.engine == "python":
        return None
    plant = sim.plant_for(sc)
    why = unsupported(sc, plant)
    if why is not None:
        if sc.solver.engine == "native":
            raise BadInput(f"{sc.name}: solver.engine = 'native' cannot run this scenario: {why}")
        return None
    engine = _ENGINES.get(plant)
    if engine is None:
        try:
            engine = _ENGINES[plant] = NativeEngine(plant)
        except (CBuildError, OSError) as exc:
            if sc.solver.engine == "native":
                raise ControllerBuildFailed(f"could not build the native engine: {exc}") from None
            _notice(f"solver.engine = 'auto': the native engine could not be built ({str(exc).splitlines()[0]}); "
                    "the Python master runs instead, to the same results")
            return None
    return engine


def simulate(sim: Simulator, sc: Scenario, progress: Callable[[float], None] | None = None) -> Trajectory:
    """One run on the engine ``solver.engine`` names (see :func:`prepare`): the master's Python
    loop, or the compiled closed loop where it supports the scenario."""
    engine = prepare(sim, sc)
    if engine is None:
        return sim.run(sc, progress=progress)
    plant = sim.plant_for(sc)
    wall0 = time.perf_counter()
    data, status, message = engine.run(sc, progress=progress)
    t_end = float(data[-1, 0]) if len(data) else 0.0
    return Trajectory(sc, status, message, t_end, data, plant.sha256, time.perf_counter() - wall0,
                      engine.columns, engine="native")


def evaluate(sim: Simulator, scenario: Scenario, progress: Callable[[float], None] | None = None) -> RunResult:
    """Simulate ``scenario`` on ``sim`` (its engine) and judge it against its criteria."""
    return judge(simulate(sim, scenario, progress=progress))

"""The robustness of a scenario's STL requirements over a run's recorded samples (rtamt).

Each ``[[requirement]]`` (``name``, ``stl``; see trirotor.spec.stl for the language) is evaluated at
t = 0 over the recorded samples t_k = k Ts with rtamt's discrete-time offline semantics: a positive
robustness is satisfied (by that much, in the unit of the compared signal), a negative one violated;
``always[a:b](c - abs(x) >= 0)`` is the minimum of c - |x_k| over the samples with a <= t_k <= b.
A requirement passes when the run finished (status ok) and its robustness is >= 0; a robustness that
is undefined (a window past the end of the run, a column the run did not record, NaN in a column the
requirement reads) fails. Criteria have a robustness too: the margin of their value to their bound
(trirotor.spec.falsification.criterion_name names them for a falsification objective).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trirotor.sim.master import Trajectory
from trirotor.spec.scenario import AXES, Scenario
from trirotor.spec.stl import CompiledStl, StlProblem, compile_stl

__all__ = ["RequirementVerdict", "evaluate_requirements", "requirement_robustness", "signal_arrays",
           "requirement_table"]


@dataclass(frozen=True)
class RequirementVerdict:
    """The outcome of one requirement: its robustness at t = 0 (None = undefined) and the verdict."""

    name: str
    stl: str
    robustness: float | None
    passed: bool
    message: str = ""
    description: str = ""


def signal_arrays(result: Trajectory, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The named signals of a run, one float array per name: recorded columns, and e_<axis> =
    <axis>_ref - <axis> [rad]. Raises KeyError naming a signal the run did not record."""
    out: dict[str, np.ndarray] = {}
    for name in names:
        if name.startswith("e_") and name[2:] in AXES:
            out[name] = result.column(f"{name[2:]}_ref") - result.column(name[2:])
        elif name in result.columns:
            out[name] = result.column(name)
        else:
            raise KeyError(name)
    return out


def requirement_robustness(result: Trajectory, stl: CompiledStl) -> tuple[float | None, str]:
    """(robustness at t = 0, why it is undefined or "") of one compiled requirement on a run."""
    n = result.data.shape[0]
    if n == 0:
        return None, "the run recorded no sample"
    try:
        signals = signal_arrays(result, stl.signals)
    except KeyError as exc:
        return None, f"the run did not record the column {exc.args[0]!r}"
    bad = [k for k, v in signals.items() if not np.isfinite(v).all()]
    if bad:
        return None, f"{bad[0]} is not finite in this run (a column the controller leaves empty?)"
    data = {"time": list(range(n)), **{k: v.tolist() for k, v in signals.items()}}
    try:
        value = float(stl.monitor().evaluate(data)[0][1])
    except Exception as exc:  # noqa: BLE001 - rtamt's evaluation is not our code
        return None, f"rtamt could not evaluate it: {type(exc).__name__}: {exc}"
    if not math.isfinite(value):
        return None, "a time window of the requirement lies past the end of the run"
    return value, ""


def evaluate_requirements(result: Trajectory) -> list[RequirementVerdict]:
    """Every requirement of the run's scenario, in the scenario's order."""
    sc: Scenario = result.scenario
    verdicts = []
    for req in sc.requirement:
        try:
            compiled = compile_stl(req.stl, sc.Ts, known=None if _fixed_columns(sc) else frozenset(result.columns)
                                   | _errors())
        except StlProblem as exc:
            verdicts.append(RequirementVerdict(req.name, req.stl, None, False, str(exc), req.description))
            continue
        value, why = requirement_robustness(result, compiled)
        if result.status != "ok":
            why = why or f"the run ended early ({result.status}): a requirement is judged on a complete run"
        passed = result.status == "ok" and value is not None and value >= 0
        verdicts.append(RequirementVerdict(req.name, req.stl, value, passed, why, req.description))
    return verdicts


def _errors() -> frozenset[str]:
    return frozenset(f"e_{a}" for a in AXES)


def _fixed_columns(sc: Scenario) -> bool:
    """True when the run's columns are known before it runs (no plugin telemetry)."""
    return getattr(sc.controller, "type", "") in ("smc_tde", "none")


def requirement_table(verdicts: list[RequirementVerdict]) -> str:
    """A plain-text table of requirement verdicts (robustness, verdict), for the terminal; "" if none."""
    if not verdicts:
        return ""
    lines = [f"{'requirement':<24} {'robustness':>12} verdict  stl"]
    for r in verdicts:
        rob = "undefined" if r.robustness is None else f"{r.robustness:+.6g}"
        note = f"  ({r.message})" if r.message else ""
        lines.append(f"{r.name:<24} {rob:>12} {'pass' if r.passed else 'FAIL':<8} {r.stl}{note}")
    return "\n".join(lines)

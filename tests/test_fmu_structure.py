"""The ModelStructure declares exactly the dependencies the equations have: every known is
perturbed in turn and the unknowns that move are compared with the declared sets (FMI 2.0 2.2.8)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from fmpy import read_model_description

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmu_helpers as H  # noqa: E402

# A generic point: nonzero angles, rates and inputs, so that no dependency vanishes by accident.
BASE = {"phi": 0.3, "theta": -0.4, "psi": 0.7, "phi_dot": 0.5, "theta_dot": -0.6, "psi_dot": 0.8,
        "f1": 1.1, "f2": 0.7, "f3": 1.3, "alpha": 0.6, "tau_d_phi": 0.05, "tau_d_theta": -0.04,
        "tau_d_psi": 0.03, "h_phi": 0.2, "h_theta": -0.3, "h_psi": 0.4}
STATE_NAMES = ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")


@pytest.fixture(scope="module")
def structure():
    md = read_model_description(str(H.built_fmu()))
    index = {v: i + 1 for i, v in enumerate(md.modelVariables)}  # 1-based, as in the XML
    by_index = {i: v.name for v, i in index.items()}

    def declared(unknowns):
        return {u.variable.name: {by_index[index[d]] for d in u.dependencies} for u in unknowns}

    return (declared(md.outputs), declared(md.derivatives), declared(md.initialUnknowns))


def _evaluate(unknowns: list[str], before_init: dict[str, float], after_init: dict[str, float]):
    with H.Instance("deps") as inst:
        assert inst.set(**before_init) == H.OK
        inst.to_continuous_time()
        if after_init:
            states = [after_init.get(n, before_init[n]) for n in STATE_NAMES]
            assert inst.set_states(states) == H.OK
            inputs = {k: v for k, v in after_init.items() if k not in STATE_NAMES}
            if inputs:
                assert inst.set(**inputs) == H.OK
        return inst.get(*unknowns)


def _moved(unknowns, base_values, values) -> set[str]:
    return {u for u, a, b in zip(unknowns, base_values, values) if abs(a - b) > 1e-12 * (1 + abs(a))}


def test_outputs_and_derivatives_depend_on_exactly_the_declared_knowns(structure) -> None:
    outputs, derivatives, _ = structure
    declared = {**outputs, **derivatives}
    unknowns = sorted(declared)
    base = _evaluate(unknowns, BASE, {})
    actual: dict[str, set[str]] = {u: set() for u in unknowns}
    for known in BASE:  # states and inputs, changed in continuous-time mode
        moved = _moved(unknowns, base, _evaluate(unknowns, BASE, {known: BASE[known] + 0.01}))
        for u in moved:
            actual[u].add(known)
    for u in unknowns:
        expected = declared[u] if u not in STATE_NAMES else {u}
        assert actual[u] == expected, u


def test_initial_unknowns_depend_on_exactly_the_declared_knowns(structure) -> None:
    _, _, initial = structure
    unknowns = sorted(initial)
    start = {**BASE, "Ix": 0.111132, "Iy": 0.13282, "Iz": 0.249039, "l1": 0.275, "l2": 0.42,
             "l3": 0.52, "pitch_limit": 1.5533430342749532}
    base = _evaluate(unknowns, start, {})
    actual: dict[str, set[str]] = {u: set() for u in unknowns}
    for known in start:
        changed = dict(start, **{known: start[known] * 1.01 + 0.001})
        if known == "pitch_limit":
            changed[known] = 1.5  # still above |theta|: the limit enters no value
        for u in _moved(unknowns, base, _evaluate(unknowns, changed, {})):
            actual[u].add(known)
    for u in unknowns:
        # pitch_limit is declared where it decides whether a value can be computed at all.
        assert actual[u] == initial[u] - {"pitch_limit"}, u

"""The ModelStructure declares exactly the dependencies the equations have: every known is
perturbed in turn and the unknowns that move are compared with the declared sets (FMI 2.0 2.2.8).

The actuators make some dependencies exist only in some configurations (with a motor lag tau_phi
depends on the motor states, without one on the commands; a limit matters only where a command is
clipped), so the declared sets are compared with the union over configurations that switch every
branch on at least once."""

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
ACTUATOR_STATE_NAMES = ("f1_motor", "f2_motor", "f3_motor", "alpha_servo")
WIDE = {"f_min": -10.0, "f_max": 10.0, "alpha_min": -3.0, "alpha_max": 3.0}
#: ideal; lags with limits that clip nothing; no lag with every command clipped at its lower limit;
#: no lag with every command clipped at its upper limit; mixed: some commands clipped, others not
#: (tau_phi = l2 (f1 - f2) depends on a limit only where one of f1, f2 is clipped).
CONFIGS = {
    "ideal": {},
    "lags": {**WIDE, "tau_motor": 0.05, "tau_servo": 0.02, "alpha_rate_max": 100.0},
    "clipped_low": {"f_min": 1.35, "f_max": 2.0, "alpha_min": 0.65, "alpha_max": 3.0},
    "clipped_high": {"f_min": 0.0, "f_max": 0.6, "alpha_min": 0.0, "alpha_max": 0.5},
    "mixed_a": {"f_min": 0.8, "f_max": 1.2},
    "mixed_b": {"f_min": 0.5, "f_max": 1.0},
}


@pytest.fixture(scope="module")
def structure():
    md = read_model_description(str(H.built_fmu()))
    index = {v: i + 1 for i, v in enumerate(md.modelVariables)}  # 1-based, as in the XML
    by_index = {i: v.name for v, i in index.items()}

    def declared(unknowns):
        return {u.variable.name: {by_index[index[d]] for d in u.dependencies} for u in unknowns}

    return (declared(md.outputs), declared(md.derivatives), declared(md.initialUnknowns))


def _evaluate(unknowns: list[str], before_init: dict[str, float], after_init: dict[str, float]):
    """Set before_init, initialize, then set the states and inputs of after_init (the actuator
    states by SetContinuousStates) and read the unknowns."""
    with H.Instance("deps") as inst:
        assert inst.set(**before_init) == H.OK
        inst.to_continuous_time()
        if after_init:
            x = dict(zip(STATE_NAMES + ACTUATOR_STATE_NAMES, inst.get_states()))
            x.update({k: v for k, v in after_init.items() if k in x})
            assert inst.set_states(list(x.values())) == H.OK
            inputs = {k: v for k, v in after_init.items() if k not in x}
            if inputs:
                assert inst.set(**inputs) == H.OK
        return inst.get(*unknowns)


def _moved(unknowns, base_values, values) -> set[str]:
    return {u for u, a, b in zip(unknowns, base_values, values) if abs(a - b) > 1e-12 * (1 + abs(a))}


def test_outputs_and_derivatives_depend_on_exactly_the_declared_knowns(structure) -> None:
    outputs, derivatives, _ = structure
    declared = {**outputs, **derivatives}
    unknowns = sorted(declared)
    actual: dict[str, set[str]] = {u: set() for u in unknowns}
    for config in CONFIGS.values():
        start = {**BASE, **config}
        base = _evaluate(unknowns, start, {})
        with H.Instance("x0") as inst:
            assert inst.set(**start) == H.OK
            inst.to_continuous_time()
            actuators = dict(zip(ACTUATOR_STATE_NAMES, inst.get_states()[6:]))
        knowns = {**BASE, **actuators}  # states and inputs, changed in continuous-time mode
        for known, value in knowns.items():
            for u in _moved(unknowns, base, _evaluate(unknowns, start, {known: value + 0.01})):
                actual[u].add(known)
    for u in unknowns:
        expected = declared[u] if u not in STATE_NAMES else {u}
        assert actual[u] == expected, u


def test_initial_unknowns_depend_on_exactly_the_declared_knowns(structure) -> None:
    _, _, initial = structure
    unknowns = sorted(initial)
    actual: dict[str, set[str]] = {u: set() for u in unknowns}
    params = {**H.PARAMS, **H.ACTUATOR_DEFAULTS}
    for config in CONFIGS.values():
        start = {**BASE, **params, **config}
        base = _evaluate(unknowns, start, {})
        for known in start:
            changed = dict(start, **{known: start[known] * 1.01 + 0.001})
            if known == "pitch_limit":
                changed[known] = 1.5  # still above |theta|: the limit enters no value
            if known == "alpha_rate_max" and not start["tau_servo"] > 0:
                continue  # a finite rate limit needs a servo lag
            for u in _moved(unknowns, base, _evaluate(unknowns, changed, {})):
                actual[u].add(known)
        # phi_0 .. psi_dot_0 are the states' start values under a parameter's name: set after the
        # states (the later Set wins), each moves what its state moves
        for state in STATE_NAMES:
            changed = dict(start, **{f"{state}_0": start[state] * 1.01 + 0.001})
            for u in _moved(unknowns, base, _evaluate(unknowns, changed, {})):
                actual[u].add(f"{state}_0")
    for u in unknowns:
        # pitch_limit is declared where it decides whether a value can be computed at all.
        assert actual[u] == initial[u] - {"pitch_limit"}, u
    # the lags and the rate limit never matter at initialization: the actuators start at rest
    assert not set().union(*actual.values()) & {"tau_motor", "tau_servo", "alpha_rate_max"}


@pytest.mark.parametrize("path", ["modelDescription-fmi3.xml", "controller/modelDescription-fmi3.xml",
                                  "source/modelDescription-fmi3.xml"])
def test_fmi3_model_variables_hold_no_xml_comments(path: str) -> None:
    """OMSimulator 3.0's model-description reader stops at a comment inside <ModelVariables> (issue 22):
    the FMI 3.0 files keep their comments outside it."""
    from trirotor.fmi.fmu_build import FMU_SRC

    text = (FMU_SRC / path).read_text(encoding="utf-8")
    inside = text[text.index("<ModelVariables>"):text.index("</ModelVariables>")]
    assert "<!--" not in inside
    read_model_description(str(FMU_SRC / path))  # still valid

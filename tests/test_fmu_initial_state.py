"""The plant FMU's initial-state parameters phi_0 .. psi_dot_0 (VR 56-61, docs/fmu.md): the start
values of the states under a parameter's name, for importers that set only parameters (libcosim).

Setting a state's start value or its parameter before initialization sets both (the later Set
wins); the run from either is bit for bit the same, in FMI 2.0 and 3.0, ME and CS."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmu_helpers as H  # noqa: E402

STATES = ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")
X0 = (-0.4363, 0.3142, 0.3491, 0.2, -0.1, 0.05)
INPUTS = {"f1": 1.2, "f2": 0.9, "f3": 1.4, "h_theta": 0.3}


def _run(version: str, interface: str, start: list[tuple[str, float]]) -> tuple[list[float], list[float]]:
    """Set ``start`` one by one (in order), initialize, take 10 steps of 3 ms (ME: states and
    derivatives at the start); return the state after, and phi_0 .. psi_dot_0 read back."""
    with H.make_instance(version, interface, "x0") as inst:
        for name, value in start:
            assert inst.set(**{name: value}) == H.OK, inst.callbacks.text()
        assert inst.set(**INPUTS) == H.OK
        inst.start()
        params = inst.get(*(f"{s}_0" for s in STATES))
        if interface == "cs":
            for k in range(10):
                assert inst.do_step(k * 0.003, 0.003)[0] == H.OK
            return inst.get(*STATES), params
        status, dx = inst.derivatives()
        assert status == H.OK
        return inst.get_states()[:6] + dx[:6], params


@pytest.mark.parametrize("version, interface", H.COMBINATIONS)
def test_the_parameters_start_the_states_as_their_start_values_do(version: str, interface: str) -> None:
    by_states = _run(version, interface, list(zip(STATES, X0)))
    by_params = _run(version, interface, [(f"{s}_0", v) for s, v in zip(STATES, X0)])
    assert by_params == by_states  # bit for bit, and phi_0 .. read the initial state either way
    assert by_states[1] == list(X0)
    at_rest = _run(version, interface, [])
    assert at_rest[1] == [0.0] * 6 and at_rest[0] != by_states[0]


@pytest.mark.parametrize("version, interface", H.COMBINATIONS)
def test_the_later_set_wins(version: str, interface: str) -> None:
    assert _run(version, interface, [("phi", 0.3), ("phi_0", 0.1)]) == _run(version, interface, [("phi", 0.1)])
    assert _run(version, interface, [("phi_0", 0.3), ("phi", 0.1)]) == _run(version, interface, [("phi", 0.1)])


@pytest.mark.parametrize("version", H.VERSIONS)
def test_after_initialization_the_parameter_is_fixed_and_keeps_the_initial_value(version: str) -> None:
    with H.make_instance(version, "cs", "x0") as inst:
        assert inst.set(phi_0=0.2, f1=1.5) == H.OK
        inst.start()
        for k in range(5):
            assert inst.do_step(k * 0.003, 0.003)[0] == H.OK
        phi, phi_0 = inst.get("phi", "phi_0")
        assert phi_0 == 0.2 and phi != 0.2
        assert inst.set(phi_0=0.0) == H.ERROR
        assert "fixed parameter can only be set before" in inst.callbacks.text()


@pytest.mark.parametrize("version", H.VERSIONS)
def test_a_non_finite_initial_state_parameter_is_refused(version: str) -> None:
    with H.make_instance(version, "cs", "x0", logging_on=True) as inst:
        assert inst.set(theta_dot_0=float("nan")) == H.ERROR
        assert "theta_dot_0" in inst.callbacks.text()

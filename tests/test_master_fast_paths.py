"""The master's fast paths give what the plain calls give: the scalar-state derivative entry points
(``derivs.at``, ``derivs.same``) against ``derivs`` itself, errors included, and the law's
one-call telemetry against its properties. Bit for bit: the whole runs are pinned elsewhere."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from trirotor.fmi.plant import FmuError, NonFiniteState
from trirotor.sim.master import Simulator, configure_plant
from trirotor.sim.schedule import build_schedule
from trirotor.spec.scenario import load_scenario
from trirotor_control import SmcTdeController

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def setup():
    sc = load_scenario(ROOT / "scenarios" / "paper_tracking.toml")
    with Simulator() as sim:
        sched = build_schedule(sc, 1)
        configure_plant(sim.plant, sc, sched.constant)
        yield sim.plant, sched


@pytest.mark.parametrize("n_states", [None, 6])
def test_scalar_entry_points_equal_derivs(setup, n_states) -> None:
    plant, sched = setup
    derivs = plant.derivative_function(sched.varying, n_states)
    x = [0.01, -0.02, 0.03, 0.4, -0.5, 0.6, 0.0, 0.0, 0.0, 0.0][: n_states or plant.nx]
    v = sched.stage_values[5]
    want = derivs(0.0075, x, v)
    assert derivs.at(0.0075, v, *x) == want
    assert derivs.same(0.0075, *x) == derivs.same_time(0.0075, x) == want
    y = [c * 1.5 for c in x]
    assert derivs.at(0.009, None, *y) == derivs(0.009, y, None)  # None: the inputs last set


def test_scalar_entry_points_raise_as_derivs(setup) -> None:
    plant, sched = setup
    sc = load_scenario(ROOT / "scenarios" / "paper_tracking.toml")
    derivs = plant.derivative_function(sched.varying, 6)
    x = [0.0, math.nan, 0.0, 0.0, 0.0, 0.0]
    messages = []
    for call in (lambda: derivs(0.003, x, sched.stage_values[2]), lambda: derivs.at(0.003, sched.stage_values[2], *x),
                 lambda: derivs.same_time(0.003, x), lambda: derivs.same(0.003, *x)):
        configure_plant(plant, sc, sched.constant)  # the refused state leaves the instance in Error
        with pytest.raises(NonFiniteState) as err:
            call()
        messages.append(str(err.value))
    configure_plant(plant, sc, sched.constant)
    assert len(set(messages)) == 1 and "non-finite at t=0.003" in messages[0], messages


def test_scalar_entry_points_report_fmu_errors_as_derivs() -> None:
    sc = load_scenario(ROOT / "scenarios" / "paper_tracking.toml")
    sc = sc.model_copy(update={"plant": sc.plant.model_copy(update={"pitch_limit": 0.1})})
    with Simulator() as sim:
        sched = build_schedule(sc, 1)
        configure_plant(sim.plant, sc, sched.constant)
        derivs = sim.plant.derivative_function(sched.varying, 6)
        x = [0.0, 0.3, 0.0, 0.0, 0.0, 0.0]  # theta past the pitch limit
        messages = []
        for call in (lambda: derivs(0.003, x, sched.stage_values[2]),
                     lambda: derivs.at(0.003, sched.stage_values[2], *x)):
            configure_plant(sim.plant, sc, sched.constant)
            with pytest.raises(FmuError) as err:
                call()
            messages.append(str(err.value))
        assert messages[0] == messages[1] and "fmi2GetDerivatives at t=0.003" in messages[0]


def test_telemetry_values_are_h_hat_then_s() -> None:
    c = SmcTdeController()
    Ts = c.params.Ts
    for k in range(4):
        c.step(k * Ts, (0.1, -0.05, 0.02), (0.3 * k, -0.1, 0.05), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        assert c.telemetry_values() == c.h_hat + c.S

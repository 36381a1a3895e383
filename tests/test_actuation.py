"""The tail-servo (thrust-aware) allocation in the loop: torques met exactly inside the limits, hover
thrust held, saturation reported to the controller so that its estimate stays right."""

from __future__ import annotations

import math
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

from trirotor.analysis.evaluate import evaluate
from trirotor.sim.master import Simulator
from trirotor.spec.scenario import ScenarioError, parse_scenario

BASE = """
kind = "trirotor.scenario"
duration = 3.0
Ts = 0.003
[initial]
phi = 0.1
theta = -0.05
[controller]
type = "smc_tde"
switching = "tanh"
phi_b = 0.5
[actuation]
allocation = "tail_servo"
{actuation}
[reference.psi]
type = "sine"
amplitude = 0.3
frequency = 0.5
[disturbance.h_phi]
type = "sine"
amplitude = 2.0
frequency = 0.4
"""


@pytest.fixture(scope="module")
def sim():
    with Simulator() as s:
        yield s


def scenario(actuation: str = ""):
    return parse_scenario(tomllib.loads(textwrap.dedent(BASE.format(actuation=actuation))), Path("servo.toml"))


def test_inside_the_limits_the_commanded_torque_is_applied_and_the_vehicle_hovers(sim: Simulator) -> None:
    sc = scenario()
    res = sim.run(sc)
    assert res.status == "ok", res.message
    f = np.column_stack([res.column(n) for n in ("f1", "f2", "f3")])
    alpha = res.column("alpha")
    T = f[:, 0] + f[:, 1] + f[:, 2] * np.cos(alpha)
    assert np.allclose(T, 1.5 * 9.80665, rtol=1e-12)
    # the FMU's torques (eqs. (3)-(5) at the commanded alpha) against the controller's command:
    # the TDE saw no correction, so S and the torque follow the SMC law exactly
    l1, l2, l3 = 0.275, 0.42, 0.52
    tau_phi = l2 * (f[:, 0] - f[:, 1])
    tau_psi = -l3 * np.sin(alpha) * f[:, 2]
    assert np.allclose(res.column("tau_phi"), tau_phi, rtol=1e-12, atol=1e-12)
    assert np.allclose(res.column("tau_psi"), tau_psi, rtol=1e-12, atol=1e-12)
    assert np.all(f > 0)  # hovering: every rotor pushes up
    # The same torques as the paper's fixed-tilt allocation gives: the closed loop does not change.
    fixed = sim.run(parse_scenario(tomllib.loads(textwrap.dedent(
        BASE.format(actuation="").replace('allocation = "tail_servo"', ""))), Path("fixed.toml")))
    for axis in ("phi", "theta", "psi"):
        assert np.allclose(res.column(f"tau_{axis}"), fixed.column(f"tau_{axis}"), rtol=0, atol=1e-9), axis


def test_saturation_is_reported_so_the_estimate_stays_right(sim: Simulator) -> None:
    free = evaluate(sim, scenario())
    limited = evaluate(sim, scenario("f_min = 0.5\nf_max = 6.0\nalpha_min = -0.35\nalpha_max = 0.35"))
    assert limited.status == "ok", limited.message
    f = np.column_stack([limited.column(n) for n in ("f1", "f2", "f3")])
    assert f.min() >= 0.5 - 1e-12 and f.max() <= 6.0 + 1e-12
    assert np.all(np.abs(limited.column("alpha")) <= 0.35 + 1e-12)
    saturated = (np.isclose(f, 0.5) | np.isclose(f, 6.0)).any(axis=1)
    assert saturated.sum() > 5, "the case must saturate"
    # h_hat tracks h because the TDE is told the achieved torque (errors of the same order as free)
    for axis in ("phi", "theta", "psi"):
        assert limited.metrics[axis]["h_error_rms"] < 5 * free.metrics[axis]["h_error_rms"] + 0.05, axis


@pytest.mark.parametrize("line, expected", [
    ('mode = "torque"', "allocation = 'tail_servo' needs mode = 'thrust'"),
    ("alpha_min = 0.3\nalpha_max = 0.2", "alpha_min (0.3) must be < alpha_max (0.2)"),
    ("alpha_min = 2.0", "actuation.alpha_min: Input should be less than or equal to 1.57"),
])
def test_bad_servo_settings(line: str, expected: str) -> None:
    with pytest.raises(ScenarioError) as err:
        scenario(line)
    assert expected in str(err.value)


def test_servo_settings_need_the_servo_allocation() -> None:
    text = BASE.format(actuation="").replace('allocation = "tail_servo"', "thrust = 10.0")
    with pytest.raises(ScenarioError, match="thrust apply only with allocation = 'tail_servo'"):
        parse_scenario(tomllib.loads(textwrap.dedent(text)), Path("x.toml"))
    assert math.isclose(scenario("thrust = 12.0").actuation.thrust, 12.0)


def test_the_servo_allocation_needs_a_controller_with_a_geometry() -> None:
    # controller 'none' has no nominal geometry to allocate with: refused at load (exit 2), not an
    # AttributeError in the run
    text = BASE.format(actuation="").replace('type = "smc_tde"\nswitching = "tanh"\nphi_b = 0.5', 'type = "none"')
    with pytest.raises(ScenarioError, match="allocation = 'tail_servo' needs a controller with a nominal geometry"):
        parse_scenario(tomllib.loads(textwrap.dedent(text)), Path("x.toml"))

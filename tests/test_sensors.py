"""Sensors between the plant and the controller: noise by seed, bias, quantization, delay, gyro rates."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from trirotor.sim.master import Simulator
from trirotor.spec.scenario import ScenarioError, parse_scenario
from trirotor.sim.sensors import MEASURED_COLUMNS
from trirotor_control import body_to_euler_rates, euler_to_body_rates

BASE = """
kind = "trirotor.scenario"
duration = 2.0
Ts = 0.003
[initial]
phi = 0.2
theta = -0.1
[controller]
type = "smc_tde"
[reference.psi]
type = "sine"
amplitude = 0.5
frequency = 0.5
[sensors]
{sensors}
"""


@pytest.fixture(scope="module")
def sim():
    with Simulator() as s:
        yield s


def run(sim: Simulator, sensors: str, controller: str = "smc_tde"):
    import tomllib

    text = BASE.format(sensors=sensors).replace('type = "smc_tde"', f'type = "{controller}"')
    sc = parse_scenario(tomllib.loads(textwrap.dedent(text)), Path("s.toml"))
    res = sim.run(sc)
    assert res.status == "ok", res.message
    true = np.column_stack([res.column(n) for n in ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")])
    meas = np.column_stack([res.column(n) for n in MEASURED_COLUMNS])
    return res, true, meas


def test_ideal_sensors_record_no_measurement_columns(sim: Simulator) -> None:
    import tomllib

    sc = parse_scenario(tomllib.loads(textwrap.dedent(BASE.format(sensors=""))), Path("s.toml"))
    assert sc.sensors.ideal
    assert not set(MEASURED_COLUMNS) & set(sim.run(sc).columns)


def test_noise_has_its_standard_deviation_and_is_reproducible_by_seed(sim: Simulator) -> None:
    spec = "angle_noise = [0.001, 0.002, 0.003]\nrate_noise = 0.05\nseed = 7"
    res, true, meas = run(sim, spec)
    err = meas - true
    assert np.allclose(err[:, :3].std(axis=0), [0.001, 0.002, 0.003], rtol=0.06)
    assert np.allclose(err[:, 3:].std(axis=0), 0.05, rtol=0.06)
    assert np.allclose(err.mean(axis=0), 0.0, atol=4 * 0.05 / math.sqrt(len(err)))
    again = run(sim, spec)[0]
    assert np.array_equal(res.data, again.data)
    other = run(sim, spec.replace("seed = 7", "seed = 8"))[0]
    assert not np.array_equal(res.data, other.data)


def test_bias_is_a_constant_offset(sim: Simulator) -> None:
    _, true, meas = run(sim, "angle_bias = [0.01, -0.02, 0.0]\nrate_bias = 0.1")
    assert np.allclose(meas - true, [0.01, -0.02, 0.0, 0.1, 0.1, 0.1], rtol=0, atol=1e-15)


def test_quantization_rounds_to_the_step(sim: Simulator) -> None:
    _, true, meas = run(sim, "angle_quantization = 0.001\nrate_quantization = [0.01, 0.02, 0.04]")
    steps = np.array([0.001] * 3 + [0.01, 0.02, 0.04])
    assert np.allclose(meas / steps, np.round(meas / steps), atol=1e-9)
    assert np.all(np.abs(meas - true) <= steps / 2 + 1e-15)


@pytest.mark.parametrize("d", [1, 3])
def test_delay_shows_the_state_of_d_samples_before(sim: Simulator, d: int) -> None:
    # Open loop: with SMC+TDE in the loop even one sample of delay diverges (docs/real_trirotor.md).
    _, true, meas = run(sim, f"delay = {d}", controller="none")
    assert np.array_equal(meas[d:], true[:-d])
    assert np.array_equal(meas[:d], np.repeat(true[:1], d, axis=0))


def test_gyro_without_errors_gives_the_euler_rates_back(sim: Simulator) -> None:
    _, true, meas = run(sim, "gyro = true")
    assert np.array_equal(meas[:, :3], true[:, :3])
    assert np.allclose(meas[:, 3:], true[:, 3:], rtol=0, atol=1e-12)


def test_gyro_noise_is_on_the_body_rates(sim: Simulator) -> None:
    _, true, meas = run(sim, "gyro = true\nrate_noise = 0.01\nseed = 1")
    body_err = np.array([np.subtract(euler_to_body_rates(m[0], m[1], m[3:]), euler_to_body_rates(m[0], m[1], t[3:]))
                         for m, t in zip(meas, true)])
    assert np.allclose(body_err.std(axis=0), 0.01, rtol=0.06)


def test_rate_conversion_helpers_are_inverse() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        phi, theta = rng.uniform(-1.2, 1.2, 2)
        rates = rng.normal(size=3)
        back = body_to_euler_rates(phi, theta, euler_to_body_rates(phi, theta, rates))
        assert np.allclose(back, rates, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("line, expected", [
    ("angle_noise = -0.1", "sensors.angle_noise: must be a finite number >= 0"),
    ("delay = 1.5", "sensors.delay: Input should be a valid integer"),
    ("rate_bias = [1, 2]", "sensors.rate_bias: must be a finite number or a list of 3"),
    ("gyros = true", "sensors.gyros: unknown field 'gyros' (did you mean 'gyro'?)"),
])
def test_bad_sensor_fields(line: str, expected: str) -> None:
    import tomllib

    with pytest.raises(ScenarioError) as err:
        parse_scenario(tomllib.loads(textwrap.dedent(BASE.format(sensors=line))), Path("s.toml"))
    assert expected in str(err.value)


def test_the_tde_filter_reaches_the_controller_in_every_implementation(sim: Simulator) -> None:
    """[controller] tde_filter_tau: h_hat's noise drops; the C library and the native engine agree."""
    from trirotor.analysis.evaluate import evaluate

    import tomllib

    def case(extra: str):
        text = BASE.format(sensors="gyro = true\nrate_noise = 0.01\nseed = 1").replace(
            'type = "smc_tde"', 'type = "smc_tde"\n' + extra)
        return parse_scenario(tomllib.loads(textwrap.dedent(text)), Path("f.toml"))

    plain = evaluate(sim, case(""))
    filt = evaluate(sim, case("tde_filter_tau = 0.01"))
    for axis in ("phi", "theta", "psi"):
        assert filt.metrics[axis]["h_error_rms"] < 0.4 * plain.metrics[axis]["h_error_rms"], axis
    c = sim.run(case('tde_filter_tau = 0.01\nimplementation = "c"'))
    assert np.array_equal(c.data, filt.data, equal_nan=True)

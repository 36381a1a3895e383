"""Gyro noise from a flight log (trirotor.analysis.gyro_noise, examples/px4_flight/gyro_noise.py).

The estimator must find a known density and bias (a synthetic log: the shipped one with white noise
of known standard deviation in place of its gyro), the shipped log's steady segment, and write the
[sensors] table that scenarios/px4_flight_gyro_noise.toml ships; bad input exits 2 with a message.
"""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog

from trirotor.analysis.gyro_noise import estimate_gyro_noise, steady_window
from trirotor.spec.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
LOG = ROOT / "tests" / "data" / "px4" / "sample.ulg"
SCRIPT = ROOT / "examples" / "px4_flight" / "gyro_noise.py"


def load_script():
    """examples/px4_flight/gyro_noise.py as a module (its main(argv) returns the exit code)."""
    spec = importlib.util.spec_from_file_location("gyro_noise_script", SCRIPT)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    return script


def test_a_known_white_noise_is_found(tmp_path: Path) -> None:
    """sigma = 2 mrad/s per sample at the log's 250 Hz (its own timestamps, gaps included) is a density
    of sigma sqrt(2 dt) = 1.79e-4 rad/s/sqrt(Hz); biases 10, 20, 30 mrad/s."""
    u = ULog(str(LOG), ["sensor_combined"])
    d = u.get_dataset("sensor_combined").data
    n = len(d["timestamp"])
    rng = np.random.default_rng(0)
    for i in range(3):
        d[f"gyro_rad[{i}]"] = (0.01 * (i + 1) + 0.002 * rng.standard_normal(n)).astype(np.float32)
    path = tmp_path / "white.ulg"
    u.write_ulog(str(path))
    est = estimate_gyro_noise(path, window=(10.0, 68.0))
    density = 0.002 * math.sqrt(2 * 0.004)
    # the median of Welch's estimate over ~80 bins: ~1.5 % spread and ~1 % low; 6 % is 4 spreads
    assert np.allclose(est.density, density, rtol=0.06), est.density
    assert np.allclose(est.bias, (0.01, 0.02, 0.03), atol=1e-4) and np.allclose(est.std, 0.002, rtol=0.03)
    assert np.allclose(est.rate_noise(0.004), 0.002, rtol=0.06)


def test_the_shipped_log_at_rest() -> None:
    est = estimate_gyro_noise(LOG)
    assert est.window[0] == pytest.approx(7.0) and est.window[1] == pytest.approx(68.879, abs=1e-3)
    assert est.sample_rate == pytest.approx(250.0, rel=1e-3)
    assert all(7e-5 < x < 1e-4 for x in est.density), est.density  # 0.004-0.006 deg/s/sqrt(Hz)
    assert all(-4e-3 < b < -1e-3 for b in est.bias), est.bias


def test_the_script_writes_the_shipped_scenarios_sensors_table(tmp_path: Path, capsys) -> None:
    out = tmp_path / "sensors.toml"
    assert load_script().main([str(LOG), "--Ts", "0.003", "-o", str(out)]) == 0
    table = tomllib.loads(out.read_text())["sensors"]
    shipped = load_scenario(ROOT / "scenarios" / "px4_flight_gyro_noise.toml").sensors
    assert shipped.gyro and table["gyro"]
    assert tuple(table["rate_noise"]) == shipped.rate_noise and tuple(table["rate_bias"]) == shipped.rate_bias
    assert load_script().main([str(LOG), "-o", str(out)]) == 2  # never overwrites
    assert "cannot write it" in capsys.readouterr().err


@pytest.mark.parametrize("args, expected", [
    (["/no/such.ulg"], "ulog file /no/such.ulg: not found"),
    ([str(LOG), "--topic", "sensor_gyro"], "topic 'sensor_gyro' is not in the log (did you mean 'sensor_combined'?); its topics: actuator_controls_0"),
    ([str(LOG), "--field", "gyro"], "field 'gyro' with 3 elements not found; its fields: accelerometer_integral_dt"),
    ([str(LOG), "--window", "60", "80"], "the window 60 .. 80 s is not inside the topic's 0 .. 68.8792 s"),
    ([str(LOG), "--band", "1", "200"], "band 1-200 Hz: must be increasing and within 0 .. 125 Hz"),
])
def test_bad_input_exits_2_with_a_message(args: list[str], expected: str, capsys) -> None:
    assert load_script().main(args) == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err, err


def test_the_steady_segment_is_the_longest_quiet_run() -> None:
    """Noise of 1 unit with bursts of 5: the longest run within 2x the quietest block is found; runs
    shorter than 5 s are refused."""
    t = np.arange(0.0, 30.0, 0.004)
    loud = ((t >= 4.0) & (t < 6.0)) | ((t >= 9.0) & (t < 10.0)) | (t >= 22.0)
    g = np.random.default_rng(1).standard_normal((len(t), 3)) * np.where(loud, 5.0, 1.0)[:, None]
    assert steady_window(t, g) == (10.0, 22.0)
    with pytest.raises(ValueError, match="no steady segment of 15 s: the longest quiet run is 12 s"):
        steady_window(t, g, min_length=15.0)


@pytest.mark.slow  # a fresh interpreter: ~5 s; the fast sibling calls main() in this one
def test_the_script_runs_as_a_script(tmp_path: Path) -> None:
    run = subprocess.run([sys.executable, str(SCRIPT), str(LOG), "--Ts", "0.004"], capture_output=True, text=True,
                         timeout=120, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    table = tomllib.loads(run.stdout)["sensors"]
    assert table["gyro"] and len(table["rate_noise"]) == 3 and list(tmp_path.iterdir()) == []

"""The ulog reference (trirotor.spec.signals.UlogSpec): a PX4 flight log's attitude as a reference.

What it must do, each shown here: take the log's Z-Y-X Euler angles (checked against scipy's own
conversion), keep them (the recorded reference equals the log's angle at the log's samples to the
stated tolerance of the smoothing), smooth with the stated bandwidth (gain 1/2 there, zero phase),
give exact derivatives of its value, unwrap yaw, and refuse bad input with the file, the topic and
what the log has. Synthetic logs are the shipped log with its attitude replaced (pyulog writes them).
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog
from scipy.spatial.transform import Rotation

from trirotor.app.cli import main as cli_main
from trirotor.sim.master import Simulator
from trirotor.spec.scenario import ScenarioError, load_scenario, parse_scenario, read_toml
from trirotor.spec.signals import BuildContext, SignalError, SumSpec, UlogSpec, for_axis, parse_signal

ROOT = Path(__file__).resolve().parents[1]
LOG = ROOT / "tests" / "data" / "px4" / "sample.ulg"
SCENARIO = ROOT / "scenarios" / "px4_flight.toml"
AXES = ("phi", "theta", "psi")

# The stated tolerance of the shipped smoothing (bandwidth 10 Hz) on the shipped window (1-8 s):
# the log's content above 10 Hz, measured 5.2, 5.0, 2.8 mrad max and 0.79, 0.77, 0.50 mrad RMS
# (docs/real_flight.md has the table for 2-100 Hz).
MAX_RESIDUAL, RMS_RESIDUAL = 6e-3, 1e-3


def ulog_spec(**kw) -> UlogSpec:
    base = {"type": "ulog", "file": str(LOG), "topic": "vehicle_attitude", "field": "q"}
    return parse_signal({**base, **kw})


def log_angles(path: Path = LOG) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The log's vehicle_attitude as Z-Y-X Euler angles by scipy (independent of our conversion)."""
    d = ULog(str(path), ["vehicle_attitude"]).get_dataset("vehicle_attitude").data
    t = (d["timestamp"].astype(np.int64) - int(d["timestamp"][0])) * 1e-6
    xyzw = np.stack([d[f"q[{i}]"] for i in (1, 2, 3, 0)], axis=1).astype(np.float64)
    psi, theta, phi = Rotation.from_quat(xyzw).as_euler("ZYX").T
    return t, {"phi": phi, "theta": theta, "psi": np.unwrap(psi)}


def synthetic_log(tmp_path: Path, angles, dt: float = 0.002, name: str = "synthetic.ulg") -> Path:
    """The shipped log's vehicle_attitude with timestamps every ``dt`` s and the attitude
    ``angles(t) -> (phi, theta, psi)`` (arrays), written by pyulog."""
    u = ULog(str(LOG), ["vehicle_attitude"])
    d = u.get_dataset("vehicle_attitude").data
    n = len(d["timestamp"])
    t = np.arange(n) * dt
    d["timestamp"] = (int(d["timestamp"][0]) + np.round(t * 1e6)).astype(d["timestamp"].dtype)
    phi, theta, psi = angles(t)
    x, y, z, w = Rotation.from_euler("ZYX", np.stack([psi, theta, phi], axis=1)).as_quat().T
    for i, c in enumerate((w, x, y, z)):
        d[f"q[{i}]"] = c.astype(np.float32)
    path = tmp_path / name
    u.write_ulog(str(path))
    return path


# -- the shipped log -----------------------------------------------------------------------------

@pytest.mark.parametrize("axis", AXES)
def test_the_reference_equals_the_logs_angle_at_the_logs_samples(axis: str) -> None:
    sig = ulog_spec(angle=axis, start=1.0).build(BuildContext(duration=7.003))
    t, ang = log_angles()
    m = (t >= 1.0) & (t <= 8.0)
    r = sig.sample(t[m] - 1.0) - ang[axis][m]
    assert np.abs(r).max() <= MAX_RESIDUAL and np.sqrt(np.mean(r * r)) <= RMS_RESIDUAL, (
        np.abs(r).max(), np.sqrt(np.mean(r * r)))


def test_the_recorded_reference_of_the_shipped_scenario_is_the_logs_attitude() -> None:
    """px4_flight's recorded phi_ref, theta_ref, psi_ref (every 3 ms) at the log's own sample times
    equal the log's angles to the stated tolerance, and are the signal's values bit for bit."""
    sc = load_scenario(SCENARIO)
    with Simulator() as sim:
        res = sim.run(sc)
    assert res.status == "ok", res.message
    col = {n: res.data[:, i] for i, n in enumerate(res.columns)}
    t, ang = log_angles()
    start = sc.reference["phi"].start
    m = (t >= start) & (t <= start + sc.duration)
    ctx = BuildContext(base_dir=sc.base_dir, duration=sc.duration + sc.Ts)
    for axis in AXES:
        v, dv, _ = sc.reference[axis].build(ctx).sample_derivs(col["time"])
        assert np.array_equal(col[f"{axis}_ref"], v) and np.array_equal(col[f"{axis}_dot_ref"], dv)
        r = np.interp(t[m] - start, col["time"], col[f"{axis}_ref"]) - ang[axis][m]
        assert np.abs(r).max() <= MAX_RESIDUAL and np.sqrt(np.mean(r * r)) <= RMS_RESIDUAL, axis


def test_a_higher_bandwidth_keeps_more_of_the_log() -> None:
    t, ang = log_angles()
    m = (t >= 1.0) & (t <= 8.0)
    worst = []
    for bw in (2.0, 10.0, 40.0):
        sig = ulog_spec(angle="phi", start=1.0, bandwidth=bw).build(BuildContext(duration=7.0))
        worst.append(np.abs(sig.sample(t[m] - 1.0) - ang["phi"][m]).max())
    assert worst[0] > worst[1] > worst[2] and worst[2] < 1e-3, worst


def test_the_default_topic_is_the_setpoint_and_a_scalar_field_is_taken_as_it_is() -> None:
    """This log's vehicle_attitude_setpoint is constant: q_d = (0.948, 0, 0, -0.318), roll_body 0."""
    ctx = BuildContext(duration=10.0)
    u = ULog(str(LOG), ["vehicle_attitude_setpoint"]).get_dataset("vehicle_attitude_setpoint").data
    w, z = float(u["q_d[0]"][0]), float(u["q_d[3]"][0])
    psi = parse_signal({"type": "ulog", "file": str(LOG), "angle": "psi"}).build(ctx)
    assert psi.value(3.0) == pytest.approx(2.0 * math.atan2(z, w), abs=1e-6)
    roll = parse_signal({"type": "ulog", "file": str(LOG), "field": "roll_body"}).build(ctx)
    assert np.abs(roll.sample(np.linspace(0.0, 10.0, 101))).max() == 0.0


def test_a_reference_takes_its_axis_as_the_angle() -> None:
    spec = ulog_spec()
    assert for_axis(spec, "theta").angle == "theta" and for_axis(ulog_spec(angle="psi"), "phi").angle == "psi"
    total = for_axis(SumSpec(terms=[spec, {"type": "constant", "value": 0.1}]), "psi")
    assert total.terms[0].angle == "psi"
    sc = load_scenario(SCENARIO)
    assert [sc.reference[a].angle for a in AXES] == list(AXES)


# -- smoothing and derivatives, on synthetic logs ------------------------------------------------

def _fit(t: np.ndarray, y: np.ndarray, f: float) -> tuple[float, float]:
    """Amplitude and phase [rad] of the f-Hz sine in y (least squares)."""
    w = 2.0 * math.pi * f
    (a, b), *_ = np.linalg.lstsq(np.stack([np.sin(w * t), np.cos(w * t)], axis=1), y, rcond=None)
    return math.hypot(a, b), math.atan2(b, a)


@pytest.mark.parametrize("f, gain", [(5.0, 0.5), (2.5, 1.0 / (1.0 + 0.5 ** 4)), (10.0, 1.0 / 17.0)])
def test_the_smoothing_has_the_stated_gain_and_no_phase(tmp_path: Path, f: float, gain: float) -> None:
    path = synthetic_log(tmp_path, lambda t: (0.1 * np.sin(2 * np.pi * f * t), 0 * t, 0 * t))
    sig = ulog_spec(file=str(path), angle="phi", start=2.0, bandwidth=5.0).build(BuildContext(duration=6.0))
    t = np.arange(0.0, 6.0, 0.001)
    amp, phase = _fit(t + 2.0, sig.sample(t), f)
    assert amp / 0.1 == pytest.approx(gain, abs=2e-3) and abs(phase) < 1e-3


def test_the_derivatives_are_the_values_derivatives(tmp_path: Path) -> None:
    """A slow sine (0.5 Hz, well inside the 10 Hz bandwidth): value, rate and acceleration are the
    sine's; and the rate is the value's derivative, the acceleration the rate's (finite differences)."""
    A, w = 0.3, 2.0 * math.pi * 0.5
    path = synthetic_log(tmp_path, lambda t: (0 * t, A * np.sin(w * t), 0 * t))
    sig = ulog_spec(file=str(path), angle="theta", start=1.0).build(BuildContext(duration=8.0))
    t = np.arange(0.0, 8.0, 0.003)
    v, dv, ddv = sig.sample_derivs(t)
    x = w * (t + 1.0)
    assert np.abs(v - A * np.sin(x)).max() < 1e-5
    assert np.abs(dv - A * w * np.cos(x)).max() < 1e-4 * A * w
    assert np.abs(ddv - -A * w * w * np.sin(x)).max() < 1e-3 * A * w * w
    h = 1e-4
    assert np.abs((sig.sample(t + h) - sig.sample(t - h)) / (2 * h) - dv).max() < 1e-6
    d_plus, d_minus = sig.sample_derivs(t + h)[1], sig.sample_derivs(t - h)[1]
    assert np.abs((d_plus - d_minus) / (2 * h) - ddv).max() < 1e-4
    assert sig.derivs(2.5) == pytest.approx(tuple(a[0] for a in sig.sample_derivs(np.array([2.5]))), rel=1e-12)


def test_yaw_is_unwrapped(tmp_path: Path) -> None:
    """Yaw turning at 1.5 rad/s passes pi and 2 pi; the reference keeps turning (a ramp is smoothed
    exactly), where the log's angle wraps to -pi."""
    path = synthetic_log(tmp_path, lambda t: (0 * t, 0 * t, 1.5 * t))
    sig = ulog_spec(file=str(path), angle="psi", start=1.0).build(BuildContext(duration=8.0))
    t = np.arange(0.0, 8.0, 0.003)
    assert np.abs(sig.sample(t) - 1.5 * (t + 1.0)).max() < 1e-5
    assert sig.value(7.0) > 4 * math.pi - 1.0


# -- bad input -----------------------------------------------------------------------------------

@pytest.mark.parametrize("kw, duration, expected", [
    ({"file": "no_such.ulg"}, 1.0, r"ulog file .*no_such\.ulg: not found"),
    ({"topic": "vehicle_atitude"}, 1.0, r"topic 'vehicle_atitude' is not in the log \(did you mean 'vehicle_attitude'\?\); its topics: "
                                         r".*sensor_combined.*"
                                         r"vehicle_attitude, vehicle_attitude_setpoint"),
    ({"field": "quat"}, 1.0, r"topic 'vehicle_attitude': field 'quat' not found; its fields: rollspeed, pitchspeed, "
                             r"yawspeed, q\[0\.\.3\]"),
    ({"field": "rolspeed"}, 1.0, r"field 'rolspeed' not found \(did you mean 'rollspeed'\?\)"),
    ({"start": 60.0}, 10.0, r"topic 'vehicle_attitude': the window 60\.0 \.\. 70 s after the topic's first "
                            r"sample .* ends after its last sample, at 68\.9144 s"),
    ({"instance": 1}, 1.0, r"topic 'vehicle_attitude': no instance 1 \(multi_id\); the log has 0"),
    ({"angle": None}, 1.0, r"field 'q' is a quaternion; say which Euler angle"),
])
def test_bad_input_names_the_file_the_topic_and_what_exists(kw, duration, expected) -> None:
    spec = ulog_spec(**{"angle": "phi", **kw})
    with pytest.raises(SignalError, match=expected):
        spec.build(BuildContext(base_dir=ROOT, duration=duration))


def test_bad_files(tmp_path: Path) -> None:
    (tmp_path / "text.ulg").write_text("not a log\n")
    for name, expected in (("text.ulg", r"not a readable ULog file \(pyulog: "), (".", "is a directory")):
        with pytest.raises(SignalError, match=expected):
            ulog_spec(file=str(tmp_path / name), angle="phi").build(BuildContext(duration=1.0))
    ctx = BuildContext(duration=1.0, max_log_bytes=1000)
    with pytest.raises(SignalError, match="larger than the limit of 1000 bytes per log file"):
        ulog_spec(angle="phi").build(ctx)
    with pytest.raises(SignalError, match=r"field 'gyro_rad' has 3 elements, not the 4 of a quaternion"):
        ulog_spec(topic="sensor_combined", field="gyro_rad", angle="phi").build(BuildContext(duration=1.0))


def test_a_bad_sample_matters_only_inside_the_window(tmp_path: Path) -> None:
    """A logged NaN quaternion (sample 1000, 10.7 s): a window before it builds, one across it is
    refused with the time."""
    u = ULog(str(LOG), ["vehicle_attitude"])
    d = u.get_dataset("vehicle_attitude").data
    d["q[0]"][1000] = np.nan
    t_bad = (int(d["timestamp"][1000]) - int(d["timestamp"][0])) * 1e-6
    path = tmp_path / "nan.ulg"
    u.write_ulog(str(path))
    ulog_spec(file=str(path), angle="psi", start=1.0).build(BuildContext(duration=7.0))
    with pytest.raises(SignalError, match=rf"field 'q' is not finite \(or not a unit quaternion\) at t = {t_bad:g} s"):
        ulog_spec(file=str(path), angle="psi", start=t_bad - 3.0).build(BuildContext(duration=7.0))


def test_a_bad_ulog_reference_is_a_scenario_error_and_exit_2(tmp_path: Path) -> None:
    """Through the scenario: the message names the reference, the file and the topic; `trirotor check`
    exits 2."""
    shutil.copy(LOG, tmp_path / "flight.ulg")
    raw = read_toml(SCENARIO)
    raw["reference"]["theta"] = {**raw["reference"]["theta"], "file": "flight.ulg", "topic": "nope"}
    path = tmp_path / "bad.toml"
    with pytest.raises(ScenarioError, match=r"reference\.theta: ulog file .*flight\.ulg: topic 'nope' is not in"):
        parse_scenario(raw, path)
    text = SCENARIO.read_text().replace('"../tests/data/px4/sample.ulg"', '"flight.ulg"', 1).replace(
        "start = 1.0", "start = 65.0", 1)
    path.write_text(text)
    assert cli_main(["check", str(path)]) == 2


def test_a_sweep_of_a_ulog_scenario_hashes_the_log_and_exports_it_absolute(tmp_path: Path) -> None:
    """The log is one of the files a sweep reads (its definition hash changes with it, --resume
    notices), and an exported run names it by its absolute path, so it runs from anywhere."""
    from trirotor.outputs.sweep_report import export_run
    from trirotor.spec.sweep_spec import load_sweep

    path = tmp_path / "sweep_px4.toml"
    path.write_text(f'kind = "trirotor.sweep"\nname = "px4_test"\nbase = "{SCENARIO}"\n\n'
                    '[[dimension]]\npath = "reference.phi.bandwidth"\nvalues = [5.0, 10.0]\n')
    sweep = load_sweep(path)
    assert sweep.files_read()["../tests/data/px4/sample.ulg"].resolve() == LOG.resolve()
    out, _ = export_run(sweep, 0, tmp_path / "export")
    sc = load_scenario(out)
    assert Path(sc.reference["phi"].file) == LOG.resolve() and sc.reference["phi"].bandwidth == 5.0

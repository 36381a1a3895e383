"""The actuator limits and lags against their closed-form responses, on every FMU and interface.

- motor lag: a thrust step from 0 to F gives f_applied(t) = F (1 - exp(-t / tau_motor));
- clipping: a command outside [f_min, f_max] / [alpha_min, alpha_max] is applied at the bound, and
  the torques follow the applied values;
- servo: a tilt step larger than alpha_rate_max * tau_servo first ramps at alpha_rate_max, then, from
  a - alpha_target = -rate tau on, approaches exponentially;
- the ideal defaults: applied = command bit for bit, the actuator states inert, and the attitude
  derivatives of today's FMU bit for bit (golden values recorded from the FMU before the actuators);
- bad parameters: refused where they enter, with the reason.

Model Exchange is integrated here with scipy's DOP853 over all ten states, Co-Simulation with the
FMU's RK4 at a small cs_max_step.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmu_helpers as H  # noqa: E402
from fmu_helpers import ERROR, OK, VR  # noqa: E402

TOL = dict(method="DOP853", rtol=1e-12, atol=1e-13)


def trajectory(version: str, interface: str, params: dict, before: dict, after: dict, times: np.ndarray,
               names: list[str]) -> np.ndarray:
    """Start at rest with the commands `before`, switch to `after` at t = 0 and sample `names` at `times`."""
    with H.make_instance(version, interface, "act") as inst:
        assert inst.set(**params, **before, cs_max_step=1e-4) == OK, inst.callbacks.text()
        inst.start()
        assert inst.set(**after) == OK
        rows = [inst.get(*names)]
        if interface == "cs":
            t = 0.0
            for t_next in times[1:]:
                status, early, t = inst.do_step(t, t_next - t)
                assert status == OK and not early, inst.callbacks.text()
                rows.append(inst.get(*names))
            return np.array(rows)

        def rhs(t, y):
            assert inst.set_states(y.tolist()) == OK
            status, dx = inst.derivatives()
            assert status == OK
            return dx

        sol = solve_ivp(rhs, (times[0], times[-1]), inst.get_states(), t_eval=times, **TOL)
        assert sol.success
        out = []
        for y in sol.y.T:
            inst.set_states(y.tolist())
            out.append(inst.get(*names))
        return np.array(out)


@pytest.mark.parametrize("version,interface", H.COMBINATIONS)
def test_motor_lag_step_response(version, interface, record_property):
    tau, F = 0.02, 1.5
    t = np.linspace(0.0, 0.1, 51)
    y = trajectory(version, interface, {"tau_motor": tau}, {"f1": 0.0, "f2": 0.0, "f3": 0.0},
                   {"f1": F, "f2": -F, "f3": 0.5 * F}, t, ["f1_applied", "f2_applied", "f3_applied", "tau_phi"])
    step = 1.0 - np.exp(-t / tau)
    error = np.max(np.abs(y[:, :3] - np.outer(step, [F, -F, 0.5 * F])))
    record_property("max_error_N", float(error))
    assert error < 1e-9
    np.testing.assert_allclose(y[:, 3], H.PARAMS["l2"] * (y[:, 0] - y[:, 1]), rtol=1e-14, atol=1e-15)
    assert y[0, 0] == 0.0 and y[-1, 0] > 0.99 * F  # starts at the initial command, settles on the new one


@pytest.mark.parametrize("version,interface", H.COMBINATIONS)
def test_clipped_step_with_motor_lag(version, interface):
    """A step beyond f_max: the lag runs to f_max; one below f_min: to f_min."""
    tau, lo, hi = 0.03, 0.2, 1.2
    t = np.linspace(0.0, 0.15, 31)
    y = trajectory(version, interface, {"tau_motor": tau, "f_min": lo, "f_max": hi},
                   {"f1": 0.5, "f2": 0.5, "f3": 0.5}, {"f1": 5.0, "f2": -3.0, "f3": 0.7}, t,
                   ["f1_applied", "f2_applied", "f3_applied"])
    decay = np.exp(-t / tau)
    expected = np.column_stack([hi + (0.5 - hi) * decay, lo + (0.5 - lo) * decay, 0.7 + (0.5 - 0.7) * decay])
    np.testing.assert_allclose(y, expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("version,interface", H.COMBINATIONS)
def test_servo_rate_limited_ramp_then_lag(version, interface, record_property):
    tau, rate, a0, a1 = 0.02, 5.0, 0.1, 0.9
    t_knee = (a1 - a0 - rate * tau) / rate  # where (a1 - a) / tau falls to the rate limit
    t = np.linspace(0.0, 0.3, 61)
    y = trajectory(version, interface, {"tau_servo": tau, "alpha_rate_max": rate}, {"alpha": a0},
                   {"alpha": a1}, t, ["alpha_applied", "tau_psi", "der(alpha_servo)" if interface == "me" else "alpha"])
    expected = np.where(t <= t_knee, a0 + rate * t, a1 - rate * tau * np.exp(-(t - t_knee) / tau))
    error = np.max(np.abs(y[:, 0] - expected))
    record_property("max_error_rad", float(error))
    assert error < 1e-8  # the ramp's end is a kink of the second derivative
    assert np.all(y[:, 1] == 0.0)  # no thrust: no yaw torque, whatever the tilt
    if interface == "me":
        ramp = t < t_knee - 1e-3
        assert np.all(y[ramp, 2] == rate)  # exactly the rate limit while ramping


@pytest.mark.parametrize("version,interface", H.COMBINATIONS)
def test_servo_range_and_rate_limit_going_down(version, interface):
    """A command below alpha_min: the servo ramps down at -rate to alpha_min + rate tau, then lags to alpha_min."""
    tau, rate, lo = 0.01, 3.0, -0.2
    t = np.linspace(0.0, 0.4, 41)
    a0 = math.pi / 6
    y = trajectory(version, interface, {"tau_servo": tau, "alpha_rate_max": rate, "alpha_min": lo},
                   {}, {"alpha": -1.0, "f3": 2.0}, t, ["alpha_applied", "tau_psi", "tau_theta"])
    t_knee = (a0 - lo - rate * tau) / rate
    expected = np.where(t <= t_knee, a0 - rate * t, lo + rate * tau * np.exp(-(t - t_knee) / tau))
    np.testing.assert_allclose(y[:, 0], expected, rtol=0, atol=1e-8)
    l3 = H.PARAMS["l3"]
    np.testing.assert_allclose(y[:, 1], -l3 * 2.0 * np.sin(y[:, 0]), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(y[:, 2], l3 * 2.0 * np.cos(y[:, 0]), rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("version,interface", H.COMBINATIONS)
def test_clipping_without_lag_is_a_direct_feed_through(version, interface):
    with H.make_instance(version, interface, "clip") as inst:
        assert inst.set(f_min=0.1, f_max=2.0, alpha_min=-0.3, alpha_max=0.4) == OK
        inst.start()
        for f, alpha in (((3.0, -1.0, 1.5), 0.9), ((0.5, 2.5, -0.2), -0.8), ((0.1, 2.0, 1.0), 0.4)):
            assert inst.set(f1=f[0], f2=f[1], f3=f[2], alpha=alpha) == OK
            fa = np.clip(f, 0.1, 2.0)
            aa = float(np.clip(alpha, -0.3, 0.4))
            assert inst.get("f1_applied", "f2_applied", "f3_applied", "alpha_applied") == [*fa, aa]
            l1, l2, l3 = H.PARAMS["l1"], H.PARAMS["l2"], H.PARAMS["l3"]
            expected = [l2 * (fa[0] - fa[1]), -l1 * (fa[0] + fa[1]) + l3 * fa[2] * math.cos(aa),
                        -l3 * fa[2] * math.sin(aa)]
            np.testing.assert_allclose(inst.get("tau_phi", "tau_theta", "tau_psi"), expected, rtol=1e-15, atol=1e-15)
        if interface == "me":
            assert inst.derivatives()[1][6:] == [0.0] * 4  # no lag: the actuator states are inert


@pytest.mark.parametrize("version", H.VERSIONS)
def test_actuator_states_start_at_the_clipped_commands(version):
    with H.make_instance(version, "me", "init", logging_on=True) as inst:
        assert inst.set(f_max=1.0, alpha_min=0.7, tau_motor=0.05, tau_servo=0.02, f1=2.0, f2=0.4, f3=-1.0) == OK
        if version == "fmi2":
            assert inst.call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0) == OK
            assert inst.call("fmi2EnterInitializationMode") == OK
        else:
            assert inst.call("fmi3EnterInitializationMode", False, 0.0, 0.0, False, 0.0) == OK
        # initial = calculated: in Initialization Mode they follow the commands
        assert inst.get("f1_motor", "f2_motor", "f3_motor", "alpha_servo") == [1.0, 0.4, -1.0, 0.7]
        assert inst.set(f1=0.6) == OK and inst.get("f1_motor") == [0.6]
        assert inst.set(f1_motor=0.3) == ERROR and "calculated at initialization" in inst.last_error()
        assert inst.call(f"{version}Reset") == OK
        assert inst.set(f_max=1.0, alpha_min=0.7, tau_motor=0.05, tau_servo=0.02, f1=2.0, f2=0.4, f3=-1.0) == OK
        inst.start()
        assert inst.get_states()[6:] == [1.0, 0.4, -1.0, 0.7]
        assert inst.derivatives()[1][6:] == [0.0] * 4  # at rest: the actuators start in equilibrium
        assert inst.get("f1_applied", "alpha_applied") == [1.0, 0.7]
        x = inst.get_states()
        assert inst.set_states(x[:6] + [0.5, 0.4, -1.0, 0.7]) == OK  # a state like any other from here on
        assert inst.get("f1_applied") == [0.5] and inst.derivatives()[1][6] == pytest.approx((1.0 - 0.5) / 0.05)


@pytest.mark.parametrize("version,interface", H.COMBINATIONS)
def test_defaults_are_the_ideal_actuators(version, interface):
    rng = np.random.default_rng(0)
    with H.make_instance(version, interface, "ideal") as inst:
        inst.start()
        assert inst.get(*H.ACTUATOR_DEFAULTS) == list(H.ACTUATOR_DEFAULTS.values())
        for _ in range(200):
            u = (rng.normal(size=4) * 10.0 ** rng.integers(-3, 4, size=4)).tolist()
            assert inst.set(f1=u[0], f2=u[1], f3=u[2], alpha=u[3]) == OK
            got = inst.get("f1_applied", "f2_applied", "f3_applied", "alpha_applied")
            assert [v.hex() for v in got] == [v.hex() for v in u]  # the commands themselves, bit for bit
        if interface == "me":
            _, dx = inst.derivatives()
            x = inst.get_states()
            assert inst.set_states(x[:6] + rng.normal(size=4).tolist()) == OK
            assert inst.derivatives()[1] == dx  # the actuator states enter nothing


# Golden values: der(phi_dot), der(theta_dot), der(psi_dot) of the FMU before the actuators were
# added (built from the commit before them), at fixed states and inputs (float.hex, bit for bit).
GOLDEN_POINTS = [
    ([-0.4363, 0.3142, 0.3491, 0.3, -0.2, 0.5], [1.2, 0.9, 1.3, 0.5235987755982988, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
    ([0.3, -0.4, 0.7, 0.5, -0.6, 0.8], [1.1, 0.7, 1.3, 0.6, 0.05, -0.04, 0.03, 0.2, -0.3, 0.4]),
    ([1.2, 1.1, -2.5, -3.0, 2.0, 4.0], [-2.0, 3.5, 0.25, -1.2, 0.5, 0.0, -0.5, 1.0, -2.0, 0.0]),
    ([0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, -0.0, 1e-300, 0.5235987755982988, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
]
GOLDEN = [
    ["0x1.77c5c0b6742f3p-1", "-0x1.39a5e603ab792p-1", "-0x1.6f24f4dee455fp+0"],
    ["0x1.4539cf4fc4c8cp+1", "0x1.3b48c4ac97c52p-1", "-0x1.bc580009272e9p-1"],
    ["0x1.c44852948aed0p+1", "0x1.63a76fac4d34cp+2", "0x1.b4050857f278cp+3"],
    ["0x0.0p+0", "0x1.22a3f89d933ebp-995", "-0x1.65f95fbaefc4bp-997"],
]


@pytest.mark.parametrize("version", H.VERSIONS)
def test_default_attitude_derivatives_equal_the_fmu_before_the_actuators(version):
    with H.make_instance(version, "me", "golden") as inst:
        inst.start()
        for (x, u), expected in zip(GOLDEN_POINTS, GOLDEN):
            assert inst.set_real(H.INPUTS, u) == OK
            assert inst.set_states(x) == OK
            status, dx = inst.derivatives()
            assert status == OK
            assert [v.hex() for v in dx[3:6]] == expected


@pytest.mark.parametrize("version", H.VERSIONS)
@pytest.mark.parametrize("name,value,fragment", [
    ("f_min", math.inf, "f_min must not be NaN or +inf"),
    ("f_max", -math.inf, "f_max must not be NaN or -inf"),
    ("alpha_min", math.inf, "alpha_min must not be NaN or +inf"),
    ("alpha_max", -math.inf, "alpha_max must not be NaN or -inf"),
    ("f_max", math.nan, "not a finite number"),
    ("alpha_rate_max", 0.0, "alpha_rate_max must be > 0"),
    ("alpha_rate_max", -1.0, "alpha_rate_max must be > 0"),
    ("tau_motor", -0.01, "a lag must be finite and >= 0"),
    ("tau_servo", math.inf, "not a finite number"),
])
def test_bad_actuator_parameters_are_refused(version, name, value, fragment):
    with H.make_instance(version, "me", "bad", logging_on=True) as inst:
        assert inst.set(**{name: value}) == ERROR
        assert fragment in inst.last_error() and name in inst.last_error()
        assert inst.get(name) == [H.ACTUATOR_DEFAULTS[name]]  # a refused setter changes nothing (read in Error)


@pytest.mark.parametrize("version,interface", H.COMBINATIONS)
@pytest.mark.parametrize("params,fragment", [
    ({"f_min": 2.0, "f_max": 1.0}, "the thrust range is empty"),
    ({"alpha_min": 0.5, "alpha_max": 0.4}, "the tilt range is empty"),
    ({"alpha_rate_max": 5.0}, "alpha_rate_max = 5 rad/s needs tau_servo > 0"),
])
def test_inconsistent_parameters_are_refused_at_initialization(version, interface, params, fragment):
    with H.make_instance(version, interface, "combo", logging_on=True) as inst:
        assert inst.set(**params) == OK  # each value alone is admissible
        if version == "fmi2":
            assert inst.call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0) == OK
            assert inst.call("fmi2EnterInitializationMode") == OK
        else:
            assert inst.call("fmi3EnterInitializationMode", False, 0.0, 0.0, False, 0.0) == OK
        assert inst.call(f"{version}ExitInitializationMode") == ERROR
        assert fragment in inst.last_error()
        assert inst.call(f"{version}Reset") == OK  # and back to the defaults
        inst.start()


def test_lag_parameters_may_be_equal_limits():
    """f_min == f_max is a constant thrust; infinite limits may be set explicitly."""
    with H.Instance("equal") as inst:
        assert inst.set(f_min=0.7, f_max=0.7, alpha_min=-math.inf, alpha_max=math.inf, alpha_rate_max=math.inf) == OK
        inst.start()
        inst.set(f1=3.0, f2=-3.0)
        assert inst.get("f1_applied", "f2_applied") == [0.7, 0.7]

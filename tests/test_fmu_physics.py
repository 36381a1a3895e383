"""Physics of TriRotorAttitude against an independent formulation written here.

The reference integrates Euler angles and *body rates* w = (p, q, r):

    Theta' = W(phi, theta)^-1 w                     (W built from rotation matrices, not eq. (2))
    w'     = J^-1 (tau + tau_d - w x J w) + W h     (Euler's equations; h mapped into body rates)

Differentiating w = W Theta' gives w' = W' Theta' + W Theta'', so the second line is exactly
eq. (1) with h added to Theta'' as in eq. (8), without ever forming W' or (J W)^-1.

The actuators are modelled here too (numpy's clip, a first-order lag per rotor, a lagged and
rate-limited servo), so the FMU's four actuator states are checked along the same trajectories,
with the ideal defaults and with every limit and lag switched on.
"""

from __future__ import annotations

import ctypes
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fmu_helpers as H  # noqa: E402
from fmu_helpers import OK, VR  # noqa: E402

P = H.PARAMS
J = np.diag([P["Ix"], P["Iy"], P["Iz"]])


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """w = W Theta' for ZYX angles: roll axis e1, pitch axis e2 seen after the roll, yaw axis e3
    seen after pitch and roll."""
    e1, e2, e3 = np.eye(3)
    back_roll = rot_x(phi).T
    return np.column_stack([e1, back_roll @ e2, back_roll @ rot_y(theta).T @ e3])


def allocation(alpha: float, l1=P["l1"], l2=P["l2"], l3=P["l3"]) -> np.ndarray:
    """Matrix form (6) of the torque equations (3)-(5)."""
    return np.array([[l2, -l2, 0.0],
                     [-l1, -l1, l3 * math.cos(alpha)],
                     [0.0, 0.0, -l3 * math.sin(alpha)]])


#: Every actuator limit and lag on (typical values: 20 ms motors, a 10 ms servo of 5 rad/s).
REAL_ACTUATORS = {"f_min": 0.05, "f_max": 1.4, "tau_motor": 0.02, "alpha_min": 0.3, "alpha_max": 0.55,
                  "alpha_rate_max": 5.0, "tau_servo": 0.01}


def actuator_rhs(u: dict, act: dict, fm: np.ndarray, a_s: float) -> tuple[np.ndarray, float, np.ndarray, float]:
    """(applied thrusts, applied tilt, d/dt motor states, d/dt servo state) of the actuator model."""
    f_target = np.clip(np.array(u["f"], dtype=float), act["f_min"], act["f_max"])
    a_target = float(np.clip(u["alpha"], act["alpha_min"], act["alpha_max"]))
    if act["tau_motor"] > 0:
        fa, dfm = fm, (f_target - fm) / act["tau_motor"]
    else:
        fa, dfm = f_target, np.zeros(3)
    if act["tau_servo"] > 0:
        rate = act["alpha_rate_max"]
        aa, das = a_s, min(max((a_target - a_s) / act["tau_servo"], -rate), rate)
    else:
        aa, das = a_target, 0.0
    return fa, aa, dfm, das


def reference_rhs(u: dict, act: dict = H.ACTUATOR_DEFAULTS):
    """Right-hand side over y = (angles, body rates, 3 motor states, servo state)."""
    h = np.array(u["h"])

    def rhs(t, y):
        angles, w = y[:3], y[3:6]
        fa, aa, dfm, das = actuator_rhs(u, act, y[6:9], y[9])
        tau = allocation(aa) @ fa + np.array(u["tau_d"])
        W = euler_rate_matrix(angles[0], angles[1])
        angle_rates = np.linalg.solve(W, w)
        w_dot = np.linalg.solve(J, tau - np.cross(w, J @ w)) + W @ h
        return np.concatenate([angle_rates, w_dot, dfm, [das]])

    return rhs


def fmu_rhs(inst: H.Instance):
    x = (ctypes.c_double * H.NX)()
    dx = (ctypes.c_double * H.NX)()
    set_time, set_states, get_derivatives = (inst.dll.fmi2SetTime, inst.dll.fmi2SetContinuousStates,
                                             inst.dll.fmi2GetDerivatives)
    c = inst.c

    def rhs(t, y):
        assert set_time(c, t) == OK
        x[:] = y.tolist()
        assert set_states(c, x, H.NX) == OK
        assert get_derivatives(c, dx, H.NX) == OK, inst.callbacks.text()
        return np.array(dx[:])

    return rhs


def set_inputs(inst: H.Instance, u: dict) -> None:
    names = ["f1", "f2", "f3", "alpha", "tau_d_phi", "tau_d_theta", "tau_d_psi", "h_phi", "h_theta", "h_psi"]
    values = [*u["f"], u["alpha"], *u["tau_d"], *u["h"]]
    assert inst.set_real([VR[n] for n in names], values) == OK


# Piecewise-constant inputs: rotor-thrust steps, a tilt change, torque steps and h steps.
SEGMENTS = [
    (0.0, 0.6, dict(f=(1.2, 0.9, 1.3), alpha=math.pi / 6, tau_d=(0.0, 0.0, 0.0), h=(0.0, 0.0, 0.0))),
    (0.6, 1.3, dict(f=(0.8, 1.1, 1.6), alpha=0.4, tau_d=(0.02, -0.03, 0.01), h=(0.3, -0.2, 0.1))),
    (1.3, 2.0, dict(f=(1.0, 1.0, 1.0), alpha=0.6, tau_d=(-0.01, 0.02, 0.0), h=(-0.1, 0.25, -0.3))),
]
X0 = np.array([-0.4363, 0.3142, 0.3491, 0.3, -0.2, 0.5])  # paper's initial angles, nonzero rates
TOL = dict(method="DOP853", rtol=1e-12, atol=1e-12)


def simulate_both(act: dict = H.ACTUATOR_DEFAULTS):
    """The FMU's states and the reference's (angles, Euler rates, actuator states) on one time grid."""
    times, fmu_x, ref_angles, ref_rates, ref_act = [], [], [], [], []
    with H.Instance("physics") as inst:
        inst.set_real(H.STATES, X0.tolist())
        inst.set(**act)
        set_inputs(inst, SEGMENTS[0][2])
        inst.to_continuous_time()
        y_fmu = np.array(inst.get_states())
        u0 = SEGMENTS[0][2]  # the actuators start at the clipped first commands
        act0 = np.concatenate([np.clip(u0["f"], act["f_min"], act["f_max"]),
                               [np.clip(u0["alpha"], act["alpha_min"], act["alpha_max"])]])
        np.testing.assert_array_equal(y_fmu[6:], act0)
        y_ref = np.concatenate([X0[:3], euler_rate_matrix(X0[0], X0[1]) @ X0[3:], act0])
        for t0, t1, u in SEGMENTS:
            set_inputs(inst, u)
            grid = np.linspace(t0, t1, 36)
            a = solve_ivp(fmu_rhs(inst), (t0, t1), y_fmu, t_eval=grid, **TOL)
            b = solve_ivp(reference_rhs(u, act), (t0, t1), y_ref, t_eval=grid, **TOL)
            assert a.success and b.success
            y_fmu, y_ref = a.y[:, -1], b.y[:, -1]
            times.append(grid)
            fmu_x.append(a.y.T)
            ref_angles.append(b.y[:3].T)
            ref_rates.append(np.array([np.linalg.solve(euler_rate_matrix(*yy[:2]), yy[3:6]) for yy in b.y.T]))
            ref_act.append(b.y[6:].T)
    return (np.concatenate(times), np.concatenate(fmu_x), np.concatenate(ref_angles),
            np.concatenate(ref_rates), np.concatenate(ref_act))


@pytest.mark.parametrize("act", [H.ACTUATOR_DEFAULTS, REAL_ACTUATORS], ids=["ideal", "limits_and_lags"])
def test_trajectory_matches_independent_model(record_property, act):
    t, x, angles, rates, actuators = simulate_both(act)
    assert t[-1] == 2.0
    assert np.ptp(x[:, 1]) > 0.1 and np.max(np.abs(x[:, 1])) < 1.3  # a real excursion, far from 90 deg
    angle_error = np.max(np.abs(x[:, :3] - angles))
    rate_error = np.max(np.abs(x[:, 3:6] - rates))
    motor_error = np.max(np.abs(x[:, 6:9] - actuators[:, :3]))
    servo_error = np.max(np.abs(x[:, 9] - actuators[:, 3]))
    record_property("max_motor_state_error_N", float(motor_error))
    record_property("max_servo_state_error_rad", float(servo_error))
    assert motor_error < 1e-8
    # Where the servo's rate limit starts or ends, its second derivative jumps: both DOP853 runs lose
    # some accuracy at those kinks (3e-8 rad measured).
    assert servo_error < 1e-7
    if act is REAL_ACTUATORS:  # the limits and lags really acted
        assert np.max(x[:, 6:9]) < 1.4 + 1e-9 and np.min(x[:, 9]) > 0.3 - 1e-9 and np.ptp(x[:, 9]) > 0.1
    record_property("max_angle_error_rad", float(angle_error))
    record_property("max_rate_error_rad_s", float(rate_error))
    print(f"max |angle difference| = {angle_error:.3e} rad, max |rate difference| = {rate_error:.3e} rad/s")
    assert angle_error < 1e-8
    assert rate_error < 1e-7


def test_derivative_matches_reference_at_a_point():
    """One evaluation, no integration: Theta'' from the FMU equals the reference's."""
    u = SEGMENTS[1][2]
    with H.Instance("point") as inst:
        inst.set_real(H.STATES, X0.tolist())
        inst.to_continuous_time()
        set_inputs(inst, u)
        status, dx = inst.derivatives()
    assert status == OK
    assert dx[6:] == [0.0] * 4  # ideal actuators: the actuator states are inert
    dx = dx[:6]
    W = euler_rate_matrix(X0[0], X0[1])
    y = np.concatenate([X0[:3], W @ X0[3:], [0.0] * 4])
    w_dot = reference_rhs(u)(0.0, y)[3:6]
    # w' = W' Theta' + W Theta''  ->  Theta'' = W^-1 (w' - W' Theta'), W' by central differences
    eps = 1e-6
    dW = (euler_rate_matrix(X0[0] + eps * X0[3], X0[1] + eps * X0[4])
          - euler_rate_matrix(X0[0] - eps * X0[3], X0[1] - eps * X0[4])) / (2 * eps)
    theta_ddot = np.linalg.solve(W, w_dot - dW @ X0[3:])
    np.testing.assert_allclose(dx[:3], X0[3:], rtol=0, atol=0)
    np.testing.assert_allclose(dx[3:], theta_ddot, rtol=0, atol=1e-8)


@pytest.mark.parametrize("f,alpha", [((1.0, 2.0, 3.0), math.pi / 6), ((0.5, -0.2, 1.7), 0.0),
                                     ((2.0, 2.0, 0.0), 1.2), ((0.0, 0.0, 4.0), -0.3)])
def test_torque_mapping(f, alpha):
    with H.Instance("torques") as inst:
        inst.set(f1=f[0], f2=f[1], f3=f[2], alpha=alpha)
        inst.initialize()
        tau = inst.get("tau_phi", "tau_theta", "tau_psi")
    np.testing.assert_allclose(tau, allocation(alpha) @ np.array(f), rtol=1e-15, atol=1e-15)


def test_torque_mapping_uses_the_lengths():
    with H.Instance("lengths") as inst:
        inst.set(l1=0.3, l2=0.5, l3=0.7, f1=1.0, f2=0.25, f3=2.0, alpha=0.9)
        inst.initialize()
        tau = inst.get("tau_phi", "tau_theta", "tau_psi")
    np.testing.assert_allclose(tau, allocation(0.9, 0.3, 0.5, 0.7) @ np.array([1.0, 0.25, 2.0]), rtol=1e-15)


def test_default_alpha_is_pi_over_6():
    with H.Instance("alpha") as inst:
        inst.set(f3=1.0)
        inst.initialize()
        assert inst.get("alpha") == [math.pi / 6]
        assert inst.get("tau_psi") == [pytest.approx(-P["l3"] * 0.5, rel=1e-15)]


def test_body_rate_outputs():
    x = [0.3, -0.7, 1.1, 0.4, -0.9, 0.25]
    with H.Instance("rates") as inst:
        inst.to_continuous_time()
        inst.set_states(x)
        pqr = inst.get("p", "q", "r")
    np.testing.assert_allclose(pqr, euler_rate_matrix(x[0], x[1]) @ np.array(x[3:]), rtol=0, atol=1e-15)


def test_get_real_of_derivatives_equals_get_derivatives():
    with H.Instance("der") as inst:
        inst.set_real(H.STATES, X0.tolist())
        inst.set(f1=1.0, f3=0.5, h_theta=0.2, tau_d_phi=0.01)
        inst.to_continuous_time()
        status, dx = inst.derivatives()
        assert status == OK
        assert inst.get_real(H.ALL_DERIVATIVES) == (OK, dx)


def test_h_and_tau_d_enter_as_specified():
    """h is added to Theta'' unchanged; tau_d acts exactly like a rotor torque of the same size."""
    x = X0.tolist()
    with H.Instance("h") as inst:
        inst.set_real(H.STATES, x)
        inst.to_continuous_time()
        _, base = inst.derivatives()
        inst.set(h_phi=0.3, h_theta=-0.2, h_psi=0.7)
        _, with_h = inst.derivatives()
        np.testing.assert_allclose(np.subtract(with_h, base), [0, 0, 0, 0.3, -0.2, 0.7, 0, 0, 0, 0], atol=1e-14)
        inst.set(h_phi=0.0, h_theta=0.0, h_psi=0.0, f1=1.3, f2=0.4, f3=0.9, alpha=0.5)
        _, with_thrust = inst.derivatives()
        tau = allocation(0.5) @ np.array([1.3, 0.4, 0.9])
        inst.set(f1=0.0, f2=0.0, f3=0.0, tau_d_phi=tau[0], tau_d_theta=tau[1], tau_d_psi=tau[2])
        _, with_tau_d = inst.derivatives()
        np.testing.assert_allclose(with_tau_d, with_thrust, rtol=1e-14, atol=1e-14)


def test_rest_is_an_equilibrium():
    with H.Instance("rest") as inst:
        inst.set(phi=0.2, theta=-0.4, psi=1.0)
        inst.to_continuous_time()
        assert inst.derivatives() == (OK, [0.0] * H.NX)


@pytest.mark.parametrize("act", [{}, REAL_ACTUATORS], ids=["ideal", "limits_and_lags"])
def test_simulate_fmu_with_cvode(act):
    """fmpy's own ME driver (CVode) runs the FMU (all ten states) and lands on the reference solution."""
    import fmpy

    u = SEGMENTS[0][2]
    start = {n: float(v) for n, v in zip(H.NAMES[:6], X0)}
    start.update(f1=u["f"][0], f2=u["f"][1], f3=u["f"][2], **act)
    result = fmpy.simulate_fmu(str(H.built_fmu()), solver="CVode", start_time=0.0, stop_time=1.0,
                               relative_tolerance=1e-10, output_interval=0.01, start_values=start,
                               output=["phi", "theta", "psi", "tau_phi", "p", "f1_applied"])
    assert result["time"][-1] == pytest.approx(1.0)
    full = {**H.ACTUATOR_DEFAULTS, **act}
    act0 = np.concatenate([np.clip(u["f"], full["f_min"], full["f_max"]),
                           [np.clip(u["alpha"], full["alpha_min"], full["alpha_max"])]])
    y0 = np.concatenate([X0[:3], euler_rate_matrix(X0[0], X0[1]) @ X0[3:], act0])
    ref = solve_ivp(reference_rhs(u, full), (0.0, 1.0), y0, **TOL)
    final = np.array([result["phi"][-1], result["theta"][-1], result["psi"][-1]])
    np.testing.assert_allclose(final, ref.y[:3, -1], rtol=0, atol=1e-6)
    f_applied = np.clip(u["f"], full["f_min"], full["f_max"])  # constant commands: at their clipped values
    assert result["f1_applied"][-1] == pytest.approx(f_applied[0], rel=1e-14)
    assert result["tau_phi"][-1] == pytest.approx(P["l2"] * (f_applied[0] - f_applied[1]), rel=1e-14)

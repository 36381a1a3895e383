"""Co-Simulation (FMI 2.0 and 3.0) and the FMI 3.0 Model Exchange interface against the independent
body-rate model and against each other: tumbling within 1e-8 rad, CS with a small internal step against
ME, CS with the internal step Ts bit for bit equal to the harness's RK4, FMI 3.0 = FMI 2.0, input
derivatives, the early end at the pitch limit, FMU-state round trips and hostile calls."""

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
from fmu_helpers import DISCARD, ERROR, OK, VR  # noqa: E402
from test_fmu_physics import SEGMENTS, TOL, X0, euler_rate_matrix, reference_rhs  # noqa: E402

INPUT_NAMES = ["f1", "f2", "f3", "alpha", "tau_d_phi", "tau_d_theta", "tau_d_psi", "h_phi", "h_theta", "h_psi"]


def inputs_of(u: dict) -> list[float]:
    return [*u["f"], u["alpha"], *u["tau_d"], *u["h"]]


def reference_trajectory(grids: list[np.ndarray]) -> np.ndarray:
    """Euler angles of the independent model (test_fmu_physics) on each segment's grid."""
    # the ideal actuators' states are inert: their values (the default commands) do not matter
    y = np.concatenate([X0[:3], euler_rate_matrix(X0[0], X0[1]) @ X0[3:], [0.0, 0.0, 0.0, H.ALPHA_DEFAULT]])
    out = []
    for (t0, t1, u), grid in zip(SEGMENTS, grids):
        sol = solve_ivp(reference_rhs(u), (t0, t1), y, t_eval=grid, **TOL)
        assert sol.success
        y = sol.y[:, -1]
        out.append(sol.y[:3].T)
    return np.concatenate(out)


def run_cs(version: str, h: float, cs_max_step: float, per_segment: int = 35) -> tuple[list[np.ndarray], np.ndarray]:
    """Step through SEGMENTS with communication step h; states at the grid points."""
    grids, states = [], []
    with H.make_instance(version, "cs", "cs") as inst:
        assert inst.set_real(H.STATES, X0.tolist()) == OK
        assert inst.set(cs_max_step=cs_max_step) == OK
        inst.start()
        t = 0.0
        for t0, t1, u in SEGMENTS:
            assert inst.set_real(H.INPUTS, inputs_of(u)) == OK
            n = round((t1 - t0) / h)
            grid = [t0]
            row = [inst.get(*H.NAMES[:6])]
            for k in range(n):
                status, early, t = inst.do_step(t, h)
                assert status == OK and not early, inst.callbacks.text()
                if (k + 1) % max(1, n // per_segment) == 0 or k == n - 1:
                    grid.append(min(max(t, t0), t1))  # the FMU's time, rounded by the additions
                    row.append(inst.get(*H.NAMES[:6]))
            grids.append(np.array(grid))
            states.append(np.array(row))
    return grids, np.concatenate(states)


@pytest.mark.parametrize("version", H.VERSIONS)
def test_co_simulation_tumbling_matches_the_independent_model(version, record_property):
    grids, x = run_cs(version, h=0.01, cs_max_step=0.0005)
    angles = reference_trajectory(grids)
    assert np.ptp(x[:, 1]) > 0.1
    error = float(np.max(np.abs(x[:, :3] - angles)))
    record_property("max_angle_error_rad", error)
    assert error < 1e-8


def test_fmi3_model_exchange_tumbling_matches_the_independent_model(record_property):
    with H.make_instance("fmi3", "me", "me3") as inst:
        inst.set_real(H.STATES, X0.tolist())
        inst.start()
        y = np.array(inst.get_states())  # the 6 attitude states, then the 4 actuator states
        grids, xs = [], []
        for t0, t1, u in SEGMENTS:
            inst.set_real(H.INPUTS, inputs_of(u))

            def rhs(t, state):
                inst.set_states(state.tolist())
                status, dx = inst.derivatives()
                assert status == OK
                return dx

            grid = np.linspace(t0, t1, 36)
            sol = solve_ivp(rhs, (t0, t1), y, t_eval=grid, **TOL)
            y = sol.y[:, -1]
            grids.append(grid)
            xs.append(sol.y.T)
    error = float(np.max(np.abs(np.concatenate(xs)[:, :3] - reference_trajectory(grids))))
    record_property("max_angle_error_rad", error)
    assert error < 1e-8


@pytest.mark.parametrize("version", H.VERSIONS)
def test_co_simulation_with_a_small_internal_step_matches_model_exchange(version):
    """CS (RK4 at 0.5 ms inside 10 ms steps) against the ME interface integrated by DOP853."""
    grids, x_cs = run_cs(version, h=0.01, cs_max_step=0.0005)
    with H.make_instance(version, "me", "me") as inst:
        inst.set_real(H.STATES, X0.tolist())
        inst.start()
        y = np.array(inst.get_states())  # the 6 attitude states, then the 4 actuator states
        xs = []
        for (t0, t1, u), grid in zip(SEGMENTS, grids):
            inst.set_real(H.INPUTS, inputs_of(u))

            def rhs(t, state):
                inst.set_states(state.tolist())
                return inst.derivatives()[1]

            sol = solve_ivp(rhs, (t0, t1), y, t_eval=grid, **TOL)
            y = sol.y[:, -1]
            xs.append(sol.y.T)
    assert np.max(np.abs(x_cs - np.concatenate(xs)[:, :6])) < 1e-8


def harness_rk4(version: str, x0: list[float], u: list[float], h: float, n: int) -> np.ndarray:
    """The harness's RK4 (harness/trirotor/sim/master.py, Simulator._run), same operations, on the ME interface."""
    with H.make_instance(version, "me", "rk4") as inst:
        inst.set_real(H.INPUTS, u)
        inst.start()

        def f(x):
            assert inst.set_states(x) == OK
            return inst.derivatives()[1]

        x, out = list(x0), []
        h2, h6 = 0.5 * h, h / 6.0
        for _ in range(n):
            k1 = f(x)
            k2 = f([a + h2 * b for a, b in zip(x, k1)])
            k3 = f([a + h2 * b for a, b in zip(x, k2)])
            k4 = f([a + h * b for a, b in zip(x, k3)])
            x = [a + h6 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
            out.append(x)
    return np.array(out)


@pytest.mark.parametrize("version", H.VERSIONS)
def test_co_simulation_step_Ts_is_the_harness_rk4_bit_for_bit(version):
    """Default cs_max_step (5 ms) >= Ts = 3 ms: one RK4 step of Ts per communication step, the
    harness's operations in the harness's order."""
    u = inputs_of(SEGMENTS[1][2])
    expected = harness_rk4(version, X0.tolist(), u, 0.003, 400)
    with H.make_instance(version, "cs", "bits") as inst:
        inst.set_real(H.STATES, X0.tolist())
        inst.set_real(H.INPUTS, u)
        inst.start()
        assert inst.get("cs_max_step") == [H.CS_MAX_STEP_DEFAULT]
        t, got = 0.0, []
        for k in range(400):
            status, _, _ = inst.do_step(t, 0.003)
            assert status == OK
            t = (k + 1) * 0.003  # the master's own time grid, off by rounding from t + h
            got.append(inst.get(*H.NAMES[:6]))
    assert np.array_equal(np.array(got), expected)


def test_substeps_divide_the_step_equally():
    """cs_max_step = 1 ms and steps of 3 ms: three RK4 steps of 1 ms, like the harness with substeps = 3."""
    u = inputs_of(SEGMENTS[0][2])
    expected = harness_rk4("fmi2", X0.tolist(), u, 0.003 / 3, 300)[2::3]
    with H.make_instance("fmi2", "cs", "substeps") as inst:
        inst.set_real(H.STATES, X0.tolist())
        inst.set_real(H.INPUTS, u)
        inst.set(cs_max_step=0.001)
        inst.start()
        got = []
        for k in range(100):
            assert inst.do_step(k * 0.003, 0.003)[0] == OK
            got.append(inst.get(*H.NAMES[:6]))
    np.testing.assert_allclose(np.array(got), expected, rtol=0, atol=1e-15)


def test_fmi3_equals_fmi2_bit_for_bit():
    """The same sources behind both versions: identical CS trajectories, variable step sizes included."""
    steps = [0.003, 0.01, 0.0007, 0.02, 0.003] * 40
    runs = []
    for version in H.VERSIONS:
        with H.make_instance(version, "cs", "same") as inst:
            inst.set_real(H.STATES, X0.tolist())
            inst.set_real(H.INPUTS, inputs_of(SEGMENTS[2][2]))
            inst.set(cs_max_step=0.004)
            inst.start()
            t, rows = 0.0, []
            for h in steps:
                status, _, t = inst.do_step(t, h)
                assert status == OK
                rows.append(inst.get(*H.NAMES[:6], "tau_phi", "p", "q", "r", "der(psi_dot)", "time"))
            runs.append(np.array(rows))
    assert np.array_equal(runs[0], runs[1])


def test_input_derivatives_give_first_order_inputs():
    """fmi2SetRealInputDerivatives: a ramp in f1 and h_theta over each step, against ME with the ramp."""
    du = {"f1": 0.8, "h_theta": -0.5}
    u0 = dict(zip(INPUT_NAMES, inputs_of(SEGMENTS[0][2])))
    h, n = 0.01, 50
    with H.make_instance("fmi2", "cs", "ramp") as inst:
        inst.set_real(H.STATES, X0.tolist())
        inst.set(**u0, cs_max_step=0.0005)
        inst.start()
        t = 0.0
        for _ in range(n):
            assert inst.set_input_derivatives([VR[k] for k in du], list(du.values())) == OK
            status, _, t = inst.do_step(t, h)
            assert status == OK
        x_cs = inst.get(*H.NAMES[:6])
        # the input was extrapolated to the end of the last step
        assert inst.get("f1") == [pytest.approx(u0["f1"] + du["f1"] * h * n, rel=1e-12)]
    with H.make_instance("fmi2", "me", "ramp-me") as inst:
        inst.set_real(H.STATES, X0.tolist())
        inst.start()

        def rhs(tt, state):
            inst.set(**{k: u0[k] + du.get(k, 0.0) * tt for k in ("f1", "h_theta")})
            inst.set_states(state.tolist())
            return inst.derivatives()[1]

        inst.set(**u0)
        sol = solve_ivp(rhs, (0.0, h * n), inst.get_states(), **TOL)
    np.testing.assert_allclose(x_cs, sol.y[:6, -1], rtol=0, atol=1e-8)


# -- the pitch limit -----------------------------------------------------------------------------------

LIMIT = 0.6
UP = dict(theta_dot=1.5, f3=0.8, pitch_limit=LIMIT)


def crossing_time() -> float:
    """When |theta| reaches LIMIT, from the ME interface with an event-locating DOP853."""
    with H.make_instance("fmi2", "me", "crossing") as inst:
        inst.set(**{**UP, "pitch_limit": 1.5})
        inst.start()

        def rhs(t, y):
            inst.set_states(y.tolist())
            return inst.derivatives()[1]

        def event(t, y):
            return abs(y[1]) - LIMIT

        event.terminal = True
        sol = solve_ivp(rhs, (0.0, 2.0), np.array(inst.get_states()), events=event, **TOL)
    assert sol.status == 1
    return float(sol.t_events[0][0])


def test_fmi2_step_ends_at_the_pitch_limit_with_discard():
    t_cross = crossing_time()
    with H.make_instance("fmi2", "cs", "limit", logging_on=False) as inst:
        inst.set(**UP, cs_max_step=1e-4)
        inst.start()
        t = 0.0
        while True:
            status, early, last = inst.do_step(t, 0.05)
            if early:
                break
            assert status == OK
            t = last
        assert status == DISCARD
        assert last == pytest.approx(t_cross, abs=1e-9) and t < last < t + 0.05
        message = inst.callbacks.records[-1]
        assert message[2] == DISCARD and message[3] == "logStatusDiscard" and "pitch_limit" in message[4]
        terminated = ctypes.c_int()
        assert inst.call("fmi2GetBooleanStatus", H.TERMINATED, ctypes.byref(terminated)) == OK and terminated.value
        theta, time = inst.get("theta", "time")
        assert theta < LIMIT and theta == pytest.approx(LIMIT, abs=1e-9) and time == last
        # stepFailed: the values are readable, another step or input is not, terminate is
        assert inst.get_real([VR["der(theta_dot)"]])[0] == OK
        assert inst.do_step(last, 0.01)[0] == ERROR and "stepFailed" in inst.last_error()


def test_fmi2_after_discard_terminate_and_restore_are_allowed():
    with H.make_instance("fmi2", "cs", "limit2") as inst:
        inst.set(**UP)
        inst.start()
        saved = inst.get_state()
        assert inst.do_step(0.0, 2.0)[0] == DISCARD
        assert inst.set(f1=1.0) == ERROR  # stepFailed: no inputs
        inst.call("fmi2Reset")
        inst.set(**UP)
        inst.start()
        assert inst.do_step(0.0, 2.0)[0] == DISCARD
        assert inst.set_state(saved) == OK  # back to stepComplete at t = 0
        assert inst.do_step(0.0, 0.1)[:2] == (OK, False)
        assert inst.call("fmi2Terminate") == OK
        inst.free_state(saved)


def test_fmi3_early_return_at_the_pitch_limit():
    t_cross = crossing_time()
    with H.make_instance("fmi3", "cs", "early", early_return_allowed=True) as inst:
        inst.set(**UP, cs_max_step=1e-4)
        inst.start()
        status, event, terminate, early, last = inst.do_step_full(0.0, 2.0)
        assert (status, event, terminate, early) == (OK, False, True, True)
        assert last == pytest.approx(t_cross, abs=1e-9)
        assert inst.get("time") == [last] and inst.get("theta")[0] < LIMIT
        # the FMU asked to terminate: a further step is refused with the reason
        assert inst.do_step_full(last, 0.01)[0] == ERROR
        assert "pitch limit" in inst.last_error()


def test_fmi3_without_early_return_the_step_is_discarded_and_nothing_changes():
    with H.make_instance("fmi3", "cs", "noearly", early_return_allowed=False) as inst:
        inst.set(**UP)
        inst.start()
        before = inst.get(*H.NAMES[:6], "time")
        status, event, terminate, early, last = inst.do_step_full(0.0, 2.0)
        assert (status, early, last) == (DISCARD, False, 0.0)
        assert "earlyReturnAllowed" in inst.callbacks.messages[-1]
        assert inst.get(*H.NAMES[:6], "time") == before
        assert inst.do_step_full(0.0, 0.1)[:4] == (OK, False, False, False)  # a shorter step is fine


# -- FMU state ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("version,interface", H.COMBINATIONS)
def test_restored_state_continues_identically(version, interface):
    """Get the state mid-run, go on, restore it (in place and through the serialized bytes in a new
    instance): the continuation is identical bit for bit."""

    def go_on(inst, t: float, n: int) -> list[list[float]]:
        rows = []
        for k in range(n):
            inst.set(f1=1.0 + 0.1 * math.sin(k))
            if interface == "cs":
                status, _, t = inst.do_step(t, 0.003)
            else:
                inst.call(f"{version}SetTime", ctypes.c_double(t + 0.003))
                x = inst.get_states()
                status, dx = inst.derivatives()
                t += 0.003
                inst.set_states([a + 0.003 * b for a, b in zip(x, dx)])
            assert status == OK
            rows.append(inst.get(*H.NAMES[:6], "tau_phi", "time"))
        return rows

    with H.make_instance(version, interface, "a") as a:
        a.set_real(H.STATES, X0.tolist())
        a.start()
        go_on(a, 0.0, 50)
        t_mid = a.get("time")[0]
        state = a.get_state()
        first = go_on(a, t_mid, 50)
        assert a.set_state(state) == OK
        assert go_on(a, t_mid, 50) == first
        data = a.serialize(state)
        a.free_state(state)
        with H.make_instance(version, interface, "b") as b:
            status, restored = b.deserialize(data)
            assert status == OK
            assert b.set_state(restored) == OK
            assert go_on(b, t_mid, 50) == first
            b.free_state(restored)


@pytest.mark.parametrize("version", H.VERSIONS)
def test_a_state_of_the_other_interface_is_refused(version):
    with H.make_instance(version, "me", "me") as me, H.make_instance(version, "cs", "cs", logging_on=True) as cs:
        me.start()
        cs.start()
        state = me.get_state()
        assert cs.set_state(state) == ERROR
        assert "Model Exchange instance" in cs.last_error()
        cs.call(f"{version}Reset")
        status, _ = cs.deserialize(me.serialize(state))
        assert status == ERROR
        me.free_state(state)


# -- hostile calls on the new functions -----------------------------------------------------------------

ME_ONLY = {"fmi2": ["fmi2SetTime", "fmi2EnterEventMode", "fmi2EnterContinuousTimeMode", "fmi2GetDerivatives"],
           "fmi3": ["fmi3SetTime", "fmi3EnterContinuousTimeMode", "fmi3GetContinuousStateDerivatives",
                    "fmi3GetNumberOfContinuousStates"]}
CS_ONLY = {"fmi2": ["fmi2DoStep", "fmi2SetRealInputDerivatives", "fmi2GetRealStatus", "fmi2CancelStep"],
           "fmi3": ["fmi3DoStep", "fmi3EnterStepMode", "fmi3GetOutputDerivatives"]}


def _call_any(inst, function: str) -> int:
    buf = (ctypes.c_double * 6)()
    vr = (ctypes.c_uint * 1)(12)
    flags = [ctypes.c_bool() for _ in range(3)]
    args = {
        "SetTime": (ctypes.c_double(0.1),), "EnterEventMode": (), "EnterContinuousTimeMode": (),
        "GetDerivatives": (buf, 6), "GetContinuousStateDerivatives": (buf, 6),
        "GetNumberOfContinuousStates": (ctypes.byref(ctypes.c_size_t()),),
        "DoStep": ((ctypes.c_double(0.0), ctypes.c_double(0.01), 1) if inst.version == "fmi2"
                   else (ctypes.c_double(0.0), ctypes.c_double(0.01), True, *map(ctypes.byref, flags),
                         ctypes.byref(ctypes.c_double()))),
        "SetRealInputDerivatives": (vr, 1, (ctypes.c_int * 1)(1), buf),
        "GetRealStatus": (H.LAST_SUCCESSFUL_TIME, ctypes.byref(ctypes.c_double())),
        "CancelStep": (), "EnterStepMode": (), "GetOutputDerivatives": (vr, 1, (ctypes.c_int * 1)(1), buf, 1),
    }[function[4:]]
    return inst.call(function, *args)


@pytest.mark.parametrize("version", H.VERSIONS)
def test_functions_of_the_other_interface_are_refused(version):
    with H.make_instance(version, "cs", "cs", logging_on=True) as cs:
        cs.start()
        for function in ME_ONLY[version]:
            assert _call_any(cs, function) == ERROR
            assert "Model Exchange function" in cs.last_error() and function in cs.last_error()
            cs.call(f"{version}Reset")
            cs.start()
    with H.make_instance(version, "me", "me", logging_on=True) as me:
        me.start()
        for function in CS_ONLY[version]:
            assert _call_any(me, function) == ERROR
            assert "Co-Simulation function" in me.last_error()
            me.call(f"{version}Reset")
            me.start()


@pytest.mark.parametrize("version", H.VERSIONS)
@pytest.mark.parametrize("t,h,fragment", [
    (0.0, 0.0, "the step > 0"), (0.0, -0.1, "the step > 0"), (0.0, float("nan"), "finite"),
    (float("inf"), 0.1, "finite"), (0.5, 0.1, "but the FMU is at t = 0"),
    (0.0, 1e6, "more than 100000000 substeps"),
])
def test_bad_step_arguments(version, t, h, fragment):
    with H.make_instance(version, "cs", "bad", logging_on=True) as inst:
        inst.set(cs_max_step=1e-3)
        inst.start()
        assert inst.do_step(t, h)[0] == ERROR
        assert fragment in inst.last_error()


@pytest.mark.parametrize("version", H.VERSIONS)
def test_step_before_initialization_and_past_stop_time(version):
    with H.make_instance(version, "cs", "seq", logging_on=True) as inst:
        assert inst.do_step(0.0, 0.01)[0] == ERROR and "Illegal call sequence" in inst.last_error()
        inst.call(f"{version}Reset")
        if version == "fmi2":
            assert inst.call("fmi2SetupExperiment", 0, 0.0, 0.0, 1, 0.05) == OK
            assert inst.call("fmi2EnterInitializationMode") == OK
        else:
            assert inst.call("fmi3EnterInitializationMode", False, 0.0, 0.0, True, 0.05) == OK
        assert inst.call(f"{version}ExitInitializationMode") == OK
        assert inst.do_step(0.0, 0.05)[0] == OK
        assert inst.do_step(0.05, 0.01)[0] == ERROR and "stopTime" in inst.last_error()


def test_fmi2_input_derivative_checks():
    with H.make_instance("fmi2", "cs", "der", logging_on=True) as inst:
        inst.start()
        one = (ctypes.c_uint * 1)(VR["f1"])
        val = (ctypes.c_double * 1)(1.0)
        assert inst.call("fmi2SetRealInputDerivatives", one, 1, (ctypes.c_int * 1)(2), val) == ERROR
        assert "order 1" in inst.last_error()
        for name, fragment in [("phi", "is not an input"), ("tau_phi", "is not an input"), ("Ix", "is not an input")]:
            inst.call("fmi2Reset")
            inst.start()
            assert inst.set_input_derivatives([VR[name]], [1.0]) == ERROR and fragment in inst.last_error()
        inst.call("fmi2Reset")
        inst.start()
        assert inst.set_input_derivatives([VR["h_psi"]], [float("nan")]) == ERROR
        assert "h_psi" in inst.last_error() and "not a finite number" in inst.last_error()
        inst.call("fmi2Reset")
        inst.start()
        assert inst.call("fmi2SetRealInputDerivatives", one, 1, None, val) == ERROR and "order" in inst.last_error()
        inst.call("fmi2Reset")
        inst.start()
        assert inst.call("fmi2GetRealOutputDerivatives", one, 1, (ctypes.c_int * 1)(1), val) == ERROR
        assert "maxOutputDerivativeOrder = 0" in inst.last_error()


def test_fmi2_status_queries():
    with H.make_instance("fmi2", "cs", "status") as inst:
        inst.start()
        assert inst.do_step(0.0, 0.01)[0] == OK
        real, boolean = ctypes.c_double(), ctypes.c_int(1)
        assert inst.call("fmi2GetRealStatus", H.LAST_SUCCESSFUL_TIME, ctypes.byref(real)) == OK and real.value == 0.01
        assert inst.call("fmi2GetBooleanStatus", H.TERMINATED, ctypes.byref(boolean)) == OK and boolean.value == 0
        status = ctypes.c_int()
        assert inst.call("fmi2GetStatus", H.DO_STEP_STATUS, ctypes.byref(status)) == DISCARD
        assert "never asynchronous" in inst.callbacks.messages[-1]
        assert inst.call("fmi2GetRealStatus", H.TERMINATED, ctypes.byref(real)) == DISCARD
        assert inst.call("fmi2GetStringStatus", H.PENDING_STATUS, ctypes.byref(ctypes.c_char_p())) == DISCARD
        assert inst.call("fmi2GetIntegerStatus", H.DO_STEP_STATUS, ctypes.byref(ctypes.c_int())) == DISCARD
        assert inst.call("fmi2GetRealStatus", H.LAST_SUCCESSFUL_TIME, None) == ERROR
        assert inst.call("fmi2CancelStep") == ERROR and "Illegal call sequence" in inst.last_error()


def test_fmi3_do_step_null_outputs():
    with H.make_instance("fmi3", "cs", "null") as inst:
        inst.start()
        flags = [ctypes.c_bool() for _ in range(3)]
        last = ctypes.c_double()
        args = [*map(ctypes.byref, flags), ctypes.byref(last)]
        for i, name in enumerate(["eventHandlingNeeded", "terminateSimulation", "earlyReturn", "lastSuccessfulTime"]):
            bad = list(args)
            bad[i] = None
            assert inst.call("fmi3DoStep", ctypes.c_double(0.0), ctypes.c_double(0.01), True, *bad) == ERROR
            assert name in inst.last_error() and "NULL" in inst.last_error()
            inst.call("fmi3Reset")
            inst.start()


def test_fmi3_event_mode_in_co_simulation():
    """eventModeUsed: Exit -> Event Mode, EnterStepMode, EnterEventMode from Step Mode, back again."""
    with H.make_instance("fmi3", "cs", "events", event_mode_used=True) as inst:
        inst.initialize()
        assert inst.do_step(0.0, 0.01)[0] == ERROR and "Event Mode" in inst.last_error()
        inst.call("fmi3Reset")
        inst.initialize()
        assert inst.call("fmi3EnterStepMode") == OK
        assert inst.do_step(0.0, 0.01)[0] == OK
        assert inst.call("fmi3EnterEventMode") == OK
        assert inst.set(f1=2.0) == OK
        assert inst.call("fmi3EnterStepMode") == OK
        assert inst.do_step(0.01, 0.01)[0] == OK
    with H.make_instance("fmi3", "cs", "noevents") as inst:
        inst.start()
        assert inst.call("fmi3EnterEventMode") == ERROR and "eventModeUsed" in inst.last_error()


@pytest.mark.parametrize("version", H.VERSIONS)
def test_time_is_readable_but_not_settable(version):
    with H.make_instance(version, "cs", "time", logging_on=True) as inst:
        assert inst.set(time=1.0) == ERROR and "independent variable" in inst.last_error()
        inst.call(f"{version}Reset")
        inst.start(start_time=2.5)
        assert inst.get("time") == [2.5]
        inst.do_step(2.5, 0.5)
        assert inst.get("time") == [3.0]

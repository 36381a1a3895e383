"""The co-simulation master against independent integrations of the same FMU, and its failure modes."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from trirotor.analysis.evaluate import evaluate
from trirotor.sim.master import COLUMNS, Simulator
from trirotor.spec.scenario import load_scenario, parse_scenario
from trirotor.spec.signals import BuildContext

ROOT = Path(__file__).resolve().parents[1]
REQUIRED_COLUMNS = (
    "time, phi, theta, psi, phi_dot, theta_dot, psi_dot, phi_ref, theta_ref, psi_ref, tau_phi, "
    "tau_theta, tau_psi, f1, f2, f3, h_phi, h_theta, h_psi, tau_d_phi, tau_d_theta, tau_d_psi, "
    "h_hat_phi, h_hat_theta, h_hat_psi, S_phi, S_theta, S_psi"
).split(", ")


@pytest.fixture(scope="module")
def sim():
    with Simulator() as s:
        yield s


def scenario(text: str, tmp_path: Path | None = None):
    import tomllib

    data = tomllib.loads(textwrap.dedent(text))
    return parse_scenario(data, (tmp_path or Path.cwd()) / "inline.toml")


OPEN_LOOP = """
kind = "trirotor.scenario"
duration = 2.0
Ts = 0.01
[initial]
phi = 0.3
theta = -0.2
psi = 0.1
phi_dot = 0.5
theta_dot = -0.3
psi_dot = 0.2
[plant]
alpha = 0.6
[controller]
type = "none"
[disturbance.h_phi]
type = "constant"
value = 0.4
[disturbance.h_psi]
type = "constant"
value = -0.3
[disturbance.tau_d_theta]
type = "constant"
value = 0.02
[solver]
substeps = 2
"""


def test_columns_start_with_the_required_ones() -> None:
    assert list(COLUMNS[: len(REQUIRED_COLUMNS)]) == REQUIRED_COLUMNS


def test_zero_control_matches_open_loop_cvode(sim: Simulator) -> None:
    """Master (zero control, RK4) against fmpy.simulate_fmu (CVode) of the same FMU, constant inputs."""
    import fmpy

    sc = scenario(OPEN_LOOP)
    res = sim.run(sc)
    assert res.status == "ok", res.message
    start = {"phi": 0.3, "theta": -0.2, "psi": 0.1, "phi_dot": 0.5, "theta_dot": -0.3, "psi_dot": 0.2,
             "alpha": 0.6, "h_phi": 0.4, "h_psi": -0.3, "tau_d_theta": 0.02}
    ref = fmpy.simulate_fmu(str(sim.plant.fmu_path), start_time=0.0, stop_time=2.0, solver="CVode",
                            relative_tolerance=1e-11, output_interval=0.01, start_values=start,
                            output=["phi", "theta", "psi"])
    for axis in ("phi", "theta", "psi"):
        ours = res.column(axis)
        theirs = np.interp(res.column("time"), ref["time"], ref[axis])
        assert np.max(np.abs(ours - theirs)) < 1e-7, axis
    assert np.all(res.column("tau_phi") == 0.0) and np.all(res.column("f1") == 0.0)


def test_time_varying_disturbance_against_scipy(sim: Simulator) -> None:
    """Disturbances are evaluated at every RK4 stage: compare with one adaptive solve of the FMU."""
    from scipy.integrate import solve_ivp

    text = OPEN_LOOP.replace('type = "constant"\nvalue = 0.4', 'type = "sine"\namplitude = 2.0\nfrequency = 3.0')
    sc = scenario(text)
    res = sim.run(sc)
    assert res.status == "ok", res.message
    h = sc.disturbance["h_phi"].build(BuildContext(duration=3.0))
    plant = sim.plant
    plant.configure({}, sc.initial.as_tuple(), {"alpha": 0.6, "h_phi": 0.0, "h_psi": -0.3, "tau_d_theta": 0.02})

    # States go through fmi2SetContinuousStates in continuous-time mode, as in any ME solver.
    def rhs_me(t, x):
        plant.set_time(t)
        plant.set_reals(["h_phi"], [h.value(t)])
        return plant.derivatives_at(list(x))

    x0 = plant.states()  # the attitude, then whatever actuator states the FMU has
    sol = solve_ivp(rhs_me, (0.0, 2.0), x0, method="DOP853", rtol=1e-12,
                    atol=1e-12, t_eval=res.column("time"))
    for i, axis in enumerate(("phi", "theta", "psi")):
        assert np.max(np.abs(res.column(axis) - sol.y[i])) < 1e-7, axis


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper_stabilization", "paper_tracking"])
def test_rk4_default_within_1e_6_of_adaptive(sim: Simulator, name: str) -> None:
    sc = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    fixed = sim.run(sc)
    adaptive = sim.run(sc.model_copy(update={"solver": sc.solver.model_copy(update={"method": "scipy"})}))
    assert fixed.status == adaptive.status == "ok"
    for axis in ("phi", "theta", "psi"):
        err = np.max(np.abs(fixed.column(axis) - adaptive.column(axis)))
        assert err < 1e-6, f"{name} {axis}: {err:.3g} rad"


@pytest.mark.parametrize("name", ["paper_stabilization", "paper_tracking"])
def test_paper_scenarios_pass_and_respect_bound_17(sim: Simulator, name: str) -> None:
    sc = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    res = evaluate(sim, sc)
    assert res.status == "ok", res.message
    assert res.passed, [v for v in res.verdicts if not v.passed]
    for axis in ("phi", "theta", "psi"):
        m = res.metrics[axis]
        assert m["reaching_time"] is not None and m["reaching_bound"] is not None
        assert m["reaching_time"] <= m["reaching_bound"] + sc.Ts, (axis, m)


def test_reset_between_runs_gives_identical_results(sim: Simulator) -> None:
    sc = load_scenario(ROOT / "scenarios" / "paper_stabilization.toml")
    sc = sc.model_copy(update={"duration": 0.5})
    a, b = sim.run(sc), sim.run(sc)
    assert np.array_equal(a.data, b.data)


def test_fmu_error_status_carries_the_fmu_message(sim: Simulator) -> None:
    sc = scenario(OPEN_LOOP.replace("[plant]", "[plant]\npitch_limit = 0.25"))
    res = evaluate(sim, sc)
    assert res.status == "fmu-error"
    assert "pitch" in res.message.lower() or "singular" in res.message.lower(), res.message
    assert "fmi2Error (3)" in res.message, res.message  # the status the call really returned
    assert not res.passed


def test_fmu_error_mid_run_reports_time(sim: Simulator) -> None:
    # theta starts at -0.2 and is pushed past the 0.4 rad limit by a large constant torque.
    text = OPEN_LOOP.replace("[plant]", "[plant]\npitch_limit = 0.4").replace("value = 0.02", "value = -2.0")
    res = sim.run(scenario(text))
    assert res.status == "fmu-error", res.message
    assert "t=" in res.message
    assert 0.0 < res.t_end < 2.0
    assert res.data.shape[0] >= 2  # what ran is kept


def test_divergence_is_a_status_not_an_exception(sim: Simulator) -> None:
    text = OPEN_LOOP.replace("value = 0.4", "value = 5000.0")
    res = sim.run(scenario(text))
    assert res.status == "diverged"
    assert "t=" in res.message and res.t_end < 2.0
    assert np.all(np.isfinite(res.data[:, 1:7]))  # only finite states are recorded


def test_thrust_limits_are_applied_and_reported(sim: Simulator) -> None:
    sc = load_scenario(ROOT / "scenarios" / "paper_stabilization.toml")
    sc = sc.model_copy(update={"duration": 0.3, "actuation": sc.actuation.model_copy(
        update={"f_min": -0.5, "f_max": 0.5})})
    res = sim.run(sc)
    assert res.status == "ok"
    f = res.data[:, [COLUMNS.index(n) for n in ("f1", "f2", "f3")]]
    assert f.min() >= -0.5 - 1e-12 and f.max() <= 0.5 + 1e-12
    assert np.isclose(np.abs(f).max(), 0.5)  # saturation was active


def test_torque_mode_applies_torques_directly(sim: Simulator) -> None:
    sc = load_scenario(ROOT / "scenarios" / "paper_stabilization.toml")
    sc = sc.model_copy(update={"duration": 3.0, "actuation": sc.actuation.model_copy(update={"mode": "torque"})})
    res = sim.run(sc)
    assert res.status == "ok"
    assert np.all(np.isnan(res.column("f1")))
    assert max(abs(res.column(a)[-1]) for a in ("phi", "theta", "psi")) < 0.05


def test_a_failed_run_does_not_spoil_the_next(sim: Simulator) -> None:
    bad = sim.run(scenario(OPEN_LOOP.replace("[plant]", "[plant]\npitch_limit = 0.1")))
    assert bad.status == "fmu-error"
    good = sim.run(scenario(OPEN_LOOP))
    assert good.status == "ok", good.message


def test_two_simulators_keep_their_own_logs() -> None:
    with Simulator() as a, Simulator() as b:
        ra = a.run(scenario(OPEN_LOOP.replace("[plant]", "[plant]\npitch_limit = 0.1")))
        rb = b.run(scenario(OPEN_LOOP))
        assert ra.status == "fmu-error" and rb.status == "ok"
        assert any("pitch" in line.lower() or "singular" in line.lower() for line in a.plant.log)
        assert not any("singular" in line.lower() for line in b.plant.log)


def test_table_reference_resolves_against_the_scenario_folder(sim: Simulator, tmp_path: Path) -> None:
    (tmp_path / "data").mkdir()
    t = np.arange(0, 2.001, 0.05)
    rows = "\n".join(f"{a:.6f},{0.1 * np.sin(np.pi * a):.9f}" for a in t)
    (tmp_path / "data" / "roll.csv").write_text("time,value\n" + rows + "\n")
    p = tmp_path / "tab.toml"
    p.write_text(textwrap.dedent("""
        kind = "trirotor.scenario"
        duration = 2.0
        Ts = 0.003
        [controller]
        type = "smc_tde"
        [reference.phi]
        type = "table"
        file = "data/roll.csv"
        interpolation = "cubic"
    """))
    res = sim.run(load_scenario(p))
    assert res.status == "ok", res.message
    ref, tt = res.column("phi_ref"), res.column("time")
    inside = tt <= 2.0  # the last sample, t = 2.001 s, is past the table: the end value holds
    assert np.max(np.abs(ref - 0.1 * np.sin(np.pi * tt))[inside]) < 1e-6
    assert ref[-1] == pytest.approx(0.1 * np.sin(np.pi * 2.0), abs=1e-9)
    late = res.column("time") > 1.0
    assert np.max(np.abs(res.column("phi") - ref)[late]) < 1e-3


def test_completed_integrator_step_path_gives_the_same_result(sim: Simulator) -> None:
    """An FMU that needs fmi2CompletedIntegratorStep gets it after every step; results unchanged."""
    sc = load_scenario(ROOT / "scenarios" / "paper_tracking.toml").model_copy(update={"duration": 0.5})
    plain = sim.run(sc)
    sim.plant.needs_completed_integrator_step = True
    try:
        with_calls = sim.run(sc)
    finally:
        sim.plant.needs_completed_integrator_step = False
    assert with_calls.status == "ok", with_calls.message
    assert np.array_equal(plain.data, with_calls.data)


def test_inert_actuator_states_left_out_of_rk4_change_nothing(sim, monkeypatch) -> None:
    """With tau_motor = tau_servo = 0 (the default) the 4 actuator states of our plant are inert and
    RK4 advances the 6 attitude states only; advancing all 10 (as before) gives the same columns bit
    for bit, and a real motor lag keeps all 10 states in the integration."""
    import gc

    sc = load_scenario(ROOT / "scenarios" / "paper_tracking.toml")
    plant = sim.plant_for(sc)
    fast = sim.run(sc)
    assert plant.active_states() == 6 and plant.nx == 10
    assert gc.isenabled()  # the loop's pause of the collector is undone
    monkeypatch.setattr(type(plant), "active_states", lambda self: self.nx)
    full = sim.run(sc)
    monkeypatch.undo()
    assert fast.status == full.status == "ok"
    assert np.array_equal(fast.data, full.data, equal_nan=True)
    lag = load_scenario(ROOT / "scenarios" / "motor_lag_20ms.toml")
    assert sim.run(lag).status == "ok" and sim.plant_for(lag).active_states() == 10

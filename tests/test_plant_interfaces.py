"""The master drives either FMU (FMI 2.0 or 3.0) through Model Exchange or the FMU's own
Co-Simulation step, with the same results where the standard lets them be the same."""

from __future__ import annotations

import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

from trirotor.sim.master import Simulator
from trirotor.spec.scenario import ScenarioError, is_scenario_file, load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted(p for p in (ROOT / "scenarios").glob("*.toml") if is_scenario_file(p))


@pytest.fixture(scope="module")
def sim():
    with Simulator() as s:
        yield s


def variant(path: Path, fmu: str, method: str | None = None, edit=None):
    d = tomllib.loads(path.read_text())
    d.setdefault("plant", {})["fmu"] = fmu
    if method:
        d.setdefault("solver", {})["method"] = method
    if edit:
        edit(d)
    return parse_scenario(d, path)


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_fmi3_equals_fmi2_bit_for_bit(sim: Simulator, path: Path) -> None:
    ref = np.load(ROOT / "tests" / "reference" / f"{path.stem}.npz")
    res = sim.run(variant(path, "fmi3"))
    assert res.status == str(ref["status"]), res.message
    for i, name in enumerate(res.columns):
        if name in ref.files:
            assert np.array_equal(res.data[:, i], ref[name], equal_nan=True), name


def constant_disturbances(d: dict) -> None:
    d["disturbance"] = {n: {"type": "constant", "value": v} for n, v in
                        (("h_phi", 1.5), ("h_theta", -1.0), ("h_psi", 2.0))}


@pytest.mark.parametrize("fmu", ["fmi2", "fmi3"])
def test_co_simulation_at_Ts_equals_the_masters_rk4_with_held_inputs(sim: Simulator, fmu: str) -> None:
    """With inputs that do not change within a step, the FMU's internal RK4 (one substep of Ts,
    cs_max_step = 5 ms) and the master's RK4 perform the same operations: identical columns."""
    path = ROOT / "scenarios" / "paper_tracking.toml"
    me = sim.run(variant(path, "fmi2", edit=constant_disturbances))
    cs = sim.run(variant(path, fmu, "fmu", edit=constant_disturbances))
    assert me.status == cs.status == "ok", cs.message
    assert np.array_equal(me.data, cs.data, equal_nan=True)


OPEN_LOOP = """
kind = "trirotor.scenario"
duration = 2.0
Ts = 0.003
[initial]
phi = 0.3
theta = -0.2
phi_dot = 0.5
[controller]
type = "none"
[disturbance.h_phi]
type = "sine"
amplitude = 3.0
frequency = 0.25
[disturbance.h_psi]
type = "sine"
amplitude = 2.5
frequency = 0.2
phase = 1.5707963267948966
{solver}
"""


@pytest.mark.parametrize("fmu, bound", [("fmi2", 4e-5), ("fmi3", 2e-2)])
def test_time_varying_disturbances_in_co_simulation(sim: Simulator, fmu: str, bound: float) -> None:
    """The master evaluates h(t) at every RK4 stage; a Co-Simulation FMU gets it once per step:
    FMI 2.0 with its first derivative (linear within the step: a second-order error), FMI 3.0 held
    (first order). Open loop over 2 s, largest state difference: 1.2e-5 (FMI 2.0) and 7.0e-3
    (FMI 3.0); the bounds are ~3x those."""
    def scenario(solver: str, plant: str = ""):
        text = OPEN_LOOP.format(solver=solver) + plant
        return parse_scenario(tomllib.loads(textwrap.dedent(text)), Path("open.toml"))

    me = sim.run(scenario(""))
    cs = sim.run(scenario('[solver]\nmethod = "fmu"', f'[plant]\nfmu = "{fmu}"\n'))
    assert cs.status == "ok", cs.message
    diff = np.max(np.abs(me.data[:, 1:7] - cs.data[:, 1:7]))
    assert 0 < diff < bound, diff


def test_the_pitch_limit_ends_a_co_simulation_run_with_the_last_successful_time(sim: Simulator) -> None:
    text = OPEN_LOOP.format(solver='[solver]\nmethod = "fmu"') + "[plant]\npitch_limit = 0.4\n"
    text = text.replace("phi_dot = 0.5", "theta_dot = -1.0")
    res = sim.run(parse_scenario(tomllib.loads(textwrap.dedent(text)), Path("pitch.toml")))
    assert res.status == "fmu-error"
    assert "ended early at fmi2LastSuccessfulTime" in res.message, res.message
    t_last = float(res.message.split("fmi2LastSuccessfulTime = ")[1].split(" s")[0])
    assert res.t_end <= t_last < res.t_end + 0.003


def test_a_plant_fmu_path_must_exist(tmp_path: Path) -> None:
    p = tmp_path / "x.toml"
    p.write_text(textwrap.dedent(OPEN_LOOP.format(solver="")) + '[plant]\nfmu = "mine.fmu"\n')
    with pytest.raises(ScenarioError, match="plant.fmu: file not found"):
        load_scenario(p)
    p.write_text(textwrap.dedent(OPEN_LOOP.format(solver="")) + '[plant]\nfmu = "fmi4"\n')
    with pytest.raises(ScenarioError, match="must be 'fmi2', 'fmi3' or the path of an .fmu file"):
        load_scenario(p)


def test_plant_fmu_is_one_thin_adapter_per_version_and_interface() -> None:
    """PlantFMU(path, interface) gives the adapter of the FMU's FMI version and the interface (as
    fmpy's FMU2Model/FMU2Slave); no condition in plant.py tests the version or the interface."""
    import ast
    import inspect

    from trirotor.fmi import plant as P
    from trirotor.fmi.fmu_build import ensure_fmu

    expected = {("fmi2", "me"): P.Fmi2ModelExchange, ("fmi2", "cs"): P.Fmi2CoSimulation,
                ("fmi3", "me"): P.Fmi3ModelExchange, ("fmi3", "cs"): P.Fmi3CoSimulation}
    for (variant, interface), cls in expected.items():
        with P.open_plant(ensure_fmu(variant), interface=interface) as plant:
            assert type(plant) is cls and isinstance(plant, P.PlantFMU)
            assert (plant.fmi3, plant.interface) == (variant == "fmi3", interface)
    with pytest.raises(P.FmuUnavailable, match="interface must be 'me'.*'cs'"):
        P.open_plant(ensure_fmu("fmi2"), interface="model-exchange")
    tests = [node.test for node in ast.walk(ast.parse(inspect.getsource(P)))
             if isinstance(node, (ast.If, ast.IfExp, ast.While))]
    words = {n.attr if isinstance(n, ast.Attribute) else getattr(n, "id", None)
             for t in tests for n in ast.walk(t)}
    assert not words & {"fmi3", "interface", "fmiVersion", "PREFIX"}, words & {"fmi3", "interface", "fmiVersion"}

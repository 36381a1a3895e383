"""[controller] type = "fmu": the controller FMU (FMI 2.0 or 3.0) in the loop records the pinned
columns of the paper's controller; a wrong mapping is bad input naming the field."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from trirotor.errors import BadInput
from trirotor.analysis.evaluate import evaluate
from trirotor.sim.master import Simulator
from trirotor.spec.scenario import ScenarioError, parse_scenario

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def sim():
    with Simulator() as s:
        yield s


def as_fmu_controller(name: str, **extra):
    path = ROOT / "scenarios" / f"{name}.toml"
    d = tomllib.loads(path.read_text())
    c = d["controller"]
    params = {"lam_phi": c.get("lam", 10.0), "lam_theta": c.get("lam", 10.0), "lam_psi": c.get("lam", 10.0),
              "K_phi": c.get("K", 2.0), "K_theta": c.get("K", 2.0), "K_psi": c.get("K", 2.0),
              "delay_samples": round(c.get("L", d["Ts"]) / d["Ts"])}
    d["controller"] = {"type": "fmu", "params": params, **extra}
    return parse_scenario(d, path)


@pytest.mark.parametrize("fmi_version", ["2.0", "3.0"])
@pytest.mark.parametrize("name", ["paper_stabilization", "paper_tracking"])
def test_the_controller_fmu_in_the_loop_gives_the_pinned_columns(sim: Simulator, name: str, fmi_version: str) -> None:
    res = evaluate(sim, as_fmu_controller(name, fmi_version=fmi_version))
    ref = np.load(ROOT / "tests" / "reference" / f"{name}.npz")
    assert res.status == "ok", res.message
    for i, col in enumerate(res.columns):
        if col in ref.files:
            assert np.array_equal(res.data[:, i], ref[col], equal_nan=True), col
    # reaching_margin needs K and the bound (17), which an FMU's parameters do not tell the metrics
    assert all(v.passed for v in res.verdicts if v.metric != "reaching_margin")


def test_a_bad_mapping_is_bad_input(sim: Simulator) -> None:
    with pytest.raises(BadInput, match="controller.mapping"):
        evaluate(sim, as_fmu_controller("paper_tracking", mapping={"phi": "no_such_input"}))


def test_a_missing_controller_fmu_is_found_at_load() -> None:
    with pytest.raises(ScenarioError, match="controller.path: file not found"):
        as_fmu_controller("paper_tracking", path="nowhere/ctl.fmu")


def test_the_fmi3_fmu_refuses_a_bad_parameter_with_its_log_line(sim: Simulator) -> None:
    with pytest.raises(BadInput, match=r"controller.params: .*fmi3SetFloat64: K_phi \(vr 33\) = 0 refused: must be > 0"):
        evaluate(sim, as_fmu_controller("paper_tracking", fmi_version="3.0", params={"K_phi": 0.0}))


def test_the_fmi3_fmu_reports_a_failed_call_as_a_controller_error(sim: Simulator) -> None:
    """theta = 1.53 rad, past the FMU's Euler-singularity guard (cos 1.53 < cos_theta_min = 0.05) and
    inside the plant's pitch limit: the FMU's getter refuses (fmi3GetFloat64, Error) and the
    run ends with controller-error, the FMU's message in it."""
    sc = as_fmu_controller("paper_stabilization", fmi_version="3.0")
    sc = sc.model_copy(update={"initial": sc.initial.model_copy(update={"theta": 1.53})})
    res = sim.run(sc)
    assert res.status == "controller-error" and "fmi3GetFloat64" in res.message and "cos_theta_min" in res.message

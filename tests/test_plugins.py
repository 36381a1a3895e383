"""Controllers from outside: the protocol, the shipped PD plugin example, and every way a plugin can be wrong."""

from __future__ import annotations

import json
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pytest

from trirotor.app.cli import main
from trirotor.analysis.evaluate import evaluate
from trirotor.sim.master import Simulator
from trirotor.spec.scenario import ScenarioError, load_scenario
from trirotor.spec.sweep_spec import load_sweep, plan_runs

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "pd_controller"


@pytest.fixture(scope="module")
def sim():
    with Simulator() as s:
        yield s


@pytest.fixture()
def example(tmp_path: Path) -> Path:
    """A copy of the example folder, so that tests can edit the scenario next to its module."""
    dest = tmp_path / "pd"
    shutil.copytree(EXAMPLE, dest, ignore=shutil.ignore_patterns("__pycache__"))
    return dest


def edit(path: Path, old: str, new: str) -> Path:
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new))
    return path


def test_the_example_passes_and_records_its_telemetry(tmp_path: Path, capsys) -> None:
    assert main(["run", str(EXAMPLE / "pd_tracking.toml"), "-o", str(tmp_path), "--no-figures"]) == 0
    out = tmp_path / "pd_tracking"
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[-3:] == ["e_phi", "e_theta", "e_psi"]
    summary = json.loads((out / "metrics.json").read_text())
    assert summary["passed"] is True and summary["status"] == "ok"


def test_telemetry_columns_hold_data_and_missing_ones_are_empty(sim: Simulator) -> None:
    res = evaluate(sim, load_scenario(EXAMPLE / "pd_tracking.toml"))
    assert res.passed, res.verdicts
    e = res.column("e_phi")
    assert np.allclose(e, res.column("phi") - res.column("phi_ref"))
    for name in ("h_hat_phi", "S_psi"):  # PdFeedforward declares neither: no data, not zero
        assert np.all(np.isnan(res.column(name))), name


def test_low_gains_fail_the_criteria(example: Path, tmp_path: Path) -> None:
    edit(example / "pd_tracking.toml", "kp = 25.0", "kp = 1.0")
    assert main(["run", str(example / "pd_tracking.toml"), "-o", str(tmp_path), "--no-figures"]) == 1


PLUGIN = '''
class Boom:
    output = "torque"
    telemetry = ()
    def __init__(self, *, Ts, at=0.5):
        self.at = at
    def reset(self):
        pass
    def report_applied(self, tau):
        pass
    def step(self, t, x1, x2, x1d, x2d, x2d_dot):
        if t >= self.at:
            raise ZeroDivisionError("the plugin's own bug")
        return (0.0, 0.0, 0.0)

class NotFinite(Boom):
    def step(self, t, x1, x2, x1d, x2d, x2d_dot):
        return (0.0, float("nan") if t > 0.1 else 0.0, 0.0)

class Thrusts(Boom):
    output = "thrust"
    def step(self, t, x1, x2, x1d, x2d, x2d_dot):
        return (0.5, 0.5, 0.0)

class NoStep:
    def reset(self):
        pass
    def report_applied(self, tau):
        pass

class BadOutput(Boom):
    output = "force"

class Strict(Boom):
    def __init__(self, *, Ts, gain=1.0):
        if gain <= 0:
            raise ValueError(f"gain must be > 0, got {gain}")
'''


def plugin_scenario(tmp_path: Path, cls: str, params: str = "", extra: str = "") -> Path:
    (tmp_path / "myplugins.py").write_text(PLUGIN)
    p = tmp_path / "plug.toml"
    p.write_text(textwrap.dedent(f"""
        kind = "trirotor.scenario"
        duration = 1.0
        Ts = 0.01
        {extra}
        [controller]
        type = "python"
        class = "{cls}"
        [controller.params]
        {params}
    """))
    return p


def test_an_exception_inside_step_is_a_controller_error_with_its_time(sim: Simulator, tmp_path: Path) -> None:
    res = evaluate(sim, load_scenario(plugin_scenario(tmp_path, "myplugins:Boom", "at = 0.5")))
    assert res.status == "controller-error"
    assert "ZeroDivisionError: the plugin's own bug" in res.message and "t = 0.5 s" in res.message
    assert res.t_end == pytest.approx(0.49) and not res.passed  # what ran is kept


def test_a_non_finite_command_is_caught_where_it_enters(sim: Simulator, tmp_path: Path) -> None:
    res = evaluate(sim, load_scenario(plugin_scenario(tmp_path, "myplugins:NotFinite")))
    assert res.status == "controller-error" and "non-finite command" in res.message, res.message


def test_a_thrust_controller_drives_the_rotors(sim: Simulator, tmp_path: Path) -> None:
    res = evaluate(sim, load_scenario(plugin_scenario(tmp_path, "myplugins:Thrusts")))
    assert res.status == "ok", res.message
    assert np.all(res.column("f1") == 0.5) and np.all(res.column("tau_phi") == 0.0)
    assert np.allclose(res.column("tau_theta"), -0.275 * 1.0)  # -l1 (f1 + f2), eq. (6)


@pytest.mark.parametrize("cls, params, extra, expected", [
    ("nomodule:Thing", "", "", "controller.class: cannot import 'nomodule'"),
    ("myplugins:Bom", "", "", "controller.class: module 'myplugins' has no class 'Bom' (did you mean 'Boom'?)"),
    ("myplugins.Boom", "", "", "controller.class: 'myplugins.Boom' is not of the form 'package.module:ClassName'"),
    ("myplugins:NoStep", "", "", "controller.class: myplugins:NoStep does not satisfy the controller protocol: no method step"),
    ("myplugins:BadOutput", "", "", "controller.class: myplugins:BadOutput.output = 'force'"),
    ("myplugins:Boom", "speed = 3", "", "controller.params: myplugins:Boom: "),
    ("myplugins:Strict", "gain = -1.0", "", "controller.params: myplugins:Strict: gain must be > 0, got -1.0"),
    ("myplugins:Boom", "Ts = 0.1", "", "controller.params: Ts is the scenario's sample time"),
    ("myplugins:Thrusts", "", '[actuation]\nmode = "torque"', "controller.class: myplugins:Thrusts returns thrusts"),
])
def test_bad_plugins_are_bad_input_naming_the_field(tmp_path: Path, capsys, cls, params, extra, expected) -> None:
    p = plugin_scenario(tmp_path, cls, params, extra)
    with pytest.raises(ScenarioError) as err:
        load_scenario(p)
    assert expected in str(err.value)
    assert main(["check", str(p)]) == 2
    assert expected in capsys.readouterr().err


def test_a_module_that_fails_to_import_is_bad_input(tmp_path: Path) -> None:
    p = plugin_scenario(tmp_path, "broken:Thing")
    (tmp_path / "broken.py").write_text("raise RuntimeError('no import for you')\n")
    with pytest.raises(ScenarioError, match="controller.class: importing 'broken' failed: RuntimeError"):
        load_scenario(p)


def test_a_plugin_from_an_installed_package_gives_the_builtin_controllers_columns(sim: Simulator) -> None:
    """The paper's controller through the plugin path (the installed trirotor_control.baselines
    adapter) records exactly the pinned columns of the builtin smc_tde path on paper_tracking."""
    import tomllib

    from trirotor.spec.scenario import parse_scenario

    path = ROOT / "scenarios" / "paper_tracking.toml"
    data = tomllib.loads(path.read_text())
    c = data["controller"]
    data["controller"] = {"type": "python", "class": "trirotor_control.baselines:SmcTde",
                          "params": {"lam": c["lam"], "K": c["K"], "L": c["L"]}}
    res = sim.run(parse_scenario(data, path))
    ref = np.load(ROOT / "tests" / "reference" / "paper_tracking.npz")
    assert res.status == "ok", res.message
    for i, name in enumerate(res.columns[: len(ref.files) - 1]):
        assert np.array_equal(res.data[:, i], ref[name], equal_nan=True), name


def test_sweeps_vary_plugin_parameters_with_the_same_validation(example: Path) -> None:
    (example / "sweep.toml").write_text(textwrap.dedent("""
        kind = "trirotor.sweep"
        base = "pd_tracking.toml"
        [[dimension]]
        path = "controller.params.kp"
        values = [4.0, 25.0]
    """))
    plans = plan_runs(load_sweep(example / "sweep.toml"))
    assert [p.data["controller"]["params"]["kp"] for p in plans] == [4.0, 25.0]
    (example / "bad.toml").write_text(textwrap.dedent("""
        kind = "trirotor.sweep"
        base = "pd_tracking.toml"
        [[dimension]]
        path = "controller.params.kp"
        values = [-1.0]
    """))
    with pytest.raises(ScenarioError, match="kp must be a positive number"):
        load_sweep(example / "bad.toml")

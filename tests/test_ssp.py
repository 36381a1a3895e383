"""SSP archives: the writer (trirotor.fmi.ssp), `trirotor export-ssp` (trirotor.app.export_ssp)
and the scenario options that give an SSP engine's run its harness equivalent
([actuation] delay_samples / delay_compensation, [solver] hold_inputs). The engines themselves
(libcosim, ecos, fmpy.ssp) run the exports in tests/test_ssp_engines.py.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.ssp.ssd import read_ssd, read_ssv

from trirotor.app.cli import main
from trirotor.app.export_ssp import ExportRefused, engine_equivalent, export_notes, export_ssp
from trirotor.fmi.controller_fmu import ensure_controller_fmu
from trirotor.fmi.fmu_build import ensure_fmu
from trirotor.fmi.plant import FmuFileMissing
from trirotor.fmi.ssp import PARAMETER_SET, SspComponent, SspConnection, SspError, fmpy_parameter_set, write_ssp
from trirotor.sim.master import Simulator
from trirotor.sim.native_engine import unsupported
from trirotor.sim.schedule import sample_inputs
from trirotor.spec.scenario import ScenarioError, load_scenario, parse_scenario
from trirotor_control import SmcTdeController, torques_to_thrusts

ROOT = Path(__file__).resolve().parents[1]
STATES = ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")
AXES = ("phi", "theta", "psi")


def scenario(name: str, drop_criteria: bool = True, **sections) -> "object":
    """A shipped scenario with sections updated (``actuation={"delay_samples": 1}``)."""
    path = ROOT / "scenarios" / f"{name}.toml"
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    if drop_criteria:
        data.pop("criteria", None)
    for key, value in sections.items():
        if isinstance(value, dict) and "type" not in value:  # a section with a type is replaced
            data.setdefault(key, {}).update(value)
        else:
            data[key] = value
    return parse_scenario(data, path)


def constant_case(**actuation):
    """paper_stabilization's start, a constant reference and constant disturbances: nothing for a
    signal source to play."""
    data = tomllib.loads((ROOT / "scenarios" / "paper_stabilization.toml").read_text(encoding="utf-8"))
    data.pop("criteria", None)
    data.pop("metrics", None)
    data.update(name="constant_case", duration=3.0, reference={"phi": {"type": "constant", "value": 0.1}},
                disturbance={"h_theta": {"type": "constant", "value": 1.0},
                             "tau_d_psi": {"type": "constant", "value": 0.2}},
                actuation={"delay_samples": 1, "delay_compensation": True, **actuation})
    return parse_scenario(data, ROOT / "scenarios" / "constant_case.toml")


# ---- the writer ---------------------------------------------------------------------------------


def _closed_loop(tmp: Path, **values) -> tuple[list[SspComponent], list[SspConnection]]:
    comps = [SspComponent("controller", ensure_controller_fmu(), STATES, ("f1", "f2", "f3"), {"Ts": 0.003, **values}),
             SspComponent("plant", ensure_fmu("fmi2"), ("f1", "f2", "f3"), STATES, {"phi": 0.1, "h_theta": 1.0})]
    wires = [SspConnection("plant", s, "controller", s) for s in STATES]
    wires += [SspConnection("controller", f, "plant", f) for f in ("f1", "f2", "f3")]
    return comps, wires


def test_the_archive_binds_each_components_values_at_component_level(tmp_path: Path) -> None:
    comps, wires = _closed_loop(tmp_path, switching="tanh", phi_b=0.05, use_tde=False, delay_samples=2)
    path = write_ssp(tmp_path / "x.ssp", "X", comps, wires, stop_time=1.0, step_size=0.003)
    with zipfile.ZipFile(path) as zf:
        assert sorted(zf.namelist()) == ["SystemStructure.ssd", "resources/SmcTdeController.fmu",
                                         "resources/TriRotorAttitude.fmu", "resources/controller.ssv",
                                         "resources/plant.ssv"]
        assert zf.read("resources/SmcTdeController.fmu") == ensure_controller_fmu().read_bytes()
        assert b"org.open-simulation-platform" in zf.read("SystemStructure.ssd")
    ssd = read_ssd(str(path), validate=True)  # the SSP 1.0 schema fmpy ships
    assert ssd.system.parameterBindings == []  # none at system level: libcosim and ecos ignore those
    by_name = {e.name: e for e in ssd.system.elements}
    for name in ("controller", "plant"):
        (binding,) = by_name[name].parameterBindings
        assert binding.source == f"resources/{name}.ssv"
        params = read_ssv(str(path), resource=f"resources/{name}.ssv", validate=True)
        assert params.name == PARAMETER_SET
    ctl = {p.name: (p.type, p.value) for p in read_ssv(str(path), resource="resources/controller.ssv").parameters}
    # typed from the model description: the Enumeration by its item's value, the Boolean as a literal
    assert ctl == {"Ts": ("Real", "0.003"), "switching": ("Integer", "3"), "phi_b": ("Real", "0.05"),
                   "use_tde": ("Boolean", "false"), "delay_samples": ("Integer", "2")}
    merged = {p.name: p.value for p in fmpy_parameter_set(path).parameters}
    assert merged["plant.phi"] == "0.1" and merged["controller.switching"] == "3"


@pytest.mark.parametrize("index, field, value, message", [
    (0, "inputs", ("phi", "nope"), "no input 'nope'"),
    (1, "outputs", ("phi", "f1"), "no output 'f1'"),
    (1, "values", {"Ixx": 1.0}, "named 'Ixx'"),
    (1, "values", {"tau_phi": 1.0}, "named 'tau_phi'"),  # a calculated output: nothing to set
    (0, "values", {"switching": "fuzzy"}, "not an item"),
])
def test_every_name_is_checked_against_the_fmu_before_writing(tmp_path: Path, index, field, value, message) -> None:
    comps, wires = _closed_loop(tmp_path)
    comps[index] = dataclasses.replace(comps[index], **{field: value})
    with pytest.raises(SspError, match=message):
        write_ssp(tmp_path / "x.ssp", "X", comps, [], stop_time=1.0, step_size=0.003)
    assert not (tmp_path / "x.ssp").exists()


def test_connections_and_files_are_checked(tmp_path: Path) -> None:
    comps, wires = _closed_loop(tmp_path)
    with pytest.raises(SspError, match="fed by two"):
        write_ssp(tmp_path / "x.ssp", "X", comps, wires + [SspConnection("plant", "phi", "controller", "phi")],
                  stop_time=1.0, step_size=0.003)
    with pytest.raises(SspError, match="no such output"):
        write_ssp(tmp_path / "x.ssp", "X", comps, [SspConnection("plant", "f1", "controller", "phi")],
                  stop_time=1.0, step_size=0.003)
    with pytest.raises(FmuFileMissing):
        write_ssp(tmp_path / "x.ssp", "X", [SspComponent("a", tmp_path / "none.fmu")], [], stop_time=1, step_size=1)
    with pytest.raises(SspError, match="different names"):
        write_ssp(tmp_path / "x.ssp", "X", [comps[0], SspComponent("b", comps[0].fmu)], [], stop_time=1, step_size=1)
    assert not (tmp_path / "x.ssp").exists()


# ---- export-ssp ---------------------------------------------------------------------------------


def test_export_of_paper_tracking_holds_the_harness_samples(tmp_path: Path) -> None:
    sc = scenario("paper_tracking")
    path = export_ssp(sc, tmp_path / "t.ssp")
    ssd = read_ssd(str(path), validate=True)
    assert [e.name for e in ssd.system.elements] == ["controller", "plant", "signals"]
    wires = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections}
    refs = {f"{a}{s}" for a in AXES for s in ("_ref", "_dot_ref", "_ddot_ref")}
    assert wires == ({("plant", s, "controller", s) for s in STATES}
                     | {("controller", f, "plant", f) for f in ("f1", "f2", "f3")}
                     | {("signals", n, "controller", n) for n in refs}
                     | {("signals", f"h_{a}", "plant", f"h_{a}") for a in AXES})
    with zipfile.ZipFile(path) as zf, zipfile.ZipFile(io.BytesIO(zf.read("resources/SignalSource.fmu"))) as src:
        rows = list(csv.reader(io.StringIO(src.read("resources/signals.csv").decode())))
    head, data = rows[0], np.array(rows[1:], dtype=float)
    s = sample_inputs(sc, 1)
    assert len(data) == sc.n_samples + 1
    assert np.array_equal(data[:, 0], np.arange(sc.n_samples + 1) * sc.Ts)
    for i, a in enumerate(AXES):  # bit for bit: what the harness feeds its controller and plant
        assert np.array_equal(data[:, head.index(f"{a}_ref")], s.x1d[:, i])
        assert np.array_equal(data[:, head.index(f"{a}_dot_ref")], s.x2d[:, i])
        assert np.array_equal(data[:, head.index(f"{a}_ddot_ref")], s.x2d_dot[:, i])
        assert np.array_equal(data[:, head.index(f"h_{a}")], s.at_samples[:, i])
    plant = {p.name: float(p.value) for p in read_ssv(str(path), resource="resources/plant.ssv").parameters}
    assert plant["cs_max_step"] == sc.Ts and plant["Ix"] == sc.plant.Ix and plant["phi_0"] == 0.0 and "phi" not in plant
    ctl = {p.name: p.value for p in read_ssv(str(path), resource="resources/controller.ssv").parameters}
    assert ctl["delay_samples"] == "1" and ctl["switching_code"] == "1" and "switching" not in ctl
    assert "tau_applied_valid" not in ctl


def test_constant_signals_are_start_values_and_compensation_feeds_the_command_back(tmp_path: Path) -> None:
    sc = constant_case()
    path = export_ssp(sc, tmp_path / "c.ssp", fmi_version="3.0")
    ssd = read_ssd(str(path), validate=True)
    assert [e.name for e in ssd.system.elements] == ["controller", "plant"]  # nothing varies: no source
    wires = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections}
    assert {("controller", f"tau_{a}", "controller", f"tau_{a}_applied") for a in AXES} <= wires
    with zipfile.ZipFile(path) as zf:
        assert "resources/SmcTdeController-fmi3.fmu" in zf.namelist()
    ctl = {p.name: p.value for p in read_ssv(str(path), resource="resources/controller.ssv").parameters}
    assert ctl["tau_applied_valid"] == "true"
    plant = {p.name: float(p.value) for p in read_ssv(str(path), resource="resources/plant.ssv").parameters}
    assert {n: plant[n] for n in ("h_theta", "tau_d_psi", "phi_0", "theta_0")} == {
        "h_theta": 1.0, "tau_d_psi": 0.2, "phi_0": -0.4363, "theta_0": 0.3142}
    assert (float(ctl["phi_ref"]), float(ctl["phi_dot_ref"])) == (0.1, 0.0)


def _plant_without_initial_state_parameters(folder: Path) -> Path:
    """The plant FMU as it was before phi_0 .. psi_dot_0 (its model description without them)."""
    import re

    out = folder / "OldPlant.fmu"
    with zipfile.ZipFile(ensure_fmu("fmi2")) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                text = re.sub(r'\s*<ScalarVariable name="\w+_0" .*?</ScalarVariable>', "", data.decode(), flags=re.S)
                text = re.sub(r'dependencies="([^"]*)"', lambda m: 'dependencies="{}"'.format(
                    " ".join(d for d in m.group(1).split() if int(d) <= 56)), text)
                data = text.encode()
            dst.writestr(item, data)
    return out


def test_the_initial_state_is_bound_as_parameters_or_for_an_older_plant_as_start_values(tmp_path: Path) -> None:
    """phi_0 .. psi_dot_0 where the plant FMU has them (libcosim sets only parameters); a plant FMU of
    the user's without them gets the states' start values, and export-ssp says libcosim ignores those."""
    sc = scenario("paper_stabilization")
    plant = {p.name: float(p.value) for p in read_ssv(str(export_ssp(sc, tmp_path / "new.ssp")),
                                                        resource="resources/plant.ssv").parameters}
    assert [plant[f"{s}_0"] for s in STATES] == list(sc.initial.as_tuple()) and not set(STATES) & set(plant)
    old = scenario("paper_stabilization", plant={"fmu": str(_plant_without_initial_state_parameters(tmp_path))})
    plant = {p.name: float(p.value) for p in read_ssv(str(export_ssp(old, tmp_path / "old.ssp")),
                                                        resource="resources/plant.ssv").parameters}
    assert [plant[s] for s in STATES] == list(sc.initial.as_tuple()) and "phi_0" not in plant
    assert any("libcosim" in n and "initial state" in n for n in export_notes(old))


@pytest.mark.parametrize("name, sections, reason", [
    ("hover_tail_servo", {}, "tail_servo"),
    ("fast_reference", {}, "actuation.f_min/f_max"),
    ("gyro_noise_rest", {}, "sensors"),
    ("paper_tracking", {"controller": {"tde_filter_tau": 0.01}}, "tde_filter_tau"),
    ("paper_tracking", {"controller": {"type": "none"}}, "controller.type = 'none'"),
])
def test_what_an_ssp_cannot_carry_is_refused_with_the_reason(tmp_path: Path, name, sections, reason) -> None:
    sc = scenario(name, **sections)
    with pytest.raises(ExportRefused, match=reason):
        export_ssp(sc, tmp_path / "x.ssp")
    assert list(tmp_path.iterdir()) == []


def test_export_ssp_and_build_fmu_controller_from_the_command_line(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out" / "tracking.ssp"
    assert main(["export-ssp", str(ROOT / "scenarios" / "paper_tracking.toml"), "-o", str(out)]) == 0
    assert zipfile.is_zipfile(out) and str(out) in capsys.readouterr().out
    comp = tmp_path / "comp.ssp"
    assert main(["export-ssp", str(ROOT / "scenarios" / "paper_tracking.toml"), "-o", str(comp),
                 "--delay-compensation", "--fmi-version", "3.0"]) == 0
    assert "delay_compensation = true" in capsys.readouterr().err
    ctl = {p.name: p.value for p in read_ssv(str(comp), resource="resources/controller.ssv").parameters}
    assert ctl["tau_applied_valid"] == "true"
    with zipfile.ZipFile(comp) as zf:
        assert "resources/SmcTdeController-fmi3.fmu" in zf.namelist()
    assert main(["export-ssp", str(ROOT / "scenarios" / "hover_tail_servo.toml"), "-o", str(tmp_path / "h.ssp")]) == 2
    assert "tail_servo" in capsys.readouterr().err and not (tmp_path / "h.ssp").exists()
    assert main(["export-ssp", str(ROOT / "scenarios" / "paper_tracking.toml"), "-o", str(tmp_path / "x.zip")]) == 2
    capsys.readouterr()
    assert main(["build-fmu", "controller"]) == 0  # the default build folder: built already, stamps current
    built = capsys.readouterr().out.split()
    assert built == [str(ensure_controller_fmu("2.0")), str(ensure_controller_fmu("3.0"))]
    assert main(["build-fmu", "controller-fmi3", "fmi2"]) == 0
    assert [Path(p).name for p in capsys.readouterr().out.split()] == ["TriRotorAttitude.fmu",
                                                                       "SmcTdeController-fmi3.fmu"]
    assert main(["build-fmu", "controller-fmi4"]) == 2
    assert "controller-fmi2" in capsys.readouterr().err


# ---- the scenario options an engine's run is compared with ----------------------------------------


def test_delay_and_compensation_act_and_report_as_documented() -> None:
    """Replay: u_k from the recorded state; the thrust recorded at k is the allocation of u_(k-1)
    (u_0 at k = 0), and the controller is told u_(k-1) acted (its TDE subtracts that one)."""
    sc = scenario("paper_tracking", actuation={"delay_samples": 1, "delay_compensation": True}, duration=0.6,
                  metrics={"start_time": 0.0})
    with Simulator() as sim:
        r = sim.run(sc)
    assert r.status == "ok"
    py, u = SmcTdeController(), []
    nom = sc.controller.nominal
    geometry = (nom.l1, nom.l2, nom.l3, nom.alpha)
    col = {n: i for i, n in enumerate(r.columns)}
    s = sample_inputs(sc, 1)
    for k, row in enumerate(r.data):
        uk = py.step(row[0], tuple(row[col[a]] for a in AXES), tuple(row[col[f"{a}_dot"]] for a in AXES),
                     tuple(s.x1d[k]), tuple(s.x2d[k]), tuple(s.x2d_dot[k]))
        u.append(uk)
        acting = u[max(k - 1, 0)]
        assert tuple(row[col[f]] for f in ("f1", "f2", "f3")) == torques_to_thrusts(acting, *geometry), k
        py.report_applied(acting)
        assert tuple(row[col[f"h_hat_{a}"]] for a in AXES) == py.h_hat, k


def test_the_delay_alone_destabilizes_and_compensation_restores_regulation() -> None:
    with Simulator() as sim:
        plain = sim.run(scenario("paper_stabilization", actuation={"delay_samples": 1}))
        comp = sim.run(scenario("paper_stabilization", drop_criteria=False,
                                actuation={"delay_samples": 1, "delay_compensation": True}))
    assert plain.status == "diverged" and 1.5 < plain.t_end < 2.0
    assert comp.status == "ok"
    late = comp.column("time") >= 4.0
    assert max(np.max(np.abs(comp.column(a)[late])) for a in AXES) < 5e-4


def test_hold_inputs_is_what_the_plants_co_simulation_step_integrates() -> None:
    """rk4 with the disturbances held over each sample = the plant FMU's own Co-Simulation step
    (RK4 with held inputs, fmu_src/cosim.c); both differ from the continuous evaluation by tens
    of urad on paper_tracking."""
    with Simulator() as sim:
        cont = sim.run(scenario("paper_tracking"))
        held = sim.run(scenario("paper_tracking", solver={"hold_inputs": True}))
        cs = sim.run(scenario("paper_tracking", solver={"hold_inputs": True, "method": "fmu"}))
    assert held.status == cs.status == "ok"
    angles = slice(1, 4)
    assert np.max(np.abs(held.data[:, angles] - cs.data[:, angles])) <= 1e-12
    diff = np.max(np.abs(held.data[:, angles] - cont.data[:, angles]))
    assert 1e-6 < diff < 1e-4  # measured 3.6e-5 rad
    assert np.array_equal(held.column("h_theta"), cont.column("h_theta"))  # the recorded h is h(t_k) in both


def test_options_validated_and_refused_by_the_native_engine() -> None:
    with pytest.raises(ScenarioError, match="delay_compensation needs delay_samples"):
        scenario("paper_tracking", actuation={"delay_compensation": True})
    assert "delay_samples" in unsupported(scenario("paper_tracking", actuation={"delay_samples": 1}))
    assert "hold_inputs" in unsupported(scenario("paper_tracking", solver={"hold_inputs": True}))
    sc = scenario("paper_tracking", actuation={"delay_samples": 1, "delay_compensation": True})
    eq = engine_equivalent(sc)
    assert eq.actuation.delay_samples == 1 and eq.actuation.delay_compensation and eq.solver.hold_inputs
    assert eq.base_dir == sc.base_dir


def test_a_scenario_file_with_the_options_loads(tmp_path: Path) -> None:
    text = (ROOT / "scenarios" / "paper_tracking.toml").read_text(encoding="utf-8")
    f = tmp_path / "s.toml"
    f.write_text(text + "\n[actuation]\ndelay_samples = 1\ndelay_compensation = true\n\n[solver]\nhold_inputs = true\n",
                 encoding="utf-8")
    sc = load_scenario(f)
    assert sc.actuation.delay_samples == 1 and sc.solver.hold_inputs
    f.write_text(text + "\n[actuation]\ndelay_samples = -1\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match="delay_samples"):
        load_scenario(f)


def test_bound_17_is_not_claimed_under_a_delay_or_held_inputs() -> None:
    """Theorem 3.1 assumes the command acts at once and h is evaluated continuously: with either
    option the reaching bound is undefined (a criterion on it fails as undefined, never passes)."""
    from trirotor.analysis.metrics import bound_17_applicability

    assert bound_17_applicability(scenario("paper_tracking")) is None
    assert "delay_samples" in bound_17_applicability(scenario("paper_tracking", actuation={"delay_samples": 1}))
    assert "hold_inputs" in bound_17_applicability(scenario("paper_tracking", solver={"hold_inputs": True}))

"""build/TriRotorClosedLoop.ssp: an SSP 1.0 archive that fmpy reads (schema-validated) and runs.

fmpy.ssp.simulate_ssp is a Jacobi master: every step it sets each FMU's inputs from the outputs of
the previous step, steps all FMUs, then copies outputs to inputs. The controller's command computed
from x(t_k) therefore reaches the plant on [t_(k+1), t_(k+2)): one sample late. The tests show
exactly that (a replay of the recorded controller inputs reproduces its outputs bit for bit), and
what it does to the paper's stabilization case: our master (controller, then plant, in one sample)
settles; the Jacobi loop diverges and the plant stops at its pitch limit (docs/controller_fmu.md).

    python tests/test_ssp.py FIGURE.png     # the figure of docs/controller_fmu.md
"""

from __future__ import annotations

import re
import sys
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssd, read_ssv

from trirotor.fmi.controller_fmu import (
    PAPER_STABILIZATION,
    ensure_closed_loop_ssp,
    ensure_controller_fmu,
    write_closed_loop_ssp,
)
from trirotor.fmi.fmu_build import ensure_fmu
from trirotor.sim.master import Simulator
from trirotor.fmi.plant import FmuFileMissing
from trirotor.spec.scenario import parse_scenario
from trirotor_control import SmcTdeController

ROOT = Path(__file__).resolve().parents[1]
STATES = ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")
AXES = ("phi", "theta", "psi")
TS = 0.003
T_STABLE = 1.7  # [s] the Jacobi loop is still inside the pitch limit here


@pytest.fixture(scope="module")
def ssp(tmp_path_factory) -> Path:
    return write_closed_loop_ssp(tmp_path_factory.mktemp("ssp") / "TriRotorClosedLoop.ssp", ensure_fmu("fmi2"),
                                 ensure_controller_fmu())


def _parameter_set(path: Path):
    return read_ssd(str(path)).system.parameterBindings[0].parameterValues[0]


def _jacobi(path: Path, stop_time: float) -> np.ndarray:
    return simulate_ssp(str(path), stop_time=stop_time, step_size=TS, parameter_set=_parameter_set(path))


def _ours(plant: Path | None = None, delay: int = 0):
    """Our master on the SSP's case: the paper's stabilization with h frozen at h(0)."""
    data = tomllib.loads((ROOT / "scenarios" / "paper_stabilization.toml").read_text(encoding="utf-8"))
    h = PAPER_STABILIZATION["plant"]
    data["disturbance"] = {n: {"type": "constant", "value": h[n]} for n in ("h_phi", "h_theta", "h_psi")}
    data["name"] = "ssp_case"
    if delay:
        data["sensors"] = {"delay": delay}
        data.pop("criteria")
    with Simulator(plant) as sim:
        return sim.run(parse_scenario(data, ROOT / "scenarios" / "ssp_case.toml"))


def test_the_archive_holds_both_fmus_and_a_valid_system_structure(ssp: Path) -> None:
    with zipfile.ZipFile(ssp) as zf:
        assert sorted(zf.namelist()) == ["SystemStructure.ssd", "resources/SmcTdeController.fmu",
                                         "resources/TriRotorAttitude.fmu", "resources/paper_stabilization.ssv"]
        assert zf.read("resources/SmcTdeController.fmu") == ensure_controller_fmu().read_bytes()
    ssd = read_ssd(str(ssp), validate=True)  # the SSP 1.0 schema fmpy ships
    assert ssd.version == "1.0" and ssd.name == "TriRotorClosedLoop"
    assert [e.name for e in ssd.system.elements] == ["controller", "plant"]
    wires = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections}
    assert wires == {("plant", s, "controller", s) for s in STATES} | {("controller", f, "plant", f)
                                                                       for f in ("f1", "f2", "f3")}
    params = read_ssv(str(ssp), resource="resources/paper_stabilization.ssv", validate=True)
    got = {p.name: float(p.value) for p in params.parameters}
    want = {f"{e}.{n}": float(v) for e, entries in PAPER_STABILIZATION.items() for n, v in entries.items()}
    assert got == want


def test_the_writer_refuses_missing_or_clashing_fmus(tmp_path: Path) -> None:
    with pytest.raises(FmuFileMissing):
        write_closed_loop_ssp(tmp_path / "x.ssp", tmp_path / "none.fmu", ensure_controller_fmu())
    with pytest.raises(ValueError, match="same file name"):
        write_closed_loop_ssp(tmp_path / "x.ssp", ensure_controller_fmu(), ensure_controller_fmu())
    assert not (tmp_path / "x.ssp").exists()


def test_build_holds_the_closed_loop_ssp() -> None:
    path = ensure_closed_loop_ssp()
    assert path.name == "TriRotorClosedLoop.ssp" and zipfile.is_zipfile(path)


def test_fmpy_runs_it_with_the_controller_one_sample_behind(ssp: Path) -> None:
    """Replay: the controller's outputs in fmpy's row k are the Python law applied to the plant's
    outputs of row k-1 (zeros at k = 0, fmpy's initial connector values), bit for bit; the plant gets
    them in row k+1. That is the Jacobi master's one-sample delay."""
    r = _jacobi(ssp, T_STABLE)
    assert len(r) > 500 and np.allclose(r["time"], TS * np.arange(len(r)), rtol=0, atol=1e-12)
    py, z = SmcTdeController(), (0.0, 0.0, 0.0)
    for k in range(len(r)):
        x = [float(r[f"plant.{s}"][k - 1]) if k else 0.0 for s in STATES]
        u = py.step(k * TS, tuple(x[:3]), tuple(x[3:]), z, z, z)
        assert u == tuple(float(r[f"controller.tau_{a}"][k]) for a in AXES), k
        assert py.S == tuple(float(r[f"controller.S_{a}"][k]) for a in AXES)
    # at k = 0 the controller saw fmpy's zeros, not the initial state: its first command is 0
    assert all(float(r[f"controller.tau_{a}"][0]) == 0.0 for a in AXES)


def test_our_master_settles_where_the_jacobi_loop_diverges(ssp: Path, capfd, record_property) -> None:
    """Same FMUs, same case: our master (controller and plant in one sample) settles within the
    paper's 5 mrad band; under fmpy's Jacobi master the one-sample delay corrupts the TDE and the
    plant reaches its pitch limit (fmi2Discard, which ends fmpy's run)."""
    ours = _ours()
    assert ours.status == "ok"
    col = {n: i for i, n in enumerate(ours.columns)}
    late = ours.data[:, 0] >= 4.0
    assert all(np.max(np.abs(ours.data[late, col[a]])) < 5e-3 for a in AXES)
    with pytest.raises(Exception, match="discard"):
        _jacobi(ssp, 10.0)
    found = re.search(r"pitch_limit = [0-9.]+ rad at t = ([0-9.]+) s", capfd.readouterr().out)
    assert found, "the plant FMU's Discard message"
    t_end = float(found.group(1))
    assert 1.7 < t_end < 2.0
    r = _jacobi(ssp, T_STABLE)
    n = len(r)
    diff = {a: float(np.max(np.abs(r[f"plant.{a}"] - ours.data[1:n + 1, col[a]]))) for a in AXES}
    record_property("jacobi_pitch_limit_time", t_end)
    record_property("max_abs_diff_to_1_7s", diff)
    assert min(diff.values()) > 0.01  # not a rounding difference: a different closed loop


def _figure(path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fmu = ensure_closed_loop_ssp()
    r = _jacobi(fmu, 1.77)
    ours = _ours()
    col = {n: i for i, n in enumerate(ours.columns)}
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 6.5))
    for ax, a in zip(axes, AXES):
        ax.plot(ours.data[:, 0], ours.data[:, col[a]], label="trirotor master (controller, then plant)")
        ax.plot(r["time"] + TS, r[f"plant.{a}"], "--", label="fmpy.ssp Jacobi master (one sample late)")
        ax.set_ylabel(f"{a} [rad]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(0, 4)
    fig.suptitle("TriRotorClosedLoop.ssp, paper stabilization case (h frozen at h(0)); Jacobi run "
                 "ends at the pitch limit", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    _figure(Path(sys.argv[1]))

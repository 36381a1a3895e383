"""`trirotor export-ssp` archives run in engines nobody here wrote: libcosim (libcosimpy), ecos
(ecospy), fmpy.ssp; pyssp-standard reads them. Real engines, no mocks (tests/ssp_engines.py).

Each engine exchanges values after the step: the plant integrates [t_k, t_k+1) with the command of
t_(k-1) and the source's values of t_k held. Their runs are compared with ``trirotor run`` of
``engine_equivalent(scenario)`` (delay_samples = 1, hold_inputs = true), row by row.

    python tests/test_ssp_engines.py      # the table of docs/ssp.md, measured
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ssp_engines import STATES, run_ecos, run_fmpy, run_libcosim, versions  # noqa: E402

from trirotor.app.export_ssp import engine_equivalent, export_notes, export_ssp  # noqa: E402
from trirotor.sim.master import Simulator  # noqa: E402
from trirotor.spec.scenario import parse_scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
AXES = ("phi", "theta", "psi")
RECORD = {"plant": STATES, "controller": ("tau_phi", "tau_theta", "tau_psi")}
TOL = 1e-9  # [rad]


def compensated(name: str, **changes):
    """A shipped scenario with [actuation] delay_samples = 1, delay_compensation = true."""
    path = ROOT / "scenarios" / f"{name}.toml"
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    data.pop("criteria", None)
    data.setdefault("actuation", {}).update(delay_samples=1, delay_compensation=True)
    for key, value in changes.items():
        if isinstance(value, dict):
            data.setdefault(key, {}).update(value)
        else:
            data[key] = value
    return parse_scenario(data, path)


def harness(sc):
    with Simulator() as sim:
        return sim.run(engine_equivalent(sc))


def max_diff(engine: dict, ref) -> float:
    """max |angle| difference over the rows both have (engine rows are t_1, t_2, ...)."""
    m = min(len(engine["plant.phi"]), len(ref.data) - 1)
    return max(float(np.max(np.abs(engine[f"plant.{a}"][:m] - ref.column(a)[1:m + 1]))) for a in AXES)


def tracking_error(engine: dict, ref, after: float = 4.0) -> float:
    """max |angle - reference| of the engine's run from ``after`` [s] (the references are the run's)."""
    m = min(len(engine["plant.phi"]), len(ref.data) - 1)
    late = ref.column("time")[1:m + 1] >= after
    if not late.any():
        return float("nan")
    return max(float(np.max(np.abs(engine[f"plant.{a}"][:m][late] - ref.column(f"{a}_ref")[1:m + 1][late])))
               for a in AXES)


@pytest.fixture(scope="module")
def tracking(tmp_path_factory):
    sc = compensated("paper_tracking")
    return sc, export_ssp(sc, tmp_path_factory.mktemp("ssp") / "tracking.ssp"), harness(sc)


@pytest.mark.parametrize("run, lead", [(run_libcosim, 1), (run_ecos, 2)], ids=["libcosim", "ecos"])
def test_libcosim_and_ecos_run_paper_tracking_as_the_harness_with_one_sample_of_delay(tracking, run, lead) -> None:
    sc, ssp, ref = tracking
    assert ref.status == "ok"
    r = run(ssp, sc.n_samples, sc.Ts, RECORD)
    assert len(r["plant.phi"]) == sc.n_samples  # to the end: t_1 .. t_N = 10.002 s
    assert max_diff(r, ref) <= TOL  # measured: libcosim 3.9e-15, ecos 0
    # the engine's controller computed the harness's commands u_k (the harness records u_(k-1) at
    # t_k, the one acting). What an engine shows after step k differs: libcosim reads the output
    # after the step (u_k, held), ecos after it has set the inputs of t_(k+1) (the FMU's direct
    # feedthrough then shows u_(k+1)).
    n = sc.n_samples - lead
    for a in AXES:
        np.testing.assert_allclose(r[f"controller.tau_{a}"][:n], ref.column(f"tau_{a}")[lead:n + lead], rtol=0,
                                   atol=1e-9)
    assert tracking_error(r, ref) < 5e-4  # the loop regulates: measured 2.5e-4 rad after 4 s


def test_fmpy_runs_it_to_the_end_from_zeros(tracking) -> None:
    """fmpy.ssp starts every connector at 0 and passes nothing at initialization: on its first
    step the controller sees zero state and references and the plant zero thrust and h (the
    harness: x_0, the references and h of t_0, u_0). The rest of the run is the same loop, so it
    regulates, a different trajectory by up to ~1e-2 rad (measured 1.1e-2)."""
    sc, ssp, ref = tracking
    r = run_fmpy(ssp, sc.n_samples, sc.Ts)
    assert len(r["plant.phi"]) == sc.n_samples
    assert 1e-4 < max_diff(r, ref) < 5e-2
    assert float(r["plant.f1"][0]) == 0.0 == float(r["controller.tau_phi"][0])  # zeros in, zeros out
    assert tracking_error(r, ref) < 5e-4


def test_fmpy_applies_booleans_and_the_switching_enumeration(tmp_path: Path) -> None:
    """With fmpy_parameter_set's Booleans as numbers, fmpy sets use_tde = false (smc_without_tde
    tracks as badly as in the harness: 0.15 rad over 10 s) and switching_code = 3 (tanh, fmi2SetInteger):
    the torque's total variation drops from ~524 to ~6.5 N m over 10 s (2 s runs here)."""
    short = {"duration": 2.0, "metrics": {"start_time": 0.0}}
    sc = compensated("smc_without_tde", **short)
    r, ref = run_fmpy(export_ssp(sc, tmp_path / "s.ssp"), sc.n_samples, sc.Ts), harness(sc)
    # measured 0.124 rad (fmpy) and 0.119 rad (harness) after 1 s; with the TDE on both are below 1e-3
    assert tracking_error(r, ref, after=1.0) > 0.05 and tracking_error(ref_as_engine(ref), ref, after=1.0) > 0.05
    tv = {}
    for switching in ("tanh", "sign"):
        sc = compensated("tanh_boundary_layer", controller={"switching": switching}, **short)
        r = run_fmpy(export_ssp(sc, tmp_path / f"{switching}.ssp"), sc.n_samples, sc.Ts)
        tv[switching] = float(np.abs(np.diff(r["controller.tau_phi"][len(r["controller.tau_phi"]) // 2:])).sum())
    assert 10 * tv["tanh"] < tv["sign"]


def ref_as_engine(ref) -> dict:
    """The harness's rows t_1.. as an engine's result (for tracking_error of the harness itself)."""
    return {f"plant.{a}": ref.column(a)[1:] for a in AXES}


@pytest.mark.parametrize("run", [run_libcosim, run_ecos], ids=["libcosim", "ecos"])
def test_both_engines_apply_the_initial_state(tmp_path: Path, run) -> None:
    """paper_stabilization starts at (-0.4363, 0.3142, 0.3491) rad. The export binds it as the plant
    FMU's parameters phi_0 .. psi_dot_0: libcosim sets parameters and inputs only (it refused the
    states' start values: 'SSP parameter set scenario: Non-input causality for variable plant:phi',
    and ran from rest, 0.44 rad away), ecos sets both. Both now run the harness's loop to 1e-9."""
    sc = compensated("paper_stabilization")
    ssp, ref = export_ssp(sc, tmp_path / "s.ssp"), harness(sc)
    r = run(ssp, sc.n_samples, sc.Ts, RECORD)
    assert len(r["plant.phi"]) == sc.n_samples and abs(ref.column("phi")[1] + 0.4363) < 1e-3
    assert max_diff(r, ref) <= TOL and tracking_error(r, ref) < 5e-4
    assert not any("initial state" in note for note in export_notes(sc))


@pytest.mark.parametrize("run", [run_libcosim, run_ecos], ids=["libcosim", "ecos"])
def test_both_engines_apply_the_switching_function(tmp_path: Path, run) -> None:
    """tanh_boundary_layer: switching = tanh. The controller FMU's Enumeration `switching` reached
    neither engine (libcosim: 'FMI 2.0 Enumeration variable type not supported, variable with name
    switching will be ignored'; ecos sets no Integer on an Enumeration and refuses ssv:Enumeration),
    so both ran sign switching (5.9e-4 rad away). The export binds the Integer twin switching_code
    = 3: both now run the harness's tanh loop to 1e-9, and not the sign one."""
    sc = compensated("tanh_boundary_layer")
    ssp = export_ssp(sc, tmp_path / "t.ssp")
    r = run(ssp, sc.n_samples, sc.Ts, RECORD)
    assert max_diff(r, harness(sc)) <= TOL
    assert max_diff(r, harness(compensated("tanh_boundary_layer", controller={"switching": "sign"}))) > 1e-4
    assert not any("switching" in note for note in export_notes(sc))


@pytest.mark.parametrize("run", [run_libcosim, run_ecos], ids=["libcosim", "ecos"])
def test_with_a_motor_lag_the_motors_start_at_the_first_command(tmp_path: Path, run) -> None:
    """The plant's motor states start at the command set before ExitInitializationMode
    (docs/fmu.md); the engines pass u_0 there, and so does trirotor run with delay_samples (it
    initializes the plant again with u_0 at k = 0): motor_lag_20ms equal to 1e-9 (measured 0 and
    3.7e-15; starting the motors at rest instead differs by 3.4e-3 rad)."""
    sc = compensated("motor_lag_20ms")
    ssp, ref = export_ssp(sc, tmp_path / "m.ssp"), harness(sc)
    assert ref.column("f1_applied")[0] == ref.column("f1")[0] != 0.0
    r = run(ssp, sc.n_samples, sc.Ts, RECORD)
    assert len(r["plant.phi"]) == sc.n_samples and max_diff(r, ref) <= TOL


def test_without_compensation_the_engines_reproduce_the_delayed_loop_diverging(tmp_path: Path) -> None:
    """The shipped paper_stabilization as it is: the engines' one-sample delay corrupts the TDE
    and the loop diverges; the harness with delay_samples = 1 diverges identically (to its end)."""
    path = ROOT / "scenarios" / "paper_stabilization.toml"
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    sc = parse_scenario(data, path)
    ref = harness(sc)
    assert ref.status == "diverged" and 1.8 < ref.t_end < 1.9
    r = run_ecos(export_ssp(sc, tmp_path / "p.ssp"), len(ref.data) - 1, sc.Ts, RECORD)
    assert max_diff(r, ref) <= TOL


def test_an_fmi3_export_runs_in_ecos_only(tmp_path: Path) -> None:
    """Plant, controller and signal source as FMI 3.0: ecos runs it as the FMI 2.0 one; libcosim
    cannot create the execution (FMI 1.0/2.0 only), fmpy.ssp instantiates FMI 1.0/2.0 only."""
    sc = compensated("paper_tracking", plant={"fmu": "fmi3"})
    ssp = export_ssp(sc, tmp_path / "t3.ssp", fmi_version="3.0")
    r = run_ecos(ssp, sc.n_samples, sc.Ts, RECORD)
    assert max_diff(r, harness(sc)) <= TOL
    with pytest.raises(AssertionError, match="Unable to create execution"):
        run_libcosim(ssp, 10, sc.Ts, RECORD)
    with pytest.raises(Exception):
        run_fmpy(ssp, 10, sc.Ts)


def test_pyssp_standard_reads_the_archive(tracking) -> None:
    from pyssp_standard import SSP

    _, ssp, _ = tracking
    with SSP(ssp) as archive:
        assert sorted(archive.resources) == ["SignalSource.fmu", "SmcTdeController.fmu", "TriRotorAttitude.fmu",
                                             "controller.ssv", "plant.ssv"]
        with archive.system_structure as ssd:
            ssd.__check_compliance__()  # its SSP 1.0 schemas (xmlschema)
            assert ssd.check_connections() == []
            assert len(ssd.connections()) == 6 + 3 + 9 + 3 + 3  # states, thrusts, references, h, fed-back torque


# ---- the table of docs/ssp.md --------------------------------------------------------------------


def _table() -> None:  # pragma: no cover - run by hand, printed for the docs
    import tempfile
    import time

    cases = [("paper_tracking", {}, "2.0"), ("paper_stabilization", {}, "2.0"),
             ("tanh_boundary_layer", {}, "2.0"), ("paper_tracking", {"plant": {"fmu": "fmi3"}}, "3.0"),
             *((name, {}, "2.0") for name in ("constant_disturbance_torque", "motor_lag_20ms", "motor_lag_50ms",
                                               "nominal_inertia_plus30", "nominal_inertia_minus30",
                                               "smc_without_tde", "tde_delay_2Ts"))]
    print(versions())
    print("| scenario (compensated) | FMI | engine | loads | runs to the end | max abs angle diff [rad] | "
          "tracking error after 4 s [rad] | wall [s] |")
    print("|---|---|---|---|---|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for name, changes, fv in cases:
            sc = compensated(name, **changes)
            ssp = export_ssp(sc, Path(tmp) / f"{name}-{fv}.ssp", fmi_version=fv)
            ref = harness(sc)
            for label, run in (("libcosim", run_libcosim), ("ecos", run_ecos), ("fmpy.ssp", None)):
                t0 = time.perf_counter()
                try:
                    r = run(ssp, sc.n_samples, sc.Ts, RECORD) if run else run_fmpy(ssp, sc.n_samples, sc.Ts)
                except Exception as exc:  # noqa: BLE001 - the table says what failed
                    print(f"| {name} | {fv} | {label} | no: {type(exc).__name__}: {str(exc)[:70]} | | | | |")
                    continue
                got = len(r["plant.phi"])
                end = "yes" if got == sc.n_samples else f"no: t = {got * sc.Ts:.4g} s"
                print(f"| {name} | {fv} | {label} | yes | {end} (harness: {ref.status}, {ref.t_end:.4g} s) | "
                      f"{max_diff(r, ref):.2g} | "
                      f"{tracking_error(r, ref):.2g} | {time.perf_counter() - t0:.2f} |")


if __name__ == "__main__":  # pragma: no cover
    _table()

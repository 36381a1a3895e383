"""trirotor.fmi.cross_check: the FMI Cross-Check layout for both FMUs and interfaces passes fmpy's vendor
repository validation, and an importer (fmpy) run on each folder's FMU and input file reproduces the
folder's reference."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_fmu_physics import TOL, euler_rate_matrix, reference_rhs  # noqa: E402

from trirotor.fmi import cross_check  # noqa: E402


@pytest.fixture(scope="module")
def repo(tmp_path_factory) -> tuple[Path, list[Path]]:
    out = tmp_path_factory.mktemp("xc")
    return out, cross_check.write_cross_check(out)


def test_layout(repo):
    out, folders = repo
    rel = [f.relative_to(out).as_posix() for f in folders]
    assert rel == [f"fmus/{v}/{t}/{p}/trirotor/{cross_check._version()}/TriRotorAttitude"
                   for v, p in (("2.0", "linux64"), ("3.0", "x86_64-linux")) for t in ("me", "cs")]
    for folder in folders:
        assert sorted(p.name for p in folder.iterdir()) == [
            "ReadMe.md", "TriRotorAttitude.fmu", "TriRotorAttitude_in.csv", "TriRotorAttitude_ref.csv",
            "TriRotorAttitude_ref.opt"]
    assert not (out / ".build").exists()


def test_csv_headers_are_quoted_as_appendix_b_asks(repo):
    """FMI-CROSS-CHECK-RULES, Appendix B: the first line holds the names in double quotes."""
    for folder in repo[1]:
        for name, columns in (("_in", ["time", *cross_check.HELD_INPUTS, *cross_check.INPUTS]),
                              ("_ref", ["time", *cross_check.STATE_NAMES])):
            lines = (folder / f"TriRotorAttitude{name}.csv").read_text(encoding="ascii").splitlines()
            assert lines[0] == ",".join(f'"{c}"' for c in columns)
            assert '"' not in "".join(lines[1:])


def test_fmpy_validates_the_vendor_repository(repo):
    from fmpy.cross_check.validate_vendor_repo import validate_repo, validate_test_fmu

    out, folders = repo
    fmu_count, result_count, problems = validate_repo(str(out))
    assert (fmu_count, result_count, problems) == (4, 0, [])
    for folder in folders:  # validate_repo skips FMI 3.0 folders; the same rules, applied to all
        assert validate_test_fmu(str(folder)) == []


def test_reference_is_the_independent_model(repo):
    from fmpy.util import read_csv

    _, folders = repo
    ref = read_csv(str(folders[0] / "TriRotorAttitude_ref.csv"))
    u = dict(f=(0.0, 0.0, 0.0), alpha=np.pi / 6,
             tau_d=tuple(cross_check.INPUTS[f"tau_d_{a}"] for a in ("phi", "theta", "psi")),
             h=tuple(cross_check.INPUTS[f"h_{a}"] for a in ("phi", "theta", "psi")))
    sol = solve_ivp(reference_rhs(u), (0.0, cross_check.STOP_TIME), np.zeros(10), t_eval=ref["time"], **TOL)
    assert np.ptp(ref["phi"]) > 0.3 and np.max(np.abs(ref["theta"])) < 1.0  # a real motion, far from the limit
    for i, name in enumerate(("phi", "theta", "psi")):
        np.testing.assert_allclose(ref[name], sol.y[i], rtol=0, atol=1e-8)
    rates = np.array([np.linalg.solve(euler_rate_matrix(*y[:2]), y[3:6]) for y in sol.y.T])
    np.testing.assert_allclose(ref["theta_dot"], rates[:, 1], rtol=0, atol=1e-7)


@pytest.mark.parametrize("index,tolerance", [(0, 1e-6), (1, 1e-12), (2, 1e-6), (3, 1e-12)])
def test_an_importer_reproduces_the_reference(repo, index, tolerance):
    import fmpy
    from fmpy.util import read_csv, read_ref_opt_file

    folder = repo[1][index]
    opt = read_ref_opt_file(str(folder / "TriRotorAttitude_ref.opt"))
    ref = read_csv(str(folder / "TriRotorAttitude_ref.csv"))
    cs = folder.parts[-5] == "cs"
    result = fmpy.simulate_fmu(str(folder / "TriRotorAttitude.fmu"), fmi_type="CoSimulation" if cs else "ModelExchange",
                               start_time=opt["StartTime"], stop_time=opt["StopTime"],
                               output_interval=opt["StepSize"], step_size=opt["StepSize"] if cs else None,
                               relative_tolerance=1e-9, input=read_csv(str(folder / "TriRotorAttitude_in.csv")),
                               output=list(cross_check.STATE_NAMES))
    for name in cross_check.STATE_NAMES:
        y = np.interp(ref["time"], result["time"], result[name])
        np.testing.assert_allclose(y, ref[name], rtol=0, atol=tolerance)

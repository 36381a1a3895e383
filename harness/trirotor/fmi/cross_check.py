"""The plant FMUs in the layout of the FMI Cross-Check repository, for FMI tool vendors.

``write_cross_check(outdir)`` writes, for FMI 2.0 and 3.0, Model Exchange and Co-Simulation::

    <outdir>/fmus/<2.0|3.0>/<me|cs>/<platform>/trirotor/<version>/TriRotorAttitude/
        TriRotorAttitude.fmu       the FMU of that FMI version (both interfaces inside)
        TriRotorAttitude_in.csv    the input signals (constant external torques and h(t))
        TriRotorAttitude_ref.csv   the reference result: the states, from the harness's adaptive solver
        TriRotorAttitude_ref.opt   StartTime, StopTime, StepSize, RelTol
        ReadMe.md                  what the experiment is and how the reference was computed

so that any importer can be run against our plant and compared with ``fmpy.cross_check`` (the FMI 2.0
part passes ``fmpy.cross_check.validate_vendor_repo.validate_repo``; its rules are applied to the
FMI 3.0 folders as well, although ``fmus/3.0/...`` lies outside FMI-CROSS-CHECK-RULES 4.1, whose
{FMI_Version} is 1.0 or 2.0). The CSV files follow the rules' Appendix B (quoted header names). The experiment starts at rest with the FMU's default start values and
parameters, the only inputs being constant disturbance torques and h(t), so that an importer needs
nothing but the FMU and the input file.
"""

from __future__ import annotations

import ctypes
import math
import shutil
from pathlib import Path

import numpy as np

from trirotor.fmi.fmu_build import MODEL_IDENTIFIER, VARIANTS, _platform, build_fmu

__all__ = ["INPUTS", "START_TIME", "STEP_SIZE", "STOP_TIME", "TOOL", "write_cross_check"]

TOOL = "trirotor"
START_TIME, STOP_TIME, STEP_SIZE = 0.0, 3.0, 0.01
REL_TOL = 1e-6
#: Constant inputs [N.m, rad/s2]: a few tenths of a radian of coupled motion in 3 s, far from the limit.
INPUTS = {"tau_d_phi": 0.01, "tau_d_theta": 0.005, "tau_d_psi": -0.01,
          "h_phi": 0.02, "h_theta": -0.03, "h_psi": 0.05}
#: The other inputs, at their start values (listed so that an importer sets every input).
HELD_INPUTS = {"f1": 0.0, "f2": 0.0, "f3": 0.0, "alpha": math.pi / 6}
STATE_NAMES = ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("trirotor")
    except PackageNotFoundError:  # a checkout without installation
        return "0.2.0"


def reference(fmu: Path) -> np.ndarray:
    """The states on the output grid, open loop, integrated as the harness's adaptive solver does it
    (scipy's DOP853 over each output interval, rtol 1e-10, atol 1e-12) on the FMU's Model Exchange
    interface, all its continuous states included; columns: time and STATE_NAMES."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Model
    from scipy.integrate import solve_ivp

    md = read_model_description(str(fmu))
    nx = md.numberOfContinuousStates
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = extract(str(fmu))
    model = FMU2Model(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=MODEL_IDENTIFIER,
                      instanceName="cross_check")
    try:
        model.instantiate()
        inputs = {**HELD_INPUTS, **INPUTS}
        model.setReal([vr[n] for n in inputs], list(inputs.values()))
        model.setupExperiment(startTime=START_TIME)
        model.enterInitializationMode()
        model.exitInitializationMode()
        model.newDiscreteStates()
        model.enterContinuousTimeMode()
        x_buf, dx_buf = (ctypes.c_double * nx)(), (ctypes.c_double * nx)()
        model.getContinuousStates(x_buf, nx)

        def rhs(t: float, y: np.ndarray) -> list[float]:
            model.setTime(t)
            x_buf[:] = y.tolist()
            model.setContinuousStates(x_buf, nx)
            model.getDerivatives(dx_buf, nx)
            return dx_buf[:]

        n = round((STOP_TIME - START_TIME) / STEP_SIZE)
        times = [START_TIME + k * STEP_SIZE for k in range(n + 1)]
        rows, x = [], [float(v) for v in x_buf]
        for k, t in enumerate(times):
            rows.append([t, *(x[vr[name]] for name in STATE_NAMES)])
            if k == n:
                break
            sol = solve_ivp(rhs, (t, t + STEP_SIZE), x, method="DOP853", rtol=1e-10, atol=1e-12)
            if not sol.success:
                raise RuntimeError(f"the cross-check reference run failed at t = {t:g} s: {sol.message}")
            x = [float(v) for v in sol.y[:, -1]]
        model.terminate()
    finally:
        model.freeInstance()
        shutil.rmtree(unzipdir, ignore_errors=True)
    return np.array(rows)


def _write_csv(path: Path, names: list[str], rows: np.ndarray) -> None:
    """FMI-CROSS-CHECK-RULES Appendix B: names in double quotes, numbers unquoted C literals."""
    lines = [",".join(f'"{n}"' for n in names)] + [",".join(f"{v:.17g}" for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n", encoding="ascii")


def _readme(fmi_version: str, interface: str) -> str:
    kind = "Model Exchange" if interface == "me" else "Co-Simulation"
    inputs = ", ".join(f"{k} = {v:g}" for k, v in INPUTS.items())
    return f"""# {MODEL_IDENTIFIER} (FMI {fmi_version}, {kind})

Attitude dynamics of a tri-rotor UAV (Kali et al., eqs. (1)-(5), (8)): ZYX Euler angles and their
rates, driven by rotor thrusts, external torques tau_d and the uncertain term h(t). Exported by
{TOOL} {_version()} (hand-written C; documentation/index.html in the FMU describes the variables).

Experiment: t = {START_TIME:g} .. {STOP_TIME:g} s from rest, default start values and parameters, rotor
thrusts 0, alpha = pi/6, constant inputs {inputs} (`{MODEL_IDENTIFIER}_in.csv`). Output interval {STEP_SIZE:g} s.

Reference (`{MODEL_IDENTIFIER}_ref.csv`): the six attitude states, computed with the FMI 2.0 Model
Exchange interface (all ten continuous states; the four actuator states stay at rest with the ideal
default actuators) with scipy's DOP853 over each output interval (rtol 1e-10, atol 1e-12), as the
{TOOL} harness's adaptive solver does it. The FMI 3.0 FMU has the same
model core and gives the same numbers. A Co-Simulation importer should land within 1e-6 of it with
communication steps of up to {STEP_SIZE:g} s (internal fixed-step RK4, cs_max_step = 5 ms by default).
"""


def write_cross_check(outdir: Path) -> list[Path]:
    """Write the FMUs, inputs, references, options and ReadMes under ``outdir`` (see the module
    docstring) and return the model folders written, FMI 2.0 ME, CS, then FMI 3.0 ME, CS. The FMUs
    are built (or reused) in a build folder inside ``outdir``, which is removed afterwards."""
    outdir = Path(outdir)
    build_dir = outdir / ".build"
    fmus = {name: build_fmu(build_dir, variant=name) for name in VARIANTS}
    ref = reference(fmus["fmi2"])
    all_inputs = {**HELD_INPUTS, **INPUTS}
    inputs = np.array([[START_TIME, *all_inputs.values()], [STOP_TIME, *all_inputs.values()]])
    options = (f"StartTime,{START_TIME:g}\nStopTime,{STOP_TIME:g}\nStepSize,{STEP_SIZE:g}\n"
               f"RelTol,{REL_TOL:g}\n")
    written = []
    for name, variant in VARIANTS.items():
        platform_dir = _platform(variant)[0]
        for interface in ("me", "cs"):
            folder = (outdir / "fmus" / variant.fmi_version / interface / platform_dir / TOOL / _version()
                      / MODEL_IDENTIFIER)
            folder.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(fmus[name], folder / f"{MODEL_IDENTIFIER}.fmu")
            _write_csv(folder / f"{MODEL_IDENTIFIER}_in.csv", ["time", *all_inputs], inputs)
            _write_csv(folder / f"{MODEL_IDENTIFIER}_ref.csv", ["time", *STATE_NAMES], ref)
            (folder / f"{MODEL_IDENTIFIER}_ref.opt").write_text(options, encoding="ascii")
            (folder / "ReadMe.md").write_text(_readme(variant.fmi_version, interface), encoding="utf-8")
            written.append(folder)
    shutil.rmtree(build_dir, ignore_errors=True)
    return written

"""Measure how closely fmpy reproduces the cross-check folders' references (docs/fmu.md, "For FMI tool vendors"):
max |fmpy - reference| over the six states, ME with CVode at the folder's own _ref.opt RelTol and at 1e-9, CS.

    python benchmarks/cross_check_fmpy.py
"""
import tempfile
from pathlib import Path
import fmpy
import numpy as np
from fmpy.util import read_csv, read_ref_opt_file
from trirotor.fmi import cross_check

_tmp = tempfile.TemporaryDirectory()
out = Path(_tmp.name)
folders = cross_check.write_cross_check(out)
for folder in folders:
    opt = read_ref_opt_file(str(folder / "TriRotorAttitude_ref.opt"))
    ref = read_csv(str(folder / "TriRotorAttitude_ref.csv"))
    cs = folder.parts[-5] == "cs"
    for rtol in ((None,) if cs else (opt["RelTol"], 1e-9)):
        r = fmpy.simulate_fmu(str(folder / "TriRotorAttitude.fmu"), fmi_type="CoSimulation" if cs else "ModelExchange",
                              start_time=opt["StartTime"], stop_time=opt["StopTime"], output_interval=opt["StepSize"],
                              step_size=opt["StepSize"] if cs else None,
                              relative_tolerance=rtol if rtol else 1e-9,
                              input=read_csv(str(folder / "TriRotorAttitude_in.csv")), output=list(cross_check.STATE_NAMES))
        err = max(float(np.max(np.abs(np.interp(ref["time"], r["time"], r[n]) - ref[n]))) for n in cross_check.STATE_NAMES)
        print(f"{folder.relative_to(out).parts[1]}/{folder.relative_to(out).parts[2]}: RelTol {rtol if rtol else '-'}: max |fmpy - ref| = {err:.2g}")
print("fmpy", fmpy.__version__)

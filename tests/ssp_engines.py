"""Run an SSP archive in engines nobody here wrote: libcosim (libcosimpy), ecos (ecospy), fmpy.ssp.

Each runner returns ``{"component.variable": array of the value at t_1, ..., t_n}`` (after each
of ``n`` communication steps of ``step`` seconds; libcosim's observer sees nothing before its
first step, which initializes), so that a test or docs/ssp.md compares them with ``trirotor run``.

    python tests/ssp_engines.py FILE.ssp N STEP     # prints the final plant state per engine
"""

from __future__ import annotations

import ctypes
import os
import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np

STATES = ("phi", "theta", "psi", "phi_dot", "theta_dot", "psi_dot")


def _preload_tbb() -> None:
    """ecospy's library links libtbb.so.12, which pip's ``tbb`` puts in <prefix>/lib (not on the
    loader's path): loaded once, globally, before ecospy is imported."""
    lib = Path(sys.prefix) / "lib" / "libtbb.so.12"
    if lib.is_file():
        ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)


def run_libcosim(ssp: Path, n: int, step: float, record: dict[str, tuple[str, ...]]) -> dict[str, np.ndarray]:
    """libcosim's fixed-step master (``cosim_ssp_fixed_step_execution_create``); time in ns."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    ex = CosimExecution.from_ssp_file(str(ssp), step_size=int(round(step * 1e9)))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    index = {s.name.decode(): s.index for s in ex.slave_infos()}
    refs = {c: {v.name.decode(): v.reference for v in ex.slave_variables(index[c])} for c in record}
    rows = []

    def read() -> list[float]:
        return [x for c, names in record.items() for x in obs.last_real_values(index[c], [refs[c][m] for m in names])]

    for _ in range(n):  # libcosim initializes on its first step; the observer then has t_1
        if not ex.step(1):  # a failed step (the plant's Discard at its pitch limit): the rows so far
            break
        rows.append(read())
    names = [f"{c}.{m}" for c, ms in record.items() for m in ms]
    data = np.array(rows)
    return {name: data[:, i] for i, name in enumerate(names)}


def run_ecos(ssp: Path, n: int, step: float, record: dict[str, tuple[str, ...]],
             parameter_set: str | None = "scenario") -> dict[str, np.ndarray]:
    """ecos's fixed-step master; the parameter set is selected by name at init."""
    _preload_tbb()
    from ecospy import EcosSimulation

    names = [(c, m) for c, ms in record.items() for m in ms]
    rows = []
    with EcosSimulation(ssp_path=str(ssp), step_size=step) as sim:
        sim.init(parameter_set=parameter_set)
        for _ in range(n):
            try:
                sim.step(1)
            except Exception:  # noqa: BLE001 - a failed step (the plant's Discard): the rows so far
                break
            rows.append([sim.get_real(f"{c}::{m}") for c, m in names])
        sim.terminate()
    data = np.array(rows)
    return {f"{c}.{m}": data[:, i] for i, (c, m) in enumerate(names)}


def run_fmpy(ssp: Path, n: int, step: float) -> dict[str, np.ndarray]:
    """fmpy.ssp.simulate_ssp (a Jacobi master) with the component-level sets merged into the one
    set it applies (trirotor.fmi.ssp.fmpy_parameter_set). fmpy records after each step."""
    from fmpy.ssp.simulation import simulate_ssp

    from trirotor.fmi.ssp import fmpy_parameter_set

    r = simulate_ssp(str(ssp), stop_time=(n - 0.5) * step, step_size=step, parameter_set=fmpy_parameter_set(ssp))
    return {name: np.asarray(r[name]) for name in r.dtype.names}


def versions() -> dict[str, str]:
    """The version of each engine: its Python package's and, where it says it, the library's."""
    out = {"libcosimpy": version("libcosimpy"), "ecospy": version("ecospy"), "fmpy": version("fmpy")}

    class _V(ctypes.Structure):
        _fields_ = [("major", ctypes.c_int), ("minor", ctypes.c_int), ("patch", ctypes.c_int)]

    try:
        from libcosimpy._internal import libcosimc

        fn = libcosimc().cosim_libcosim_version
        fn.restype = _V
        v = fn()
        out["libcosim"] = f"{v.major}.{v.minor}.{v.patch}"
        _preload_tbb()
        from ecospy.lib import EcosLib

        out["ecos"] = str(EcosLib.version()).lstrip("v")
    except Exception:  # noqa: BLE001 - the version is information, not a requirement
        pass
    return out


if __name__ == "__main__":
    path, n, h = Path(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
    rec = {"plant": STATES}
    os.environ.setdefault("TRIROTOR_QUIET", "1")
    for label, run in (("libcosim", run_libcosim), ("ecos", run_ecos)):
        r = run(path, n, h, rec)
        print(label, [float(r[f"plant.{s}"][-1]) for s in STATES])
    print(versions())

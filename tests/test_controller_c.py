"""The C controller (controller/trirotor_control/c) against the Python one, its C unit tests, its build and binding.

- every shipped scenario's recorded trajectory (tests/reference/*.npz) replayed sample by sample
  through SmcTdeController and CSmcTdeController, report_applied included where thrusts are clipped:
  torques, S, h_hat and thrusts agree to 1e-12 relative (bit for bit on Linux);
- a fuzz over every switching mode, n = 1..4 and use_tde, with reports and refused steps;
- every error path raises the same exception, with the same words, and leaves the C state's bytes
  untouched;
- tests/c_controller/test_smc_tde.c compiled with the strict warning set (and -fanalyzer, and under
  AddressSanitizer + UBSan) and run; the header compiles as C++; only smc_tde_* is exported;
- cbuild.build_shared_library rebuilds exactly when sources or flags change, atomically.
"""

from __future__ import annotations

import ctypes
import math
import os
import random
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from trirotor_control import (
    EulerSingularityError,
    NonFiniteInputError,
    NonFiniteOutputError,
    SampleTimeError,
    SmcTdeController,
    SmcTdeParams,
    __version__,
    euler_matrix_inv,
    reaching_time_bound,
    thrusts_to_torques,
    torques_to_thrusts,
)
from trirotor_control import cbuild
from trirotor_control import c_binding
from trirotor_control.c_binding import CSmcTdeController

ROOT = Path(__file__).resolve().parents[1]
C_DIR = ROOT / "controller" / "trirotor_control" / "c"
C_TEST = ROOT / "tests" / "c_controller" / "test_smc_tde.c"
# Each C test program and the library source it tests.
C_PROGRAMS = {"smc_tde": (C_TEST, C_DIR / "smc_tde.c"),
              "thrust_allocation": (ROOT / "tests" / "c_controller" / "test_thrust_allocation.c",
                                    C_DIR / "thrust_allocation.c")}
REFERENCES = ROOT / "tests" / "reference"
STRICT = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wshadow", "-Werror",
          "-O2", "-ffp-contract=off")
TS = 0.003
Z = (0.0, 0.0, 0.0)
X1 = (-0.4363, 0.3142, 0.3491)
X2 = (0.2, -0.1, 0.3)
RTOL = 1e-12
# Python and C call the same libm in-process; with -ffp-contract=off they agree bit for bit. That is
# measured on Linux/glibc; elsewhere only the 1e-12 requirement is asserted.
BIT_IDENTICAL = sys.platform.startswith("linux")


def _cc() -> list[str]:
    return os.environ.get("CC", "").split() or ["cc"]


def rel_diff(a, b) -> float:
    """Largest |a - b| / max(|a|, |b|) over the elements (0 where both are 0)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = np.maximum(np.abs(a), np.abs(b))
    d = np.abs(a - b)
    return float(np.max(np.where(scale > 0, d / np.where(scale > 0, scale, 1.0), 0.0), initial=0.0))


# ------------------------------------------------------------ scenario replays
def _scenarios() -> list[Path]:
    from trirotor.spec.scenario import is_scenario_file

    return sorted(p for p in (ROOT / "scenarios").glob("*.toml") if is_scenario_file(p))


SCENARIOS = _scenarios()


def _reference_derivatives(sc, n: int) -> np.ndarray:
    """[order, axis, k] of the scenario's reference on t_k = k Ts, as trirotor.sim.master computes it."""
    from trirotor.spec.scenario import AXES
    from trirotor.spec.signals import BuildContext

    ctx = BuildContext(base_dir=sc.base_dir, duration=sc.duration + sc.Ts)
    t_grid = np.arange(sc.n_samples + 1) * sc.Ts
    ref = np.zeros((3, 3, sc.n_samples + 1))
    for i, axis in enumerate(AXES):
        spec = sc.reference.get(axis)
        if spec is not None:
            ref[0, i], ref[1, i], ref[2, i] = spec.build(ctx).sample_derivs(t_grid)
    return ref[:, :, :n]


def replay(path: Path) -> dict:
    """Feed one scenario's recorded states through both controllers; returns their outputs."""
    from trirotor.spec.scenario import load_scenario, smc_tde_params

    sc = load_scenario(path)
    if getattr(sc.controller, "type", None) != "smc_tde":
        pytest.skip(f"{path.stem}: controller type {getattr(sc.controller, 'type', '?')!r} is not smc_tde")
    with np.load(REFERENCES / f"{path.stem}.npz") as npz:
        rec = {name: npz[name] for name in npz.files}  # NpzFile decompresses on every access
    n = len(rec["time"])
    ref = _reference_derivatives(sc, n)
    # The recorded reference columns are what the recomputation gives (so x2d' is the run's too).
    for i, axis in enumerate(("phi", "theta", "psi")):
        assert np.array_equal(rec[f"{axis}_ref"], ref[0, i]), f"{axis}_ref"
        assert np.array_equal(rec[f"{axis}_dot_ref"], ref[1, i]), f"{axis}_dot_ref"
    p = smc_tde_params(sc)
    py, cc = SmcTdeController(p), CSmcTdeController(p)
    act = sc.actuation
    thrust_mode = act.mode == "thrust"
    lo = -math.inf if act.f_min is None else act.f_min
    hi = math.inf if act.f_max is None else act.f_max
    # The controller saw the sensors' output where the scenario has sensors (the *_meas columns).
    meas = "_meas" if "phi_meas" in rec else ""
    x1s = np.column_stack([rec[f"phi{meas}"], rec[f"theta{meas}"], rec[f"psi{meas}"]]).tolist()
    x2s = np.column_stack([rec[f"phi_dot{meas}"], rec[f"theta_dot{meas}"], rec[f"psi_dot{meas}"]]).tolist()
    servo = _tail_servo_allocator(sc) if thrust_mode and act.allocation == "tail_servo" else None
    servo_c = _tail_servo_allocator(sc, c_binding.CThrustAllocator)[0] if servo is not None else None
    x1d, x2d, x2dd = (list(zip(*ref[j].tolist())) for j in range(3))
    out = {name: np.empty((n, 3)) for name in ("u_py", "u_c", "S_py", "S_c", "hh_py", "hh_c", "f_py", "f_c", "f_alloc_c")}
    reported = 0
    for k in range(n):
        t = k * sc.Ts
        assert t == rec["time"][k]
        args = (t, tuple(x1s[k]), tuple(x2s[k]), x1d[k], x2d[k], x2dd[k])
        out["u_py"][k], out["u_c"][k] = py.step(*args), cc.step(*args)
        f_py, f_c = py.thrusts, cc.thrusts
        out["f_py"][k], out["f_c"][k] = f_py, f_c
        if servo is not None:  # trirotor.sim.master._tail_servo: the achieved torque when limited
            allocator, T = servo
            alloc = allocator.allocate(out["u_py"][k].tolist(), T)
            out["f_py"][k] = alloc.f
            out["f_alloc_c"][k] = servo_c.allocate(out["u_c"][k].tolist(), T).f
            if alloc.limited:
                py.report_applied(alloc.tau)
                cc.report_applied(alloc.tau)
                reported += 1
        # trirotor.sim.master: clip the thrusts and feed the torque they make back to the TDE
        elif thrust_mode and not (lo <= f_py[0] <= hi and lo <= f_py[1] <= hi and lo <= f_py[2] <= hi):
            f = tuple(min(max(v, lo), hi) for v in f_py)
            out["f_py"][k] = f
            applied = thrusts_to_torques(f, p.l1, p.l2, p.l3, p.alpha)
            py.report_applied(applied)
            cc.report_applied(applied)
            reported += 1
        out["S_py"][k], out["S_c"][k] = py.S, cc.S
        out["hh_py"][k], out["hh_c"][k] = py.h_hat, cc.h_hat
    out.update(rec=rec, reported=reported, servo=servo is not None, geometry=(p.l1, p.l2, p.l3, p.alpha), thrust_mode=thrust_mode, clipped=thrust_mode and (lo, hi) != (-math.inf, math.inf))
    return out


def _tail_servo_allocator(sc, cls=None):
    """The ThrustAllocator (or ``cls``) and total thrust of trirotor.sim.master._tail_servo for ``sc``."""
    from trirotor_control import ThrustAllocator

    a, nom = sc.actuation, sc.controller.nominal
    allocator = (cls or ThrustAllocator)(l1=nom.l1, l2=nom.l2, l3=nom.l3, mass=a.mass, f_min=a.f_min, f_max=a.f_max,
                                alpha_min=a.alpha_min, alpha_max=a.alpha_max)
    return allocator, allocator.hover_thrust if a.thrust is None else a.thrust


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_c_equals_python_on_every_shipped_scenario(path: Path) -> None:
    r = replay(path)
    rec = r["rec"]
    # The Python replay reproduces the recorded run exactly: the inputs are the run's inputs.
    assert np.array_equal(r["S_py"], np.column_stack([rec["S_phi"], rec["S_theta"], rec["S_psi"]]))
    assert np.array_equal(r["hh_py"], np.column_stack([rec["h_hat_phi"], rec["h_hat_theta"], rec["h_hat_psi"]]))
    if r["thrust_mode"]:
        assert np.array_equal(r["f_py"], np.column_stack([rec["f1"], rec["f2"], rec["f3"]]))
    else:
        assert np.array_equal(r["u_py"], np.column_stack([rec["tau_phi"], rec["tau_theta"], rec["tau_psi"]]))
    if r["clipped"]:
        assert r["reported"] > 0, "the scenario clips thrusts but no sample saturated: report path untested"
    diffs = {name: rel_diff(r[f"{name}_py"], r[f"{name}_c"]) for name in ("u", "S", "hh")}
    f_c = r["f_c"]
    geometry = r["geometry"]
    if not r["servo"]:  # the tail-servo allocation is not the controller's fixed-tilt thrusts
        diffs["f"] = rel_diff([torques_to_thrusts(u, *geometry) for u in r["u_py"].tolist()], f_c)
    else:  # the C allocator on the C torques gives the recorded thrusts
        assert rel_diff(r["f_alloc_c"], r["f_py"]) <= RTOL
        if BIT_IDENTICAL:
            assert np.array_equal(r["f_alloc_c"], r["f_py"])
    assert max(diffs.values()) <= RTOL, diffs
    if BIT_IDENTICAL:
        assert max(diffs.values()) == 0.0, diffs


def test_the_replays_cover_the_features() -> None:
    """The shipped scenarios exercise what the C code has to match: every switching mode used by a
    scenario, n > 1, use_tde off and report_applied (fast_reference clips the thrusts)."""
    from trirotor.spec.scenario import load_scenario, smc_tde_params

    params = [smc_tde_params(sc) for sc in map(load_scenario, SCENARIOS) if getattr(sc.controller, "type", "") == "smc_tde"]
    assert {"sign", "tanh"} <= {p.switching for p in params}
    assert any(p.n > 1 for p in params) and any(not p.use_tde for p in params)
    assert any(p.stem == "fast_reference" for p in SCENARIOS)


# ------------------------------------------------------------------------ fuzz
MODES = [dict(), dict(switching="sat", phi_b=0.05), dict(switching="tanh", phi_b=0.2),
         dict(switching="sign", phi_b=0.1)]


@pytest.mark.parametrize("tde_filter_tau", [None, 0.01], ids=["unfiltered", "filtered"])
@pytest.mark.parametrize("n", [1, 2, 3, 4])
@pytest.mark.parametrize("use_tde", [True, False])
@pytest.mark.parametrize("mode", MODES, ids=["sign", "sat", "tanh", "sign_phib"])
def test_fuzz_c_equals_python(mode, n, use_tde, tde_filter_tau) -> None:
    rnd = random.Random(hash((n, use_tde, str(mode), tde_filter_tau)) & 0xFFFF)
    p = SmcTdeParams(L=n * TS, use_tde=use_tde, lam=(8.0, 10.0, 12.0), K=(1.5, 2.0, 2.5),
                     tde_filter_tau=tde_filter_tau, **mode)
    py, cc = SmcTdeController(p), CSmcTdeController(p)
    k = 0
    worst = 0.0
    for _ in range(1500):
        vec = [tuple(rnd.uniform(-1.2, 1.2) * s for _ in range(3)) for s in (1.0, 3.0, 1.0, 3.0, 10.0)]
        t = k * TS
        r = rnd.random()
        if r < 0.03:
            vec[rnd.randrange(5)] = (math.nan, 0.0, 0.0)
        elif r < 0.05:
            t += 2 * TS  # a skipped sample
        outs = []
        for ctl in (py, cc):
            try:
                outs.append(ctl.step(t, *vec))
            except ValueError as exc:
                outs.append((type(exc), str(exc)))
        assert type(outs[0]) is type(outs[1])
        if isinstance(outs[0][0], type):
            assert outs[0] == outs[1]
            continue
        k += 1
        if rnd.random() < 0.25:
            applied = tuple(u * rnd.uniform(0.3, 1.0) for u in outs[0])
            py.report_applied(applied)
            cc.report_applied(applied)
        for a, b in ((outs[0], outs[1]), (py.S, cc.S), (py.h_hat, cc.h_hat), (py.e, cc.e),
                     (py.u_applied, cc.u_applied), (py.thrusts, cc.thrusts)):
            worst = max(worst, rel_diff(a, b))
        if rnd.random() < 0.005:
            py.reset()
            cc.reset()
            k = 0
    assert py.steps == cc.steps
    assert worst <= RTOL
    if BIT_IDENTICAL:
        assert worst == 0.0


def test_long_delay_builds_a_larger_library() -> None:
    """n above SMC_TDE_MAX_DELAY (16) is handled by a library compiled with a larger maximum."""
    p = SmcTdeParams(L=20 * TS)
    py, cc = SmcTdeController(p), CSmcTdeController(p)
    assert cc.library_path != CSmcTdeController(SmcTdeParams()).library_path
    for k in range(60):
        x1 = (0.1 * math.sin(k), 0.2, -0.1)
        x2 = (0.3 * math.cos(k), -0.2, 0.1 * k / 60)
        assert rel_diff(py.step(k * TS, x1, x2, Z, Z, Z), cc.step(k * TS, x1, x2, Z, Z, Z)) <= RTOL
        assert rel_diff(py.h_hat, cc.h_hat) <= RTOL


# ------------------------------------------------------------ errors and state
def snapshot(c: CSmcTdeController):
    return (bytes(c._mem), c.S, c.e, c.h_hat, c.u, c.u_applied, c.steps)


def run_steps(c, k0, k1):
    out = []
    for k in range(k0, k1):
        x1 = (X1[0] + 0.01 * k, X1[1] - 0.005 * k, X1[2])
        x2 = tuple(v * (1 + 0.1 * k) for v in X2)
        out.append(c.step(k * TS, x1, x2, Z, (0.1, 0.0, 0.0), Z))
    return out


ARGS = ["t", "x1", "x2", "x1d", "x2d", "x2d_dot"]
WHERE = [("t", None)] + [(a, i) for a in ARGS[1:] for i in range(3)]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("arg,comp", WHERE)
def test_non_finite_input_same_error_and_state_untouched(bad, arg, comp):
    p = SmcTdeParams(L=2 * TS)
    py, cc, twin = SmcTdeController(p), CSmcTdeController(p), CSmcTdeController(p)
    for c in (py, cc, twin):
        run_steps(c, 0, 4)
    before = snapshot(cc)
    vals = {"t": 4 * TS, "x1": list(X1), "x2": list(X2), "x1d": [0.0] * 3, "x2d": [0.0] * 3, "x2d_dot": [0.0] * 3}
    if arg == "t":
        vals["t"] = bad
    else:
        vals[arg][comp] = bad
    errors = []
    for c in (py, cc):
        with pytest.raises(NonFiniteInputError) as ei:
            c.step(*(vals[k] for k in ARGS))
        errors.append(ei.value)
    assert (errors[1].argument, errors[1].component) == (arg, comp)
    assert str(errors[1]) == str(errors[0])
    assert snapshot(cc) == before
    assert run_steps(cc, 4, 9) == run_steps(twin, 4, 9)


def _both(p=None, **kw):
    p = p or SmcTdeParams()
    return SmcTdeController(p, **kw), CSmcTdeController(p, **kw)


def _same_error(ctls, exc_type, *args, method="step"):
    msgs = []
    for c in ctls:
        with pytest.raises(exc_type) as ei:
            getattr(c, method)(*args)
        msgs.append(str(ei.value))
    return msgs


def test_sample_time_euler_and_overflow_errors_match_python():
    py, cc = _both()
    for c in (py, cc):
        c.step(10.0, X1, X2, Z, Z, Z)
        c.step(10.0 + TS, X1, X2, Z, Z, Z)
    before = snapshot(cc)
    for bad_t in (10.0 + TS, 10.0 + 3 * TS, 10.0 + 1.5 * TS, 10.0):
        a, b = _same_error((py, cc), SampleTimeError, bad_t, X1, X2, Z, Z, Z)
        assert a == b and "advance by Ts" in b
    for theta in (math.pi / 2 - 1e-3, -math.pi / 2):
        a, b = _same_error((py, cc), EulerSingularityError, 10.0 + 2 * TS, (0.0, theta, 0.0), X2, Z, Z, Z)
        assert a == b and "cos_theta_min" in b
    _same_error((py, cc), NonFiniteOutputError, 10.0 + 2 * TS, X1, (1e200, 1e200, -1e200), Z, Z, Z)
    with pytest.raises((NonFiniteOutputError, NonFiniteInputError)):
        cc.step(10.0 + 2 * TS, X1, (1.7e308, 1.7e308, 1.7e308), Z, Z, Z)  # the input sum overflows
    assert snapshot(cc) == before
    assert cc.step(10.0 + 2 * TS + 1e-9, X1, X2, Z, Z, Z) == py.step(10.0 + 2 * TS + 1e-9, X1, X2, Z, Z, Z)
    free_py, free_c = _both(time_tolerance=None)
    for t in (0.0, 5.0, 5.0):
        assert free_py.step(t, X1, X2, Z, Z, Z) == free_c.step(t, X1, X2, Z, Z, Z)


def test_report_applied_errors_and_effect():
    py, cc = _both(SmcTdeParams(L=2 * TS))
    a, b = _same_error((py, cc), RuntimeError, Z, method="report_applied")
    assert a == b
    u = cc.step(0.0, X1, X2, Z, Z, Z)
    py.step(0.0, X1, X2, Z, Z, Z)
    before = snapshot(cc)
    a, b = _same_error((py, cc), NonFiniteInputError, (0.0, math.nan, 0.0), method="report_applied")
    assert a == b and "tau_applied[1]" in b
    assert snapshot(cc) == before
    with pytest.raises(ValueError):
        cc.report_applied((1.0, 2.0))
    with pytest.raises(TypeError):
        cc.report_applied((1.0, "2", 3.0))
    assert snapshot(cc) == before
    applied = (u[0] * 0.5, u[1] - 0.1, 0.0)
    for c in (py, cc):
        c.report_applied(u)  # overridden by the second call
        c.report_applied(applied)
    assert cc.u == u and cc.u_applied == applied == py.u_applied
    assert run_steps(cc, 1, 5) == run_steps(py, 1, 5)


def test_reset_equals_fresh_and_properties():
    p = SmcTdeParams(L=3 * TS, switching="tanh", phi_b=0.1)
    used, fresh = CSmcTdeController(p), CSmcTdeController(p)
    run_steps(used, 0, 7)
    used.report_applied(Z)
    used.reset()
    assert used.steps == 0 and used.h_hat == Z and used.u == Z and used.S == Z and used.u_applied == Z
    assert snapshot(used) == snapshot(fresh)
    assert run_steps(used, 0, 8) == run_steps(fresh, 0, 8)
    assert used.steps == 8 and used.params is p
    for name in ("S", "e", "h_hat", "u", "thrusts", "params", "u_applied", "steps"):
        with pytest.raises(AttributeError):
            setattr(used, name, Z)
    assert all(isinstance(v, tuple) and len(v) == 3 and all(type(x) is float for x in v)
               for v in (used.S, used.e, used.h_hat, used.u, used.u_applied, used.thrusts))


def test_constructor_and_input_checks():
    with pytest.raises(TypeError):
        CSmcTdeController({"K": 2.0})  # type: ignore[arg-type]
    for tol in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="time_tolerance"):
            CSmcTdeController(SmcTdeParams(), time_tolerance=tol)
    assert CSmcTdeController().params == SmcTdeParams()
    c = CSmcTdeController()
    before = snapshot(c)
    with pytest.raises(ValueError, match="x2 must have 3 components, got 2"):
        c.step(0.0, X1, (0.0, 0.0), Z, Z, Z)
    with pytest.raises(TypeError, match="x1d must hold real numbers"):
        c.step(0.0, X1, X2, (0.0, "a", 0.0), Z, Z)
    with pytest.raises(TypeError, match="t must be a real number"):
        c.step("0", X1, X2, Z, Z, Z)
    assert snapshot(c) == before
    np_in = c.step(0.0, np.array(X1), np.array(X2), np.zeros(3), np.zeros(3), np.zeros(3))
    assert np_in == SmcTdeController().step(0.0, X1, X2, Z, Z, Z)


@pytest.mark.parametrize("tau", [-1e-3, -math.inf, math.inf, math.nan])
def test_tde_filter_tau_validated_alike(tau):
    """Python names tde_filter_tau; C's own check (fed directly) returns its status code."""
    with pytest.raises(c_binding.ParameterError, match="tde_filter_tau"):
        SmcTdeParams(tde_filter_tau=tau)
    lib = c_binding.load_library()
    cp = c_binding.c_params(SmcTdeParams())
    cp.tde_filter_tau = tau
    mem = (ctypes.c_double * -(-lib.smc_tde_sizeof() // 8))()
    st = lib.smc_tde_init(mem, ctypes.byref(cp), ctypes.c_double(1e-3))
    assert st == -28 and "tde_filter_tau" in lib.smc_tde_status_string(st).decode()
    for off in (0, 0.0, None):  # 0 and None both mean no filter, in both implementations
        assert SmcTdeParams(tde_filter_tau=off) == SmcTdeParams()
    with pytest.raises(c_binding.ParameterError, match="tde_filter_tau"):
        SmcTdeParams(tde_filter_tau="0.01")


def test_filter_off_is_the_unfiltered_law_and_on_differs():
    """tde_filter_tau = None is today's law (same bytes of state after the same steps); on, h_hat
    changes from the second estimate on, in C and Python alike."""
    off, on = (SmcTdeParams(L=2 * TS), SmcTdeParams(L=2 * TS, tde_filter_tau=0.02))
    c_off, c_on = CSmcTdeController(off), CSmcTdeController(on)
    run_steps(c_off, 0, 3)
    run_steps(c_on, 0, 3)
    assert c_off.h_hat == c_on.h_hat != Z  # k = n: the first estimate starts the filter
    run_steps(c_off, 3, 6)
    run_steps(c_on, 3, 6)
    assert c_off.h_hat != c_on.h_hat


# ------------------------------------------------------------------- helpers
def test_c_helpers_equal_the_python_ones():
    rnd = random.Random(5)
    for _ in range(200):
        tau = tuple(rnd.uniform(-2, 2) for _ in range(3))
        geo = (rnd.uniform(0.1, 1), rnd.uniform(0.1, 1), rnd.uniform(0.1, 1), rnd.uniform(0.1, 3.0))
        assert c_binding.torques_to_thrusts(tau, *geo) == torques_to_thrusts(tau, *geo)
        assert c_binding.thrusts_to_torques(tau, *geo) == thrusts_to_torques(tau, *geo)
        phi, theta = rnd.uniform(-3, 3), rnd.uniform(-1.4, 1.4)
        er = c_binding.body_to_euler_rates(phi, theta, tau)
        wi = euler_matrix_inv(phi, theta)
        assert rel_diff(er, [sum(wi[i][j] * tau[j] for j in range(3)) for i in range(3)]) < 1e-12
        assert rel_diff(c_binding.euler_to_body_rates(phi, theta, er), tau) < 1e-12
        S0 = tuple(rnd.uniform(-5, 5) for _ in range(3))
        K = tuple(rnd.uniform(1, 3) for _ in range(3))
        d = tuple(rnd.uniform(0, 0.9) for _ in range(3))
        assert c_binding.reaching_time_bound(S0, K, d) == reaching_time_bound(S0, K, d)
    with pytest.raises(ValueError, match="allocation"):
        c_binding.torques_to_thrusts(Z, 0.275, 0.42, 0.52, 0.0)
    with pytest.raises(EulerSingularityError):
        c_binding.body_to_euler_rates(0.0, math.pi / 2, X2)
    with pytest.raises(ValueError, match=r"gain condition \(16\) violated on axis 1"):
        c_binding.reaching_time_bound((1.0, 1.0, 1.0), (2.0, 2.0, 2.0), (0.0, 2.0, 0.0))
    with pytest.raises(ValueError, match=r"gain condition \(16\) violated on axis 1"):
        reaching_time_bound((1.0, 1.0, 1.0), (2.0, 2.0, 2.0), (0.0, 2.0, 0.0))


def test_header_version_equals_package_version():
    text = (C_DIR / "smc_tde.h").read_text()
    assert f'#define SMC_TDE_VERSION "{__version__}"' in text


# ------------------------------------------------------------ the C test program
def _compile(tmp: Path, name: str, *flags: str, program: str = "smc_tde") -> Path:
    exe = tmp / name
    test, source = C_PROGRAMS[program]
    cmd = [*_cc(), *STRICT, *flags, f"-I{C_DIR}", str(test), str(source), "-o", str(exe), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, f"{' '.join(cmd)}\n{r.stdout}{r.stderr}"
    assert r.stderr.strip() == "", r.stderr  # no warning at all
    return exe


def _run(exe: Path) -> str:
    r = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.strip().endswith(", 0 failed"), r.stdout
    return r.stdout


def _gcc_supports(flag: str) -> bool:
    r = subprocess.run([*_cc(), flag, "-x", "c", "-c", "-o", os.devnull, "-"], input="int x;\n",
                       capture_output=True, text=True)
    return r.returncode == 0


@pytest.mark.parametrize("program", list(C_PROGRAMS))
def test_c_unit_tests_strict_flags(tmp_path, program):
    assert int(_run(_compile(tmp_path, f"test_{program}", program=program)).split()[-4]) > 1000


@pytest.mark.slow  # gcc -fanalyzer / ASan+UBSan builds; fast sibling: test_c_unit_tests_strict_flags
@pytest.mark.parametrize("program", list(C_PROGRAMS))
def test_c_library_is_clean_under_fanalyzer(tmp_path, program):
    if not _gcc_supports("-fanalyzer"):
        pytest.skip("the C compiler has no -fanalyzer (GCC >= 10)")
    _compile(tmp_path, f"test_{program}_analyzed", "-fanalyzer", program=program)


@pytest.mark.slow  # gcc -fanalyzer / ASan+UBSan builds; fast sibling: test_c_unit_tests_strict_flags
@pytest.mark.parametrize("program", list(C_PROGRAMS))
def test_c_unit_tests_under_sanitizers(tmp_path, program):
    flags = ("-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all")
    if not _gcc_supports(flags[1]):
        pytest.skip("the C compiler cannot build with AddressSanitizer/UBSan here")
    _run(_compile(tmp_path, f"test_{program}_asan", *flags, program=program))


def test_header_compiles_as_cpp(tmp_path):
    cxx = shutil.which("c++") or shutil.which("g++") or shutil.which("clang++")
    if cxx is None:
        pytest.skip("no C++ compiler")
    src = tmp_path / "use.cpp"
    src.write_text('#include "smc_tde.h"\n#include "thrust_allocation.h"\n'
                   "int main() { smc_tde_controller c; smc_tde_params p; thrust_alloc a; thrust_alloc_params q;\n"
                   "smc_tde_params_default(&p); thrust_alloc_params_default(&q);\n"
                   "return smc_tde_init(&c, &p, 1e-3) + thrust_alloc_init(&a, &q); }\n")
    r = subprocess.run([cxx, "-std=c++11", "-Wall", "-Wextra", "-Werror", f"-I{C_DIR}", "-fsyntax-only", str(src)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_library_exports_only_the_api():
    nm = shutil.which("nm")
    if nm is None or not sys.platform.startswith("linux"):
        pytest.skip("nm -D needed (Linux)")
    for lib, prefix, header in ((CSmcTdeController().library_path, "smc_tde_", "smc_tde.h"),
                                (c_binding.CThrustAllocator().library_path, "thrust_alloc_", "thrust_allocation.h")):
        r = subprocess.run([nm, "-D", "--defined-only", str(lib)], capture_output=True, text=True, check=True)
        names = {line.split()[-1] for line in r.stdout.splitlines() if line.split()[1:2] == ["T"]}
        text = (C_DIR / header).read_text()
        assert names and all(n.startswith(prefix) and f"{n}(" in text for n in names), names


# -------------------------------------------------------------------- the build
def _sources(tmp: Path) -> tuple[Path, Path]:
    d = tmp / "src"
    d.mkdir()
    return shutil.copy(C_DIR / "smc_tde.c", d), shutil.copy(C_DIR / "smc_tde.h", d)


def test_build_rebuilds_only_when_sources_or_flags_change(tmp_path):
    src, hdr = (Path(p) for p in _sources(tmp_path))
    out = tmp_path / "build"
    lib = cbuild.build_shared_library("smc_tde", [src], depends=[hdr], build_dir=out)
    assert lib.parent == out and lib.is_file() and lib.name.startswith("libsmc_tde-")
    mtime = lib.stat().st_mtime_ns
    assert cbuild.build_shared_library("smc_tde", [src], depends=[hdr], build_dir=out) == lib
    assert lib.stat().st_mtime_ns == mtime  # not compiled again
    hdr.write_text(hdr.read_text() + "\n/* a change */\n")
    lib2 = cbuild.build_shared_library("smc_tde", [src], depends=[hdr], build_dir=out)
    assert lib2 != lib and lib2.is_file() and lib.is_file()  # the old build stays for whoever loaded it
    lib3 = cbuild.build_shared_library("smc_tde", [src], depends=[hdr], build_dir=out,
                                       defines=("SMC_TDE_MAX_DELAY=4",))
    assert lib3 not in (lib, lib2)
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in (lib, lib2, lib3))  # no temp left


def test_build_errors_name_the_cause(tmp_path, monkeypatch):
    src, hdr = (Path(p) for p in _sources(tmp_path))
    src.write_text(src.read_text() + "\nint broken(void) { return }\n")
    with pytest.raises(cbuild.CBuildError, match="compiling smc_tde failed") as ei:
        cbuild.build_shared_library("smc_tde", [src], depends=[hdr], build_dir=tmp_path / "b")
    assert "error" in ei.value.output
    assert not any((tmp_path / "b").iterdir())
    with pytest.raises(cbuild.CBuildError, match="not found"):
        cbuild.build_shared_library("smc_tde", [tmp_path / "missing.c"], build_dir=tmp_path / "b")
    monkeypatch.setenv("CC", "/nonexistent/cc")
    with pytest.raises(cbuild.CBuildError, match="cannot run the C compiler"):
        cbuild.build_shared_library("smc_tde", [C_DIR / "smc_tde.c"], build_dir=tmp_path / "c")


def test_binding_builds_into_the_given_or_default_build_dir(tmp_path, monkeypatch):
    c = CSmcTdeController(build_dir=tmp_path / "mine")
    assert c.library_path.parent == tmp_path / "mine"
    monkeypatch.setenv("TRIROTOR_BUILD_DIR", str(tmp_path / "env"))
    assert CSmcTdeController().library_path.parent == tmp_path / "env"
    monkeypatch.delenv("TRIROTOR_BUILD_DIR")
    assert CSmcTdeController().library_path.parent == cbuild.default_build_dir() == ROOT / "build"


@pytest.mark.slow  # builds all four artefacts; fast sibling: tests/test_fmu_build.py::test_CC_is_honoured
def test_one_compiler_lookup_and_one_flag_set_for_every_artefact(tmp_path, monkeypatch):
    """$CC is parsed once, with shlex (a quoted path with a space, an extra argument), and every C
    artefact (a ctypes library, the native engine, the plant FMU, the controller FMU) is compiled
    with cbuild.C_FLAGS, the FMUs also with -fvisibility=hidden."""
    from trirotor.fmi.controller_fmu import build_controller_fmu
    from trirotor.fmi.fmu_build import build_fmu
    from trirotor.sim.native_engine import load_native_library

    folder = tmp_path / "a folder"
    folder.mkdir()
    log = tmp_path / "cc.log"
    wrapper = folder / "my cc"
    wrapper.write_text(f'#!/bin/sh\necho "$@" >> "{log}"\nexec cc "$@"\n')
    wrapper.chmod(0o755)
    monkeypatch.setenv("CC", f"'{wrapper}' -DTRIROTOR_CC_ARG=1")
    assert cbuild.compiler() == [str(wrapper), "-DTRIROTOR_CC_ARG=1"]
    monkeypatch.setenv("CC", "  ")
    assert cbuild.compiler() == ["cc"]
    monkeypatch.setenv("CC", f"'{wrapper}' -DTRIROTOR_CC_ARG=1")
    out = tmp_path / "out"
    cbuild.build_shared_library("smc_tde", [C_DIR / "smc_tde.c"], depends=[C_DIR / "smc_tde.h"], build_dir=out)
    load_native_library(out)
    build_fmu(out, force=True)
    build_controller_fmu(out, force=True)
    lines = log.read_text().splitlines()
    assert len(lines) == 4
    for line, fmu in zip(lines, (False, False, True, True)):
        args = line.split()
        assert args[0] == "-DTRIROTOR_CC_ARG=1" and args[1:1 + len(cbuild.C_FLAGS)] == list(cbuild.C_FLAGS), line
        assert ("-fvisibility=hidden" in args) is fmu, line
    with pytest.raises(ValueError, match="one flag set"):
        cbuild.compile_command([C_DIR / "smc_tde.c"], "out.so", flags=("-O0",))

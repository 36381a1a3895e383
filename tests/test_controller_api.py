"""API contract: parameter validation, non-finite policy, timing, report_applied, reset, imports."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from trirotor_control import (
    EulerSingularityError,
    NonFiniteInputError,
    NonFiniteOutputError,
    ParameterError,
    SampleTimeError,
    SmcTdeController,
    SmcTdeParams,
    euler_matrix_inv,
)

REPO = Path(__file__).resolve().parents[1]
TS = 0.003
Z = (0.0, 0.0, 0.0)
X1 = (-0.4363, 0.3142, 0.3491)
X2 = (0.2, -0.1, 0.3)


# --------------------------------------------------------------- parameters
def test_defaults_are_the_papers():
    p = SmcTdeParams()
    assert p.lam == (10.0, 10.0, 10.0) and p.K == (2.0, 2.0, 2.0)
    assert (p.Ts, p.L, p.n) == (0.003, 0.003, 1)
    assert (p.Ix, p.Iy, p.Iz) == (0.111132, 0.13282, 0.249039)
    assert (p.l1, p.l2, p.l3) == (0.275, 0.42, 0.52)
    assert p.alpha == pytest.approx(math.pi / 6)
    assert p.switching == "sign" and p.use_tde is True


def test_vector_and_scalar_gains_and_n():
    p = SmcTdeParams(lam=[1, 2, 3], K=4, L=0.006)
    assert p.lam == (1.0, 2.0, 3.0) and p.K == (4.0, 4.0, 4.0) and p.n == 2
    assert SmcTdeParams(Ts=0.001, L=0.007).n == 7
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.K = 3.0  # type: ignore[misc]
    assert dataclasses.replace(p, L=0.009).n == 3


@pytest.mark.parametrize(
    "kw,msg",
    [
        (dict(K=(2.0, -2.0, 2.0)), r"K\[1\] must be > 0, got -2.0"),
        (dict(K=0.0), r"K must be > 0, got 0.0"),
        (dict(lam=(10.0, 10.0, math.nan)), r"lam\[2\] must be finite, got nan"),
        (dict(lam=(1.0, 2.0)), r"lam must be a scalar or have 3 components, got 2"),
        (dict(K="2"), r"K must be a scalar or 3 real numbers"),
        (dict(L=0.0045), r"L must be a positive integer multiple of Ts \(L/Ts = 1.5"),
        (dict(L=0.001), r"L must be a positive integer multiple of Ts \(L/Ts = 0.333"),
        (dict(L=-0.003), r"L must be > 0, got -0.003"),
        (dict(Ts=math.inf), r"Ts must be finite, got inf"),
        (dict(Ts=0.0), r"Ts must be > 0"),
        (dict(Ix=-0.1), r"Ix must be > 0, got -0.1"),
        (dict(Iz=math.nan), r"Iz must be finite"),
        (dict(l2=0.0), r"l2 must be > 0"),
        (dict(Iy=True), r"Iy must be a real number, got True"),
        (dict(alpha=0.0), r"alpha must be in \(0, pi\)"),
        (dict(alpha=math.pi), r"alpha must be in \(0, pi\)"),
        (dict(alpha=-1.0), r"alpha must be in \(0, pi\)"),
        (dict(alpha=math.nan), r"alpha must be finite"),
        (dict(switching="sgn"), r"switching must be one of \('sign', 'sat', 'tanh'\), got 'sgn'"),
        (dict(switching="tanh"), r"phi_b \(> 0\) is required when switching='tanh'"),
        (dict(switching="sat", phi_b=0.0), r"phi_b must be > 0, got 0.0"),
        (dict(switching="sat", phi_b=-1.0), r"phi_b must be > 0"),
        (dict(use_tde=1), r"use_tde must be a bool, got 1"),
        (dict(cos_theta_min=0.0), r"cos_theta_min must be in \(0, 1\)"),
    ],
)
def test_parameter_validation_messages(kw, msg):
    with pytest.raises(ParameterError, match=msg):
        SmcTdeParams(**kw)


def test_parameter_error_is_value_error():
    assert issubclass(ParameterError, ValueError)
    with pytest.raises(ValueError):
        SmcTdeParams(K=-1.0)


def test_controller_constructor_checks():
    with pytest.raises(TypeError):
        SmcTdeController({"K": 2.0})  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        SmcTdeController(SmcTdeParams(), time_tolerance=0.0)
    assert SmcTdeController().params == SmcTdeParams()


# -------------------------------------------------------------- state helper
def snapshot(c: SmcTdeController):
    return (c.S, c.e, c.h_hat, c.u, c.u_applied, c.steps, list(c._buf), c._t_prev)


def run_steps(c, k0, k1, x2scale=1.0):
    out = []
    for k in range(k0, k1):
        x1 = (X1[0] + 0.01 * k, X1[1] - 0.005 * k, X1[2])
        x2 = tuple(x2scale * v * (1 + 0.1 * k) for v in X2)
        out.append(c.step(k * TS, x1, x2, Z, (0.1, 0.0, 0.0), Z))
    return out


# ------------------------------------------------------------------ non-finite
ARGS = ["t", "x1", "x2", "x1d", "x2d", "x2d_dot"]


WHERE = [("t", None)] + [(a, i) for a in ARGS[1:] for i in range(3)]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("arg,comp", WHERE)
def test_non_finite_input_raises_and_leaves_state(bad, arg, comp):
    p = SmcTdeParams(L=2 * TS)
    a, b = SmcTdeController(p), SmcTdeController(p)
    run_steps(a, 0, 4)
    run_steps(b, 0, 4)
    before = snapshot(a)
    vals = {"t": 4 * TS, "x1": list(X1), "x2": list(X2), "x1d": [0.0] * 3, "x2d": [0.0] * 3, "x2d_dot": [0.0] * 3}
    if arg == "t":
        vals["t"] = bad
    else:
        vals[arg][comp] = bad
    with pytest.raises(NonFiniteInputError) as ei:
        a.step(*(vals[k] for k in ARGS))
    assert ei.value.argument == arg
    assert ei.value.component == comp
    assert (f"{arg}[{comp}]" if arg != "t" else "input t") in str(ei.value)
    assert snapshot(a) == before
    # The caller holds the last command (a.u) and continues: identical to a twin that never saw it.
    assert run_steps(a, 4, 9) == run_steps(b, 4, 9)


def test_overflowing_finite_input_never_returns_non_finite_torque():
    c = SmcTdeController()
    run_steps(c, 0, 2)
    before = snapshot(c)
    with pytest.raises(NonFiniteOutputError):
        c.step(2 * TS, X1, (1e200, 1e200, -1e200), Z, Z, Z)
    with pytest.raises((NonFiniteOutputError, NonFiniteInputError)):
        c.step(2 * TS, X1, (1.7e308, 1.7e308, 1.7e308), Z, Z, Z)  # the input sum overflows
    assert snapshot(c) == before


def test_no_non_finite_torque_in_a_fuzz():
    import random

    rnd = random.Random(1)
    specials = [math.nan, math.inf, -math.inf, 1e300, -1e300, 1e-300, 0.0]
    c = SmcTdeController(SmcTdeParams(L=2 * TS))
    k = 0
    for _ in range(3000):
        vec = [[rnd.uniform(-1, 1) for _ in range(3)] for _ in range(5)]
        if rnd.random() < 0.3:
            vec[rnd.randrange(5)][rnd.randrange(3)] = rnd.choice(specials)
        try:
            u = c.step(k * TS, *vec)
        except (NonFiniteInputError, NonFiniteOutputError, EulerSingularityError):
            continue
        assert all(math.isfinite(x) for x in u)
        assert all(math.isfinite(x) for x in c.h_hat)
        k += 1
    assert k > 1000


def test_euler_singularity():
    p = SmcTdeParams()
    c = SmcTdeController(p)
    run_steps(c, 0, 2)
    before = snapshot(c)
    with pytest.raises(EulerSingularityError, match="cos_theta_min"):
        c.step(2 * TS, (0.0, math.pi / 2 - 1e-3, 0.0), X2, Z, Z, Z)
    with pytest.raises(EulerSingularityError):
        c.step(2 * TS, (0.0, -math.pi / 2, 0.0), X2, Z, Z, Z)
    assert snapshot(c) == before
    # just outside the threshold is accepted
    th = math.acos(p.cos_theta_min) - 1e-6
    assert all(math.isfinite(v) for v in c.step(2 * TS, (0.0, th, 0.0), X2, Z, Z, Z))
    loose = SmcTdeController(SmcTdeParams(cos_theta_min=1e-3))
    loose.step(0.0, (0.0, math.pi / 2 - 0.01, 0.0), X2, Z, Z, Z)
    assert abs(euler_matrix_inv(0.0, math.pi / 2 - 0.01)[2][2]) > 99


# ---------------------------------------------------------------------- timing
def test_sample_time_must_advance_by_Ts():
    c = SmcTdeController()
    c.step(10.0, X1, X2, Z, Z, Z)
    c.step(10.0 + TS, X1, X2, Z, Z, Z)
    before = snapshot(c)
    for bad_t in (10.0 + TS, 10.0 + 3 * TS, 10.0 + 1.5 * TS, 10.0):
        with pytest.raises(SampleTimeError, match="advance by Ts"):
            c.step(bad_t, X1, X2, Z, Z, Z)
    assert snapshot(c) == before
    c.step(10.0 + 2 * TS + 1e-9, X1, X2, Z, Z, Z)  # tiny jitter tolerated
    c.reset()
    c.step(0.0, X1, X2, Z, Z, Z)  # after reset any start time is fine
    free = SmcTdeController(time_tolerance=None)
    free.step(0.0, X1, X2, Z, Z, Z)
    free.step(5.0, X1, X2, Z, Z, Z)


def test_accumulated_float_time_is_accepted():
    c = SmcTdeController()
    t = 0.0
    for _ in range(5000):
        c.step(t, X1, X2, Z, Z, Z)
        t += TS


# -------------------------------------------------------------- report_applied
@pytest.mark.parametrize("n", [1, 2])
def test_report_applied_changes_h_hat_by_g_times_difference(n):
    p = SmcTdeParams(L=n * TS)
    a, b = SmcTdeController(p), SmcTdeController(p)
    x1s = [(0.1 * k, -0.05 * k, 0.02 * k) for k in range(n + 1)]
    x2s = [(0.3, -0.2 + 0.1 * k, 0.1) for k in range(n + 1)]
    ua = a.step(0.0, x1s[0], x2s[0], Z, Z, Z)
    ub = b.step(0.0, x1s[0], x2s[0], Z, Z, Z)
    assert ua == ub
    applied = (ua[0] * 0.5, ua[1] - 0.1, max(min(ua[2], 0.05), -0.05))  # e.g. saturated
    b.report_applied(applied)
    assert b.u == ub and b.u_applied == applied and a.u_applied == ua
    for k in range(1, n + 1):
        a.step(k * TS, x1s[k], x2s[k], Z, Z, Z)
        b.step(k * TS, x1s[k], x2s[k], Z, Z, Z)
    # h_hat = ... - g(x_0) u_0: reporting u_applied instead of u adds g(x_0) (u - u_applied).
    Winv = euler_matrix_inv(x1s[0][0], x1s[0][1])
    d = [(ua[i] - applied[i]) / (p.Ix, p.Iy, p.Iz)[i] for i in range(3)]
    expected = [a.h_hat[i] + sum(Winv[i][j] * d[j] for j in range(3)) for i in range(3)]
    assert b.h_hat == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert b.h_hat != a.h_hat


def test_report_applied_same_value_is_a_no_op_and_errors():
    a, b = SmcTdeController(), SmcTdeController()
    with pytest.raises(RuntimeError):
        a.report_applied((0.0, 0.0, 0.0))
    u = a.step(0.0, X1, X2, Z, Z, Z)
    b.step(0.0, X1, X2, Z, Z, Z)
    before = snapshot(a)
    with pytest.raises(NonFiniteInputError, match=r"tau_applied\[1\]"):
        a.report_applied((0.0, math.nan, 0.0))
    assert snapshot(a) == before
    a.report_applied(u)
    assert run_steps(a, 1, 4) == run_steps(b, 1, 4)


# ------------------------------------------------------------------------ reset
def test_reset_equals_fresh_controller():
    p = SmcTdeParams(L=3 * TS, switching="tanh", phi_b=0.1)
    used, fresh = SmcTdeController(p), SmcTdeController(p)
    run_steps(used, 0, 7, x2scale=3.0)
    used.report_applied((0.0, 0.0, 0.0))
    used.reset()
    assert used.steps == 0 and used.h_hat == Z and used.u == Z and used.S == Z
    assert snapshot(used) == snapshot(fresh)
    assert run_steps(used, 0, 8) == run_steps(fresh, 0, 8)


def test_read_only_properties():
    c = SmcTdeController()
    c.step(0.0, X1, X2, Z, Z, Z)
    for name in ("S", "e", "h_hat", "u", "thrusts", "params", "u_applied", "steps"):
        with pytest.raises(AttributeError):
            setattr(c, name, (0.0, 0.0, 0.0))
    assert all(isinstance(v, tuple) and len(v) == 3 for v in (c.S, c.e, c.h_hat, c.u, c.thrusts))


def test_accepts_numpy_inputs():
    np = pytest.importorskip("numpy")
    a, b = SmcTdeController(), SmcTdeController()
    ua = a.step(0.0, np.array(X1), np.array(X2), np.zeros(3), np.zeros(3), np.zeros(3))
    ub = b.step(0.0, X1, X2, Z, Z, Z)
    assert ua == pytest.approx(ub, rel=1e-15)
    with pytest.raises(NonFiniteInputError):
        a.step(TS, np.array([np.nan, 0, 0]), np.array(X2), Z, Z, Z)


# ---------------------------------------------------------------------- imports
def test_import_controller_without_fmpy_or_harness():
    code = textwrap.dedent(
        f"""
        import sys
        BLOCKED = ("fmpy", "trirotor")
        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in BLOCKED:
                    raise ImportError("blocked for this test: " + name)
                return None
        sys.meta_path.insert(0, Block())
        for m in list(sys.modules):
            if m.split(".")[0] in BLOCKED:
                del sys.modules[m]
        import trirotor_control
        from trirotor_control import SmcTdeController, SmcTdeParams
        c = SmcTdeController(SmcTdeParams())
        z = (0.0, 0.0, 0.0)
        u = c.step(0.0, (0.1, 0.2, 0.3), z, z, z, z)
        assert all(isinstance(x, float) for x in u)
        bad = [m for m in sys.modules if m.split(".")[0] in BLOCKED + ("numpy",)]
        assert not bad, bad
        assert trirotor_control.__file__.startswith({str(REPO / 'controller')!r}), trirotor_control.__file__
        print("ok")
        """
    )
    r = subprocess.run([sys.executable, "-I", "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "ok"


# --------------------------------------------------------------- usable from a pip install alone
def test_L_defaults_to_Ts_as_in_scenarios():
    for ts in (0.002, 0.003, 0.01):
        p = SmcTdeParams(Ts=ts)
        assert p.L == ts and p.n == 1
    assert SmcTdeParams(Ts=0.002, L=0.004).n == 2
    assert SmcTdeParams() == SmcTdeParams(L=0.003)
    with pytest.raises(ParameterError, match="L/Ts = 1.5"):
        SmcTdeParams(Ts=0.002, L=0.003)


def test_c_controller_is_importable_from_the_package_and_listed():
    import trirotor_control

    assert "CSmcTdeController" in dir(trirotor_control) and "CThrustAllocator" in dir(trirotor_control)
    code = "from trirotor_control import CSmcTdeController, CThrustAllocator; print(CSmcTdeController.__name__)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == "CSmcTdeController", done.stderr


def test_docstrings_never_send_an_installed_user_to_docs_without_saying_what_is_there():
    """The wheel ships no docs/: a pointer says it is the source repository's, and the sentence
    around it says what is there (the facts a user needs are in the docstring itself)."""
    import re
    from pathlib import Path

    import trirotor_control

    pkg = Path(trirotor_control.__file__).parent
    for f in sorted(pkg.glob("*.py")):
        text = f.read_text(encoding="utf-8")
        for m in re.finditer(r"docs/\w+\.md", text):
            before = " ".join(text[max(0, m.start() - 40):m.start()].split())
            assert before.endswith("the source repository's"), f"{f.name}: {m.group()} after {before!r}"
    doc = trirotor_control.__doc__
    for needed in ("step(", "report_applied", "Ts", "[N m]", "ParameterError", "CSmcTdeController"):
        assert needed in doc

"""Tests for trirotor.signals: closed forms, finite differences, scalar/vector agreement, tables,
noise determinism, spec validation, and bad input (one test per class of failure: exceptions and
non-finite results while building, strict values, the per-scenario budget, table file safety).

Micro-benchmark (by hand, never asserted):
    .venv/bin/python -m timeit -s "from trirotor.signals import parse_signal, BuildContext; \
s = parse_signal({'type': 'sine', 'amplitude': 0.17, 'frequency': 0.5}).build(BuildContext()); \
f = s.value" "f(1.234)"
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from trirotor.signals import (
    BuildContext,
    ChirpSpec,
    ConstantSpec,
    NoiseSpec,
    RampSpec,
    Signal,
    SignalError,
    SineSpec,
    SquareSpec,
    StepSpec,
    SumSpec,
    TableSpec,
    parse_signal,
)

def build(data: dict, ctx: BuildContext | None = None) -> Signal:
    """Build with a fresh 10 s context unless one is given (a context's knot budget is shared)."""
    return parse_signal(data).build(ctx if ctx is not None else BuildContext(base_dir=Path("."), duration=10.0))


def fd(sig: Signal, t: float, h: float = 1e-5) -> tuple[float, float]:
    """Central finite differences of value(): first and second derivative."""
    vp, v0, vm = sig.value(t + h), sig.value(t), sig.value(t - h)
    return (vp - vm) / (2 * h), (vp - 2 * v0 + vm) / (h * h)


def check_fd(sig: Signal, times, tol1: float = 1e-7, tol2: float = 1e-3) -> None:
    for t in times:
        v, d1, d2 = sig.derivs(t)
        f1, f2 = fd(sig, t)
        assert v == sig.value(t)
        assert d1 == pytest.approx(f1, abs=tol1, rel=1e-6), t
        assert d2 == pytest.approx(f2, abs=tol2, rel=1e-4), t


def check_vector(sig: Signal, times, atol: float = 1e-12) -> None:
    """sample/sample_derivs agree with the scalar calls (to atol, usually bit-for-bit)."""
    t = np.asarray(times, dtype=float)
    v = sig.sample(t)
    vv, dv, ddv = sig.sample_derivs(t)
    assert v.shape == t.shape and vv.shape == t.shape and dv.shape == t.shape and ddv.shape == t.shape
    sc = np.array([sig.derivs(x) for x in t.tolist()]).reshape(t.shape + (3,))
    np.testing.assert_allclose(v, [sig.value(x) for x in t.tolist()], rtol=0, atol=atol)
    np.testing.assert_allclose(vv, sc[..., 0], rtol=0, atol=atol)
    np.testing.assert_allclose(dv, sc[..., 1], rtol=0, atol=atol)
    np.testing.assert_allclose(ddv, sc[..., 2], rtol=0, atol=atol)


def check_exact_vector(sig: Signal, times) -> None:
    t = np.asarray(times, dtype=float)
    v = sig.sample(t)
    vv, dv, ddv = sig.sample_derivs(t)
    sc = [sig.derivs(x) for x in t.tolist()]
    assert v.tolist() == [s[0] for s in sc]
    assert vv.tolist() == [s[0] for s in sc]
    assert dv.tolist() == [s[1] for s in sc]
    assert ddv.tolist() == [s[2] for s in sc]


GRID = np.linspace(-1.0, 12.0, 1301)


# ------------------------------------------------------------------------------ constant


def test_constant():
    s = build({"type": "constant", "value": 0.3})
    assert s.is_constant
    assert s.value(5.0) == 0.3
    assert s.derivs(-2.0) == (0.3, 0.0, 0.0)
    check_exact_vector(s, GRID)
    assert s.sample(np.zeros((2, 3))).shape == (2, 3)


# ------------------------------------------------------------------------------ step / ramp


def test_step():
    s = build({"type": "step", "time": 1.5, "initial": -1.0, "final": 2.0})
    assert not s.is_constant
    assert s.value(1.4999) == -1.0 and s.value(1.5) == 2.0 and s.value(9.0) == 2.0
    assert s.derivs(1.5) == (2.0, 0.0, 0.0) and s.derivs(0.0) == (-1.0, 0.0, 0.0)
    assert build({"type": "step", "time": 0.0, "final": 1.0}).value(-0.1) == 0.0  # initial default 0
    check_exact_vector(s, GRID)


def test_ramp_with_stop():
    s = build({"type": "ramp", "slope": 0.5, "start": 1.0, "initial": 0.2, "stop": 3.0})
    assert s.value(0.0) == 0.2
    assert s.value(2.0) == pytest.approx(0.7)
    assert s.value(3.0) == pytest.approx(1.2) and s.value(7.0) == pytest.approx(1.2)
    assert s.derivs(0.5) == (0.2, 0.0, 0.0)
    assert s.derivs(2.0)[1:] == (0.5, 0.0)
    assert s.derivs(1.0)[1] == 0.5  # right derivative at the kink
    assert s.derivs(3.0)[1] == 0.0
    assert s.derivs(5.0)[1:] == (0.0, 0.0)
    check_fd(s, [0.3, 1.7, 2.5, 4.0])
    check_exact_vector(s, GRID)


def test_ramp_without_stop_and_defaults():
    s = build({"type": "ramp", "slope": -2.0})
    assert s.value(-1.0) == 0.0 and s.value(4.0) == -8.0
    assert s.derivs(4.0) == (-8.0, -2.0, 0.0)
    check_fd(s, [0.5, 3.0, 11.0])
    check_exact_vector(s, GRID)


def test_ramp_stop_must_follow_start():
    with pytest.raises(ValidationError, match="greater than start"):
        parse_signal({"type": "ramp", "slope": 1.0, "start": 2.0, "stop": 2.0})


# ------------------------------------------------------------------------------ sine / square / chirp


def test_sine_closed_form_and_derivatives():
    a, f, ph, off = 0.17, 0.5, 0.3, -0.05
    s = build({"type": "sine", "amplitude": a, "frequency": f, "phase": ph, "offset": off})
    w = 2 * math.pi * f
    for t in [0.0, 0.37, 1.0, 2.9, 7.5]:
        v, d1, d2 = s.derivs(t)
        assert v == pytest.approx(off + a * math.sin(w * t + ph), abs=1e-15)
        assert d1 == pytest.approx(a * w * math.cos(w * t + ph), abs=1e-14)
        assert d2 == pytest.approx(-a * w * w * math.sin(w * t + ph), abs=1e-14)
    check_fd(s, [0.1, 0.37, 1.3, 5.55])
    check_vector(s, GRID)


def test_sine_paper_frequency_convention():
    # The paper's sin(pi t) is frequency 0.5 Hz.
    s = build({"type": "sine", "amplitude": 1.0, "frequency": 0.5})
    for t in [0.25, 0.5, 1.7]:
        assert s.value(t) == pytest.approx(math.sin(math.pi * t), abs=1e-15)
    assert s.value(0.5) == pytest.approx(1.0)


def test_sine_zero_frequency_is_allowed():
    s = build({"type": "sine", "amplitude": 2.0, "frequency": 0.0, "phase": math.pi / 2})
    assert s.derivs(3.0) == pytest.approx((2.0, 0.0, 0.0))


def test_square():
    s = build({"type": "square", "amplitude": 1.0, "frequency": 2.0, "duty": 0.25, "offset": 0.5})
    # period 0.5 s, high for the first 0.125 s
    assert s.value(0.05) == 1.5 and s.value(0.2) == -0.5 and s.value(0.55) == 1.5 and s.value(0.9) == -0.5
    assert s.derivs(0.05) == (1.5, 0.0, 0.0)
    assert s.value(-0.45) == 1.5  # periodic for negative times too
    pts = GRID + 0.0031  # stay off the edges
    check_exact_vector(s, pts)


def test_square_default_duty_follows_sine_sign():
    sq = build({"type": "square", "amplitude": 1.0, "frequency": 0.7, "phase": 0.4})
    sn = build({"type": "sine", "amplitude": 1.0, "frequency": 0.7, "phase": 0.4})
    for t in np.linspace(0.013, 9.9, 400):
        if abs(sn.value(t)) > 1e-6:
            assert sq.value(t) == math.copysign(1.0, sn.value(t))


def test_chirp_closed_form_and_derivatives():
    a, f0, f1, T, ph, off = 0.1, 0.2, 2.0, 5.0, 0.4, 0.01
    s = build({"type": "chirp", "amplitude": a, "f0": f0, "f1": f1, "duration": T, "phase": ph, "offset": off})
    k = (f1 - f0) / T

    def theta(t):
        if t < 0:
            return ph + 2 * math.pi * f0 * t
        if t <= T:
            return ph + 2 * math.pi * (f0 * t + 0.5 * k * t * t)
        return ph + 2 * math.pi * (f0 * T + 0.5 * k * T * T) + 2 * math.pi * f1 * (t - T)

    def freq(t):
        return f0 if t < 0 else (f0 + k * t if t <= T else f1)

    for t in [-0.5, 0.0, 0.8, 2.5, 4.99, 6.0, 9.0]:
        v, d1, d2 = s.derivs(t)
        w = 2 * math.pi * freq(t)
        rr = 2 * math.pi * k if 0 <= t < T else 0.0
        x = theta(t)
        assert v == pytest.approx(off + a * math.sin(x), abs=1e-13)
        assert d1 == pytest.approx(a * w * math.cos(x), abs=1e-12)
        assert d2 == pytest.approx(a * (rr * math.cos(x) - w * w * math.sin(x)), abs=1e-11)
    # continuity at the end of the sweep, and it holds f1 afterwards
    assert s.value(T - 1e-12) == pytest.approx(s.value(T), abs=1e-10)
    check_fd(s, [-0.5, 0.5, 2.5, 4.9, 5.2, 8.0])
    check_vector(s, GRID)


def test_chirp_derivs_value_consistency_downward_sweep():
    s = build({"type": "chirp", "amplitude": 1.0, "f0": 3.0, "f1": 0.5, "duration": 2.0})
    check_fd(s, [0.3, 1.1, 1.9, 3.0])
    check_vector(s, GRID)


# ------------------------------------------------------------------------------ pulse / 1-cos gusts


def test_pulse_known_answers():
    s = build({"type": "pulse", "start": 2.0, "duration": 1.5, "amplitude": -0.4})
    assert not s.is_constant
    assert [s.value(t) for t in [0.0, 1.999, 2.0, 3.0, 3.4999, 3.5, 9.0]] == [0.0, 0.0, -0.4, -0.4, -0.4, 0.0, 0.0]
    assert s.derivs(2.0) == (-0.4, 0.0, 0.0) and s.derivs(3.5) == (0.0, 0.0, 0.0)
    check_fd(s, [1.0, 2.7, 5.0], tol1=0.0, tol2=0.0)  # flat between the edges
    check_exact_vector(s, np.concatenate([GRID, [2.0, 3.5]]))
    assert s.bounds == (0.4, 0.0, 0.0)


def one_minus_cos(t: float, a: float, t0: float, T: float) -> tuple[float, float, float]:
    """Closed form of the 1-cos gust and its right derivatives."""
    if not t0 <= t < t0 + T:
        return 0.0, 0.0, 0.0
    w = 2 * math.pi / T
    x = w * (t - t0)
    return a / 2 * (1 - math.cos(x)), a / 2 * w * math.sin(x), a / 2 * w * w * math.cos(x)


def test_one_minus_cosine_known_answers():
    a, t0, T = 0.3, 1.0, 2.5
    s = build({"type": "1-cos", "start": t0, "duration": T, "amplitude": a})
    assert s.value(t0 + T / 2) == pytest.approx(a, abs=1e-15)  # the peak
    assert s.value(t0) == 0.0 and s.value(t0 + T) == 0.0 and s.value(0.5) == 0.0 and s.value(8.0) == 0.0
    assert s.value(t0 + T / 4) == pytest.approx(a / 2, abs=1e-15)
    for t in [0.0, 1.0, 1.3, 2.25, 3.0, 3.49, 3.5, 6.0]:
        v, d1, d2 = s.derivs(t)
        ev, e1, e2 = one_minus_cos(t, a, t0, T)
        assert v == pytest.approx(ev, abs=1e-15)
        assert d1 == pytest.approx(e1, abs=1e-14)
        assert d2 == pytest.approx(e2, abs=1e-14)
    # right derivatives at the ends: the second derivative jumps to A w^2 / 2 at the start, to 0 at the end
    assert s.derivs(t0)[2] == pytest.approx(a / 2 * (2 * math.pi / T) ** 2, rel=1e-15)
    assert s.derivs(t0 + T) == (0.0, 0.0, 0.0)
    check_fd(s, [0.5, 1.2, 2.0, 2.25, 3.1, 5.0])
    check_vector(s, np.concatenate([GRID, [t0, t0 + T]]))
    w = 2 * math.pi / T
    assert s.bounds == pytest.approx((a, a / 2 * w, a / 2 * w * w), rel=1e-15)


def test_one_minus_cosine_first_derivative_is_continuous():
    s = build({"type": "1-cos", "start": 0.5, "duration": 1.0, "amplitude": 2.0})
    for edge in (0.5, 1.5):
        assert s.value(edge - 1e-9) == pytest.approx(s.value(edge), abs=1e-12)
        assert s.derivs(edge - 1e-9)[1] == pytest.approx(s.derivs(edge)[1], abs=1e-7)


def test_gusts_from_toml_type_names():
    import tomllib

    doc = tomllib.loads('g = {type = "1-cos", start = 1, duration = 2, amplitude = 0.1}\n'
                        'p = {type = "pulse", start = 1, duration = 2, amplitude = 0.1}\n')
    assert type(parse_signal(doc["g"])).__name__ == "OneMinusCosineSpec"
    assert type(parse_signal(doc["p"])).__name__ == "PulseSpec"


@pytest.mark.parametrize("kind", ["pulse", "1-cos"])
@pytest.mark.parametrize("bad", [{"duration": 0.0}, {"duration": -1.0}, {"amplitude": "0.1"}, {"start": True}])
def test_gust_validation(kind, bad):
    with pytest.raises(ValidationError):
        parse_signal({"type": kind, "start": 1.0, "duration": 1.0, "amplitude": 0.1, **bad})


@pytest.mark.parametrize("kind", ["pulse", "1-cos"])
def test_gust_too_short_for_its_start_time(kind):
    with pytest.raises(SignalError, match="duration too small"):
        build({"type": kind, "start": 1e20, "duration": 1e-10, "amplitude": 0.1})


# ------------------------------------------------------------------------------ sum


def test_sum_of_mixed_terms():
    data = {
        "type": "sum",
        "terms": [
            {"type": "constant", "value": 0.1},
            {"type": "sine", "amplitude": 0.2, "frequency": 0.5},
            {"type": "ramp", "slope": 0.01},
            {"type": "sum", "terms": [{"type": "constant", "value": -0.3}, {"type": "step", "time": 2.0, "final": 1.0}]},
        ],
    }
    s = build(data)
    assert not s.is_constant
    t = 3.3
    exp = 0.1 + 0.2 * math.sin(math.pi * t) + 0.01 * t - 0.3 + 1.0
    assert s.value(t) == pytest.approx(exp, abs=1e-15)
    v, d1, d2 = s.derivs(t)
    assert d1 == pytest.approx(0.2 * math.pi * math.cos(math.pi * t) + 0.01, abs=1e-14)
    assert d2 == pytest.approx(-0.2 * math.pi**2 * math.sin(math.pi * t), abs=1e-14)
    check_fd(s, [0.7, 3.3, 6.1])
    check_vector(s, GRID)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_sum_sizes(n):
    terms = [{"type": "sine", "amplitude": 0.1 * (i + 1), "frequency": 0.3 * (i + 1)} for i in range(n)]
    s = build({"type": "sum", "terms": terms + [{"type": "constant", "value": 0.5}]})
    parts = [build(x) for x in terms]
    for t in [0.2, 1.9, 4.4]:
        assert s.value(t) == pytest.approx(0.5 + sum(p.value(t) for p in parts), abs=1e-15)
        for k in range(3):
            assert s.derivs(t)[k] == pytest.approx(
                (0.5 if k == 0 else 0.0) + sum(p.derivs(t)[k] for p in parts), abs=1e-14
            )
    check_vector(s, GRID)


def test_sum_of_constants_is_constant():
    s = build({"type": "sum", "terms": [{"type": "constant", "value": 1.0}, {"type": "constant", "value": 2.5}]})
    assert s.is_constant and s.value(3.0) == 3.5 and s.derivs(0.0) == (3.5, 0.0, 0.0)


def test_sum_needs_terms():
    with pytest.raises(ValidationError):
        parse_signal({"type": "sum", "terms": []})


def test_is_constant_flags():
    assert build({"type": "constant", "value": 1.0}).is_constant
    for d in [
        {"type": "step", "time": 1.0, "final": 1.0},
        {"type": "sine", "amplitude": 1.0, "frequency": 1.0},
        {"type": "sum", "terms": [{"type": "constant", "value": 1.0}, {"type": "ramp", "slope": 1.0}]},
        {"type": "noise", "std": 0.1, "seed": 1, "sample_time": 0.1},
    ]:
        assert not build(d).is_constant


# ------------------------------------------------------------------------------ table


def write_csv(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


TABLE = "time,value,other\n0,0,5\n1,2,5\n2,1,5\n4,3,5\n"


def test_table_linear(tmp_path):
    write_csv(tmp_path / "ref.csv", TABLE)
    s = build({"type": "table", "file": "ref.csv"}, BuildContext(tmp_path, 10.0))
    assert s.value(0.5) == 1.0 and s.value(1.5) == 1.5 and s.value(3.0) == 2.0
    assert s.value(1.0) == 2.0
    assert s.derivs(0.5) == (1.0, 2.0, 0.0)
    assert s.derivs(1.0) == (2.0, -1.0, 0.0)  # right derivative at a knot
    assert s.derivs(3.0) == (2.0, 1.0, 0.0)
    # extrapolation holds the end values, derivative 0
    assert s.derivs(-1.0) == (0.0, 0.0, 0.0) and s.derivs(9.0) == (3.0, 0.0, 0.0)
    assert s.derivs(4.0) == (3.0, 0.0, 0.0)
    check_fd(s, [0.3, 1.4, 3.1], tol2=1e-3)
    check_exact_vector(s, np.concatenate([GRID, [0.0, 1.0, 2.0, 4.0]]))


def test_table_zoh(tmp_path):
    write_csv(tmp_path / "ref.csv", TABLE)
    s = build({"type": "table", "file": "ref.csv", "interpolation": "zoh"}, BuildContext(tmp_path, 10.0))
    assert [s.value(t) for t in [-1.0, 0.0, 0.99, 1.0, 2.5, 4.0, 8.0]] == [0.0, 0.0, 0.0, 2.0, 1.0, 3.0, 3.0]
    assert s.derivs(1.5) == (2.0, 0.0, 0.0)
    check_exact_vector(s, np.concatenate([GRID, [0.0, 1.0, 2.0, 4.0]]))


def test_table_cubic_matches_scipy(tmp_path):
    from scipy.interpolate import CubicSpline

    write_csv(tmp_path / "ref.csv", TABLE)
    s = build({"type": "table", "file": "ref.csv", "interpolation": "cubic"}, BuildContext(tmp_path, 10.0))
    cs = CubicSpline([0, 1, 2, 4], [0, 2, 1, 3], bc_type="not-a-knot")
    for t in [0.0, 0.3, 1.0, 1.7, 2.2, 3.9]:
        v, d1, d2 = s.derivs(t)
        assert v == pytest.approx(float(cs(t)), abs=1e-12)
        assert d1 == pytest.approx(float(cs(t, 1)), abs=1e-12)
        assert d2 == pytest.approx(float(cs(t, 2)), abs=1e-12)
    assert s.value(1.0) == 2.0  # passes through the knots
    assert s.derivs(-2.0) == (0.0, 0.0, 0.0) and s.derivs(5.0) == (3.0, 0.0, 0.0)
    check_fd(s, [0.3, 1.5, 2.8, 3.7])
    check_exact_vector(s, np.concatenate([GRID, [0.0, 1.0, 2.0, 4.0]]))


def test_table_pchip_matches_scipy(tmp_path):
    from scipy.interpolate import PchipInterpolator

    write_csv(tmp_path / "ref.csv", TABLE)
    s = build({"type": "table", "file": "ref.csv", "interpolation": "pchip"}, BuildContext(tmp_path, 10.0))
    pc = PchipInterpolator([0, 1, 2, 4], [0, 2, 1, 3])
    for t in [0.0, 0.3, 1.0, 1.7, 2.2, 3.9]:
        v, d1, d2 = s.derivs(t)
        assert v == pytest.approx(float(pc(t)), abs=1e-12)
        assert d1 == pytest.approx(float(pc(t, 1)), abs=1e-12)
        assert d2 == pytest.approx(float(pc(t, 2)), abs=1e-12)
    assert [s.value(t) for t in (0.0, 1.0, 2.0)] == [0.0, 2.0, 1.0]
    assert s.derivs(-2.0) == (0.0, 0.0, 0.0) and s.derivs(5.0) == (3.0, 0.0, 0.0)
    check_fd(s, [0.3, 1.5, 2.8, 3.7])
    check_exact_vector(s, np.concatenate([GRID, [0.0, 1.0, 2.0, 4.0]]))


PLATEAU = "time,value\n0,0\n1,0\n2,0.15\n4,0.15\n5,0\n6,0\n"  # a flat 0.15 rad plateau


def test_table_pchip_does_not_overshoot_a_plateau(tmp_path):
    write_csv(tmp_path / "p.csv", PLATEAU)
    ctx = BuildContext(tmp_path, 10.0)
    t = np.linspace(-1.0, 7.0, 80001)
    cubic = build({"type": "table", "file": "p.csv", "interpolation": "cubic"}, ctx).sample(t)
    assert cubic.max() > 0.2 and cubic.min() < -0.03  # the overshoot that pchip exists to avoid
    s = build({"type": "table", "file": "p.csv", "interpolation": "pchip"}, ctx)
    v, dv, _ = s.sample_derivs(t)
    assert v.max() == 0.15 and v.min() == 0.0
    flat = (t >= 2.0) & (t <= 4.0) | (t <= 1.0) | (t >= 5.0)
    assert np.all(v[flat & (t >= 2.0) & (t <= 4.0)] == 0.15) and np.all(dv[flat] == 0.0)
    assert np.all(np.diff(v[(t >= 1.0) & (t <= 2.0)]) >= 0.0)  # monotone where the data is


def test_table_columns_and_absolute_path(tmp_path):
    p = write_csv(tmp_path / "d.csv", "t , roll, pitch\n0, 1, 10\n2, 3, 30\n")
    spec = {"type": "table", "file": str(p), "time_column": "t", "value_column": "pitch"}
    s = build(spec, BuildContext(Path("/nonexistent"), 1.0))
    assert s.value(1.0) == 20.0


def test_table_relative_path_resolved_against_base_dir(tmp_path, monkeypatch):
    sub = tmp_path / "scen" / "data"
    sub.mkdir(parents=True)
    write_csv(sub / "r.csv", "time,value\n0,1\n1,2\n")
    monkeypatch.chdir(tmp_path)  # cwd is not the scenario folder
    s = build({"type": "table", "file": "data/r.csv"}, BuildContext(tmp_path / "scen", 1.0))
    assert s.value(0.5) == 1.5
    with pytest.raises(SignalError, match="r.csv"):
        build({"type": "table", "file": "r.csv"}, BuildContext(tmp_path / "scen", 1.0))


def test_table_two_rows_cubic_is_linear(tmp_path):
    write_csv(tmp_path / "r.csv", "time,value\n0,1\n2,5\n")
    s = build({"type": "table", "file": "r.csv", "interpolation": "cubic"}, BuildContext(tmp_path, 1.0))
    assert s.derivs(1.0) == pytest.approx((3.0, 2.0, 0.0), abs=1e-12)


@pytest.mark.parametrize(
    "text, pattern",
    [
        ("time,value\n0,1\n1,nan\n", r"bad\.csv, line 3, column 'value': not finite"),
        ("time,value\n0,1\n1,\n", r"bad\.csv, line 3, column 'value': not a number"),
        ("time,value\n0,1\n1,abc\n", r"bad\.csv, line 3, column 'value': not a number"),
        ("time,value\n0,1\ninf,2\n", r"bad\.csv, line 3, column 'time': not finite"),
        ("time,value\n0,1\n1,2\n1,3\n", r"bad\.csv, line 4, column 'time'.*strictly increasing"),
        ("time,value\n0,1\n2,2\n1,3\n", r"bad\.csv, line 4, column 'time'.*strictly increasing"),
        ("time,val\n0,1\n1,2\n", r"bad\.csv, line 1: column 'value' not in header"),
        ("tim,value\n0,1\n1,2\n", r"bad\.csv, line 1: column 'time' not in header"),
        ("time,value\n0,1\n", r"bad\.csv: needs at least 2 data rows"),
        ("", r"bad\.csv: empty"),
        ("0,1\n1,2\n2,3\n", r"bad\.csv, line 1: column 'time' not in header"),  # no header row
    ],
)
def test_table_errors(tmp_path, text, pattern):
    write_csv(tmp_path / "bad.csv", text)
    with pytest.raises(SignalError, match=pattern) as exc:
        build({"type": "table", "file": "bad.csv"}, BuildContext(tmp_path, 1.0))
    assert str(tmp_path / "bad.csv") in str(exc.value)
    assert isinstance(exc.value, ValueError)


def test_table_missing_file(tmp_path):
    with pytest.raises(SignalError, match="missing.csv") as exc:
        build({"type": "table", "file": "missing.csv"}, BuildContext(tmp_path, 1.0))
    assert str(tmp_path) in str(exc.value)


# ------------------------------------------------------------------------------ noise


def noise(seed=7, std=0.2, mean=0.0, dt=0.01, interp="linear", duration=10.0) -> Signal:
    spec = {"type": "noise", "std": std, "mean": mean, "seed": seed, "sample_time": dt, "interpolation": interp}
    return build(spec, BuildContext(Path("."), duration))


def test_noise_knot_values_and_determinism():
    s = noise(seed=7, std=0.2, mean=0.05, dt=0.01)
    z = np.random.default_rng(7).standard_normal(5)
    for k in range(5):
        assert s.value(k * 0.01) == pytest.approx(0.05 + 0.2 * z[k], abs=1e-15)
    t = np.linspace(0, 10, 777)
    a = noise(seed=7, std=0.2, mean=0.05).sample(t)
    assert np.array_equal(a, s.sample(t))
    assert not np.allclose(a, noise(seed=8, std=0.2, mean=0.05).sample(t))
    # the values over [0, 5] do not depend on the horizon
    t5 = np.linspace(0, 5, 333)
    assert np.array_equal(noise(seed=7, std=0.2, mean=0.05, duration=5.0).sample(t5), s.sample(t5))


def test_noise_statistics():
    s = noise(seed=123, std=0.3, mean=-0.1, dt=0.001, duration=100.0)  # ~100k knots
    knots = s.sample(np.arange(100_000) * 0.001)
    assert knots.mean() == pytest.approx(-0.1, abs=0.005)
    assert knots.std() == pytest.approx(0.3, rel=0.02)


def test_noise_linear_derivatives_and_vector():
    s = noise(dt=0.1)
    t = 0.1234
    k0, k1 = s.value(0.1), s.value(0.2)
    assert s.derivs(t)[1] == pytest.approx((k1 - k0) / 0.1, rel=1e-12)
    assert s.derivs(t)[2] == 0.0
    check_fd(s, [0.1234, 3.05, 7.77], tol2=1e-3)
    check_exact_vector(s, np.concatenate([GRID, np.arange(0.0, 10.5, 0.1)]))
    # beyond the horizon: end value held
    assert s.derivs(50.0)[1:] == (0.0, 0.0) and s.value(50.0) == s.value(100.0)


def test_noise_zoh():
    s = noise(dt=0.1, interp="zoh")
    assert s.value(0.15) == s.value(0.1) and s.value(0.1999) == s.value(0.1)
    assert s.derivs(0.15) == (s.value(0.1), 0.0, 0.0)
    check_exact_vector(s, GRID)


def test_noise_needs_duration():
    with pytest.raises(SignalError, match="duration"):
        parse_signal({"type": "noise", "std": 0.1, "seed": 1, "sample_time": 0.1}).build(BuildContext())


def test_noise_zero_std_is_mean():
    s = noise(std=0.0, mean=0.4)
    assert s.derivs(3.3) == (0.4, 0.0, 0.0)


# ------------------------------------------------------------------------------ validation


def test_parse_returns_models():
    assert isinstance(parse_signal({"type": "constant", "value": 1}), ConstantSpec)
    assert isinstance(parse_signal({"type": "step", "time": 1, "final": 2}), StepSpec)
    assert isinstance(parse_signal({"type": "ramp", "slope": 1}), RampSpec)
    assert isinstance(parse_signal({"type": "sine", "amplitude": 1, "frequency": 1}), SineSpec)
    assert isinstance(parse_signal({"type": "square", "amplitude": 1, "frequency": 1}), SquareSpec)
    assert isinstance(parse_signal({"type": "chirp", "amplitude": 1, "f0": 0, "f1": 1, "duration": 1}), ChirpSpec)
    assert isinstance(parse_signal({"type": "sum", "terms": [{"type": "constant", "value": 1}]}), SumSpec)
    assert isinstance(parse_signal({"type": "table", "file": "x.csv"}), TableSpec)
    assert isinstance(parse_signal({"type": "noise", "std": 1, "seed": 0, "sample_time": 1}), NoiseSpec)


def test_round_trip_dump():
    spec = parse_signal({"type": "sum", "terms": [{"type": "sine", "amplitude": 0.17, "frequency": 0.5}]})
    assert parse_signal(spec.model_dump()) == spec


@pytest.mark.parametrize(
    "data",
    [
        {"type": "sine", "amplitude": 1.0, "frequency": 1.0, "amplitud": 2.0},  # extra field
        {"type": "constant", "value": 1.0, "scale": 2.0},
        {"type": "sine", "amplitude": float("inf"), "frequency": 1.0},
        {"type": "sine", "amplitude": 1.0, "frequency": float("nan")},
        {"type": "constant", "value": float("nan")},
        {"type": "ramp", "slope": 1.0, "stop": float("inf")},
        {"type": "sinus", "amplitude": 1.0, "frequency": 1.0},  # wrong discriminator
        {"amplitude": 1.0, "frequency": 1.0},  # missing discriminator
        {"type": "noise", "std": -0.1, "seed": 1, "sample_time": 0.1},
        {"type": "noise", "std": 0.1, "seed": -1, "sample_time": 0.1},
        {"type": "noise", "std": 0.1, "seed": 1, "sample_time": 0.0},
        {"type": "noise", "std": 0.1, "seed": 1.5, "sample_time": 0.1},
        {"type": "sine", "amplitude": 1.0, "frequency": -1.0},
        {"type": "square", "amplitude": 1.0, "frequency": 0.0},
        {"type": "square", "amplitude": 1.0, "frequency": 1.0, "duty": 1.5},
        {"type": "chirp", "amplitude": 1.0, "f0": 0.0, "f1": 1.0, "duration": 0.0},
        {"type": "table", "file": "x.csv", "interpolation": "spline"},
        {"type": "table", "file": "x.csv", "extrapolation": "linear"},
        {"type": "sum", "terms": [{"type": "constant", "value": 1.0, "bogus": 1}]},  # nested extra
        {"type": "step", "time": 1.0},  # missing final
    ],
)
def test_validation_errors(data):
    with pytest.raises(ValidationError):
        parse_signal(data)


def test_wrong_discriminator_message_names_the_tag():
    with pytest.raises(ValidationError, match="sinus"):
        parse_signal({"type": "sinus", "amplitude": 1.0, "frequency": 1.0})


def test_build_context_validation():
    with pytest.raises(SignalError):
        BuildContext(Path("."), float("inf"))
    with pytest.raises(SignalError):
        BuildContext(Path("."), -1.0)
    assert isinstance(BuildContext("some/dir", 1).base_dir, Path)


def test_derivs_value_matches_value_everywhere():
    specs = [
        {"type": "step", "time": 1.0, "final": 1.0},
        {"type": "ramp", "slope": 0.3, "start": 1.0, "stop": 4.0},
        {"type": "sine", "amplitude": 0.2, "frequency": 1.3, "phase": 0.1},
        {"type": "square", "amplitude": 0.2, "frequency": 1.3},
        {"type": "chirp", "amplitude": 0.2, "f0": 0.1, "f1": 3.0, "duration": 6.0},
        {"type": "noise", "std": 0.2, "seed": 3, "sample_time": 0.05},
        {"type": "pulse", "start": 1.0, "duration": 2.0, "amplitude": 0.3},
        {"type": "1-cos", "start": 1.0, "duration": 2.0, "amplitude": 0.3},
    ]
    for d in specs:
        s = build(d)
        for t in GRID.tolist():
            assert s.derivs(t)[0] == s.value(t), (d["type"], t)

"""Tests for trirotor.spec.signals: closed forms, finite differences, scalar/vector agreement, tables,
noise determinism, spec validation, and bad input (one test per class of failure: exceptions and
non-finite results while building, strict values, the per-scenario budget, table file safety).

Micro-benchmark (by hand, never asserted):
    .venv/bin/python -m timeit -s "from trirotor.spec.signals import parse_signal, BuildContext; \
s = parse_signal({'type': 'sine', 'amplitude': 0.17, 'frequency': 0.5}).build(BuildContext()); \
f = s.value" "f(1.234)"
"""

from __future__ import annotations

import math
import os
import re
import threading
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from trirotor.spec.signals import (
    DEFAULT_MAX_KNOTS,
    DEFAULT_MAX_TABLE_BYTES,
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


# ------------------------------------------------------------------------------ bad input, by class
# Every failure while building is a SignalError naming what is wrong; a built signal is finite, with
# finite derivatives, over [0, duration]; no numpy/scipy warning reaches the user.

HOSTILE_NUMBERS = [
    # (spec, words the message must contain): numbers that overflow only once combined
    ({"type": "sum", "terms": [{"type": "constant", "value": 1.7e308}, {"type": "constant", "value": 1.7e308}]},
     ["value is not finite", "t = 0 s"]),
    ({"type": "sine", "amplitude": 1e308, "frequency": 1e10}, ["first derivative is not finite", "t = 0 s"]),
    ({"type": "sine", "amplitude": 1.0, "frequency": 1e307}, ["value is not finite", "sine"]),
    ({"type": "sine", "amplitude": 1e200, "frequency": 1e60}, ["second derivative is not finite"]),
    ({"type": "square", "amplitude": 1.0, "frequency": 1e308}, ["square signal", "frequency too large"]),
    ({"type": "ramp", "slope": 1e308, "start": -1e308}, ["value is not finite", "ramp"]),
    ({"type": "ramp", "slope": 1e300, "start": 0.0, "stop": 1e10}, ["value is not finite", "ramp"]),
    ({"type": "chirp", "amplitude": 1.0, "f0": 0.0, "f1": 1.0, "duration": 5e-324}, ["not finite", "chirp"]),
    ({"type": "chirp", "amplitude": 1e300, "f0": 1e10, "f1": 1.0, "duration": 1.0}, ["derivative", "chirp"]),
    ({"type": "1-cos", "start": 0.0, "duration": 1e-160, "amplitude": 1.0}, ["second derivative", "1-cos"]),
    ({"type": "sum", "terms": [{"type": "sine", "amplitude": 1e308, "frequency": 0.1},
                               {"type": "sine", "amplitude": 1e308, "frequency": 0.1}]}, ["value", "sum"]),
    ({"type": "noise", "std": 1e308, "seed": 1, "sample_time": 0.1}, ["noise", "not finite"]),
    ({"type": "noise", "std": 1.0, "seed": 1, "sample_time": 5e-324}, ["noise", "knots", "2000000"]),
]


@pytest.mark.filterwarnings("error")  # a RuntimeWarning would fail the test
@pytest.mark.parametrize("data, words", HOSTILE_NUMBERS)
def test_overflowing_numbers_are_signal_errors(data, words):
    """Class: arithmetic on valid, finite numbers overflows (an exception or a silent inf/nan)."""
    spec = parse_signal(data)  # valid input: every number is finite
    with pytest.raises(SignalError) as exc:
        spec.build(BuildContext(duration=10.0))
    msg = str(exc.value)
    for w in words:
        assert w in msg, msg
    assert "np.float64" not in msg and "Traceback" not in msg


HOSTILE_TABLES = [
    ("time,value\n0,1e308\n1,-1e308\n2,1e308\n3,0\n", "lines 2-3: the slope"),
    ("time,value\n0,1e300\n1e-300,0\n", "lines 2-3: the slope"),
    ("time,value\n-1e308,0\n1e308,1\n", "line 3, column 'time': the step"),
    ("time,value\n0,1e308\n1,1e308\n2,-1e308\n", "lines 3-4: the slope"),
]


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("interp", ["linear", "cubic", "pchip"])
@pytest.mark.parametrize("text, where", HOSTILE_TABLES)
def test_overflowing_tables_are_signal_errors(tmp_path, interp, text, where):
    """Class: a table of finite numbers whose interpolation overflows (scipy used to raise)."""
    write_csv(tmp_path / "big.csv", text)
    with pytest.raises(SignalError, match=re.escape(f"big.csv, {where}")):
        build({"type": "table", "file": "big.csv", "interpolation": interp}, BuildContext(tmp_path, 10.0))


def test_huge_values_that_fit_still_build(tmp_path):
    # 1e308 is a double: a zoh table and a flat cubic of such values are fine
    write_csv(tmp_path / "t.csv", "time,value\n0,1e308\n1,-1e308\n2,1e308\n")
    assert build({"type": "table", "file": "t.csv", "interpolation": "zoh"}, BuildContext(tmp_path, 3.0)).value(1.5) == -1e308
    write_csv(tmp_path / "f.csv", "time,value\n0,1e308\n1,1e308\n2,1e308\n")
    s = build({"type": "table", "file": "f.csv", "interpolation": "cubic"}, BuildContext(tmp_path, 3.0))
    assert s.value(0.5) == 1e308
    assert build({"type": "constant", "value": 1.7e308}).value(0.0) == 1.7e308


BOUNDED_SPECS = [
    {"type": "constant", "value": -0.3},
    {"type": "step", "time": 1.0, "initial": 0.5, "final": -2.0},
    {"type": "ramp", "slope": -0.7, "start": 1.0},
    {"type": "ramp", "slope": 0.7, "start": -2.0, "stop": 4.0, "initial": 1.0},
    {"type": "sine", "amplitude": 0.2, "frequency": 1.3, "phase": 0.1, "offset": 0.4},
    {"type": "square", "amplitude": 0.2, "frequency": 1.3, "offset": -1.0},
    {"type": "chirp", "amplitude": 0.2, "f0": 3.0, "f1": 0.1, "duration": 6.0, "offset": 0.1},
    {"type": "chirp", "amplitude": 0.2, "f0": 0.1, "f1": 3.0, "duration": 20.0},
    {"type": "pulse", "start": 1.0, "duration": 2.0, "amplitude": -0.3},
    {"type": "1-cos", "start": 1.0, "duration": 0.4, "amplitude": 0.3},
    {"type": "noise", "std": 0.2, "seed": 3, "sample_time": 0.05},
    {"type": "sum", "terms": [{"type": "constant", "value": 1.0}, {"type": "sine", "amplitude": 2.0, "frequency": 0.3},
                              {"type": "ramp", "slope": 0.1}]},
]


@pytest.mark.parametrize("data", BOUNDED_SPECS, ids=lambda d: d["type"])
def test_bounds_hold_over_the_horizon(data):
    """The bounds that make a built signal finite are true bounds of value and derivatives."""
    s = build(data)
    t = np.linspace(0.0, 10.0, 20001)
    for arr, b in zip(s.sample_derivs(t), s.bounds):
        assert math.isfinite(b) and np.max(np.abs(arr)) <= b * (1 + 1e-12) + 1e-300


def test_any_exception_while_building_is_a_signal_error(tmp_path, monkeypatch):
    """Class: an exception from a library (numpy, scipy) escapes build(). It becomes a SignalError."""

    def boom(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(np.random, "default_rng", boom)
    with pytest.raises(SignalError, match="noise signal: not enough memory"):
        build({"type": "noise", "std": 0.1, "seed": 1, "sample_time": 0.1})
    import scipy.interpolate

    def bad_spline(*args, **kwargs):
        raise ValueError("scipy says no")

    monkeypatch.setattr(scipy.interpolate, "CubicSpline", bad_spline)
    write_csv(tmp_path / "t.csv", TABLE)
    with pytest.raises(SignalError, match=r"t\.csv: cubic interpolation failed: scipy says no"):
        build({"type": "table", "file": "t.csv", "interpolation": "cubic"}, BuildContext(tmp_path, 1.0))

    def overflow(*args, **kwargs):
        raise OverflowError("cannot convert float infinity to integer")

    monkeypatch.setattr(math, "ceil", overflow)
    with pytest.raises(SignalError, match="noise signal cannot be built: OverflowError: cannot convert"):
        build({"type": "noise", "std": 0.1, "seed": 1, "sample_time": 0.1})


def test_messages_show_plain_numbers():
    with pytest.raises(SignalError) as exc:
        build({"type": "pulse", "start": 1e20, "duration": 1e-10, "amplitude": 0.1})
    assert "start 1e+20 s + duration 1e-10 s" in str(exc.value)


# ------------------------------------------------------------------------------ strict values


@pytest.mark.parametrize(
    "data",
    [
        {"type": "sine", "amplitude": "0.3", "frequency": 1.0},
        {"type": "sine", "amplitude": True, "frequency": 1.0},
        {"type": "constant", "value": "1"},
        {"type": "constant", "value": False},
        {"type": "step", "time": "1", "final": 1.0},
        {"type": "noise", "std": 0.1, "seed": 1.0, "sample_time": 0.1},  # a float is not an int seed
        {"type": "noise", "std": 0.1, "seed": "1", "sample_time": 0.1},
        {"type": "noise", "std": 0.1, "seed": True, "sample_time": 0.1},
        {"type": "table", "file": 1},
        {"type": "table", "file": "x.csv", "time_column": 0},
        {"type": "1-cos", "start": 0.0, "duration": "2", "amplitude": 0.1},
    ],
)
def test_no_lax_coercion(data):
    with pytest.raises(ValidationError):
        parse_signal(data)


def test_int_where_a_float_is_meant_is_accepted():
    spec = parse_signal({"type": "sine", "amplitude": 1, "frequency": 2})
    assert spec.amplitude == 1.0 and isinstance(spec.amplitude, float)


# ------------------------------------------------------------------------------ bounded resources


def test_budget_is_per_context_not_per_signal():
    noise_spec = parse_signal({"type": "noise", "std": 0.1, "seed": 1, "sample_time": 0.01})  # 1002 knots
    ctx = BuildContext(duration=10.0, max_knots=2500)
    noise_spec.build(ctx)
    noise_spec.build(ctx)
    assert ctx.knots_used == 2004
    with pytest.raises(SignalError, match=r"1002 knots/rows, more than the limit of 2500 .* per scenario, "
                                          r"with 2004 already taken"):
        noise_spec.build(ctx)
    noise_spec.build(BuildContext(duration=10.0, max_knots=2500))  # a fresh scenario, a fresh budget


def test_table_rows_count_against_the_budget(tmp_path):
    write_csv(tmp_path / "t.csv", "time,value\n" + "".join(f"{k},{k}\n" for k in range(100)))
    ctx = BuildContext(tmp_path, 1.0, max_knots=150)
    build({"type": "table", "file": "t.csv"}, ctx)
    assert ctx.knots_used == 100
    with pytest.raises(SignalError, match=r"t\.csv needs at least 51 knots/rows, more than the limit of 150"):
        build({"type": "table", "file": "t.csv"}, ctx)
    with pytest.raises(SignalError, match="noise signal.*limit of 150"):
        build({"type": "noise", "std": 0.1, "seed": 1, "sample_time": 0.01}, ctx)


def test_default_limits():
    ctx = BuildContext(Path("."), 1.0)  # positional and keyword construction as before
    assert ctx == BuildContext(base_dir=Path("."), duration=1.0)
    assert ctx.max_knots == DEFAULT_MAX_KNOTS == 2_000_000
    assert ctx.max_table_bytes == DEFAULT_MAX_TABLE_BYTES == 20_000_000
    for bad in ({"max_knots": -1}, {"max_knots": 1.5}, {"max_table_bytes": True}):
        with pytest.raises(SignalError, match="BuildContext.max_"):
            BuildContext(**bad)


def test_table_file_size_limit(tmp_path):
    write_csv(tmp_path / "t.csv", TABLE)
    size = (tmp_path / "t.csv").stat().st_size
    build({"type": "table", "file": "t.csv"}, BuildContext(tmp_path, 1.0, max_table_bytes=size))
    with pytest.raises(SignalError, match=rf"t\.csv: larger than the limit of {size - 1} bytes per table file"):
        build({"type": "table", "file": "t.csv"}, BuildContext(tmp_path, 1.0, max_table_bytes=size - 1))


# ------------------------------------------------------------------------------ table files


SECRET = "hunter2-s3cr3t"


@pytest.mark.parametrize(
    "text, where",
    [
        (f"{SECRET},value\n0,1\n1,2\n", "line 1: column 'time' not in header (2 columns)"),
        (f"time,value\n0,1\n1,{SECRET}\n", "line 3, column 'value': not a number"),
        (f"time,value\n{SECRET}=1,1\n1,2\n", "line 2, column 'time': not a number"),
        ("time,value\n0,1\n5,2\n3,3\n", "line 4, column 'time': not greater than the time on line 3"),
        (f"time,value\n0,1\n1,{SECRET}\0\n", "line 3, column 'value': not a number"),
        (f'time,value\n0,1\n1,"{SECRET * 10_000}"\n', "line 3: not valid CSV (field larger than field limit"),
        ("time,value\n0,1\n1\n", "line 3, column 'value': missing (the row has 1 cells)"),
    ],
)
def test_table_messages_never_quote_the_file(tmp_path, text, where):
    write_csv(tmp_path / "t.csv", text)
    with pytest.raises(SignalError) as exc:
        build({"type": "table", "file": "t.csv"}, BuildContext(tmp_path, 1.0))
    msg = str(exc.value)
    assert f"t.csv, {where}" in msg
    assert SECRET not in msg and "5" not in msg.replace(str(tmp_path), "")


def test_table_pointing_at_the_environment(monkeypatch):
    environ = Path("/proc/self/environ")
    if not environ.exists():
        pytest.skip("no /proc")
    with pytest.raises(SignalError) as exc:
        build({"type": "table", "file": str(environ)})
    msg = str(exc.value)
    assert msg.startswith("table file /proc/self/environ")
    for value in os.environ.values():
        assert len(value) < 4 or value not in msg.replace("/proc/self/environ", "")


def test_table_not_utf8_names_the_line(tmp_path):
    (tmp_path / "t.csv").write_bytes(b"time,value\n0,1\n1,\xff2\n")
    with pytest.raises(SignalError, match=r"t\.csv, line 3: not UTF-8 text$"):
        build({"type": "table", "file": "t.csv"}, BuildContext(tmp_path, 1.0))


def test_table_with_a_byte_order_mark(tmp_path):
    (tmp_path / "t.csv").write_bytes("\ufefftime,value\n0,1\n1,2\n".encode())
    assert build({"type": "table", "file": "t.csv"}, BuildContext(tmp_path, 1.0)).value(0.5) == 1.5


def build_in_thread(data: dict, ctx: BuildContext, timeout: float = 10.0) -> BaseException | None:
    """Build in a thread so that a hang fails the test instead of stalling the suite."""
    result: list[BaseException | None] = []

    def target() -> None:
        try:
            build(data, ctx)
            result.append(None)
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            result.append(exc)

    th = threading.Thread(target=target, daemon=True)
    th.start()
    th.join(timeout)
    assert result, "build() hung"
    return result[0]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs")
def test_table_fifo_is_refused_without_hanging(tmp_path):
    os.mkfifo(tmp_path / "fifo.csv")
    exc = build_in_thread({"type": "table", "file": "fifo.csv"}, BuildContext(tmp_path, 1.0))
    assert isinstance(exc, SignalError) and "fifo.csv: not a regular file" in str(exc)


def test_table_unreadable_paths(tmp_path):
    (tmp_path / "dir.csv").mkdir()
    os.symlink(tmp_path / "loop.csv", tmp_path / "loop.csv")
    cases = {"dir.csv": "is a directory", "loop.csv": "cannot be read (", "a\0b.csv": "not a valid file name"}
    if os.geteuid() != 0:  # root reads anything
        write_csv(tmp_path / "locked.csv", TABLE)
        (tmp_path / "locked.csv").chmod(0)
        cases["locked.csv"] = "cannot be read (Permission denied)"
    for name, what in cases.items():
        with pytest.raises(SignalError) as exc:
            build({"type": "table", "file": name}, BuildContext(tmp_path, 1.0))
        assert name.replace("\0", "\\x00") in str(exc.value) and what in str(exc.value), str(exc.value)

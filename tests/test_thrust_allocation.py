"""Thrust-aware allocation with the tail tilt (trirotor_control.thrust_allocation).

Round trip against the forward map (3)-(5) + T inside the limits; the saturation priority
(roll and pitch before yaw before total thrust) on constructed cases and on random ones checked
against a brute-force search of the feasible set; edge cases that must never give NaN.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from trirotor_control import NonFiniteInputError, ParameterError
from trirotor_control.allocation import thrusts_to_torques
from trirotor_control.thrust_allocation import (
    DEFAULT_MASS,
    STANDARD_GRAVITY,
    ThrustAllocator,
    allocate,
    forward,
    norm2,
)

L1, L2, L3 = 0.275, 0.42, 0.52
HOVER = DEFAULT_MASS * STANDARD_GRAVITY
LIMITS = dict(f_min=0.5, f_max=9.0, alpha_min=-0.6, alpha_max=0.6)


def _inside(a: ThrustAllocator, f, alpha, tol=1e-9):
    lo_f = -math.inf if a.f_min is None else a.f_min
    hi_f = math.inf if a.f_max is None else a.f_max
    return (all(lo_f - tol <= v <= hi_f + tol for v in f[:2]) and max(lo_f, 0.0) - tol <= f[2] <= hi_f + tol
            and a.alpha_min - tol <= alpha <= a.alpha_max + tol)


# ------------------------------------------------------------------- closed form
def test_forward_is_eqs_3_to_5_plus_thrust():
    f, alpha = (3.0, 2.0, 4.0), 0.3
    tau, T = forward(f, alpha)
    assert tau == pytest.approx(thrusts_to_torques(f, L1, L2, L3, alpha), abs=1e-15)
    assert T == pytest.approx(5.0 + 4.0 * math.cos(0.3), abs=1e-15)


def test_round_trip_random_unlimited():
    rng = np.random.default_rng(12)
    for _ in range(2000):
        tau = tuple(rng.uniform(-3.0, 3.0, 3))
        T = float(rng.uniform(-5.0, 40.0))
        f, alpha = allocate(tau, T)
        assert f[2] >= 0.0 and -math.pi <= alpha <= math.pi
        tau2, T2 = forward(f, alpha)
        np.testing.assert_allclose(tau2, tau, rtol=0, atol=1e-12)
        assert abs(T2 - T) <= 1e-12 * max(1.0, abs(T))


def test_round_trip_random_inside_limits_is_exact_and_unsaturated():
    a = ThrustAllocator(**LIMITS)
    rng = np.random.default_rng(3)
    n_inside = 0
    for _ in range(3000):
        # Draw a feasible actuator state, map it forward, allocate the result back.
        f = tuple(rng.uniform(0.5, 9.0, 3))
        alpha = float(rng.uniform(-0.6, 0.6))
        tau, T = forward(f, alpha)
        r = a.allocate(tau, T)
        assert not r.saturated
        np.testing.assert_allclose(r.f, f, rtol=0, atol=1e-12)
        assert abs(r.alpha - alpha) <= 1e-12
        np.testing.assert_allclose(r.tau, tau, rtol=0, atol=1e-12)
        assert abs(r.T - T) <= 1e-12
        n_inside += 1
    assert n_inside == 3000


def test_hover_split_and_default_mass():
    a = ThrustAllocator()
    assert a.hover_thrust == pytest.approx(1.5 * 9.80665)
    r = a.allocate((0.0, 0.0, 0.0))
    f1, f2, f3 = r.f
    assert f1 == f2 == pytest.approx(HOVER * L3 / (2 * (L1 + L3)))
    assert f3 == pytest.approx(HOVER * L1 / (L1 + L3)) and r.alpha == 0.0 and not math.copysign(1, r.alpha) < 0
    assert r.T == pytest.approx(HOVER) and r.tau == pytest.approx((0.0, 0.0, 0.0), abs=1e-15)


def test_table1_is_point_masses_of_0p315_kg_at_the_rotors():
    """The documented basis of the mass choice (docs/baselines.md)."""
    m = 0.315
    assert 2 * m * L2**2 == pytest.approx(0.111132, abs=1e-6)
    assert m * (2 * L1**2 + L3**2) == pytest.approx(0.13282, abs=1e-6)


def test_yaw_is_made_by_the_tilt():
    a = ThrustAllocator()
    r = a.allocate((0.0, 0.0, 0.5))
    assert r.alpha < 0.0  # tau_psi = -l3 f3 sin(alpha)
    assert r.tau == pytest.approx((0.0, 0.0, 0.5), abs=1e-12)
    assert r.f[2] * math.cos(r.alpha) == pytest.approx(HOVER * L1 / (L1 + L3))  # vertical part kept


# -------------------------------------------------------------- saturation priority
def test_thrust_gives_way_first():
    a = ThrustAllocator(**LIMITS)
    r = a.allocate((0.0, 0.0, 0.0), 40.0)  # more than 3 rotors at f_max can lift
    assert r.limited == ("thrust",)
    assert r.tau == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert max(r.f) == pytest.approx(9.0) and r.T < 40.0


def test_yaw_gives_way_before_roll_and_pitch_but_after_thrust():
    a = ThrustAllocator(**LIMITS)
    # 3 N m of yaw needs Y = 5.8 N at the tail: beyond f_max sin(0.6) = 5.08 N.
    r = a.allocate((0.2, -0.1, 3.0))
    assert "yaw" in r.limited and "roll" not in r.limited and "pitch" not in r.limited
    assert r.tau[:2] == pytest.approx((0.2, -0.1), abs=1e-12)
    assert r.alpha == pytest.approx(-0.6) and r.f[2] == pytest.approx(9.0)
    assert r.tau[2] == pytest.approx(L3 * 9.0 * math.sin(0.6))  # the most yaw there is


def test_yaw_feasible_only_by_changing_thrust_keeps_yaw():
    a = ThrustAllocator(**LIMITS)
    # At hover the tail carries 5.1 N vertically; 2.2 N m of yaw needs Y = 4.23 N, i.e. f3 = 6.6 N,
    # alpha = -0.69 > 0.6: only a larger vertical part (more thrust) can carry it.
    r = a.allocate((0.0, 0.0, 2.2))
    assert r.limited == ("thrust",)
    assert r.tau == pytest.approx((0.0, 0.0, 2.2), abs=1e-12)
    assert r.alpha == pytest.approx(-0.6) and r.T > HOVER


def test_roll_beyond_the_rotors_is_scaled_with_pitch():
    a = ThrustAllocator(**LIMITS)
    r = a.allocate((5.0, -1.0, 0.0))  # |f1 - f2| <= 8.5 N -> |tau_phi| <= 3.57 N m
    assert "roll" in r.limited and "pitch" in r.limited
    s = r.tau[0] / 5.0
    assert 0.0 < s < 1.0 and r.tau[1] == pytest.approx(-1.0 * s, rel=1e-9)  # direction kept
    assert r.tau[0] == pytest.approx(L2 * 8.5, rel=1e-9)
    assert _inside(a, r.f, r.alpha)


def test_random_saturation_respects_limits_and_priority():
    """Random demands: outputs inside the limits, achieved = forward(outputs), and the priority
    holds against perturbations: no feasible point does better on a higher-priority demand."""
    a = ThrustAllocator(**LIMITS)
    rng = np.random.default_rng(7)
    for _ in range(400):
        tau = tuple(rng.uniform(-4.0, 4.0, 3))
        T = float(rng.uniform(0.0, 35.0))
        r = a.allocate(tau, T)
        assert all(math.isfinite(v) for v in (*r.f, r.alpha, *r.tau, r.T))
        assert _inside(a, r.f, r.alpha)
        tau2, T2 = a.forward(r.f, r.alpha)
        assert tau2 == pytest.approx(r.tau, abs=1e-12) and T2 == pytest.approx(r.T, abs=1e-12)
        if "roll" not in r.limited and "pitch" not in r.limited:
            assert r.tau[:2] == pytest.approx(tau[:2], abs=1e-9)
        if not r.limited:
            assert r.tau == pytest.approx(tau, abs=1e-9)
        # Roll/pitch exact whenever some tail tilt and thrust allow it: check with a dense search
        # over (f3, alpha) for the fronts solving roll and pitch exactly.
        if "roll" in r.limited or "pitch" in r.limited:
            f3 = np.linspace(0.5, 9.0, 400)[:, None]
            al = np.linspace(-0.6, 0.6, 200)[None, :]
            sigma = (L3 * f3 * np.cos(al) - tau[1]) / L1
            d = tau[0] / L2
            ok = (sigma + d >= 1.0) & (sigma - d >= 1.0) & (sigma + d <= 18.0) & (sigma - d <= 18.0)
            assert not ok.any(), (tau, T, r)


def test_yaw_is_the_best_possible_once_roll_and_pitch_hold():
    """Against a dense search: with roll and pitch as achieved, no tail state gives more yaw."""
    a = ThrustAllocator(**LIMITS)
    rng = np.random.default_rng(11)
    f3 = np.linspace(0.5, 9.0, 600)[:, None]
    al = np.linspace(-0.6, 0.6, 600)[None, :]
    checked = 0
    for _ in range(300):
        tau = (float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)), float(rng.uniform(-4, 4)))
        r = a.allocate(tau, float(rng.uniform(5, 30)))
        if "yaw" not in r.limited:
            continue
        checked += 1
        sigma = (L3 * f3 * np.cos(al) - r.tau[1]) / L1
        d = r.tau[0] / L2
        ok = (sigma - abs(d) >= 1.0) & (sigma + abs(d) <= 18.0)
        ty = -L3 * f3 * np.sin(al)
        best = np.min(np.abs(ty[ok] - tau[2]))
        assert abs(r.tau[2] - tau[2]) <= best + 1e-9, (tau, r)
    assert checked > 20


# ----------------------------------------------------------------------- edge cases
@pytest.mark.parametrize("kw", [dict(), LIMITS, dict(f_min=0.0, f_max=9.0), dict(f_max=9.0),
                                dict(alpha_min=0.0, alpha_max=0.5, f_min=0.0, f_max=9.0),
                                dict(alpha_min=-0.5, alpha_max=0.0, f_min=1.0, f_max=9.0),
                                dict(f_min=0.0)])
@pytest.mark.parametrize("tau,T", [((0, 0, 0), 0.0), ((0, 0, 0), None), ((1, -2, 3), 0.0),
                                   ((0, 0, 0), -10.0), ((50, 50, 50), 1e4), ((-50, 30, -40), 0.0),
                                   ((0, 0, 1e-300), 0.0), ((1e6, -1e6, 1e6), 1e6)])
def test_never_nan(kw, tau, T):
    a = ThrustAllocator(**kw)
    r = a.allocate(tau, T)
    assert all(math.isfinite(v) for v in (*r.f, r.alpha, *r.tau, r.T)), r
    if a.limited:
        assert _inside(a, r.f, r.alpha)


def test_zero_thrust_without_lower_limit_gives_rest_tilt():
    a = ThrustAllocator(f_min=0.0, f_max=9.0, alpha_rest=0.1)
    r = a.allocate((0.0, 0.0, 0.0), 0.0)
    assert r.f == (0.0, 0.0, 0.0) and r.alpha == 0.1 and not r.saturated


def test_minimum_tail_thrust_can_forbid_zero_yaw_tilt():
    """Fronts nearly idle and pitch nose-down: the tail's vertical part must be below f_min, so it
    tilts (yaw is then still exact at the demand 0 only if possible; here the thrust gives way)."""
    a = ThrustAllocator(f_min=2.0, f_max=9.0, alpha_min=-1.2, alpha_max=1.2)
    r = a.allocate((0.0, -1.5, 0.0), 0.0)
    assert _inside(a, r.f, r.alpha)
    assert r.tau[:2] == pytest.approx((0.0, -1.5), abs=1e-12) or "pitch" in r.limited


def test_bad_inputs_and_parameters():
    a = ThrustAllocator(**LIMITS)
    with pytest.raises(NonFiniteInputError, match=r"tau\[1\]"):
        a.allocate((0.0, math.nan, 0.0))
    with pytest.raises(NonFiniteInputError, match="T"):
        a.allocate((0.0, 0.0, 0.0), math.inf)
    with pytest.raises(ValueError, match="3 components"):
        a.allocate((0.0, 0.0))
    for kw, name in [(dict(mass=0.0), "mass"), (dict(l2=-1.0), "l2"), (dict(f_max=0.0), "f_max"),
                     (dict(f_min=1.0, f_max=0.5), "f_max"), (dict(alpha_min=-2.0), "alpha_min"),
                     (dict(alpha_max=2.0), "alpha_max"), (dict(alpha_min=0.3, alpha_max=0.1), "alpha_max"),
                     (dict(f_min=math.nan), "f_min"), (dict(g=True), "g")]:
        with pytest.raises(ParameterError, match=name):
            ThrustAllocator(**kw)


# ------------------------------------------------------------------ the C allocator
from trirotor_control import c_binding  # noqa: E402
from trirotor_control.c_binding import CThrustAllocator  # noqa: E402

C_CONFIGS = [dict(), LIMITS, dict(f_min=0.0, f_max=9.0), dict(f_max=9.0), dict(f_min=0.0),
             dict(alpha_min=0.0, alpha_max=0.5, f_min=0.0, f_max=9.0),
             dict(alpha_min=-0.5, alpha_max=0.0, f_min=1.0, f_max=9.0),
             dict(f_min=2.0, f_max=9.0, alpha_min=-1.2, alpha_max=1.2),
             dict(f_min=-3.0, f_max=6.0, alpha_min=0.1, alpha_max=0.9, alpha_rest=0.5),
             dict(alpha_min=-0.3), dict(f_min=0.5, f_max=6.0, alpha_min=-0.3, alpha_max=0.3, mass=1.2)]


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    s = np.maximum(np.abs(a), np.abs(b))
    return float(np.max(np.where(s > 0, np.abs(a - b) / np.where(s > 0, s, 1.0), 0.0)))


@pytest.mark.parametrize("kw", C_CONFIGS, ids=[",".join(f"{k}={v}" for k, v in c.items()) or "unlimited"
                                              for c in C_CONFIGS])
def test_c_allocator_equals_python(kw):
    """Random demands (most of them saturating when there are limits): f, alpha, the achieved torque
    and thrust are bit-identical and the unmet demands are the same (f3 is the same IEEE expression
    in both, norm2 and thrust_alloc_norm2)."""
    py, cc = ThrustAllocator(**kw), CThrustAllocator(**kw)
    rng = np.random.default_rng(len(str(kw)))
    n, saturated = 2500, 0
    for k in range(n):
        scale = 10.0 ** rng.uniform(-3, 1)
        tau = tuple(float(v) for v in rng.uniform(-4.0, 4.0, 3) * scale)
        T = None if k % 7 == 0 else float(rng.uniform(-5.0, 40.0))
        a, b = py.allocate(tau, T), cc.allocate(tau, T)
        assert a.limited == b.limited, (tau, T, a, b)
        assert (a.f, a.alpha, a.tau, a.T) == (b.f, b.alpha, b.tau, b.T), (kw, tau, T, a, b)
        saturated += a.saturated
    if py.limited:
        assert saturated > n // 10  # the saturation path is exercised, not just the closed form
    for name in ("l1", "l2", "l3", "mass", "g", "f_min", "f_max", "alpha_min", "alpha_max", "alpha_rest",
                 "limited", "hover_thrust"):
        assert getattr(cc, name) == getattr(py, name), name
    f, alpha = (3.0, 2.0, 4.0), 0.3
    assert _rel(np.hstack(cc.forward(f, alpha)), np.hstack(py.forward(f, alpha))) <= 1e-15


def test_c_allocator_errors_are_the_python_ones():
    cc = CThrustAllocator(**LIMITS)
    with pytest.raises(NonFiniteInputError, match=r"tau\[1\]"):
        cc.allocate((0.0, math.nan, 0.0))
    with pytest.raises(NonFiniteInputError, match="T"):
        cc.allocate((0.0, 0.0, 0.0), math.inf)
    with pytest.raises(ValueError, match="3 components"):
        cc.allocate((0.0, 0.0))
    with pytest.raises(TypeError):
        cc.allocate((0.0, "a", 0.0))
    for kw, name in [(dict(mass=0.0), "mass"), (dict(l2=-1.0), "l2"), (dict(f_max=0.0), "f_max"),
                     (dict(f_min=1.0, f_max=0.5), "f_max"), (dict(alpha_min=-2.0), "alpha_min"),
                     (dict(alpha_max=2.0), "alpha_max"), (dict(alpha_min=0.3, alpha_max=0.1), "alpha_max"),
                     (dict(f_min=math.nan), "f_min"), (dict(g=True), "g")]:
        with pytest.raises(ParameterError, match=name):
            CThrustAllocator(**kw)


_C_CODES = {"l1": -10, "l2": -11, "l3": -12, "mass": -13, "g": -14, "f_min": -15, "f_max": -16,
            "alpha_min": -17, "alpha_max": -18, "alpha_rest": -19}


@pytest.mark.parametrize("name,value", [("l1", 0.0), ("l2", math.nan), ("l3", -1.0), ("mass", math.inf),
                                        ("g", 0.0), ("f_min", math.nan), ("f_max", 0.3), ("alpha_min", 1.6),
                                        ("alpha_max", -0.7), ("alpha_rest", math.inf)])
def test_c_validation_names_the_field(name, value):
    """The C library's own check (fed directly, past ThrustAllocator's) returns the field's code, and
    ThrustAllocator refuses the same value naming the field."""
    lib = c_binding.load_allocation_library()
    base = dict(l1=L1, l2=L2, l3=L3, mass=DEFAULT_MASS, g=STANDARD_GRAVITY, f_min=0.5, f_max=9.0,
                alpha_min=-0.6, alpha_max=0.6, alpha_rest=0.0)
    base[name] = value
    mem = (c_binding.ctypes.c_double * 16)()
    st = lib.thrust_alloc_init(mem, c_binding.ctypes.byref(c_binding.AllocParams(**base)))
    assert st == _C_CODES[name] and name in lib.thrust_alloc_status_string(st).decode()
    kw = {k: v for k, v in base.items() if k != "alpha_rest" or name == "alpha_rest"}
    with pytest.raises(ParameterError, match=name):
        ThrustAllocator(**kw)


def test_c_closed_form_equals_python():
    lib = c_binding.load_allocation_library()
    ct = c_binding.ctypes
    rng = np.random.default_rng(1)
    for _ in range(2000):
        tau = rng.uniform(-3.0, 3.0, 3)
        T = float(rng.uniform(-5.0, 40.0))
        f_py, alpha_py = allocate(tuple(tau), T)
        f, alpha = (ct.c_double * 3)(), ct.c_double()
        d = ct.c_double
        st = lib.thrust_alloc_closed_form((ct.c_double * 3)(*tau), d(T), d(L1), d(L2), d(L3), d(0.0), f,
                                          ct.byref(alpha))
        assert st == 0
        assert (*f_py, alpha_py) == (*f, alpha.value), (tau, T)


def _hypot_inputs(n: int, seed: int) -> list[tuple[float, float]]:
    """Pairs over the whole double range: the allocator's magnitudes, tiny and huge ones, subnormals,
    random bit patterns (NaNs included), signed zeros and infinities."""
    rng = np.random.default_rng(seed)
    pairs = [tuple(float(v) for v in rng.uniform(-20.0, 20.0, 2) * 10.0 ** rng.uniform(-3, 1, 2))
             for _ in range(n)]
    pairs += [tuple(float(v) for v in rng.uniform(-1.0, 1.0, 2) * 10.0 ** rng.integers(-323, 308, 2).astype(float))
              for _ in range(n // 4)]
    pairs += [tuple(float(v) for v in rng.integers(0, 2**63, 2, dtype=np.uint64).view(np.float64)) for _ in range(n // 4)]
    special = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, math.inf, -math.inf,
               math.nan, 3.0, 4.0]
    return pairs + [(a, b) for a in special for b in special]


def _same_double(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1.0, a) == math.copysign(1.0, b))


def _c_norm2():
    lib = c_binding.load_allocation_library()
    fn = lib.thrust_alloc_norm2
    fn.restype = c_binding.ctypes.c_double
    fn.argtypes = (c_binding.ctypes.c_double, c_binding.ctypes.c_double)
    return fn


def test_c_norm2_is_pythons_norm2_bit_for_bit():
    """thrust_alloc_norm2, the C allocator's f3, gives the Python norm2's double for every input, the
    whole double range included (the scaled branches, subnormals, NaNs, signed zeros, infinities):
    the same IEEE expression in the same order, no interpreter's or C library's hypot."""
    c_norm2 = _c_norm2()
    pairs = _hypot_inputs(20000, 7)
    bad = [(x, y) for x, y in pairs if not _same_double(c_norm2(x, y), norm2(x, y))]
    assert not bad, bad[:5]
    big, small = 2.0 ** 500, 2.0 ** -500
    branches = {("big" if max(abs(x), abs(y)) > big else "small" if max(abs(x), abs(y)) < small else "plain")
                for x, y in pairs if math.isfinite(x) and math.isfinite(y)}
    assert branches == {"big", "small", "plain"}  # every branch compared


def test_norm2_is_within_2_ulp_of_the_exact_length():
    """norm2 = sqrt(x*x + y*y) with power-of-two scaling: within 2 ulp of math.hypot (correctly
    rounded or nearly) wherever the length is finite; no overflow below the largest double."""
    for x, y in _hypot_inputs(20000, 8):
        want = math.hypot(x, y)
        got = norm2(x, y)
        if math.isnan(x) or math.isnan(y) or math.isinf(want):
            continue
        assert math.isfinite(got) and abs(got - want) <= 2 * math.ulp(want), (x, y, got, want)
    assert norm2(3.0, 4.0) == 5.0 and norm2(-3.0, 4.0) == 5.0 and norm2(0.0, -2.5) == 2.5
    assert norm2(1e308, 1e308) == 1.4142135623730951e308 and norm2(0.0, 0.0) == 0.0
    assert math.copysign(1.0, norm2(-0.0, -0.0)) == 1.0 and math.isnan(norm2(math.nan, 1.0))

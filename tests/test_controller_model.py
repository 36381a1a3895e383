"""Model, law and allocation checks against hand derivations (numpy).

Hand derivation of (8) from (1):
    J W Theta'' = tau - J W' Theta' - (W Theta') x (J W Theta')
    Theta''     = (J W)^-1 tau - (J W)^-1 (J W' Theta' + (W Theta') x (J W Theta'))
so g = (J W)^-1 and f = -(J W)^-1 (J W' Theta' + (W Theta') x (J W Theta')).
Here W is built entry by entry from (2) and W' is the central finite difference
of W along the rates, (W(Theta + h Theta') - W(Theta - h Theta')) / (2 h).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from trirotor_control import (
    SmcTdeController,
    SmcTdeParams,
    euler_matrix,
    euler_matrix_dot,
    euler_matrix_inv,
    f_and_g,
    gain_condition,
    nonlinear_torque,
    reaching_time_bound,
    tde_error_bound,
    thrusts_to_torques,
    torques_to_thrusts,
)
from trirotor_control.allocation import allocation_matrix, paper_eq7_matrix

J_NOM = (0.111132, 0.13282, 0.249039)


def W_np(ang):
    phi, th = ang[0], ang[1]
    return np.array(
        [
            [1.0, 0.0, -math.sin(th)],
            [0.0, math.cos(phi), math.cos(th) * math.sin(phi)],
            [0.0, -math.sin(phi), math.cos(th) * math.cos(phi)],
        ]
    )


def Wdot_fd(ang, rate, h=1e-6):
    a, r = np.asarray(ang, float), np.asarray(rate, float)
    return (W_np(a + h * r) - W_np(a - h * r)) / (2 * h)


def fg_hand(ang, rate, J=J_NOM):
    Jm = np.diag(J)
    W = W_np(ang)
    x2 = np.asarray(rate, float)
    om = W @ x2
    JW = Jm @ W
    g = np.linalg.inv(JW)
    f = -g @ (Jm @ Wdot_fd(ang, rate) @ x2 + np.cross(om, Jm @ om))
    return f, g


STATES = [
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    ((-0.4363, 0.3142, 0.3491), (0.0, 0.0, 0.0)),
    ((-0.4363, 0.3142, 0.3491), (0.5, -1.2, 0.8)),
    ((0.9, -1.1, 2.5), (-2.0, 1.5, 3.0)),
    ((2.8, 0.7, -3.0), (4.0, -3.0, -2.5)),
    ((-1.3, 1.4, 0.1), (0.3, 0.2, -0.1)),
]


@pytest.mark.parametrize("x1,x2", STATES)
def test_f_and_g_match_hand_derivation(x1, x2):
    f_ref, g_ref = fg_hand(x1, x2)
    f, g = f_and_g(x1, x2, *J_NOM)
    np.testing.assert_allclose(f, f_ref, rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(np.array(g), g_ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("x1,x2", STATES)
def test_W_helpers(x1, x2):
    np.testing.assert_allclose(np.array(euler_matrix(x1[0], x1[1])), W_np(x1), atol=1e-15)
    np.testing.assert_allclose(np.array(euler_matrix_dot(x1[0], x1[1], x2[0], x2[1])), Wdot_fd(x1, x2), atol=1e-7)
    np.testing.assert_allclose(np.array(euler_matrix_inv(x1[0], x1[1])) @ W_np(x1), np.eye(3), atol=1e-12)
    # N(x) = -g^-1 f
    f, g = fg_hand(x1, x2)
    np.testing.assert_allclose(nonlinear_torque(x1, x2, *J_NOM), -np.linalg.inv(g) @ f, rtol=1e-7, atol=1e-8)


def _law_hand(p, x1, x2, x1d, x2d, x2dd, hh):
    f, g = fg_hand(x1, x2, (p.Ix, p.Iy, p.Iz))
    lam, K = np.array(p.lam), np.array(p.K)
    e = np.subtract(x1, x1d)
    ed = np.subtract(x2, x2d)
    S = ed + lam * e
    if p.switching == "sign":
        sw = np.sign(S)
    elif p.switching == "sat":
        sw = np.clip(S / p.phi_b, -1.0, 1.0)
    else:
        sw = np.tanh(S / p.phi_b)
    ginv = np.linalg.inv(g)
    return ginv @ (np.asarray(x2dd) - lam * ed - f - hh) - ginv @ (K * sw), S, e


@pytest.mark.parametrize(
    "kw",
    [dict(), dict(switching="sat", phi_b=0.5), dict(switching="tanh", phi_b=0.3),
     dict(lam=(3.0, 7.0, 11.0), K=(0.5, 1.0, 4.0), Ix=0.2, Iy=0.1, Iz=0.4)],
)
@pytest.mark.parametrize("x1,x2", STATES[1:])
def test_first_step_is_eq_11_to_13_with_zero_h_hat(kw, x1, x2):
    p = SmcTdeParams(**kw)
    ctl = SmcTdeController(p)
    x1d, x2d, x2dd = (0.1, -0.2, 0.3), (0.4, 0.1, -0.6), (1.0, -2.0, 0.5)
    u = ctl.step(0.0, x1, x2, x1d, x2d, x2dd)
    u_ref, S_ref, e_ref = _law_hand(p, x1, x2, x1d, x2d, x2dd, np.zeros(3))
    np.testing.assert_allclose(u, u_ref, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(ctl.S, S_ref, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(ctl.e, e_ref, rtol=1e-14, atol=1e-14)
    assert ctl.h_hat == (0.0, 0.0, 0.0)
    assert type(u) is tuple and all(type(c) is float for c in u)


def test_sign_of_zero_is_zero():
    p = SmcTdeParams()
    ctl = SmcTdeController(p)
    z = (0.0, 0.0, 0.0)
    # S = 0 exactly, at rest, no reference: sign(0) = 0 -> zero torque.
    assert ctl.step(0.0, z, z, z, z, z) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_tde_estimate_is_eq_15(n):
    p = SmcTdeParams(L=n * 0.003)
    ctl = SmcTdeController(p)
    rng = np.random.default_rng(n)
    xs = [(tuple(rng.uniform(-0.6, 0.6, 3)), tuple(rng.uniform(-1, 1, 3))) for _ in range(n + 3)]
    z = (0.0, 0.0, 0.0)
    us = []
    for k, (x1, x2) in enumerate(xs):
        u = ctl.step(k * p.Ts, x1, x2, z, z, z)
        if k < n:
            assert ctl.h_hat == (0.0, 0.0, 0.0)  # before n past samples exist
        else:
            x1o, x2o = xs[k - n]
            x2next = xs[k - n + 1][1]
            f, g = fg_hand(x1o, x2o)
            h_ref = (np.array(x2next) - np.array(x2o)) / p.Ts - f - g @ np.array(us[k - n])
            np.testing.assert_allclose(ctl.h_hat, h_ref, rtol=1e-7, atol=1e-7)
        us.append(u)


def test_use_tde_false_keeps_h_hat_zero():
    ctl = SmcTdeController(SmcTdeParams(use_tde=False))
    for k in range(5):
        ctl.step(k * 0.003, (0.1 * k, 0.2, 0.0), (0.5, -0.1 * k, 0.2), (0, 0, 0), (0, 0, 0), (0, 0, 0))
        assert ctl.h_hat == (0.0, 0.0, 0.0)


# ----------------------------------------------------------------- allocation
ALLOC = dict(l1=0.275, l2=0.42, l3=0.52, alpha=math.pi / 6)


@pytest.mark.parametrize("alpha", [math.pi / 6, 0.3, math.pi / 2, 2.5])
def test_allocation_round_trip(alpha):
    geo = dict(ALLOC, alpha=alpha)
    rng = np.random.default_rng(0)
    for _ in range(20):
        tau = tuple(rng.uniform(-2, 2, 3))
        f = torques_to_thrusts(tau, **geo)
        np.testing.assert_allclose(thrusts_to_torques(f, **geo), tau, rtol=1e-12, atol=1e-12)
        f0 = tuple(rng.uniform(-5, 5, 3))
        np.testing.assert_allclose(torques_to_thrusts(thrusts_to_torques(f0, **geo), **geo), f0, atol=1e-12)
    M = np.array(allocation_matrix(**geo))
    np.testing.assert_allclose(M, [[0.42, -0.42, 0], [-0.275, -0.275, 0.52 * math.cos(alpha)], [0, 0, -0.52 * math.sin(alpha)]])


def test_eq3_to_5_by_hand():
    f1, f2, f3 = 1.0, 2.0, 3.0
    a = ALLOC["alpha"]
    tau = thrusts_to_torques((f1, f2, f3), **ALLOC)
    assert tau == pytest.approx((0.42 * (f1 - f2), -0.275 * (f1 + f2) + 0.52 * f3 * math.cos(a), -0.52 * f3 * math.sin(a)))


def test_paper_eq7_is_minus_the_inverse_of_eq6():
    """Sign check of the printed (7): it equals -M^-1, so it is misprinted."""
    M = np.array(allocation_matrix(**ALLOC))
    P7 = np.array(paper_eq7_matrix(**ALLOC))
    np.testing.assert_allclose(P7, -np.linalg.inv(M), rtol=1e-12)
    assert not np.allclose(P7 @ M, np.eye(3))
    # and the implemented map is the true inverse
    cols = [torques_to_thrusts(tuple(c), **ALLOC) for c in np.eye(3)]
    np.testing.assert_allclose(np.array(cols).T, np.linalg.inv(M), rtol=1e-12)


def test_thrusts_property_uses_allocation():
    p = SmcTdeParams()
    ctl = SmcTdeController(p)
    ctl.step(0.0, (0.2, -0.1, 0.3), (0.1, 0.2, -0.3), (0, 0, 0), (0, 0, 0), (0, 0, 0))
    f = ctl.thrusts
    np.testing.assert_allclose(thrusts_to_torques(f, p.l1, p.l2, p.l3, p.alpha), ctl.u, rtol=1e-12, atol=1e-14)


def test_allocation_singular_alpha():
    with pytest.raises(ValueError):
        torques_to_thrusts((1.0, 0.0, 0.0), 0.275, 0.42, 0.52, 0.0)


# -------------------------------------------------------------- Theorem 3.1
def test_reaching_time_bound_and_gain_condition():
    S0 = (-4.363, 3.142, 3.491)
    assert reaching_time_bound(S0, 2.0, 0.0) == pytest.approx((2.1815, 1.571, 1.7455))
    assert reaching_time_bound(S0, (2.0, 2.0, 2.0), (0.5, 1.0, 1.5)) == pytest.approx((4.363 / 1.5, 3.142, 3.491 / 0.5))
    with pytest.raises(ValueError, match=r"axis 1.*K\[1\] = 2.0 <= delta\[1\] = 2.5"):
        reaching_time_bound(S0, 2.0, (0.0, 2.5, 0.0))
    with pytest.raises(ValueError, match="axis 2"):
        reaching_time_bound(S0, 2.0, (0.0, 0.0, 2.0))  # K == delta is not enough
    assert tde_error_bound(0.003, (100.0, 1000.0, 0.0)) == pytest.approx((0.3, 3.0, 0.0))
    assert gain_condition(2.0, 0.003, (100.0, 1000.0, 0.0)) == (True, False, True)
    with pytest.raises(ValueError):
        tde_error_bound(0.003, (-1.0, 0.0, 0.0))

"""Nominal attitude model of eqs. (1), (2), (8), written out in closed form.

These readable reference functions define exactly what the fast inline code in
:mod:`trirotor_control.smc_tde` computes; tests compare both against an independent
numpy derivation.

Notation: x1 = Theta = (phi, theta, psi) [rad], x2 = Theta' [rad/s],
omega = W Theta' (body rates), J = diag(Ix, Iy, Iz).

Eq. (1):  J W Theta'' + J W' Theta' + omega x (J omega) = tau, hence (8) with

    f(x) = -(J W)^-1 (J W' Theta' + omega x (J omega)) = -W^-1 J^-1 N(x)
    g(x) = (J W)^-1 = W^-1 J^-1,    g^-1 = J W

where N(x) = J W' Theta' + omega x (J omega) [N m] is the "nonlinear torque".
(The paper's printed f has J W Theta' where eq. (1) has J W' Theta'; we follow (1).)
"""

from __future__ import annotations

import math

__all__ = [
    "body_to_euler_rates",
    "euler_to_body_rates",
    "euler_matrix",
    "euler_matrix_dot",
    "euler_matrix_inv",
    "nonlinear_torque",
    "f_and_g",
]

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]


def euler_matrix(phi: float, theta: float) -> Mat3:
    """W of eq. (2): omega = W Theta'."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return ((1.0, 0.0, -st), (0.0, cf, ct * sf), (0.0, -sf, ct * cf))


def euler_matrix_dot(phi: float, theta: float, dphi: float, dtheta: float) -> Mat3:
    """dW/dt along a trajectory with rates (dphi, dtheta)."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return (
        (0.0, 0.0, -ct * dtheta),
        (0.0, -sf * dphi, -st * sf * dtheta + ct * cf * dphi),
        (0.0, -cf * dphi, -st * cf * dtheta - ct * sf * dphi),
    )


def euler_matrix_inv(phi: float, theta: float) -> Mat3:
    """Closed-form W^-1 (det W = cos(theta)); Theta' = W^-1 omega."""
    sf, cf = math.sin(phi), math.cos(phi)
    ct = math.cos(theta)
    tt = math.tan(theta)
    return ((1.0, sf * tt, cf * tt), (0.0, cf, -sf), (0.0, sf / ct, cf / ct))


def body_to_euler_rates(phi: float, theta: float, pqr) -> Vec3:
    """Gyro body rates (p, q, r) [rad/s] -> Euler-angle rates Theta' = W^-1 omega [rad/s], as an
    autopilot converts them with its own angle estimate (phi, theta) [rad]; singular at cos(theta) = 0."""
    p, q, r = pqr
    sf, cf = math.sin(phi), math.cos(phi)
    ct = math.cos(theta)
    tt = math.tan(theta)
    return (p + (sf * q + cf * r) * tt, cf * q - sf * r, (sf * q + cf * r) / ct)


def euler_to_body_rates(phi: float, theta: float, euler_rates) -> Vec3:
    """Euler-angle rates [rad/s] -> body rates omega = W Theta' (p, q, r) [rad/s], eq. (2)."""
    dphi, dtheta, dpsi = euler_rates
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return (dphi - st * dpsi, cf * dtheta + ct * sf * dpsi, -sf * dtheta + ct * cf * dpsi)


def nonlinear_torque(x1, x2, Ix: float, Iy: float, Iz: float) -> Vec3:
    """N(x) = J W' Theta' + omega x (J omega)  [N m]."""
    phi, theta, _ = x1
    dphi, dtheta, dpsi = x2
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    p = dphi - st * dpsi
    q = cf * dtheta + ct * sf * dpsi
    r = -sf * dtheta + ct * cf * dpsi
    wd1 = -ct * dtheta * dpsi
    wd2 = -sf * dphi * dtheta + (ct * cf * dphi - st * sf * dtheta) * dpsi
    wd3 = -cf * dphi * dtheta - (st * cf * dtheta + ct * sf * dphi) * dpsi
    return (
        Ix * wd1 + (Iz - Iy) * q * r,
        Iy * wd2 + (Ix - Iz) * r * p,
        Iz * wd3 + (Iy - Ix) * p * q,
    )


def f_and_g(x1, x2, Ix: float, Iy: float, Iz: float) -> tuple[Vec3, Mat3]:
    """f(x) [rad/s^2] and g(x) [rad/(s^2 N m)] of eq. (8) for J = diag(Ix, Iy, Iz)."""
    wi = euler_matrix_inv(x1[0], x1[1])
    n1, n2, n3 = nonlinear_torque(x1, x2, Ix, Iy, Iz)
    a = (n1 / Ix, n2 / Iy, n3 / Iz)
    f = tuple(-(row[0] * a[0] + row[1] * a[1] + row[2] * a[2]) for row in wi)
    g = tuple((row[0] / Ix, row[1] / Iy, row[2] / Iz) for row in wi)
    return f, g  # type: ignore[return-value]

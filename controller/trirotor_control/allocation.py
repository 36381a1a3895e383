"""Torque <-> rotor-thrust allocation of the tri-rotor, eqs. (3)-(7).

Forward map, eq. (6) (equivalently (3)-(5))::

    tau_phi   =  l2 (f1 - f2)
    tau_theta = -l1 (f1 + f2) + l3 cos(alpha) f3
    tau_psi   = -l3 sin(alpha) f3

Its exact inverse (derived here, checked in tests/test_controller_model.py)::

    f1 = 0.5 * ( tau_phi/l2 - tau_theta/l1 - cot(alpha) tau_psi/l1)
    f2 = 0.5 * (-tau_phi/l2 - tau_theta/l1 - cot(alpha) tau_psi/l1)
    f3 = -tau_psi / (l3 sin(alpha))

The matrix printed as eq. (7) in Kali et al. is the NEGATIVE of this inverse
(every entry has the wrong sign: it inverts -M, not M), so it is a misprint;
this module implements the true inverse of (6) (derivation: the source repository's docs/controller.md).

The map is linear and contains no collective (hover) thrust: the thrusts are
the attitude part only, and may be negative.
"""

from __future__ import annotations

import math
from typing import Any, Callable

__all__ = ["torques_to_thrusts", "torques_to_thrusts_map", "thrusts_to_torques", "allocation_matrix",
           "paper_eq7_matrix"]


def thrusts_to_torques(f, l1: float, l2: float, l3: float, alpha: float) -> tuple[float, float, float]:
    """Eq. (6): thrusts (f1, f2, f3) [N] -> torques (tau_phi, tau_theta, tau_psi) [N m]."""
    f1, f2, f3 = f
    return (
        l2 * (f1 - f2),
        -l1 * (f1 + f2) + l3 * math.cos(alpha) * f3,
        -l3 * math.sin(alpha) * f3,
    )


def torques_to_thrusts(tau, l1: float, l2: float, l3: float, alpha: float) -> tuple[float, float, float]:
    """Exact inverse of eq. (6): torques [N m] -> thrusts (f1, f2, f3) [N].

    Raises ``ValueError`` if ``sin(alpha) == 0`` or a lever arm is zero.
    """
    tp, tt, ty = tau
    s = math.sin(alpha)
    if s == 0.0 or l1 == 0.0 or l2 == 0.0 or l3 == 0.0:
        raise ValueError("allocation (6) is singular: need sin(alpha) != 0 and l1, l2, l3 != 0")
    a = tp / l2
    b = -(tt + (math.cos(alpha) / s) * ty) / l1  # = f1 + f2
    return (0.5 * (a + b), 0.5 * (b - a), -ty / (l3 * s))


def torques_to_thrusts_map(l1: float, l2: float, l3: float, alpha: float) -> Callable[[Any], tuple[float, float, float]]:
    """:func:`torques_to_thrusts` for one geometry, as a function of the torques alone: the same
    operations on the same operands (so the same doubles), with sin(alpha), cos(alpha) / sin(alpha)
    and l3 sin(alpha) computed once instead of at every call. ``ValueError`` as torques_to_thrusts."""
    s = math.sin(alpha)
    if s == 0.0 or l1 == 0.0 or l2 == 0.0 or l3 == 0.0:
        raise ValueError("allocation (6) is singular: need sin(alpha) != 0 and l1, l2, l3 != 0")
    cot, l3s = math.cos(alpha) / s, l3 * s

    def allocate(tau) -> tuple[float, float, float]:
        tp, tt, ty = tau
        a = tp / l2
        b = -(tt + cot * ty) / l1  # = f1 + f2
        return (0.5 * (a + b), 0.5 * (b - a), -ty / l3s)

    return allocate


def allocation_matrix(l1: float, l2: float, l3: float, alpha: float) -> tuple[tuple[float, ...], ...]:
    """The 3x3 matrix M of eq. (6), tau = M f (row-major tuples)."""
    return (
        (l2, -l2, 0.0),
        (-l1, -l1, l3 * math.cos(alpha)),
        (0.0, 0.0, -l3 * math.sin(alpha)),
    )


def paper_eq7_matrix(l1: float, l2: float, l3: float, alpha: float) -> tuple[tuple[float, ...], ...]:
    """The matrix exactly as printed in eq. (7) of the paper (kept for the sign check only).

    It equals ``-inverse(allocation_matrix(...))``; do not use it for allocation.
    """
    c = math.cos(alpha) / math.sin(alpha)
    return (
        (-0.5 / l2, 0.5 / l1, 0.5 * c / l1),
        (0.5 / l2, 0.5 / l1, 0.5 * c / l1),
        (0.0, 0.0, 1.0 / (l3 * math.sin(alpha))),
    )

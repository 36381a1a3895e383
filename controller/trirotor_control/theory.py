"""Helpers for Theorem 3.1 (gain condition (16), reaching-time bound (17)).

With the TDE error eps = h - h_hat bounded by |eps_i| <= delta_i = L * DeltaH_i
(DeltaH_i: Lipschitz bound of h_i, Assumption 3), the closed loop (18)
S' = -K sign(S) + eps reaches S_i = 0 before T_c,i = |S_i(0)| / (K_i - delta_i),
provided K_i > delta_i (16).
"""

from __future__ import annotations

import math

__all__ = ["tde_error_bound", "gain_condition", "reaching_time_bound"]


def _vec3(name: str, v) -> tuple[float, float, float]:
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return (float(v),) * 3
    out = tuple(float(c) for c in v)
    if len(out) != 3:
        raise ValueError(f"{name} must be a scalar or have 3 components, got {len(out)}")
    return out  # type: ignore[return-value]


def tde_error_bound(L: float, delta_H) -> tuple[float, float, float]:
    """delta_i = L * DeltaH_i [rad/s^2]: the TDE error bound used in (16)-(17)."""
    if not (math.isfinite(L) and L > 0.0):
        raise ValueError(f"L must be finite and > 0, got {L!r}")
    dh = _vec3("delta_H", delta_H)
    for i, d in enumerate(dh):
        if not (math.isfinite(d) and d >= 0.0):
            raise ValueError(f"delta_H[{i}] must be finite and >= 0, got {d!r}")
    return (L * dh[0], L * dh[1], L * dh[2])


def gain_condition(K, L: float, delta_H) -> tuple[bool, bool, bool]:
    """Per-axis truth of eq. (16): K_i > L * DeltaH_i."""
    k = _vec3("K", K)
    d = tde_error_bound(L, delta_H)
    return (k[0] > d[0], k[1] > d[1], k[2] > d[2])


def reaching_time_bound(S0, K, delta) -> tuple[float, float, float]:
    """Eq. (17): T_c,i = |S_i(0)| / (K_i - delta_i) [s] per axis.

    ``delta`` is the TDE error bound L * DeltaH (see :func:`tde_error_bound`);
    scalars broadcast. Raises ``ValueError`` naming the axis if K_i <= delta_i
    (condition (16) violated: no finite-time guarantee).
    """
    s = _vec3("S0", S0)
    k = _vec3("K", K)
    d = _vec3("delta", delta)
    out = []
    for i in range(3):
        if not all(math.isfinite(v) for v in (s[i], k[i], d[i])):
            raise ValueError(f"axis {i}: S0, K and delta must be finite")
        if d[i] < 0.0:
            raise ValueError(f"delta[{i}] must be >= 0, got {d[i]!r}")
        if k[i] <= d[i]:
            raise ValueError(
                f"gain condition (16) violated on axis {i}: K[{i}] = {k[i]!r} <= delta[{i}] = {d[i]!r}"
            )
        out.append(abs(s[i]) / (k[i] - d[i]))
    return (out[0], out[1], out[2])

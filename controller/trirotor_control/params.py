"""Parameter set of the SMC+TDE attitude controller (validated once, at construction)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from numbers import Real

from .errors import ParameterError

__all__ = ["SmcTdeParams", "SWITCHING_MODES"]

SWITCHING_MODES = ("sign", "sat", "tanh")

# Relative tolerance on L/Ts being an integer (absorbs e.g. 0.006/0.003 rounding).
_INT_RTOL = 1e-9


def _real(name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, Real):
        raise ParameterError(f"{name} must be a real number, got {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise ParameterError(f"{name} must be finite, got {x!r}")
    return x


def _positive(name: str, v) -> float:
    x = _real(name, v)
    if not x > 0.0:
        raise ParameterError(f"{name} must be > 0, got {x!r}")
    return x


def _vec3_positive(name: str, v) -> tuple[float, float, float]:
    if isinstance(v, Real) and not isinstance(v, bool):
        x = _positive(name, v)
        return (x, x, x)
    if isinstance(v, (str, bytes)):
        raise ParameterError(f"{name} must be a scalar or 3 real numbers, got {v!r}")
    try:
        items = list(v)
    except TypeError:
        raise ParameterError(f"{name} must be a scalar or 3 real numbers, got {v!r}") from None
    if len(items) != 3:
        raise ParameterError(f"{name} must be a scalar or have 3 components, got {len(items)}")
    return tuple(_positive(f"{name}[{i}]", c) for i, c in enumerate(items))  # type: ignore[return-value]


@dataclass(frozen=True)
class SmcTdeParams:
    """Gains, sampling and nominal model of :class:`trirotor_control.SmcTdeController`.

    Defaults are the paper's section IV / Table I.

    lam      sliding-surface slopes lambda_i [1/s], eq. (9); scalar broadcasts to 3.
    K        switching gains K_i [rad/s^2], eq. (13); scalar broadcasts to 3.
    Ts       sample period [s]; ``step`` must be called every Ts.
    L        TDE delay [s], a positive integer multiple n of Ts (``n`` property); default (None): Ts,
             as in a scenario file.
    Ix, Iy, Iz  nominal principal inertias [kg m^2] (the controller's model J).
    l1, l2, l3  lever arms [m] of eq. (6) (used only by the ``thrusts`` allocation).
    alpha    tail-rotor tilt [rad], in (0, pi) (allocation only).
    switching  "sign" (eq. (14), the paper's), "sat" (sat(S/phi_b)) or "tanh" (tanh(S/phi_b)).
    phi_b    boundary-layer width [rad/s] (> 0), required for "sat" and "tanh".
    use_tde  False: h_hat = 0 always (plain SMC, for comparisons).
    cos_theta_min  smallest |cos(theta)| accepted before raising EulerSingularityError.
    tde_filter_tau  time constant [s] of the optional first-order low-pass on h_hat (eq. (15)):
             h_k = a h_{k-1} + (1 - a) h_raw,k with a = exp(-Ts / tau).
             None or 0 (the default): no filter, the paper's estimate.
    """

    lam: tuple[float, float, float] | float = 10.0
    K: tuple[float, float, float] | float = 2.0
    Ts: float = 0.003
    L: float | None = None
    Ix: float = 0.111132
    Iy: float = 0.13282
    Iz: float = 0.249039
    l1: float = 0.275
    l2: float = 0.42
    l3: float = 0.52
    alpha: float = math.pi / 6
    switching: str = "sign"
    phi_b: float | None = None
    use_tde: bool = True
    cos_theta_min: float = 0.05
    tde_filter_tau: float | None = None
    n: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        s = object.__setattr__
        if self.L is None:  # one sample, as scenarios default it: SmcTdeParams(Ts=0.002) is valid
            s(self, "L", self.Ts)
        s(self, "lam", _vec3_positive("lam", self.lam))
        s(self, "K", _vec3_positive("K", self.K))
        for name in ("Ts", "L", "Ix", "Iy", "Iz", "l1", "l2", "l3"):
            s(self, name, _positive(name, getattr(self, name)))
        ratio = self.L / self.Ts
        n = round(ratio)
        if n < 1 or abs(ratio - n) > _INT_RTOL * max(1.0, ratio):
            raise ParameterError(f"L must be a positive integer multiple of Ts (L/Ts = {ratio:.6g})")
        s(self, "n", int(n))
        alpha = _real("alpha", self.alpha)
        if not (0.0 < alpha < math.pi) or abs(math.sin(alpha)) < 1e-9:
            raise ParameterError(f"alpha must be in (0, pi) with sin(alpha) != 0, got {alpha!r}")
        s(self, "alpha", alpha)
        if self.switching not in SWITCHING_MODES:
            raise ParameterError(f"switching must be one of {SWITCHING_MODES}, got {self.switching!r}")
        if self.switching == "sign":
            if self.phi_b is not None:
                s(self, "phi_b", _positive("phi_b", self.phi_b))
        else:
            if self.phi_b is None:
                raise ParameterError(f"phi_b (> 0) is required when switching={self.switching!r}")
            s(self, "phi_b", _positive("phi_b", self.phi_b))
        if not isinstance(self.use_tde, bool):
            raise ParameterError(f"use_tde must be a bool, got {self.use_tde!r}")
        c = _real("cos_theta_min", self.cos_theta_min)
        if not 0.0 < c < 1.0:
            raise ParameterError(f"cos_theta_min must be in (0, 1), got {c!r}")
        s(self, "cos_theta_min", c)
        if self.tde_filter_tau is not None:
            tau = _real("tde_filter_tau", self.tde_filter_tau)
            if tau < 0.0:
                raise ParameterError(f"tde_filter_tau must be >= 0 (0 or None: no filter), got {tau!r}")
            s(self, "tde_filter_tau", tau if tau > 0.0 else None)  # 0 and None are the same: off

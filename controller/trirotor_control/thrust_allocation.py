"""Thrust-aware allocation with the tail tilt, as a real tri-rotor flies (issue 12).

The paper's allocation (:mod:`trirotor_control.allocation`) maps three torques to three thrusts at a
FIXED tail tilt alpha and leaves the total thrust to chance. A tri-rotor that hovers also needs a
total (vertical) thrust T, and the tail servo is what makes the yaw torque (ArduPilot's AP_MotorsTri
turns the tail servo by the pivot angle asin(yaw demand) and divides the rear thrust by
cos(pivot) so that its vertical part is kept). Here alpha is a fourth actuator. Eqs. (3)-(5) plus
the thrust equation, with Z = f3 cos(alpha) (the tail's vertical component) and Y = f3 sin(alpha)
(its lateral one)::

    tau_phi   =  l2 (f1 - f2)                        (3)
    tau_theta = -l1 (f1 + f2) + l3 Z                 (4)
    tau_psi   = -l3 Y                                (5)
    T         =  f1 + f2 + Z

are linear in (f1, f2, Z, Y), hence the closed form (:func:`allocate`)::

    Z = (tau_theta + l1 T) / (l1 + l3),    f1 + f2 = T - Z = (l3 T - tau_theta) / (l1 + l3)
    f1 = (T - Z + tau_phi / l2) / 2,       f2 = (T - Z - tau_phi / l2) / 2
    Y = -tau_psi / l3,   f3 = sqrt(Z^2 + Y^2) >= 0,   alpha = atan2(Y, Z)

(alpha = 0 with the tail vertical; the branch f3 >= 0 is the one a rotor can produce; with
f3 = 0, alpha is undefined and returned as ``alpha_rest`` clipped to the limits). At hover
(torques 0) the front rotors each carry l3 / (2 (l1 + l3)) = 32.7 % of T and the tail 34.6 %.

Limits (:class:`ThrustAllocator`): f_min <= f_i <= f_max [N] and alpha_min <= alpha <= alpha_max
[rad] (within [-pi/2, pi/2]: a tail tilted past horizontal is no tri-rotor servo). If the closed
form violates one, the demand is saturated by priority, each stage in closed form:

1. roll and pitch: (tau_phi, tau_theta) are scaled by the largest s in [0, 1] (direction kept, as
   ArduPilot's rpy_scale) for which some tail state and some total thrust realise them;
2. yaw: among the tail states that keep that roll and pitch, the lateral component Y closest to
   the demand (the feasible Y form at most two intervals, one per sign: the tail's minimum thrust
   can forbid Y = 0 when its vertical component must be small);
3. total thrust: the vertical component Z closest to the one that gives T, among those left.

The result reports the torque and thrust actually achieved: the forward map of the returned
thrusts and tilt, so a TDE fed with it sees what really acts. Rotor drag torques and the tilt's
own reaction are not modelled (as in the paper).

Default mass (``DEFAULT_MASS`` = 1.5 kg, hover T = m g = 14.7 N): the paper gives no mass. Table I
is reproduced exactly by point masses of 0.315 kg at the three rotors (Ix = 2 m l2^2 = 0.111132,
Iy = m (2 l1^2 + l3^2) = 0.13282 to 5e-7; Iz = Ix + Iy plus 0.005087 kg m^2 of a flat central part),
i.e. 0.945 kg in the rotor groups. A central body (battery, electronics) adds mass at the centre
but no Ix, Iy; 0.555 kg for it (a 4S LiPo of 3-4 Ah is 0.3-0.4 kg, plus the flight controller and
hub) gives 1.5 kg, an assumption (argued in the source repository's docs/baselines.md); pass ``mass`` to change it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import NonFiniteInputError, ParameterError
from .params import _positive, _real

__all__ = [
    "DEFAULT_MASS",
    "STANDARD_GRAVITY",
    "ThrustAllocation",
    "ThrustAllocator",
    "allocate",
    "forward",
    "norm2",
]

DEFAULT_MASS = 1.5  # [kg], see the module docstring
STANDARD_GRAVITY = 9.80665  # [m/s^2]
_HALF_PI = 0.5 * math.pi
_EPS = 1e-12  # relative slack on limit checks (round-off only)

Vec3 = tuple[float, float, float]

# norm2's scaling: beyond these the squares would overflow or lose digits to underflow.
_NORM2_BIG, _NORM2_SMALL = 2.0 ** 500, 2.0 ** -500
_NORM2_DOWN, _NORM2_UP = 2.0 ** -600, 2.0 ** 600


def norm2(x: float, y: float) -> float:
    """sqrt(x*x + y*y): the tail thrust f3 [N] from its vertical and lateral parts Z, Y [N].

    One IEEE expression (two products, a sum, a correctly rounded sqrt), the one the C allocator's
    thrust_alloc_norm2 evaluates in the same order, so the two agree bit for bit on any interpreter
    (math.hypot's algorithm differs between CPython versions and from the C library's hypot).
    Where a square would overflow or underflow, x and y are scaled by the same power of two first
    (exact) and the result scaled back. Error: below 2 ulp of the exact length.
    """
    a, b = abs(x), abs(y)
    m = a if a >= b else b
    if m > _NORM2_BIG:
        x, y = x * _NORM2_DOWN, y * _NORM2_DOWN
        return math.sqrt(x * x + y * y) * _NORM2_UP
    if m < _NORM2_SMALL:
        x, y = x * _NORM2_UP, y * _NORM2_UP
        return math.sqrt(x * x + y * y) * _NORM2_DOWN
    return math.sqrt(x * x + y * y)


def forward(f, alpha: float, l1: float = 0.275, l2: float = 0.42, l3: float = 0.52) -> tuple[Vec3, float]:
    """Eqs. (3)-(5) and T: thrusts (f1, f2, f3) [N] and tail tilt alpha [rad] -> (torques [N m], T [N])."""
    f1, f2, f3 = f
    z = f3 * math.cos(alpha)
    return (l2 * (f1 - f2), -l1 * (f1 + f2) + l3 * z, -l3 * f3 * math.sin(alpha)), f1 + f2 + z


def allocate(tau, T: float, l1: float = 0.275, l2: float = 0.42, l3: float = 0.52,
             alpha_rest: float = 0.0) -> tuple[Vec3, float]:
    """Unlimited closed form: torques [N m] and total thrust T [N] -> ((f1, f2, f3) [N], alpha [rad]).

    f3 >= 0 and alpha in (-pi, pi]; ``alpha_rest`` is returned when f3 = 0.
    """
    tp, tt, ty = tau
    z = (tt + l1 * T) / (l1 + l3)
    s = T - z
    d = tp / l2
    y = 0.0 - ty / l3  # 0.0 - : no -0.0 tilt at zero yaw
    f3 = norm2(z, y)
    alpha = math.atan2(y, z) if f3 > 0.0 else alpha_rest
    return (0.5 * (s + d), 0.5 * (s - d), f3), alpha


@dataclass(frozen=True)
class ThrustAllocation:
    """Result of :meth:`ThrustAllocator.allocate`.

    f: (f1, f2, f3) [N]; alpha: tail tilt [rad]; tau: the torque achieved (tau_phi, tau_theta,
    tau_psi) [N m]; T: the total vertical thrust achieved [N]; limited: the demands not met, a
    subset of ("roll", "pitch", "yaw", "thrust") in that order (empty: all met).
    """

    f: Vec3
    alpha: float
    tau: Vec3
    T: float
    limited: tuple[str, ...] = ()

    @property
    def saturated(self) -> bool:
        return bool(self.limited)


class ThrustAllocator:
    """Thrust-aware allocation with the tail tilt, with limits and priority saturation.

    Parameters (keywords): ``l1``, ``l2``, ``l3`` [m] (Table I); ``mass`` [kg] (default
    :data:`DEFAULT_MASS`) and ``g`` [m/s^2] give the hover thrust m g used when ``T`` is omitted;
    ``f_min``, ``f_max`` [N] (None: unlimited; with f_min None the front rotors may push both ways,
    the tail's thrust stays >= 0); ``alpha_min``, ``alpha_max`` [rad] (None: +-pi/2 when any limit
    is set, any angle otherwise); ``alpha_rest`` [rad]: the tilt reported when f3 = 0.
    Raises :class:`ParameterError` naming a bad parameter.
    """

    def __init__(
        self,
        *,
        l1: float = 0.275,
        l2: float = 0.42,
        l3: float = 0.52,
        mass: float = DEFAULT_MASS,
        g: float = STANDARD_GRAVITY,
        f_min: float | None = None,
        f_max: float | None = None,
        alpha_min: float | None = None,
        alpha_max: float | None = None,
        alpha_rest: float = 0.0,
    ) -> None:
        self.l1, self.l2, self.l3 = _positive("l1", l1), _positive("l2", l2), _positive("l3", l3)
        self.mass, self.g = _positive("mass", mass), _positive("g", g)
        self.f_min = None if f_min is None else _real("f_min", f_min)
        self.f_max = None if f_max is None else _real("f_max", f_max)
        if self.f_max is not None and not self.f_max > max(self.f_min or 0.0, 0.0):
            raise ParameterError(f"f_max must be > max(f_min, 0), got {self.f_max!r}")
        self.limited = not (f_min is None and f_max is None and alpha_min is None and alpha_max is None)
        lo = -_HALF_PI if alpha_min is None else _real("alpha_min", alpha_min)
        hi = _HALF_PI if alpha_max is None else _real("alpha_max", alpha_max)
        if self.limited:
            if not -_HALF_PI <= lo <= _HALF_PI:
                raise ParameterError(f"alpha_min must be in [-pi/2, pi/2], got {lo!r}")
            if not -_HALF_PI <= hi <= _HALF_PI:
                raise ParameterError(f"alpha_max must be in [-pi/2, pi/2], got {hi!r}")
            if not lo < hi:
                raise ParameterError(f"alpha_max must be > alpha_min, got {hi!r} <= {lo!r}")
        self.alpha_min, self.alpha_max = lo, hi
        rest = _real("alpha_rest", alpha_rest)
        self.alpha_rest = min(max(rest, lo), hi) if self.limited else rest

    @property
    def hover_thrust(self) -> float:
        """m g [N]."""
        return self.mass * self.g

    def forward(self, f, alpha: float) -> tuple[Vec3, float]:
        """Thrusts [N] and tilt [rad] -> (torques [N m], total vertical thrust [N])."""
        return forward(f, alpha, self.l1, self.l2, self.l3)

    def allocate(self, tau, T: float | None = None) -> ThrustAllocation:
        """Torque demand [N m] and total thrust demand T [N] (default m g) -> :class:`ThrustAllocation`."""
        t3 = tuple(tau)
        if len(t3) != 3:
            raise ValueError(f"tau must have 3 components, got {len(t3)}")
        for i, v in enumerate(t3):
            if not math.isfinite(v):
                raise NonFiniteInputError("tau", i, v)
        T = self.hover_thrust if T is None else T
        if not math.isfinite(T):
            raise NonFiniteInputError("T", None, T)
        tp, tt, ty = (float(v) for v in t3)
        T = float(T)
        f, alpha = allocate((tp, tt, ty), T, self.l1, self.l2, self.l3, self.alpha_rest)
        if not self.limited or self._inside(f, alpha):
            ach, T_ach = self.forward(f, alpha)
            return ThrustAllocation(f, alpha, ach, T_ach, ())
        f, alpha = self._saturate(tp, tt, ty, T)
        ach, T_ach = self.forward(f, alpha)
        return ThrustAllocation(f, alpha, ach, T_ach, _unmet((tp, tt, ty), T, ach, T_ach))

    # ------------------------------------------------------------- saturation
    def _bounds(self) -> tuple[float, float, float, float]:
        """(front min, front max, tail min, tail max) thrusts [N], +-inf where unlimited."""
        a = -math.inf if self.f_min is None else self.f_min
        b = math.inf if self.f_max is None else self.f_max
        return a, b, max(a, 0.0), b

    def _inside(self, f, alpha: float) -> bool:
        a, b, r0, r1 = self._bounds()
        tol = _EPS * max(1.0, abs(f[0]), abs(f[1]), abs(f[2]))
        return (a - tol <= f[0] <= b + tol and a - tol <= f[1] <= b + tol and r0 - tol <= f[2] <= r1 + tol
                and self.alpha_min - _EPS <= alpha <= self.alpha_max + _EPS)

    def _saturate(self, tp: float, tt: float, ty: float, T: float) -> tuple[Vec3, float]:
        l1, l2, l3 = self.l1, self.l2, self.l3
        a, b, r0, r1 = self._bounds()
        amin, amax = self.alpha_min, self.alpha_max
        D, P = tp / l2, tt
        # Stage 1: roll and pitch, scaled by s. The tail's vertical component can be anything in
        # [zmin, zmax] (image of [r0, r1] x [amin, amax] under f3 cos(alpha)).
        cmin = min(math.cos(amin), math.cos(amax))
        cmax = 1.0 if amin <= 0.0 <= amax else max(math.cos(amin), math.cos(amax))
        zmin, zmax = r0 * cmin, (math.inf if r1 == math.inf else r1 * cmax)
        s = _largest_scale(D, P, a, b, zmin, zmax, l1, l3)
        D, P = s * D, s * P
        # Front sum sigma = f1 + f2 = (l3 Z - P) / l1 must lie in [2a + |D|, 2b - |D|]: a strip in Z.
        za = (P + l1 * (2.0 * a + abs(D))) / l3 if a > -math.inf else -math.inf
        zb = (P + l1 * (2.0 * b - abs(D))) / l3 if b < math.inf else math.inf
        za, zb = max(za, zmin), min(zb, zmax)
        # Stage 2: yaw, the feasible lateral component Y closest to the demand.
        y = _closest_feasible_y(0.0 - ty / l3, za, zb, r0, r1, amin, amax)
        # Stage 3: thrust, the vertical component closest to the one giving T.
        lo, hi = _z_interval(y, za, zb, r0, r1, amin, amax)
        z_T = (P + l1 * T) / (l1 + l3)
        z = min(max(z_T, lo), hi) if lo <= hi else lo
        sigma = (l3 * z - P) / l1
        f1, f2 = 0.5 * (sigma + D), 0.5 * (sigma - D)
        f3 = norm2(z, y)
        alpha = math.atan2(y, z) if f3 > 0.0 else self.alpha_rest
        # Round-off only: the stages keep every value inside the limits.
        f1, f2 = min(max(f1, a), b), min(max(f2, a), b)
        return (f1, f2, min(max(f3, r0), r1)), min(max(alpha, amin), amax)


def _largest_scale(D, P, a, b, zmin, zmax, l1, l3) -> float:
    """Largest s in [0, 1] for which s (D, P) is realisable (three affine constraints g0 + s g1 <= 0)."""
    cons = []
    ad = abs(D)
    if a > -math.inf and b < math.inf:          # f1, f2 in [a, b] at all: 2 a + 2 s |D| <= 2 b
        cons.append((2.0 * (a - b), 2.0 * ad))
    if a > -math.inf and zmax < math.inf:       # strip's lower edge below the tail's highest Z
        cons.append((2.0 * l1 * a / l3 - zmax, (P + l1 * ad) / l3))
    if b < math.inf:                            # strip's upper edge above the tail's lowest Z
        cons.append((zmin - 2.0 * l1 * b / l3, (-P + l1 * ad) / l3))
    s = 1.0
    for g0, g1 in cons:
        if g0 > 0.0:
            return 0.0  # even zero roll and pitch are infeasible: limits inconsistent; best effort
        if g1 > 0.0:
            s = min(s, -g0 / g1)
    return max(s, 0.0)


def _half_y_interval(za, zb, r0, r1, amin, amax) -> tuple[float, float] | None:
    """Feasible Y >= 0: [lo, hi] or None. Each pairwise condition of the Z interval at Y is a ray."""
    if amax <= 0.0:
        # Y > 0 needs alpha > 0. Y = 0 needs alpha = 0 in range (any Z), or f3 = 0 (Z = 0).
        z_lo = max(za, 0.0, r0) if amax == 0.0 else max(za, 0.0)
        z_hi = min(zb, r1) if amax == 0.0 else (0.0 if r0 == 0.0 else -1.0)
        return (0.0, 0.0) if z_lo <= z_hi else None
    lo = 0.0
    hi = r1
    if amin > 0.0:
        lo = max(lo, za * math.tan(amin), r0 * math.sin(amin))
    if zb < math.inf:
        lo = max(lo, math.sqrt(max(r0 * r0 - zb * zb, 0.0)))
    if za > 0.0 and r1 < math.inf:
        hi = min(hi, math.sqrt(max(r1 * r1 - za * za, 0.0)))
    if amax < _HALF_PI:
        if zb < math.inf:
            hi = min(hi, zb * math.tan(amax))
        if r1 < math.inf:
            hi = min(hi, r1 * math.sin(amax))
    if max(za, 0.0) > zb:
        return None
    return (lo, hi) if lo <= hi * (1.0 + 1e-12) + 1e-15 else None


def _closest_feasible_y(y_des, za, zb, r0, r1, amin, amax) -> float:
    pos = _half_y_interval(za, zb, r0, r1, amin, amax)
    neg = _half_y_interval(za, zb, r0, r1, -amax, -amin)
    cands = []
    if pos is not None:
        cands.append(min(max(y_des, pos[0]), pos[1]))
    if neg is not None:
        cands.append(-min(max(-y_des, neg[0]), neg[1]))
    cands = [c for c in cands if math.isfinite(c)]
    if not cands:
        return 0.0  # round-off fallback (stage 1 guarantees a feasible point)
    return min(cands, key=lambda c: (abs(c - y_des), c * y_des < 0.0))


def _z_interval(y, za, zb, r0, r1, amin, amax) -> tuple[float, float]:
    """Vertical components Z that, with lateral Y, satisfy every limit: [lo, hi] (lo > hi: empty)."""
    lo = max(za, 0.0, math.sqrt(max(r0 * r0 - y * y, 0.0)))
    hi = min(zb, math.sqrt(max(r1 * r1 - y * y, 0.0)) if r1 < math.inf else math.inf)
    if y > 0.0:
        if amax < _HALF_PI:
            lo = max(lo, y / math.tan(amax)) if amax > 0.0 else math.inf
        if amin > 0.0:
            hi = min(hi, y / math.tan(amin))
    elif y < 0.0:
        if amin > -_HALF_PI:
            lo = max(lo, y / math.tan(amin)) if amin < 0.0 else math.inf
        if amax < 0.0:
            hi = min(hi, y / math.tan(amax))
    elif not amin <= 0.0 <= amax:
        hi = min(hi, 0.0)  # Y = 0 off the tilt range: only f3 = 0
    return lo, hi


def _unmet(tau: Vec3, T: float, ach: Vec3, T_ach: float) -> tuple[str, ...]:
    names = ("roll", "pitch", "yaw")
    out = [n for n, d, g in zip(names, tau, ach) if abs(d - g) > 1e-9 * max(1.0, abs(d))]
    if abs(T - T_ach) > 1e-9 * max(1.0, abs(T)):
        out.append("thrust")
    return tuple(out)

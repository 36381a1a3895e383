"""Signal library for scenario files: references (per axis) and disturbances (per FMU input).

A scenario file describes each signal as a TOML table whose ``type`` field selects one of the
spec models below (a pydantic discriminated union, :data:`SignalSpec`). A spec is validated once,
when the scenario is loaded, and then *built* into a :class:`Signal`: a small object holding plain
Python closures over floats, cheap enough to be called at every integrator stage of a
co-simulation inner loop (see docs/signals.md for the measured cost).

Units are SI throughout: time in s, angles in rad, frequencies in Hz (``sin(pi t)`` is a sine of
frequency 0.5 Hz). A signal's own unit is that of the quantity it drives (rad for an attitude
reference, the FMU input's unit for a disturbance).

Derivative convention: ``derivs(t)`` returns ``(value, first, second)`` time derivatives. Where a
signal is only piecewise smooth, the derivatives are those of the piece that starts at ``t``
(right derivatives); Dirac impulses at jumps or kinks are ignored.

Bad input is a :class:`SignalError` (a ``ValueError``) naming what is wrong, never another
exception: ``build`` maps every failure, and checks that value and both derivatives are finite
over the horizon ``[0, BuildContext.duration]`` (where the master evaluates them), so the hot-path
closures need no checks of their own. Resources are bounded per scenario: one
:class:`BuildContext` carries a budget of noise knots and table rows shared by all its signals,
and table files have a size limit.
"""

from __future__ import annotations

import csv
import io
import math
import os
import stat
from array import array
from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, model_validator

__all__ = [
    "DEFAULT_MAX_KNOTS",
    "DEFAULT_MAX_LOG_BYTES",
    "DEFAULT_ULOG_BANDWIDTH",
    "ULOG_GRID",
    "DEFAULT_MAX_TABLE_BYTES",
    "BuildContext",
    "ChirpSpec",
    "ConstantSpec",
    "NoiseSpec",
    "OneMinusCosineSpec",
    "PulseSpec",
    "RampSpec",
    "Signal",
    "SignalError",
    "SignalSpec",
    "SineSpec",
    "SquareSpec",
    "StepSpec",
    "SumSpec",
    "TableSpec",
    "UlogSpec",
    "for_axis",
    "quaternion_to_euler",
    "read_ulog_topic",
    "parse_signal",
]

_TWO_PI = 2.0 * math.pi
#: Default budget of noise knots plus table rows for all the signals of one scenario (one context).
DEFAULT_MAX_KNOTS = 2_000_000
#: Default size limit of one table file [bytes].
DEFAULT_MAX_TABLE_BYTES = 20_000_000
#: Default size limit of one ULog file [bytes] (pyulog reads the whole file, keeping one topic).
DEFAULT_MAX_LOG_BYTES = 1_000_000_000
_ORDER_NAMES = ("value", "first derivative", "second derivative")


class SignalError(ValueError):
    """A signal cannot be built: bad table file, over a limit, not finite on the horizon, ..."""


def _num(x: float) -> str:
    """A number as a user reads it (``1e+308``, ``0.15``), never ``np.float64(...)``."""
    return repr(float(x))


def _count(n: float) -> str:
    if not n < math.inf:
        return "unboundedly many"
    return str(int(n)) if n < 1e15 else f"{n:.3g}"


@dataclass(frozen=True, slots=True)
class BuildContext:
    """What a spec needs from the scenario to build its signal.

    ``base_dir``: folder of the scenario file; relative table paths are resolved against it.
    ``duration``: simulated horizon [s]; noise knots are generated over ``[0, duration]``, and
    value and derivatives are checked finite over it.
    ``max_knots``: budget of noise knots plus table rows for *all* signals built with this
    context (one context per scenario check or run); ``max_table_bytes``: size limit of one table
    file [bytes]; ``max_log_bytes``: size limit of one ULog file [bytes]. Over any limit, ``build``
    raises :class:`SignalError` naming the limit.
    """

    base_dir: Path = field(default_factory=lambda: Path("."))
    duration: float = 0.0
    max_knots: int = DEFAULT_MAX_KNOTS
    max_table_bytes: int = DEFAULT_MAX_TABLE_BYTES
    max_log_bytes: int = DEFAULT_MAX_LOG_BYTES
    _used: list[int] = field(default_factory=lambda: [0], init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "base_dir", Path(self.base_dir))
        try:
            d = float(self.duration)
        except (TypeError, ValueError):
            d = math.nan
        if not math.isfinite(d) or d < 0.0:
            raise SignalError(f"BuildContext.duration must be finite and >= 0 s, got {self.duration!r}")
        object.__setattr__(self, "duration", d)
        for name in ("max_knots", "max_table_bytes", "max_log_bytes"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise SignalError(f"BuildContext.{name} must be an int >= 0, got {v!r}")

    @property
    def knots_used(self) -> int:
        """Noise knots and table rows charged to this context so far."""
        return self._used[0]

    def charge(self, n: float, what: str, *, at_least: bool = False) -> None:
        """Take ``n`` knots/rows from the budget, or raise SignalError naming the limit."""
        used = self._used[0]
        if not n <= self.max_knots - used:
            more = "at least " if at_least else ""
            others = f", with {used} already taken by its other signals" if used else ""
            raise SignalError(
                f"{what} needs {more}{_count(n)} knots/rows, more than the limit of {self.max_knots} noise "
                f"knots and table rows per scenario{others}"
            )
        self._used[0] = used + int(n)


# --------------------------------------------------------------------------------------------
# Built signals
# --------------------------------------------------------------------------------------------

ScalarFn = Callable[[float], float]
DerivsFn = Callable[[float], tuple[float, float, float]]
ArrayFn = Callable[[np.ndarray], np.ndarray]
ArrayDerivsFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
Bounds = tuple[float, float, float]
_NO_BOUNDS: Bounds = (math.inf, math.inf, math.inf)


class Signal:
    """A built, evaluable signal.

    The four callables are plain closures stored on the instance (no bound-method creation, no
    ``self`` look-ups at call time):

    - ``value(t: float) -> float``
    - ``derivs(t: float) -> (value, d/dt, d2/dt2)``
    - ``sample(t: ndarray) -> ndarray``: vectorized ``value``, same shape as ``t``
    - ``sample_derivs(t: ndarray) -> (v, dv, ddv)`` arrays

    ``is_constant`` is True for a constant signal (and a sum of constants), so a master may set
    it once and skip it afterwards. ``bounds`` are upper bounds of ``|value|``, ``|d/dt|`` and
    ``|d2/dt2|`` over the build horizon ``[0, duration]`` (finite for a built signal).
    """

    __slots__ = ("value", "derivs", "sample", "sample_derivs", "is_constant", "kind", "bounds")

    value: ScalarFn
    derivs: DerivsFn
    sample: ArrayFn
    sample_derivs: ArrayDerivsFn
    is_constant: bool
    kind: str
    bounds: Bounds

    def __init__(
        self,
        value: ScalarFn,
        derivs: DerivsFn,
        sample: ArrayFn,
        sample_derivs: ArrayDerivsFn,
        *,
        is_constant: bool = False,
        kind: str = "",
        bounds: Bounds = _NO_BOUNDS,
    ) -> None:
        self.value = value
        self.derivs = derivs
        self.sample = sample
        self.sample_derivs = sample_derivs
        self.is_constant = is_constant
        self.kind = kind
        self.bounds = bounds

    def __repr__(self) -> str:
        return f"Signal(kind={self.kind!r}, is_constant={self.is_constant})"


def _as_array(t: Any) -> np.ndarray:
    return np.asarray(t, dtype=np.float64)


def _mag(*xs: float) -> float:
    """max |x|; inf when any x is nan (a bound that cannot be trusted)."""
    if any(x != x for x in xs):
        return math.inf
    return max(abs(x) for x in xs)


def _constant(c: float, kind: str = "constant") -> Signal:
    c = float(c)
    triple = (c, 0.0, 0.0)

    def value(t: float) -> float:
        return c

    def derivs(t: float) -> tuple[float, float, float]:
        return triple

    def sample(t: Any) -> np.ndarray:
        return np.full(np.shape(t), c, dtype=np.float64)

    def sample_derivs(t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        shape = np.shape(t)
        return np.full(shape, c, dtype=np.float64), np.zeros(shape), np.zeros(shape)

    return Signal(value, derivs, sample, sample_derivs, is_constant=True, kind=kind, bounds=(_mag(c), 0.0, 0.0))


def _not_finite_message(sig: Signal, horizon: float, order: int) -> str:
    """Where a signal whose bound is not finite actually is not finite (probed on a grid)."""
    t = np.linspace(0.0, horizon, 2001) if horizon > 0.0 else np.zeros(1)
    arr = sig.sample_derivs(t)[order]
    bad = np.flatnonzero(~np.isfinite(arr))
    what = _ORDER_NAMES[order]
    if bad.size:
        return f"the {what} is not finite at t = {float(t[bad[0]]):g} s ({sig.kind} signal)"
    return (f"the {what} can exceed the largest double (about 1.8e308) between t = 0 and {horizon:g} s "
            f"({sig.kind} signal)")


def _check_finite(sig: Signal, ctx: BuildContext) -> Signal:
    for order, b in enumerate(sig.bounds):
        if not b < math.inf:  # also nan
            raise SignalError(_not_finite_message(sig, ctx.duration, order))
    return sig


# --------------------------------------------------------------------------------------------
# Spec models
# --------------------------------------------------------------------------------------------

# strict: a number is a TOML number (an int is accepted where a float is meant), never a string or
# a bool; a bool is a bool.
_CONFIG = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)

_V = "in the signal's unit (rad for attitude references, the FMU input's unit for disturbances)"


class _SignalModel(BaseModel):
    """Base of the spec models: ``build`` maps every failure to SignalError and checks that the
    built signal is finite over the horizon; subclasses implement ``_build``."""

    model_config = _CONFIG

    def build(self, ctx: BuildContext) -> Signal:
        """Build the evaluable signal (raises SignalError on any failure, never another exception)."""
        kind = getattr(self, "type", "signal")
        try:
            with np.errstate(all="ignore"):  # non-finite results are found below, not warned about
                return _check_finite(self._build(ctx), ctx)
        except SignalError:
            raise
        except RecursionError:
            raise SignalError(f"{kind} signal: nested too deeply") from None
        except MemoryError:
            raise SignalError(f"{kind} signal: not enough memory to build it") from None
        except (ArithmeticError, ValueError, OSError) as exc:
            raise SignalError(f"{kind} signal cannot be built: {type(exc).__name__}: {exc}") from None

    def _build(self, ctx: BuildContext) -> Signal:
        raise NotImplementedError


class ConstantSpec(_SignalModel):
    """A constant value."""

    type: Literal["constant"] = "constant"
    value: float = Field(description=f"Constant value, {_V}.")

    def _build(self, ctx: BuildContext) -> Signal:
        return _constant(self.value)


class StepSpec(_SignalModel):
    """``initial`` for t < time, ``final`` for t >= time. Derivatives 0 (the Dirac is ignored)."""

    type: Literal["step"] = "step"
    time: float = Field(description="Step time [s]; the value is `final` from this instant on.")
    initial: float = Field(0.0, description=f"Value before the step, {_V}.")
    final: float = Field(description=f"Value from the step time on, {_V}.")

    def _build(self, ctx: BuildContext) -> Signal:
        t0, a, b = self.time, self.initial, self.final
        ta, tb = (a, 0.0, 0.0), (b, 0.0, 0.0)

        def value(t: float) -> float:
            return b if t >= t0 else a

        def derivs(t: float) -> tuple[float, float, float]:
            return tb if t >= t0 else ta

        def sample(t: Any) -> np.ndarray:
            t = _as_array(t)
            return np.where(t >= t0, b, a)

        def sample_derivs(t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            t = _as_array(t)
            return np.where(t >= t0, b, a), np.zeros(t.shape), np.zeros(t.shape)

        return Signal(value, derivs, sample, sample_derivs, kind="step", bounds=(_mag(a, b), 0.0, 0.0))


class RampSpec(_SignalModel):
    """``initial`` until ``start``, then rising at ``slope``; holds from ``stop`` on (if given)."""

    type: Literal["ramp"] = "ramp"
    slope: float = Field(description="Rate of change while ramping [signal unit/s] (rad/s for an angle).")
    start: float = Field(0.0, description="Time the ramp starts [s].")
    initial: float = Field(0.0, description=f"Value before the ramp starts, {_V}.")
    stop: float | None = Field(
        None, description="Optional time the ramp stops [s], must be > start; the value holds afterwards."
    )

    @model_validator(mode="after")
    def _check_stop(self) -> RampSpec:
        if self.stop is not None and not self.stop > self.start:
            raise ValueError(f"ramp stop ({self.stop} s) must be greater than start ({self.start} s)")
        return self

    def _build(self, ctx: BuildContext) -> Signal:
        k, t0, y0 = self.slope, self.start, self.initial
        t1 = math.inf if self.stop is None else self.stop
        y1 = y0 + k * (t1 - t0) if self.stop is not None else math.inf
        before, after = (y0, 0.0, 0.0), (y1, 0.0, 0.0)

        def value(t: float) -> float:
            if t < t0:
                return y0
            if t >= t1:
                return y1
            return y0 + k * (t - t0)

        def derivs(t: float) -> tuple[float, float, float]:
            if t < t0:
                return before
            if t >= t1:
                return after
            return (y0 + k * (t - t0), k, 0.0)

        def sample(t: Any) -> np.ndarray:
            t = _as_array(t)
            v = y0 + k * (t - t0)
            v = np.where(t < t0, y0, v)
            return np.where(t >= t1, y1, v)

        def sample_derivs(t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            t = _as_array(t)
            on = (t >= t0) & (t < t1)
            return sample(t), np.where(on, k, 0.0), np.zeros(t.shape)

        h = ctx.duration
        if not math.isfinite(y1) and self.stop is not None:  # held from stop on, even past the horizon
            raise SignalError(f"the value is not finite at t = {t1:g} s (ramp signal: initial + slope (stop - start) "
                              "is more than the largest double, about 1.8e308)")
        corners = [0.0, h] + [x for x in (t0, t1) if 0.0 <= x <= h]
        return Signal(value, derivs, sample, sample_derivs, kind="ramp",
                      bounds=(_mag(*(value(x) for x in corners)), abs(k), 0.0))


class SineSpec(_SignalModel):
    """``offset + amplitude * sin(2 pi frequency t + phase)``; exact derivatives."""

    type: Literal["sine"] = "sine"
    amplitude: float = Field(description=f"Amplitude, {_V}.")
    frequency: float = Field(ge=0.0, description="Frequency [Hz] (>= 0); sin(pi t) is 0.5 Hz.")
    phase: float = Field(0.0, description="Phase at t = 0 [rad].")
    offset: float = Field(0.0, description=f"Mean value, {_V}.")

    def _build(self, ctx: BuildContext) -> Signal:
        a, ph, off = self.amplitude, self.phase, self.offset
        w = _TWO_PI * self.frequency
        aw, maw2 = a * w, -a * w * w
        sin, cos = math.sin, math.cos

        def value(t: float) -> float:
            return off + a * sin(w * t + ph)

        def derivs(t: float) -> tuple[float, float, float]:
            x = w * t + ph
            s = sin(x)
            return (off + a * s, aw * cos(x), maw2 * s)

        def sample(t: Any) -> np.ndarray:
            return off + a * np.sin(w * _as_array(t) + ph)

        def sample_derivs(t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            x = w * _as_array(t) + ph
            s = np.sin(x)
            return off + a * s, aw * np.cos(x), maw2 * s

        vb = abs(off) + abs(a) if math.isfinite(w * ctx.duration + abs(ph)) else math.inf
        return Signal(value, derivs, sample, sample_derivs, kind="sine", bounds=(vb, _mag(aw), _mag(maw2)))


class SquareSpec(_SignalModel):
    """``offset + amplitude`` for the first ``duty`` fraction of each period, ``offset - amplitude``
    for the rest. Cycle position is ``frac(frequency t + phase / 2 pi)``, so with duty 0.5 it has the
    sign of the sine of the same frequency and phase. Derivatives 0 (Diracs ignored)."""

    type: Literal["square"] = "square"
    amplitude: float = Field(description=f"Half peak-to-peak, {_V}.")
    frequency: float = Field(gt=0.0, description="Frequency [Hz] (> 0).")
    duty: float = Field(0.5, ge=0.0, le=1.0, description="Fraction of the period at the high level [-] (0..1).")
    offset: float = Field(0.0, description=f"Mid level, {_V}.")
    phase: float = Field(0.0, description="Phase at t = 0 [rad] (2 pi is one period).")

    def _build(self, ctx: BuildContext) -> Signal:
        f, d = self.frequency, self.duty
        p = self.phase / _TWO_PI
        hi, lo = self.offset + self.amplitude, self.offset - self.amplitude
        thi, tlo = (hi, 0.0, 0.0), (lo, 0.0, 0.0)

        def value(t: float) -> float:
            return hi if (f * t + p) % 1.0 < d else lo

        def derivs(t: float) -> tuple[float, float, float]:
            return thi if (f * t + p) % 1.0 < d else tlo

        def sample(t: Any) -> np.ndarray:
            return np.where(np.mod(f * _as_array(t) + p, 1.0) < d, hi, lo)

        def sample_derivs(t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            v = sample(t)
            return v, np.zeros(v.shape), np.zeros(v.shape)

        if not math.isfinite(f * ctx.duration + abs(p)):  # the cycle position would be nan: always low
            raise SignalError(f"square signal: frequency x t + phase / 2 pi is not finite by t = {ctx.duration:g} s "
                              "(frequency too large)")
        return Signal(value, derivs, sample, sample_derivs, kind="square", bounds=(_mag(hi, lo), 0.0, 0.0))


class ChirpSpec(_SignalModel):
    """Linear frequency sweep from ``f0`` at t = 0 to ``f1`` at t = ``duration``.

    Phase ``theta(t) = phase + 2 pi (f0 t + (f1 - f0) t^2 / (2 duration))`` on [0, duration];
    afterwards the frequency holds at ``f1`` with a continuous phase (before t = 0 it is ``f0``).
    ``value = offset + amplitude sin(theta)``; exact first and second derivatives (the second
    derivative jumps at 0 and ``duration``, where the sweep rate switches on and off).
    """

    type: Literal["chirp"] = "chirp"
    amplitude: float = Field(description=f"Amplitude, {_V}.")
    f0: float = Field(ge=0.0, description="Start frequency [Hz] (>= 0), at t = 0.")
    f1: float = Field(ge=0.0, description="End frequency [Hz] (>= 0), reached at t = duration and held.")
    duration: float = Field(gt=0.0, description="Sweep duration T [s] (> 0).")
    phase: float = Field(0.0, description="Phase at t = 0 [rad].")
    offset: float = Field(0.0, description=f"Mean value, {_V}.")

    def _build(self, ctx: BuildContext) -> Signal:
        a, off, ph, T = self.amplitude, self.offset, self.phase, self.duration
        w0, w1 = _TWO_PI * self.f0, _TWO_PI * self.f1
        r = (w1 - w0) / T  # sweep rate [rad/s^2]
        hr = 0.5 * r
        ph_end = ph + w0 * T + hr * T * T
        sin, cos = math.sin, math.cos

        def value(t: float) -> float:
            if t < 0.0:
                return off + a * sin(ph + w0 * t)
            if t < T:
                return off + a * sin(ph + (w0 + hr * t) * t)
            return off + a * sin(ph_end + w1 * (t - T))

        def derivs(t: float) -> tuple[float, float, float]:
            if t < 0.0:
                x = ph + w0 * t
                wd, rr = w0, 0.0
            elif t < T:
                x = ph + (w0 + hr * t) * t
                wd, rr = w0 + r * t, r
            else:
                x = ph_end + w1 * (t - T)
                wd, rr = w1, 0.0
            s, c = sin(x), cos(x)
            return (off + a * s, a * wd * c, a * (rr * c - wd * wd * s))

        def _phase(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            neg, mid = t < 0.0, (t >= 0.0) & (t < T)
            x = np.where(neg, ph + w0 * t, np.where(mid, ph + (w0 + hr * t) * t, ph_end + w1 * (t - T)))
            wd = np.where(neg, w0, np.where(mid, w0 + r * t, w1))
            rr = np.where(mid, r, 0.0)
            return x, wd, rr

        def sample(t: Any) -> np.ndarray:
            x, _, _ = _phase(_as_array(t))
            return off + a * np.sin(x)

        def sample_derivs(t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            x, wd, rr = _phase(_as_array(t))
            s, c = np.sin(x), np.cos(x)
            return off + a * s, a * wd * c, a * (rr * c - wd * wd * s)

        h = ctx.duration
        tm = min(h, T)
        phases = (ph + (w0 + hr * tm) * tm, ph_end + w1 * max(h - T, 0.0))
        vb = abs(off) + abs(a) if all(math.isfinite(x) for x in phases) else math.inf
        wmax = max(w0, w1)
        bounds = (vb, _mag(a * wmax), _mag(abs(a) * (abs(r) + wmax * wmax)))
        return Signal(value, derivs, sample, sample_derivs, kind="chirp", bounds=bounds)


class PulseSpec(_SignalModel):
    """Rectangular pulse: ``amplitude`` on ``[start, start + duration)``, 0 elsewhere.
    Derivatives 0 (the Diracs at the edges are ignored, as for ``step``)."""

    type: Literal["pulse"] = "pulse"
    start: float = Field(description="Time the pulse starts [s]; the value is `amplitude` from this instant on.")
    duration: float = Field(gt=0.0, description="Pulse length [s] (> 0); the value is 0 again from start + duration.")
    amplitude: float = Field(description=f"Pulse height, {_V}.")

    def _build(self, ctx: BuildContext) -> Signal:
        t0, a = self.start, self.amplitude
        t1 = _gust_end(t0, self.duration, "pulse")
        on, off = (a, 0.0, 0.0), (0.0, 0.0, 0.0)

        def value(t: float) -> float:
            return a if t0 <= t < t1 else 0.0

        def derivs(t: float) -> tuple[float, float, float]:
            return on if t0 <= t < t1 else off

        def sample(t: Any) -> np.ndarray:
            t = _as_array(t)
            return np.where((t >= t0) & (t < t1), a, 0.0)

        def sample_derivs(t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            v = sample(t)
            return v, np.zeros(v.shape), np.zeros(v.shape)

        return Signal(value, derivs, sample, sample_derivs, kind="pulse", bounds=(abs(a), 0.0, 0.0))


class OneMinusCosineSpec(_SignalModel):
    """Discrete "1-cos" gust: ``amplitude / 2 (1 - cos(2 pi (t - start) / duration))`` on
    ``[start, start + duration]``, 0 elsewhere. Value and first derivative are continuous; exact
    derivatives ``A pi / T sin(.)`` and ``A 2 pi^2 / T^2 cos(.)`` (the second jumps at both ends;
    right derivatives, as everywhere)."""

    type: Literal["1-cos"] = "1-cos"
    start: float = Field(description="Time the gust starts [s].")
    duration: float = Field(gt=0.0, description="Gust length T [s] (> 0); the peak is at start + T/2.")
    amplitude: float = Field(description=f"Peak value A, {_V}.")

    def _build(self, ctx: BuildContext) -> Signal:
        t0 = self.start
        t1 = _gust_end(t0, self.duration, "1-cos")
        w = _TWO_PI / self.duration
        h = 0.5 * self.amplitude
        hw, hw2 = h * w, h * w * w
        zero = (0.0, 0.0, 0.0)
        sin, cos = math.sin, math.cos

        def value(t: float) -> float:
            if t0 <= t < t1:
                return h * (1.0 - cos(w * (t - t0)))
            return 0.0

        def derivs(t: float) -> tuple[float, float, float]:
            if t0 <= t < t1:
                x = w * (t - t0)
                c = cos(x)
                return (h * (1.0 - c), hw * sin(x), hw2 * c)
            return zero

        def sample(t: Any) -> np.ndarray:
            t = _as_array(t)
            return np.where((t >= t0) & (t < t1), h * (1.0 - np.cos(w * (t - t0))), 0.0)

        def sample_derivs(t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            t = _as_array(t)
            inside = (t >= t0) & (t < t1)
            x = w * (t - t0)
            c = np.cos(x)
            return (np.where(inside, h * (1.0 - c), 0.0), np.where(inside, hw * np.sin(x), 0.0),
                    np.where(inside, hw2 * c, 0.0))

        bounds = (_mag(self.amplitude), _mag(hw), _mag(hw2))
        return Signal(value, derivs, sample, sample_derivs, kind="1-cos", bounds=bounds)


def _gust_end(start: float, duration: float, kind: str) -> float:
    end = start + duration
    if not end > start:
        raise SignalError(f"{kind} signal: start {_num(start)} s + duration {_num(duration)} s does not end after "
                          "the start in double precision (duration too small for this start time)")
    return end


class SumSpec(_SignalModel):
    """Sum of other signals (any types, nested sums allowed). Derivatives are sums."""

    type: Literal["sum"] = "sum"
    terms: list[SignalSpec] = Field(min_length=1, description="Signals to add (at least one), same unit.")

    def _build(self, ctx: BuildContext) -> Signal:
        built = [term.build(ctx) for term in self.terms]
        try:
            const = math.fsum(s.value(0.0) for s in built if s.is_constant)
        except OverflowError:
            raise SignalError("the value is not finite at t = 0 s (sum signal: its constant terms add up "
                              "to more than the largest double, about 1.8e308)") from None
        live = [s for s in built if not s.is_constant]
        if not live:
            return _constant(const, kind="sum")
        if len(live) == 1 and const == 0.0:
            return live[0]
        vfs = tuple(s.value for s in live)
        dfs = tuple(s.derivs for s in live)
        sfs = tuple(s.sample for s in live)
        sdfs = tuple(s.sample_derivs for s in live)

        if len(live) == 1:
            (v0,), (d0,) = vfs, dfs

            def value(t: float) -> float:
                return const + v0(t)

            def derivs(t: float) -> tuple[float, float, float]:
                a, b, c = d0(t)
                return (const + a, b, c)

        elif len(live) == 2:
            v0, v1 = vfs
            d0, d1 = dfs

            def value(t: float) -> float:
                return const + v0(t) + v1(t)

            def derivs(t: float) -> tuple[float, float, float]:
                a0, b0, c0 = d0(t)
                a1, b1, c1 = d1(t)
                return (const + a0 + a1, b0 + b1, c0 + c1)

        else:

            def value(t: float) -> float:
                s = const
                for f in vfs:
                    s += f(t)
                return s

            def derivs(t: float) -> tuple[float, float, float]:
                a = const
                b = c = 0.0
                for f in dfs:
                    x, y, z = f(t)
                    a += x
                    b += y
                    c += z
                return (a, b, c)

        def sample(t: Any) -> np.ndarray:
            t = _as_array(t)
            out = np.full(t.shape, const)
            for f in sfs:
                out += f(t)
            return out

        def sample_derivs(t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            t = _as_array(t)
            a, b, c = np.full(t.shape, const), np.zeros(t.shape), np.zeros(t.shape)
            for f in sdfs:
                x, y, z = f(t)
                a += x
                b += y
                c += z
            return a, b, c

        bounds = tuple(sum(x) for x in zip(  # plain floats: inf, not OverflowError
            (abs(const), 0.0, 0.0), *(s.bounds for s in live)))
        return Signal(value, derivs, sample, sample_derivs, kind="sum", bounds=bounds)


# --------------------------------------------------------------------------------------------
# Knot-based signals: table and noise
# --------------------------------------------------------------------------------------------

#: Names segment i (knots i and i + 1) of a knot-based signal for messages; -1 names the whole source.
SegmentName = Callable[[int], str]


def _slopes(ts: np.ndarray, vs: np.ndarray, segment: SegmentName) -> np.ndarray:
    """Segment slopes [unit/s]; a non-finite one (values too large for their time step) is an error."""
    slopes = np.diff(vs) / np.diff(ts)
    bad = np.flatnonzero(~np.isfinite(slopes))
    if bad.size:
        raise SignalError(f"{segment(int(bad[0]))}: the slope (value change / time step) is not finite")
    return slopes


def _linear_signal(ts: np.ndarray, vs: np.ndarray, kind: str, segment: SegmentName) -> Signal:
    """Piecewise linear through the knots, end values held outside. Derivative: segment slope."""
    slopes_a = _slopes(ts, vs, segment)
    tl, vl, kl = ts.tolist(), vs.tolist(), slopes_a.tolist()
    t_first, t_last, v_first, v_last = tl[0], tl[-1], vl[0], vl[-1]
    first, last = (v_first, 0.0, 0.0), (v_last, 0.0, 0.0)
    n_seg = len(kl)

    def value(t: float) -> float:
        if t <= t_first:
            return v_first
        if t >= t_last:
            return v_last
        i = bisect_right(tl, t) - 1
        return kl[i] * (t - tl[i]) + vl[i]

    def derivs(t: float) -> tuple[float, float, float]:
        if t < t_first:
            return first
        if t >= t_last:
            return last
        i = bisect_right(tl, t) - 1
        k = kl[i]
        return (k * (t - tl[i]) + vl[i], k, 0.0)

    def sample(t: Any) -> np.ndarray:
        return np.interp(_as_array(t), ts, vs)

    def sample_derivs(t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = _as_array(t)
        i = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, n_seg - 1)
        inside = (t >= t_first) & (t < t_last)
        return np.interp(t, ts, vs), np.where(inside, slopes_a[i], 0.0), np.zeros(t.shape)

    bounds = (float(np.max(np.abs(vs))), float(np.max(np.abs(slopes_a))), 0.0)
    return Signal(value, derivs, sample, sample_derivs, kind=kind, bounds=bounds)


def _zoh_signal(ts: np.ndarray, vs: np.ndarray, kind: str, segment: SegmentName) -> Signal:
    """Each knot value held until the next knot; first value before, last value after."""
    tl, vl = ts.tolist(), vs.tolist()
    v_first = vl[0]
    n = len(vl)

    def value(t: float) -> float:
        i = bisect_right(tl, t) - 1
        return vl[i] if i >= 0 else v_first

    def derivs(t: float) -> tuple[float, float, float]:
        i = bisect_right(tl, t) - 1
        return (vl[i] if i >= 0 else v_first, 0.0, 0.0)

    def sample(t: Any) -> np.ndarray:
        t = _as_array(t)
        i = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, n - 1)
        return vs[i]

    def sample_derivs(t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        v = sample(t)
        return v, np.zeros(v.shape), np.zeros(v.shape)

    return Signal(value, derivs, sample, sample_derivs, kind=kind, bounds=(float(np.max(np.abs(vs))), 0.0, 0.0))


def _ppoly_bounds(ts: np.ndarray, c: np.ndarray, name: str, segment: SegmentName) -> Bounds:
    """Bounds of a piecewise cubic and its derivatives, per segment (|c3| h^3 + ... ), or an error
    naming the first segment where it is not finite."""
    h = np.diff(ts)
    a3, a2, a1, a0 = np.abs(c)
    per_order = (((a3 * h + a2) * h + a1) * h + a0, (3.0 * a3 * h + 2.0 * a2) * h + a1, 6.0 * a3 * h + 2.0 * a2)
    for order, b in enumerate(per_order):
        bad = np.flatnonzero(~np.isfinite(b))
        if bad.size:
            raise SignalError(f"{segment(int(bad[0]))}: the {name} interpolation's {_ORDER_NAMES[order]} is not "
                              "finite (values too large for their time steps)")
    return float(np.max(per_order[0])), float(np.max(per_order[1])), float(np.max(per_order[2]))


def _ppoly_signal(ts: np.ndarray, vs: np.ndarray, c: np.ndarray, kind: str, bounds: Bounds) -> Signal:
    """A piecewise cubic with coefficients ``c`` (scipy PPoly layout, shape (4, n-1): c[0] dx^3 +
    c[1] dx^2 + c[2] dx + c[3]), evaluated by Horner; end values held outside."""
    c = np.ascontiguousarray(c)
    c3a, c2a, c1a, c0a = c[0], c[1], c[2], c[3]
    c3, c2, c1, c0 = c3a.tolist(), c2a.tolist(), c1a.tolist(), c0a.tolist()
    tl = ts.tolist()
    t_first, t_last = tl[0], tl[-1]
    v_first, v_last = float(vs[0]), float(vs[-1])
    first, last = (v_first, 0.0, 0.0), (v_last, 0.0, 0.0)
    n_seg = len(c0)

    def value(t: float) -> float:
        if t < t_first:
            return v_first
        if t >= t_last:
            return v_last
        i = bisect_right(tl, t) - 1
        x = t - tl[i]
        return ((c3[i] * x + c2[i]) * x + c1[i]) * x + c0[i]

    def derivs(t: float) -> tuple[float, float, float]:
        if t < t_first:
            return first
        if t >= t_last:
            return last
        i = bisect_right(tl, t) - 1
        x = t - tl[i]
        a, b, k = c3[i], c2[i], c1[i]
        return (
            ((a * x + b) * x + k) * x + c0[i],
            (3.0 * a * x + 2.0 * b) * x + k,
            6.0 * a * x + 2.0 * b,
        )

    def _eval(t: Any, with_derivs: bool):
        t = _as_array(t)
        i = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, n_seg - 1)
        x = t - ts[i]
        a, b, k = c3a[i], c2a[i], c1a[i]
        before, after = t < t_first, t >= t_last
        v = ((a * x + b) * x + k) * x + c0a[i]
        v = np.where(before, v_first, np.where(after, v_last, v))
        if not with_derivs:
            return v
        out = before | after
        dv = np.where(out, 0.0, (3.0 * a * x + 2.0 * b) * x + k)
        ddv = np.where(out, 0.0, 6.0 * a * x + 2.0 * b)
        return v, dv, ddv

    def sample(t: Any) -> np.ndarray:
        return _eval(t, False)

    def sample_derivs(t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return _eval(t, True)

    return Signal(value, derivs, sample, sample_derivs, kind=kind, bounds=bounds)


def _spline_signal(ts: np.ndarray, vs: np.ndarray, kind: str, segment: SegmentName, method: str) -> Signal:
    """scipy CubicSpline (not-a-knot, C2) or PchipInterpolator (shape-preserving, C1)."""
    from scipy.interpolate import CubicSpline, PchipInterpolator

    _slopes(ts, vs, segment)  # scipy divides by the time steps too; say where it would overflow
    try:
        if method == "cubic":
            pp = CubicSpline(ts, vs, bc_type="not-a-knot", extrapolate=False)
        else:
            pp = PchipInterpolator(ts, vs, extrapolate=False)
    except ValueError as exc:  # scipy's own checks; its messages do not quote the data
        raise SignalError(f"{segment(-1)}: {method} interpolation failed: {exc}") from None
    return _ppoly_signal(ts, vs, pp.c, kind, _ppoly_bounds(ts, pp.c, method, segment))


def _cubic_signal(ts: np.ndarray, vs: np.ndarray, kind: str, segment: SegmentName) -> Signal:
    return _spline_signal(ts, vs, kind, segment, "cubic")


def _pchip_signal(ts: np.ndarray, vs: np.ndarray, kind: str, segment: SegmentName) -> Signal:
    return _spline_signal(ts, vs, kind, segment, "pchip")


_INTERPOLATORS = {"linear": _linear_signal, "zoh": _zoh_signal, "cubic": _cubic_signal, "pchip": _pchip_signal}


def _os_reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _read_bounded(path: Path, limit: int) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes. A FIFO, device, socket or directory
    is refused before it is opened (a FIFO would block); the open is non-blocking in case the path
    is swapped after the check, and the read stops at limit + 1 bytes (files in /proc report size 0)."""
    where = f"table file {path}"
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise SignalError(f"{where}: not found") from None
    except ValueError:  # a NUL character in the name
        raise SignalError(f"table file {str(path)!r}: not a valid file name") from None
    except OSError as exc:  # permission, symlink loop, name too long, ...
        raise SignalError(f"{where}: cannot be read ({_os_reason(exc)})") from None
    if stat.S_ISDIR(st.st_mode):
        raise SignalError(f"{where}: is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise SignalError(f"{where}: not a regular file (a FIFO, socket or device); a table must be a plain file")
    too_big = f"{where}: larger than the limit of {limit} bytes per table file"
    if st.st_size > limit:
        raise SignalError(f"{too_big} ({st.st_size} bytes)")
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
                raise SignalError(f"{where}: not a regular file")
            data = fh.read(limit + 1)
    except OSError as exc:
        raise SignalError(f"{where}: cannot be read ({_os_reason(exc)})") from None
    if len(data) > limit:
        raise SignalError(too_big)
    return data


def _decode(data: bytes, where: str) -> str:
    try:
        return data.decode("utf-8-sig")  # a leading BOM is not part of the first column's name
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise SignalError(f"{where}, line {line}: not UTF-8 text") from None


def _read_table(path: Path, time_column: str, value_column: str,
                ctx: BuildContext) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Read and validate two columns of a CSV file with a header row; returns times, values and
    the file's line number of each row. Messages name the file, line and column and never quote
    the file's content (the path could be a file of secrets)."""
    where = f"table file {path}"
    reader = csv.reader(io.StringIO(_decode(_read_bounded(path, ctx.max_table_bytes), where), newline=""))
    left = ctx.max_knots - ctx.knots_used
    ts, vs, lines = array("d"), array("d"), array("q")
    cols: tuple[tuple[str, int, array], ...] = ()
    try:
        for row in reader:
            if not any(cell.strip() for cell in row):
                continue  # blank lines are skipped; line numbers stay the file's
            line = reader.line_num
            if not cols:
                cols = _header_columns(row, (time_column, value_column), (ts, vs), f"{where}, line {line}")
                continue
            if len(ts) >= left:
                ctx.charge(len(ts) + 1, where, at_least=True)
            for col, idx, dest in cols:
                try:
                    dest.append(_cell(row, idx))
                except _BadCell as bad:  # the message is built only for the failing cell
                    raise SignalError(f"{where}, line {line}, column {col!r}: {bad}") from None
            if lines and not ts[-1] > ts[-2]:
                raise SignalError(f"{where}, line {line}, column {time_column!r}: not greater than the time on "
                                  f"line {lines[-1]} (times must be strictly increasing)")
            if lines and not math.isfinite(ts[-1] - ts[-2]):
                raise SignalError(f"{where}, line {line}, column {time_column!r}: the step from the time on line "
                                  f"{lines[-1]} is too large for a double")
            lines.append(line)
    except csv.Error as exc:  # the csv module's messages do not quote the data
        raise SignalError(f"{where}, line {reader.line_num}: not valid CSV ({exc})") from None
    if not cols:
        raise SignalError(f"{where}: empty (a header row is required)")
    if len(ts) < 2:
        raise SignalError(f"{where}: needs at least 2 data rows, has {len(ts)}")
    ctx.charge(len(ts), where)
    return np.frombuffer(ts, dtype=np.float64).copy(), np.frombuffer(vs, dtype=np.float64).copy(), lines.tolist()


def _header_columns(row: list[str], wanted: tuple[str, str], dests: tuple[array, array],
                    where: str) -> tuple[tuple[str, int, array], ...]:
    names = [cell.strip() for cell in row]
    for col in wanted:
        if col not in names:
            raise SignalError(f"{where}: column {col!r} not in header ({len(names)} columns)")
    return tuple((col, names.index(col), dest) for col, dest in zip(wanted, dests))


class _BadCell(Exception):
    """What is wrong with one cell (never its content)."""


def _cell(row: list[str], idx: int) -> float:
    if idx >= len(row):
        raise _BadCell(f"missing (the row has {len(row)} cells)")
    cell = row[idx]
    try:
        x = float(cell)  # float() ignores surrounding whitespace
    except ValueError:
        raise _BadCell("not a number" + (" (empty cell)" if not cell.strip() else "")) from None
    if not math.isfinite(x):
        raise _BadCell("not finite")
    return x


class TableSpec(_SignalModel):
    """Samples from a CSV file (header row required), interpolated; end values held outside.

    Derivatives: linear -> segment slope and 0; zoh -> 0 and 0; cubic, pchip -> exact derivatives
    of the piecewise cubic. cubic (C2) is for smooth data; pchip (C1, shape-preserving: no
    overshoot, flat stays flat) for piecewise-flat or monotone data such as step-like references.
    """

    type: Literal["table"] = "table"
    file: str = Field(description="CSV file path; a relative path is resolved against the scenario file's folder.")
    time_column: str = Field("time", description="Header name of the time column [s].")
    value_column: str = Field("value", description=f"Header name of the value column, {_V}.")
    interpolation: Literal["linear", "zoh", "cubic", "pchip"] = Field(
        "linear",
        description="linear, zoh (zero-order hold), cubic (not-a-knot cubic spline, C2) or pchip "
        "(shape-preserving piecewise cubic, C1, no overshoot).",
    )
    extrapolation: Literal["hold"] = Field("hold", description="Outside the table the end values are held.")

    def resolve(self, ctx: BuildContext) -> Path:
        """The table file's path: a relative ``file`` is taken from the scenario's folder."""
        try:
            p = Path(self.file).expanduser()
        except RuntimeError:  # "~user" with no such user / no home directory
            raise SignalError(f"table file {self.file!r}: its home directory cannot be determined") from None
        return p if p.is_absolute() else ctx.base_dir / p

    def _build(self, ctx: BuildContext) -> Signal:
        path = self.resolve(ctx)
        ts, vs, lines = _read_table(path, self.time_column, self.value_column, ctx)

        def segment(i: int) -> str:
            return f"table file {path}" + (f", lines {lines[i]}-{lines[i + 1]}" if i >= 0 else "")

        return _INTERPOLATORS[self.interpolation](ts, vs, f"table/{self.interpolation}", segment)


class NoiseSpec(_SignalModel):
    """Seeded Gaussian noise, a deterministic function of t.

    Knot k at t_k = k * sample_time (k = 0 .. ceil(duration / sample_time) + 1, one spare knot past
    the horizon against rounding) has the value
    ``mean + std * z_k`` with ``z = numpy.random.default_rng(seed).standard_normal(n)``; the knots
    cover the whole horizon and are generated at build time. Between knots: linear (default,
    Lipschitz) or zoh; outside: end values held. Derivatives: linear -> segment slope and 0;
    zoh -> 0 and 0. Noise is a disturbance, not meant as a reference. Its knots count against the
    context's budget (``BuildContext.max_knots``).
    """

    type: Literal["noise"] = "noise"
    std: float = Field(ge=0.0, description=f"Standard deviation, {_V}.")
    mean: float = Field(0.0, description=f"Mean, {_V}.")
    seed: int = Field(ge=0, description="Seed of numpy.random.default_rng (int >= 0).")
    sample_time: float = Field(gt=0.0, description="Knot spacing [s] (> 0).")
    interpolation: Literal["linear", "zoh"] = Field("linear", description="linear (default) or zoh between knots.")

    def _build(self, ctx: BuildContext) -> Signal:
        if not ctx.duration > 0.0:
            raise SignalError("noise signal needs the run duration (BuildContext.duration > 0 s)")
        ratio = ctx.duration / self.sample_time  # may be inf for a tiny sample_time
        what = (f"noise signal (duration {ctx.duration:g} s / sample_time {self.sample_time:g} s)")
        ctx.charge(ratio + 2.0 if ratio > 1e15 else math.ceil(ratio) + 2, what)
        n = math.ceil(ratio) + 2
        ts = np.arange(n, dtype=np.float64) * self.sample_time
        z = np.random.default_rng(self.seed).standard_normal(n)
        vs = self.mean + self.std * z
        bad = np.flatnonzero(~np.isfinite(vs))
        if bad.size:
            raise SignalError(f"noise signal: mean + std * z is not finite at knot {int(bad[0])} (std or mean "
                              "too large for a double)")

        def segment(i: int) -> str:
            return "noise signal" + (f", knots {i}-{i + 1} (t = {ts[i]:g} .. {ts[i + 1]:g} s)" if i >= 0 else "")

        maker = _linear_signal if self.interpolation == "linear" else _zoh_signal
        return maker(ts, vs, f"noise/{self.interpolation}", segment)


# --------------------------------------------------------------------------------------------
# Flight logs: PX4 ULog, read with pyulog
# --------------------------------------------------------------------------------------------

#: Spacing of the uniform grid a ulog signal's samples are linearly interpolated onto before the
#: smoothing [s] (the log's own samples are irregular: PX4 logs each topic as it is published).
ULOG_GRID = 1e-3
#: Default smoothing bandwidth of a ulog signal [Hz]: the smoothing's gain is 1/2 there.
DEFAULT_ULOG_BANDWIDTH = 10.0
_ULOG_CACHE: dict[tuple, tuple[np.ndarray, dict[str, np.ndarray]]] = {}
_ULOG_CACHE_SIZE = 8
_QUATERNION = ("[0]", "[1]", "[2]", "[3]")


def _field_names(keys: Any) -> str:
    """A topic's fields as a user reads them: arrays collapsed (``q[0..3]``), no timestamp."""
    names: list[str] = []
    counts: dict[str, int] = {}
    for k in keys:
        if k == "timestamp":
            continue
        base, bracket, _ = k.partition("[")
        if bracket:
            if base not in counts:
                names.append(base)
            counts[base] = counts.get(base, 0) + 1
        else:
            names.append(k)
    return ", ".join(f"{n}[0..{counts[n] - 1}]" if n in counts else n for n in names)


def _did_you_mean(name: str, names: list[str]) -> str:
    import difflib

    close = difflib.get_close_matches(name, names, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _stat_log(path: Path, limit: int) -> os.stat_result:
    where = f"ulog file {path}"
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise SignalError(f"{where}: not found") from None
    except ValueError:
        raise SignalError(f"ulog file {str(path)!r}: not a valid file name") from None
    except OSError as exc:
        raise SignalError(f"{where}: cannot be read ({_os_reason(exc)})") from None
    if stat.S_ISDIR(st.st_mode):
        raise SignalError(f"{where}: is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise SignalError(f"{where}: not a regular file (a FIFO, socket or device)")
    if st.st_size > limit:
        raise SignalError(f"{where}: larger than the limit of {limit} bytes per log file ({st.st_size} bytes)")
    return st


def _parse_ulog(path: Path, topics: list[str] | None) -> Any:
    """pyulog's ULog of ``path`` (only ``topics``' data); pyulog's own failures and prints contained."""
    import contextlib

    from pyulog import ULog

    where = f"ulog file {path}"
    sink = io.StringIO()
    try:
        with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
            return ULog(str(path), topics)
    except MemoryError:
        raise SignalError(f"{where}: not enough memory to read it") from None
    except Exception as exc:  # pyulog is not our code: whatever it raises is a bad file to the user
        raise SignalError(f"{where}: not a readable ULog file (pyulog: {type(exc).__name__}: {exc})") from None


def read_ulog_topic(path: Path | str, topic: str, instance: int = 0,
                    max_bytes: int = DEFAULT_MAX_LOG_BYTES) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """One topic instance (multi_id) of a ULog file, parsed by pyulog: times [s] after the topic's
    first sample and its fields as float64 arrays (``q[0]`` ..., no ``timestamp``). Raises
    SignalError naming the file, the topic and what the log has instead (missing file, not a ULog,
    unknown topic or instance, over ``max_bytes``)."""
    ts, fields = _read_topic(Path(path), topic, instance, max_bytes)
    return (ts - ts[0]) * 1e-6, dict(fields)


def _read_topic(path: Path, topic: str, instance: int, max_bytes: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Timestamps [us, int64] and fields (float64 arrays) of one topic instance of a ULog file, or
    SignalError naming the file, the topic and what the log has instead. Cached by file identity."""
    st = _stat_log(path, max_bytes)
    key = (str(path), st.st_size, st.st_mtime_ns, st.st_ino, topic, instance)
    hit = _ULOG_CACHE.get(key)
    if hit is not None:
        return hit
    where = f"ulog file {path}"
    found = [d for d in _parse_ulog(path, [topic]).data_list if d.name == topic]
    if not found:
        names = sorted({d.name for d in _parse_ulog(path, None).data_list})
        raise SignalError(f"{where}: topic {topic!r} is not in the log{_did_you_mean(topic, names)}; its topics: "
                          f"{', '.join(names) or 'none'}")
    data = next((d for d in found if d.multi_id == instance), None)
    if data is None:
        ids = ", ".join(str(d.multi_id) for d in sorted(found, key=lambda d: d.multi_id))
        raise SignalError(f"{where}, topic {topic!r}: no instance {instance} (multi_id); the log has {ids}")
    ts = np.asarray(data.data["timestamp"]).astype(np.int64)
    if len(ts) < 2:
        raise SignalError(f"{where}, topic {topic!r}: {len(ts)} samples; at least 2 are needed")
    fields = {k: np.asarray(v, dtype=np.float64) for k, v in data.data.items() if k != "timestamp"}
    for arr in (ts, *fields.values()):
        arr.setflags(write=False)  # shared through the cache
    if len(_ULOG_CACHE) >= _ULOG_CACHE_SIZE:
        _ULOG_CACHE.pop(next(iter(_ULOG_CACHE)))
    _ULOG_CACHE[key] = (ts, fields)
    return ts, fields


def quaternion_to_euler(w: np.ndarray, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, ...]:
    """The paper's Z-Y-X Euler angles (phi, theta, psi) [rad] of unit quaternions w, x, y, z
    (Hamilton, body to world: PX4's convention); R = Rz(psi) Ry(theta) Rx(phi), the rotation whose
    Euler matrix is the paper's W (2). Yaw is wrapped to (-pi, pi] here."""
    phi = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    theta = np.arcsin(np.clip(2.0 * (w * y - x * z), -1.0, 1.0))
    psi = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return phi, theta, psi


class UlogSpec(_SignalModel):
    """An angle (or any scalar) from a PX4 flight log (ULog), read with pyulog.

    ``field`` is a quaternion (``q``, ``q_d``: elements [0..3] = w, x, y, z), converted to the
    paper's Z-Y-X Euler angle ``angle`` (under ``[reference.X]`` it defaults to X), or a scalar field
    (``roll_body``, ``gyro_rad[0]``), taken as it is. The scenario's t = 0 is ``start`` s after the
    topic's first sample. ``psi`` is unwrapped (jumps of more than pi between samples are wraps).

    How value and derivatives are made: the log's samples are joined by straight lines (linear
    interpolation), sampled every ULOG_GRID = 1 ms, and smoothed by a cubic smoothing spline
    (scipy ``make_smoothing_spline``, penalty lam = 1 / (ULOG_GRID (2 pi bandwidth)^4)), whose gain on a
    sine of frequency f is 1 / (1 + (f / bandwidth)^4): 1/2 at ``bandwidth``, 0.94 at half of it. Value,
    first and second derivative are that spline's exact ones (consistent: the derivative is the
    value's). The spline is fitted over the window plus ten decay times of its kernel on each side
    (2.25 / bandwidth s, clipped to the log), so the window's ends see no edge effect. The smoothed
    value differs from the log by the log's content above the bandwidth (docs/real_flight.md).
    """

    type: Literal["ulog"] = "ulog"
    file: str = Field(description="ULog file path; a relative path is resolved against the scenario file's folder.")
    topic: str = Field("vehicle_attitude_setpoint", description="uORB topic (message name) in the log.")
    field: str = Field("q_d", description="Quaternion field (q, q_d: w, x, y, z) or scalar field (roll_body, "
                                          "gyro_rad[0]).")
    angle: Literal["phi", "theta", "psi"] | None = Field(
        None, description="Euler angle of a quaternion field; under [reference.X] it defaults to X.")
    instance: int = Field(0, ge=0, description="Topic instance (multi_id) when the topic is logged more than once.")
    start: float = Field(0.0, ge=0.0,
                         description="Time after the topic's first sample that is the scenario's t = 0 [s].")
    # 0.1 Hz: a kernel reaching 22 s each way, already more a trend than an attitude; 100 Hz: beyond
    # any log's attitude rate, where the 1 ms grid of the linear interpolation is what is left
    bandwidth: float = Field(DEFAULT_ULOG_BANDWIDTH, ge=0.1, le=100.0,
                             description="Smoothing bandwidth [Hz] (0.1 to 100): the smoothing's gain is 1/2 there.")

    def resolve(self, ctx: BuildContext) -> Path:
        """The log file's path: a relative ``file`` is taken from the scenario's folder."""
        try:
            p = Path(self.file).expanduser()
        except RuntimeError:
            raise SignalError(f"ulog file {self.file!r}: its home directory cannot be determined") from None
        return p if p.is_absolute() else ctx.base_dir / p

    def samples(self, ctx: BuildContext) -> tuple[np.ndarray, np.ndarray]:
        """The log's samples of this signal: times [s] after the topic's first sample and values
        (the Euler angle, psi unwrapped; or the scalar field), before interpolation and smoothing."""
        path = self.resolve(ctx)
        ts, fields = _read_topic(path, self.topic, self.instance, ctx.max_log_bytes)
        where = f"ulog file {path}, topic {self.topic!r}"
        f = self.field
        if f == "timestamp":
            raise SignalError(f"{where}: field 'timestamp' is the time axis; fields: {_field_names(fields)}")
        if f in fields:
            y = fields[f].copy()
        elif all(f + i in fields for i in _QUATERNION) and f + "[4]" not in fields:
            y = self._euler(where, ts, [fields[f + i] for i in _QUATERNION])
        elif f + "[0]" in fields:
            n = sum(1 for k in fields if k.startswith(f + "["))
            raise SignalError(f"{where}: field {f!r} has {n} elements, not the 4 of a quaternion; take one "
                              f"element as {f}[0] .. {f}[{n - 1}]")
        else:
            bases = list(dict.fromkeys(k.partition("[")[0] for k in fields))
            raise SignalError(f"{where}: field {f!r} not found{_did_you_mean(f, bases)}; its fields: "
                              f"{_field_names(fields)}")
        if self.angle == "psi":
            ok = np.isfinite(y)
            y[ok] = np.unwrap(y[ok])
        return (ts - ts[0]) * 1e-6, y

    def _euler(self, where: str, ts: np.ndarray, q: list[np.ndarray]) -> np.ndarray:
        if self.angle is None:
            raise SignalError(f"{where}: field {self.field!r} is a quaternion; say which Euler angle with "
                              "angle = 'phi', 'theta' or 'psi' (under [reference.X] it is X)")
        norm = np.sqrt(sum(c * c for c in q))
        # a sample that is no rotation (a logged NaN, a zero quaternion) is nan here: an error only
        # where the window needs it (_build), so a bad sample elsewhere in the log does not matter
        norm = np.where(np.isfinite(norm) & (np.abs(norm - 1.0) < 0.1), norm, np.nan)
        w, x, y, z = (c / norm for c in q)
        return quaternion_to_euler(w, x, y, z)[("phi", "theta", "psi").index(self.angle)]

    def _build(self, ctx: BuildContext) -> Signal:
        path = self.resolve(ctx)
        t, y = self.samples(ctx)
        where = f"ulog file {path}, topic {self.topic!r}"
        start, end, span = self.start, self.start + ctx.duration, float(t[-1])
        if not end <= span:
            raise SignalError(
                f"{where}: the window {_num(start)} .. {end:g} s after the topic's first sample (start + the "
                f"run's horizon, {ctx.duration:g} s) ends after its last sample, at {span:g} s ({len(t)} samples)")
        margin = 10.0 * math.sqrt(2.0) / (_TWO_PI * self.bandwidth)
        lo, hi = max(0.0, start - margin), min(span, end + margin)
        i0 = max(int(np.searchsorted(t, lo, side="right")) - 1, 0)
        i1 = min(int(np.searchsorted(t, hi, side="left")) + 1, len(t))
        ts, ys = t[i0:i1], y[i0:i1]
        bad = np.flatnonzero(~np.isfinite(ys))
        if bad.size:
            raise SignalError(f"{where}: field {self.field!r} is not finite (or not a unit quaternion) at "
                              f"t = {ts[bad[0]]:g} s after the topic's first sample")
        back = np.flatnonzero(~(np.diff(ts) > 0.0))
        if back.size:
            raise SignalError(f"{where}: the timestamp at t = {ts[back[0] + 1]:g} s is not after the one before "
                              "(timestamps must increase)")
        n = math.ceil((hi - lo) / ULOG_GRID) + 1
        ctx.charge(n, f"{where} (a {ULOG_GRID * 1e3:g} ms grid over {hi - lo:g} s)")
        return _smoothed(lo + np.arange(n) * ULOG_GRID, ts, ys, self.bandwidth, start, where)


def _smoothed(grid: np.ndarray, ts: np.ndarray, ys: np.ndarray, bandwidth: float, start: float,
              where: str) -> Signal:
    """The cubic smoothing spline of the samples' linear interpolation on ``grid`` (log time), as a
    piecewise cubic in scenario time (log time - ``start``)."""
    from scipy.interpolate import make_smoothing_spline

    lam = 1.0 / (ULOG_GRID * (_TWO_PI * bandwidth) ** 4)
    spl = make_smoothing_spline(grid, np.interp(grid, ts, ys), lam=lam)
    left, mid = grid[:-1], 0.5 * (grid[:-1] + grid[1:])
    c = np.stack([spl(mid, 3) / 6.0, spl(left, 2) / 2.0, spl(left, 1), spl(left)])
    knots = grid - start

    def segment(i: int) -> str:
        return where + (f", t = {knots[i]:g} .. {knots[i + 1]:g} s" if i >= 0 else "")

    return _ppoly_signal(knots, spl(grid), c, "ulog", _ppoly_bounds(knots, c, "ulog smoothing", segment))


def for_axis(spec: Any, axis: str) -> Any:
    """``spec`` as the reference of ``axis``: a ulog signal without an ``angle`` takes the axis's
    (also inside a sum); any other spec is returned unchanged."""
    if isinstance(spec, UlogSpec) and spec.angle is None:
        return spec.model_copy(update={"angle": axis})
    if isinstance(spec, SumSpec):
        terms = [for_axis(t, axis) for t in spec.terms]
        if any(a is not b for a, b in zip(terms, spec.terms)):
            return spec.model_copy(update={"terms": terms})
    return spec


SignalSpec = Annotated[
    Union[ConstantSpec, StepSpec, RampSpec, SineSpec, SquareSpec, ChirpSpec, PulseSpec, OneMinusCosineSpec,
          SumSpec, TableSpec, NoiseSpec, UlogSpec],
    Field(discriminator="type"),
]
"""Any signal spec; the ``type`` field selects the model."""

SumSpec.model_rebuild()

_ADAPTER: TypeAdapter[Any] = TypeAdapter(SignalSpec)


def parse_signal(data: dict[str, Any]) -> Any:
    """Validate a raw dict (one TOML table) into the matching spec model (pydantic ValidationError
    on bad input)."""
    return _ADAPTER.validate_python(data)

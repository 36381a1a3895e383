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
"""

from __future__ import annotations

import csv
import math
from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, model_validator

__all__ = [
    "BuildContext",
    "ChirpSpec",
    "ConstantSpec",
    "NoiseSpec",
    "RampSpec",
    "Signal",
    "SignalError",
    "SignalSpec",
    "SineSpec",
    "SquareSpec",
    "StepSpec",
    "SumSpec",
    "TableSpec",
    "parse_signal",
    "zero_signal",
]

_TWO_PI = 2.0 * math.pi
#: Upper bound on the knots a noise signal may allocate (duration / sample_time).
MAX_NOISE_KNOTS = 50_000_000


class SignalError(ValueError):
    """A signal cannot be built (bad table file, missing horizon, ...)."""


@dataclass(frozen=True, slots=True)
class BuildContext:
    """What a spec needs from the scenario to build its signal.

    ``base_dir``: folder of the scenario file; relative table paths are resolved against it.
    ``duration``: simulated horizon [s]; noise knots are generated over ``[0, duration]``.
    """

    base_dir: Path = field(default_factory=lambda: Path("."))
    duration: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "base_dir", Path(self.base_dir))
        d = float(self.duration)
        if not math.isfinite(d) or d < 0.0:
            raise SignalError(f"BuildContext.duration must be finite and >= 0 s, got {self.duration!r}")
        object.__setattr__(self, "duration", d)


# --------------------------------------------------------------------------------------------
# Built signals
# --------------------------------------------------------------------------------------------

ScalarFn = Callable[[float], float]
DerivsFn = Callable[[float], tuple[float, float, float]]
ArrayFn = Callable[[np.ndarray], np.ndarray]
ArrayDerivsFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


class Signal:
    """A built, evaluable signal.

    The four callables are plain closures stored on the instance (no bound-method creation, no
    ``self`` look-ups at call time):

    - ``value(t: float) -> float``
    - ``derivs(t: float) -> (value, d/dt, d2/dt2)``
    - ``sample(t: ndarray) -> ndarray``: vectorized ``value``, same shape as ``t``
    - ``sample_derivs(t: ndarray) -> (v, dv, ddv)`` arrays

    ``is_constant`` is True for a constant signal (and a sum of constants), so a master may set
    it once and skip it afterwards.
    """

    __slots__ = ("value", "derivs", "sample", "sample_derivs", "is_constant", "kind")

    value: ScalarFn
    derivs: DerivsFn
    sample: ArrayFn
    sample_derivs: ArrayDerivsFn
    is_constant: bool
    kind: str

    def __init__(
        self,
        value: ScalarFn,
        derivs: DerivsFn,
        sample: ArrayFn,
        sample_derivs: ArrayDerivsFn,
        *,
        is_constant: bool = False,
        kind: str = "",
    ) -> None:
        self.value = value
        self.derivs = derivs
        self.sample = sample
        self.sample_derivs = sample_derivs
        self.is_constant = is_constant
        self.kind = kind

    def __repr__(self) -> str:
        return f"Signal(kind={self.kind!r}, is_constant={self.is_constant})"


def _as_array(t: Any) -> np.ndarray:
    return np.asarray(t, dtype=np.float64)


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

    return Signal(value, derivs, sample, sample_derivs, is_constant=True, kind=kind)


def zero_signal() -> Signal:
    """The constant 0 signal (is_constant True)."""
    return _constant(0.0)


# --------------------------------------------------------------------------------------------
# Spec models
# --------------------------------------------------------------------------------------------

_CONFIG = ConfigDict(extra="forbid", allow_inf_nan=False)

_V = "in the signal's unit (rad for attitude references, the FMU input's unit for disturbances)"


class ConstantSpec(BaseModel):
    """A constant value."""

    model_config = _CONFIG
    type: Literal["constant"] = "constant"
    value: float = Field(description=f"Constant value, {_V}.")

    def build(self, ctx: BuildContext) -> Signal:
        return _constant(self.value)


class StepSpec(BaseModel):
    """``initial`` for t < time, ``final`` for t >= time. Derivatives 0 (the Dirac is ignored)."""

    model_config = _CONFIG
    type: Literal["step"] = "step"
    time: float = Field(description="Step time [s]; the value is `final` from this instant on.")
    initial: float = Field(0.0, description=f"Value before the step, {_V}.")
    final: float = Field(description=f"Value from the step time on, {_V}.")

    def build(self, ctx: BuildContext) -> Signal:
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

        return Signal(value, derivs, sample, sample_derivs, kind="step")


class RampSpec(BaseModel):
    """``initial`` until ``start``, then rising at ``slope``; holds from ``stop`` on (if given)."""

    model_config = _CONFIG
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

    def build(self, ctx: BuildContext) -> Signal:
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

        return Signal(value, derivs, sample, sample_derivs, kind="ramp")


class SineSpec(BaseModel):
    """``offset + amplitude * sin(2 pi frequency t + phase)``; exact derivatives."""

    model_config = _CONFIG
    type: Literal["sine"] = "sine"
    amplitude: float = Field(description=f"Amplitude, {_V}.")
    frequency: float = Field(ge=0.0, description="Frequency [Hz] (>= 0); sin(pi t) is 0.5 Hz.")
    phase: float = Field(0.0, description="Phase at t = 0 [rad].")
    offset: float = Field(0.0, description=f"Mean value, {_V}.")

    def build(self, ctx: BuildContext) -> Signal:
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

        return Signal(value, derivs, sample, sample_derivs, kind="sine")


class SquareSpec(BaseModel):
    """``offset + amplitude`` for the first ``duty`` fraction of each period, ``offset - amplitude``
    for the rest. Cycle position is ``frac(frequency t + phase / 2 pi)``, so with duty 0.5 it has the
    sign of the sine of the same frequency and phase. Derivatives 0 (Diracs ignored)."""

    model_config = _CONFIG
    type: Literal["square"] = "square"
    amplitude: float = Field(description=f"Half peak-to-peak, {_V}.")
    frequency: float = Field(gt=0.0, description="Frequency [Hz] (> 0).")
    duty: float = Field(0.5, ge=0.0, le=1.0, description="Fraction of the period at the high level [-] (0..1).")
    offset: float = Field(0.0, description=f"Mid level, {_V}.")
    phase: float = Field(0.0, description="Phase at t = 0 [rad] (2 pi is one period).")

    def build(self, ctx: BuildContext) -> Signal:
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

        return Signal(value, derivs, sample, sample_derivs, kind="square")


class ChirpSpec(BaseModel):
    """Linear frequency sweep from ``f0`` at t = 0 to ``f1`` at t = ``duration``.

    Phase ``theta(t) = phase + 2 pi (f0 t + (f1 - f0) t^2 / (2 duration))`` on [0, duration];
    afterwards the frequency holds at ``f1`` with a continuous phase (before t = 0 it is ``f0``).
    ``value = offset + amplitude sin(theta)``; exact first and second derivatives (the second
    derivative jumps at 0 and ``duration``, where the sweep rate switches on and off).
    """

    model_config = _CONFIG
    type: Literal["chirp"] = "chirp"
    amplitude: float = Field(description=f"Amplitude, {_V}.")
    f0: float = Field(ge=0.0, description="Start frequency [Hz] (>= 0), at t = 0.")
    f1: float = Field(ge=0.0, description="End frequency [Hz] (>= 0), reached at t = duration and held.")
    duration: float = Field(gt=0.0, description="Sweep duration T [s] (> 0).")
    phase: float = Field(0.0, description="Phase at t = 0 [rad].")
    offset: float = Field(0.0, description=f"Mean value, {_V}.")

    def build(self, ctx: BuildContext) -> Signal:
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

        return Signal(value, derivs, sample, sample_derivs, kind="chirp")


class SumSpec(BaseModel):
    """Sum of other signals (any types, nested sums allowed). Derivatives are sums."""

    model_config = _CONFIG
    type: Literal["sum"] = "sum"
    terms: list[SignalSpec] = Field(min_length=1, description="Signals to add (at least one), same unit.")

    def build(self, ctx: BuildContext) -> Signal:
        built = [term.build(ctx) for term in self.terms]
        const = math.fsum(s.value(0.0) for s in built if s.is_constant)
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

        return Signal(value, derivs, sample, sample_derivs, kind="sum")


# --------------------------------------------------------------------------------------------
# Knot-based signals: table and noise
# --------------------------------------------------------------------------------------------


def _linear_signal(ts: np.ndarray, vs: np.ndarray, kind: str) -> Signal:
    """Piecewise linear through the knots, end values held outside. Derivative: segment slope."""
    slopes_a = np.diff(vs) / np.diff(ts)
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

    return Signal(value, derivs, sample, sample_derivs, kind=kind)


def _zoh_signal(ts: np.ndarray, vs: np.ndarray, kind: str) -> Signal:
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

    return Signal(value, derivs, sample, sample_derivs, kind=kind)


def _cubic_signal(ts: np.ndarray, vs: np.ndarray, kind: str) -> Signal:
    """scipy CubicSpline (not-a-knot), evaluated by Horner on its piecewise coefficients."""
    from scipy.interpolate import CubicSpline

    cs = CubicSpline(ts, vs, bc_type="not-a-knot", extrapolate=False)
    c = np.ascontiguousarray(cs.c)  # shape (4, n-1): c[0] dx^3 + c[1] dx^2 + c[2] dx + c[3]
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

    return Signal(value, derivs, sample, sample_derivs, kind=kind)


_INTERPOLATORS = {"linear": _linear_signal, "zoh": _zoh_signal, "cubic": _cubic_signal}


def _read_table(path: Path, time_column: str, value_column: str) -> tuple[np.ndarray, np.ndarray]:
    """Read and validate two columns of a CSV file with a header row."""
    if not path.is_file():
        raise SignalError(f"table file {path}: not found")
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise SignalError(f"table file {path}: cannot be read: {exc}") from exc
    # Drop fully blank lines but keep the file's line numbers for messages.
    numbered = [(n, row) for n, row in enumerate(rows, start=1) if any(cell.strip() for cell in row)]
    if not numbered:
        raise SignalError(f"table file {path}: empty (a header row is required)")
    header_line, header = numbered[0]
    names = [cell.strip() for cell in header]
    for col in (time_column, value_column):
        if col not in names:
            raise SignalError(
                f"table file {path}, line {header_line}: column {col!r} not in header {names}"
            )
    it, iv = names.index(time_column), names.index(value_column)
    data = numbered[1:]
    if len(data) < 2:
        raise SignalError(f"table file {path}: needs at least 2 data rows, has {len(data)}")
    ts = np.empty(len(data))
    vs = np.empty(len(data))
    for k, (line, row) in enumerate(data):
        for col, idx, dest in ((time_column, it, ts), (value_column, iv, vs)):
            cell = row[idx].strip() if idx < len(row) else ""
            try:
                x = float(cell)
            except ValueError:
                raise SignalError(
                    f"table file {path}, line {line}, column {col!r}: not a number: {cell!r}"
                ) from None
            if not math.isfinite(x):
                raise SignalError(f"table file {path}, line {line}, column {col!r}: not finite: {cell!r}")
            dest[k] = x
        if k > 0 and not ts[k] > ts[k - 1]:
            raise SignalError(
                f"table file {path}, line {line}, column {time_column!r}: time {ts[k]!r} is not greater "
                f"than the previous time {ts[k - 1]!r} (times must be strictly increasing)"
            )
    return ts, vs


class TableSpec(BaseModel):
    """Samples from a CSV file (header row required), interpolated; end values held outside.

    Derivatives: linear -> segment slope and 0; zoh -> 0 and 0; cubic -> exact spline derivatives
    (recommended for references, since it is C2).
    """

    model_config = _CONFIG
    type: Literal["table"] = "table"
    file: str = Field(description="CSV file path; a relative path is resolved against the scenario file's folder.")
    time_column: str = Field("time", description="Header name of the time column [s].")
    value_column: str = Field("value", description=f"Header name of the value column, {_V}.")
    interpolation: Literal["linear", "zoh", "cubic"] = Field(
        "linear", description="linear, zoh (zero-order hold) or cubic (not-a-knot cubic spline)."
    )
    extrapolation: Literal["hold"] = Field("hold", description="Outside the table the end values are held.")

    def resolve(self, ctx: BuildContext) -> Path:
        p = Path(self.file).expanduser()
        return p if p.is_absolute() else ctx.base_dir / p

    def build(self, ctx: BuildContext) -> Signal:
        ts, vs = _read_table(self.resolve(ctx), self.time_column, self.value_column)
        return _INTERPOLATORS[self.interpolation](ts, vs, f"table/{self.interpolation}")


class NoiseSpec(BaseModel):
    """Seeded Gaussian noise, a deterministic function of t.

    Knot k at t_k = k * sample_time (k = 0 .. ceil(duration / sample_time) + 1, one spare knot past
    the horizon against rounding) has the value
    ``mean + std * z_k`` with ``z = numpy.random.default_rng(seed).standard_normal(n)``; the knots
    cover the whole horizon and are generated at build time. Between knots: linear (default,
    Lipschitz) or zoh; outside: end values held. Derivatives: linear -> segment slope and 0;
    zoh -> 0 and 0. Noise is a disturbance, not meant as a reference.
    """

    model_config = _CONFIG
    type: Literal["noise"] = "noise"
    std: float = Field(ge=0.0, description=f"Standard deviation, {_V}.")
    mean: float = Field(0.0, description=f"Mean, {_V}.")
    seed: int = Field(ge=0, description="Seed of numpy.random.default_rng (int >= 0).")
    sample_time: float = Field(gt=0.0, description="Knot spacing [s] (> 0).")
    interpolation: Literal["linear", "zoh"] = Field("linear", description="linear (default) or zoh between knots.")

    def build(self, ctx: BuildContext) -> Signal:
        if not ctx.duration > 0.0:
            raise SignalError("noise signal needs the run duration (BuildContext.duration > 0 s)")
        n_float = math.ceil(ctx.duration / self.sample_time) + 2
        if n_float > MAX_NOISE_KNOTS:
            raise SignalError(
                f"noise signal: {n_float} knots (duration {ctx.duration} s / sample_time "
                f"{self.sample_time} s) exceeds {MAX_NOISE_KNOTS}"
            )
        n = int(n_float)
        ts = np.arange(n, dtype=np.float64) * self.sample_time
        z = np.random.default_rng(self.seed).standard_normal(n)
        vs = self.mean + self.std * z
        maker = _linear_signal if self.interpolation == "linear" else _zoh_signal
        return maker(ts, vs, f"noise/{self.interpolation}")


SignalSpec = Annotated[
    Union[ConstantSpec, StepSpec, RampSpec, SineSpec, SquareSpec, ChirpSpec, SumSpec, TableSpec, NoiseSpec],
    Field(discriminator="type"),
]
"""Any signal spec; the ``type`` field selects the model."""

SumSpec.model_rebuild()

_ADAPTER: TypeAdapter[Any] = TypeAdapter(SignalSpec)


def parse_signal(data: dict[str, Any]) -> Any:
    """Validate a raw dict (one TOML table) into the matching spec model."""
    return _ADAPTER.validate_python(data)

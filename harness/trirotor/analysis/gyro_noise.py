"""Gyro noise from a flight log: the white-noise density and the bias of a gyro at rest.

A steady segment of the log's gyro (by default ``sensor_combined.gyro_rad``, body rates p, q, r in
rad/s; the vehicle still) is split where the log has gaps; each gap-free piece is detrended
(a straight line: the bias and its slow drift) and its one-sided power spectral density estimated
with Welch's method (scipy.signal.welch, Hann windows of 1024 samples, half overlap). The noise
density [rad/s/sqrt(Hz)] is the square root of the median PSD over a band where the spectrum is
flat: above the drift and below the autopilot's own gyro low-pass (PX4's driver filters at about
30 Hz; the default band is 1-20 Hz). The bias is the segment's mean, its drift the fitted slope.

The scenario's sensor model draws white noise once per controller sample Ts. White noise of
standard deviation sigma at 1/Ts has the one-sided density sigma sqrt(2 Ts), so the
``[sensors] rate_noise`` with the log's density is ``density / sqrt(2 Ts)``
(:meth:`GyroNoise.rate_noise`). That is more noise than the log's samples carry above the
autopilot's filter (the log's per-sample standard deviation, :attr:`GyroNoise.std`, is smaller):
it is the density the controller sees below 20 Hz, extended white to the Nyquist frequency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from trirotor.spec.signals import SignalError, read_ulog_topic

__all__ = ["GyroNoise", "estimate_gyro_noise", "steady_window"]

_NPERSEG = 1024


@dataclass(frozen=True)
class GyroNoise:
    """What :func:`estimate_gyro_noise` measured; per axis x, y, z (p, q, r)."""

    file: str
    topic: str
    field: str
    window: tuple[float, float]  # [s] after the topic's first sample
    samples: int  # log samples in the window
    sample_rate: float  # [Hz], median
    band: tuple[float, float]  # [Hz], where the density is read
    density: tuple[float, float, float]  # [rad/s/sqrt(Hz)]
    bias: tuple[float, float, float]  # [rad/s], mean over the window
    drift: tuple[float, float, float]  # [rad/s per s], slope over the window
    std: tuple[float, float, float]  # [rad/s], per log sample, detrended

    def rate_noise(self, Ts: float) -> tuple[float, float, float]:
        """Per-sample standard deviation [rad/s] of white noise at 1/Ts [s] with this density."""
        return tuple(d / math.sqrt(2.0 * Ts) for d in self.density)  # type: ignore[return-value]

    def sensors_table(self, Ts: float, seed: int = 1) -> str:
        """The matching ``[sensors]`` table of a scenario with sample time Ts [s], as TOML text."""
        def vec(v: tuple[float, ...]) -> str:
            return "[" + ", ".join(f"{x:.3e}" for x in v) + "]"

        a, b = self.window
        return "\n".join([
            f"# gyro noise of {self.file}, {self.topic}.{self.field}, {a:.2f} .. {b:.2f} s after its first sample",
            f"# ({self.samples} samples at {self.sample_rate:.0f} Hz; examples/px4_flight/gyro_noise.py):",
            f"# noise density {vec(self.density)} rad/s/sqrt(Hz) ({self.band[0]:g}-{self.band[1]:g} Hz),",
            f"# rate_noise = density / sqrt(2 Ts) at Ts = {Ts:g} s; rate_bias = the mean, which drifts by",
            f"# {vec(self.drift)} rad/s per s; the log's own per-sample std {vec(self.std)} rad/s.",
            "[sensors]",
            "gyro = true",
            f"rate_noise = {vec(self.rate_noise(Ts))}",
            f"rate_bias = {vec(self.bias)}",
            f"seed = {seed}",
            "",
        ])


def steady_window(t: np.ndarray, g: np.ndarray, block: float = 1.0, factor: float = 2.0,
                  min_length: float = 5.0) -> tuple[float, float]:
    """The longest run of ``block``-s blocks whose largest per-axis standard deviation is within
    ``factor`` of the quietest block's: the vehicle at rest. ``t`` [s], ``g`` (n, 3) [rad/s].
    ValueError when no run is ``min_length`` s long."""
    edges = np.arange(t[0], t[-1] + block, block)
    idx = np.searchsorted(t, edges)
    spread = np.array([g[i:j].std(axis=0).max() if j - i > 10 else np.inf for i, j in zip(idx[:-1], idx[1:])])
    quiet = spread <= factor * spread.min()
    best, run_start = (0, 0), None
    for k, q in enumerate(np.append(quiet, False)):
        if q and run_start is None:
            run_start = k
        elif not q and run_start is not None:
            best = max(best, (k - run_start, run_start))
            run_start = None
    n, k0 = best
    if n * block < min_length:
        raise ValueError(f"no steady segment of {min_length:g} s: the longest quiet run is {n * block:g} s "
                         "(give the window)")
    return float(edges[k0]), min(float(edges[k0 + n]), float(t[-1]))


def _density(t: np.ndarray, g: np.ndarray, fs: float, band: tuple[float, float]) -> np.ndarray:
    """Median one-sided PSD over ``band`` of the gap-free pieces of g (n, 3), detrended; (3,)."""
    from scipy.signal import welch

    gaps = np.flatnonzero(np.diff(t) > 1.5 / fs) + 1
    psd, weight = 0.0, 0
    for piece_t, piece in zip(np.split(t, gaps), np.split(g, gaps)):
        if len(piece) < _NPERSEG:
            continue
        detrended = piece - np.polynomial.polynomial.polyval(
            piece_t, np.polynomial.polynomial.polyfit(piece_t, piece, 1)).T
        f, P = welch(detrended, fs=fs, nperseg=_NPERSEG, axis=0)
        psd, weight = psd + P * len(piece), weight + len(piece)
    if not weight:
        raise ValueError(f"the window has no gap-free stretch of {_NPERSEG} samples for the spectrum")
    inside = (f >= band[0]) & (f <= band[1])
    if inside.sum() < 3:
        raise ValueError(f"the band {band[0]:g}-{band[1]:g} Hz holds fewer than 3 frequencies of the spectrum")
    return np.sqrt(np.median(psd[inside] / weight, axis=0))


def estimate_gyro_noise(path: Path | str, window: tuple[float, float] | None = None,
                        band: tuple[float, float] = (1.0, 20.0), topic: str = "sensor_combined",
                        field: str = "gyro_rad", instance: int = 0) -> GyroNoise:
    """Noise density and bias of a gyro in a ULog file (see the module's docstring). ``window``
    [s after the topic's first sample]: the steady segment; default :func:`steady_window`.
    ``band`` [Hz]. Raises SignalError (file, topic, field: what is wrong) on bad input."""
    t, fields = read_ulog_topic(path, topic, instance)
    where = f"ulog file {path}, topic {topic!r}"
    names = [f"{field}[{i}]" for i in range(3)]
    if not all(n in fields for n in names):
        have = sorted({k.partition("[")[0] for k in fields})
        raise SignalError(f"{where}: field {field!r} with 3 elements not found; its fields: {', '.join(have)}")
    g = np.stack([fields[n] for n in names], axis=1)
    try:
        a, b = window if window is not None else steady_window(t, g)
    except ValueError as exc:
        raise SignalError(f"{where}: {exc}") from None
    if not (0.0 <= a < b <= t[-1]):
        raise SignalError(f"{where}: the window {a:g} .. {b:g} s is not inside the topic's 0 .. {t[-1]:g} s")
    m = (t >= a) & (t <= b)
    tw, gw = t[m], g[m]
    if not np.isfinite(gw).all():
        raise SignalError(f"{where}: field {field!r} is not finite in the window {a:g} .. {b:g} s")
    fs = 1.0 / float(np.median(np.diff(tw)))
    if not (0.0 < band[0] < band[1] <= fs / 2):
        raise SignalError(f"band {band[0]:g}-{band[1]:g} Hz: must be increasing and within 0 .. {fs / 2:g} Hz "
                          "(half the log's rate)")
    try:
        density = _density(tw, gw, fs, band)
    except ValueError as exc:
        raise SignalError(f"{where}, window {a:g} .. {b:g} s: {exc}") from None
    line = np.polynomial.polynomial.polyfit(tw, gw, 1)  # (2, 3): offset, slope per axis
    resid = gw - np.polynomial.polynomial.polyval(tw, line).T
    return GyroNoise(
        file=str(path), topic=topic, field=field, window=(float(a), float(b)), samples=int(m.sum()),
        sample_rate=fs, band=(float(band[0]), float(band[1])), density=_vec(density), bias=_vec(gw.mean(axis=0)),
        drift=_vec(line[1]), std=_vec(resid.std(axis=0)))


def _vec(v: np.ndarray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))

"""What the controller measures: the plant's state through noise, bias, quantization and delay.

For sample k the sensors see the true state of sample k - delay (the first state before that) and
return the measured angles and Euler-angle rates the controller is given:

    angles  y1 = Q_a(x1 + b_a + n_a,k)
    rates   y2 = Q_r(x2 + b_r + n_r,k)                       (gyro = false)
            y2 = W^-1(y1) Q_r(W(x1) x2 + b_r + n_r,k)        (gyro = true: p, q, r measured)

with n ~ N(0, std^2) drawn per sample from ``numpy.random.default_rng(seed)`` (angles first, then
rates, for all samples at once: the same seed gives the same noise), b a constant bias and Q the
rounding to a multiple of the quantization step (none for a step of 0). The recorded state columns
stay the plant's true state; the measurement is recorded in the ``*_meas`` columns.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from trirotor_control import body_to_euler_rates, euler_to_body_rates
from trirotor.spec.scenario import STATE_NAMES, Scenario

#: Columns recorded when the sensors are not ideal.
MEASURED_COLUMNS = tuple(f"{n}_meas" for n in STATE_NAMES)

Measure = Callable[[int, list], tuple[tuple[float, float, float], tuple[float, float, float]]]


def _quantizer(step: tuple[float, float, float]) -> Callable[[int, float], float]:
    def q(i: int, v: float) -> float:
        return step[i] * round(v / step[i]) if step[i] > 0.0 else v

    return q


def sensor_noise(spec, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The noise of ``n`` samples: (n_a [rad], n_r [rad/s]), each n x 3, from one
    ``default_rng(spec.seed)``: angles drawn first, then rates (one draw of both, the same stream
    in the same order), each scaled by its standard deviation."""
    z = np.random.default_rng(spec.seed).standard_normal((2, n, 3))
    z[0] *= spec.angle_noise
    z[1] *= spec.rate_noise
    return z[0], z[1]


def make_sensors(sc: Scenario) -> Measure | None:
    """``measure(k, x) -> (y1, y2)`` for a run (called once per sample, in order), or None for
    ideal sensors (the controller then gets the state itself)."""
    spec = sc.sensors
    if spec.ideal:
        return None
    n_a, n_r = (z.tolist() for z in sensor_noise(spec, sc.n_samples + 1))
    b_a, b_r, d, gyro = spec.angle_bias, spec.rate_bias, spec.delay, spec.gyro
    qa, qr = _quantizer(spec.angle_quantization), _quantizer(spec.rate_quantization)
    history: list = []

    def measure(k: int, x: list):
        history.append(x)
        s = history[k - d] if k >= d else history[0]
        y1 = tuple(qa(i, s[i] + b_a[i] + n_a[k][i]) for i in range(3))
        if gyro:
            w = euler_to_body_rates(s[0], s[1], s[3:6])
            w_m = [qr(i, w[i] + b_r[i] + n_r[k][i]) for i in range(3)]
            y2 = body_to_euler_rates(y1[0], y1[1], w_m)
        else:
            y2 = tuple(qr(i, s[3 + i] + b_r[i] + n_r[k][i]) for i in range(3))
        return y1, y2

    return measure

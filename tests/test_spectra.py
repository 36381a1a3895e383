"""The frequency-domain chattering measure against signals with a known spectrum."""

from __future__ import annotations

import numpy as np
import pytest

from trirotor.analysis.spectra import rms_above

Ts = 0.003


@pytest.mark.parametrize("n", [3000, 3001])
def test_two_tones_either_side_of_the_cutoff(n: int) -> None:
    t = np.arange(n) * Ts
    T = n * Ts
    f1, f2 = 30 / T, 500 / T  # whole periods in the window for n = 3000: no leakage (3.3 and 55.6 Hz)
    u = 0.7 + 2.0 * np.sin(2 * np.pi * f1 * t) + 0.5 * np.sin(2 * np.pi * f2 * t + 0.3)
    assert rms_above(u, Ts, f_c=20.0) == pytest.approx(0.5 / np.sqrt(2), rel=1e-9 if n == 3000 else 2e-3)
    assert rms_above(u, Ts, f_c=0.0) == pytest.approx(np.sqrt(2.0**2 / 2 + 0.5**2 / 2), rel=2e-3)


def test_a_sign_every_sample_is_all_chattering() -> None:
    u = np.where(np.arange(2000) % 2 == 0, 1.0, -1.0)  # the Nyquist frequency, amplitude 1
    assert rms_above(u, Ts) == pytest.approx(1.0, rel=1e-12)


def test_a_constant_and_short_signals_have_none() -> None:
    assert rms_above(np.full(100, 3.0), Ts) == 0.0
    assert rms_above(np.array([1.0]), Ts) == 0.0

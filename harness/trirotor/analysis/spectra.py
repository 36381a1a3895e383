"""A chattering measure in the frequency domain: the RMS of a signal's content above a frequency.

For u sampled at Ts on a window of N samples (from the metrics start time on), with its mean
removed, Parseval's theorem splits the variance over the one-sided spectrum U(f_j), f_j = j/(N Ts):

    rms_above(f_c) = sqrt( sum_{f_j > f_c} P_j ),   P_j = c_j |U_j|^2 / N^2,

c_j = 2 except at 0 and Nyquist (1). It is the RMS [in u's unit] of what an ideal high-pass filter
at f_c would let through: a torque that switches sign every sample puts all its power near the
Nyquist frequency 1/(2 Ts), a smooth one almost none above a few Hz. Default f_c: 20 Hz, above the
bandwidth of the references and disturbances of the shipped scenarios and below Nyquist for any
Ts < 25 ms.
"""

from __future__ import annotations

import numpy as np

#: Frequency above which torque content counts as chattering [Hz].
CHATTER_CUTOFF_HZ = 20.0


def rms_above(u: np.ndarray, Ts: float, f_c: float = CHATTER_CUTOFF_HZ) -> float:
    """RMS of the content of ``u`` (sampled every ``Ts`` [s]) above ``f_c`` [Hz]; 0 for < 2 samples."""
    u = np.asarray(u, dtype=float)
    n = len(u)
    if n < 2:
        return 0.0
    U = np.fft.rfft(u - u.mean())
    f = np.fft.rfftfreq(n, Ts)
    weight = np.full(len(f), 2.0)
    weight[0] = 1.0
    if n % 2 == 0:
        weight[-1] = 1.0  # the Nyquist bin has no mirror
    power = weight * np.abs(U) ** 2 / n**2
    return float(np.sqrt(np.sum(power[f > f_c])))

"""The optional low-pass on the TDE estimate (SmcTdeParams.tde_filter_tau), Python and C alike.

    h_hat_k = a h_hat_{k-1} + (1 - a) h_raw_k,   a = exp(-Ts / tau),   started at h_hat_n = h_raw_n

- the filter's transfer function H(z) = (1 - a) / (1 - a z^-1): its step response (which equals the
  continuous lag's 1 - exp(-t / tau) at the sample times) and its response to sinusoids at several
  frequencies, transient included, against the closed form to 1e-12;
- the wiring: with the same reported torques, the filtered controller's h_hat is the recurrence
  applied to the unfiltered one's; reset restarts it;
- its effect on noise: open loop against the closed-form variance of filtered, differenced white
  noise, and in closed loop on the pure-Python plant with gyro noise of 0.01 and 0.1 rad/s at
  Ts = 3 ms (``python tests/test_tde_filter.py`` prints the table of docs/controller.md).
"""

from __future__ import annotations

import cmath
import math
import random
import sys

import numpy as np
import pytest

from trirotor_control import SmcTdeController, SmcTdeParams, body_to_euler_rates, euler_to_body_rates
from trirotor_control.c_binding import CSmcTdeController

TS = 0.003
Z = (0.0, 0.0, 0.0)
IMPLS = [SmcTdeController, CSmcTdeController]
IDS = ["python", "c"]


def drive(ctl, xs: np.ndarray) -> np.ndarray:
    """Make the controller's raw estimate the sequence xs[j] (shape (m, 3)) and return its h_hat.

    At rest (x1 = x2 = 0: W = I, N = 0) the estimate (15) is h_raw_k = -u_{k-n} / J, so reporting
    the applied torque -J xs[j] after step j makes h_raw = xs[j] at step j + n (to one rounding of
    J * (1/J)). Returns h_hat of steps n .. n + m - 1, i.e. the filter's outputs y_0 .. y_{m-1}.
    """
    p = ctl.params
    J = (p.Ix, p.Iy, p.Iz)
    out = []
    for k in range(len(xs) + p.n):
        ctl.step(k * p.Ts, Z, Z, Z, Z, Z)
        if k >= p.n:
            out.append(ctl.h_hat)
        if k < len(xs):
            ctl.report_applied(tuple(-J[i] * float(xs[k][i]) for i in range(3)))
    return np.array(out)


def pole(tau: float, Ts: float = TS) -> float:
    return math.exp(-Ts / tau)


@pytest.mark.parametrize("impl", IMPLS, ids=IDS)
@pytest.mark.parametrize("tau", [0.001, 0.003, 0.01, 0.05])
@pytest.mark.parametrize("n", [1, 3])
def test_step_response_is_the_continuous_lag_at_the_samples(impl, tau, n):
    """Input 0 at the first estimate, then 1: y_m = 1 - a^m = 1 - exp(-m Ts / tau)."""
    m = int(10 * tau / TS) + 20
    xs = np.ones((m, 3))
    xs[0] = 0.0
    xs[:, 1] *= -2.5  # linear: each axis its own amplitude
    y = drive(impl(SmcTdeParams(L=n * TS, tde_filter_tau=tau)), xs)
    k = np.arange(m)
    closed = 1.0 - np.exp(-k * TS / tau)
    np.testing.assert_allclose(y[:, 0], closed, rtol=0, atol=1e-12)
    np.testing.assert_allclose(y[:, 1], -2.5 * closed, rtol=0, atol=1e-12)
    np.testing.assert_allclose(y[:, 2], 1.0 - pole(tau) ** k, rtol=0, atol=1e-12)


@pytest.mark.parametrize("impl", IMPLS, ids=IDS)
@pytest.mark.parametrize("tau", [0.002, 0.01, 0.04])
@pytest.mark.parametrize("f_hz", [1.0, 10.0, 50.0, 166.0])
def test_frequency_response_matches_the_closed_form(impl, tau, f_hz):
    """Input e^{i w j Ts} (cos on one axis, sin on another): y_j = H e^{i w j Ts} + (1 - H) a^j with
    H = (1 - a) / (1 - a e^{-i w Ts}), the transient set by y_0 = x_0; checked at every sample."""
    a = pole(tau)
    w = 2.0 * math.pi * f_hz
    m = 400
    j = np.arange(m)
    xs = np.column_stack([np.cos(w * j * TS), np.sin(w * j * TS), 0.5 * np.cos(w * j * TS)])
    y = drive(impl(SmcTdeParams(tde_filter_tau=tau)), xs)
    H = (1.0 - a) / (1.0 - a * cmath.exp(-1j * w * TS))
    closed = H * np.exp(1j * w * j * TS) + (1.0 - H) * a**j
    np.testing.assert_allclose(y[:, 0], closed.real, rtol=0, atol=1e-12)
    np.testing.assert_allclose(y[:, 1], closed.imag, rtol=0, atol=1e-12)
    np.testing.assert_allclose(y[:, 2], 0.5 * closed.real, rtol=0, atol=1e-12)
    # The steady state's gain and phase are |H| and arg H (what docs/controller.md tabulates).
    steady = y[:, 0] + 1j * y[:, 1] - (1.0 - H) * a**j
    z = np.mean(steady * np.exp(-1j * w * j * TS))
    assert abs(abs(z) - abs(H)) < 1e-12 and abs(cmath.phase(z) - cmath.phase(H)) < 1e-11


def test_the_phase_lag_table_of_the_docs():
    """docs/controller.md: phase lag of the filter at 10 Hz (arg H) and its low-frequency delay
    a Ts / (1 - a) ~ tau - Ts/2, for tau = 10 ms at Ts = 3 ms."""
    a = pole(0.01)
    H = (1.0 - a) / (1.0 - a * cmath.exp(-2j * math.pi * 10.0 * TS))
    assert math.degrees(cmath.phase(H)) == pytest.approx(-27.0, abs=0.05)
    assert a * TS / (1.0 - a) == pytest.approx(0.01 - TS / 2, rel=0.01)


@pytest.mark.parametrize("impl", IMPLS, ids=IDS)
@pytest.mark.parametrize("n", [1, 2, 4])
def test_filtered_estimate_is_the_recurrence_on_the_raw_one(impl, n):
    """Same inputs and reported torques: filtered h_hat = a y + (1 - a) h_raw of the unfiltered
    controller, from its first estimate on; reset restarts the filter (no memory of before)."""
    tau = 0.008
    a, b = math.exp(-TS / tau), -math.expm1(-TS / tau)
    raw, filt = impl(SmcTdeParams(L=n * TS)), impl(SmcTdeParams(L=n * TS, tde_filter_tau=tau))
    rnd = random.Random(n)
    for _round in range(2):
        y = None
        for k in range(60):
            x1 = tuple(rnd.uniform(-0.5, 0.5) for _ in range(3))
            x2 = tuple(rnd.uniform(-2.0, 2.0) for _ in range(3))
            x2d_dot = tuple(rnd.uniform(-5.0, 5.0) for _ in range(3))
            raw.step(k * TS, x1, x2, Z, Z, x2d_dot)
            filt.step(k * TS, x1, x2, Z, Z, x2d_dot)
            tau_applied = tuple(rnd.uniform(-0.3, 0.3) for _ in range(3))
            raw.report_applied(tau_applied)
            filt.report_applied(tau_applied)
            if k < n:
                assert filt.h_hat == raw.h_hat == Z
                continue
            y = raw.h_hat if y is None else tuple(a * yi + b * xi for yi, xi in zip(y, raw.h_hat))
            assert filt.h_hat == y
        raw.reset()
        filt.reset()


# ------------------------------------------------------------------------- noise
def filtered_difference_noise(sigma: float, tau: float | None, Ts: float = TS) -> float:
    """Closed-form std of the filter's output for x_k = (nu_k - nu_{k-1}) / Ts, nu white of std
    sigma: (1 - a) (1 - z^-1) / (1 - a z^-1) has squared impulse-response sum 2 (1 - a)^2 / (1 + a)."""
    if tau is None:
        return math.sqrt(2.0) * sigma / Ts
    a = pole(tau, Ts)
    return sigma / Ts * (1.0 - a) * math.sqrt(2.0 / (1.0 + a))


@pytest.mark.parametrize("tau", [None, 0.005, 0.02])
def test_open_loop_noise_follows_the_closed_form(tau):
    """Rates that are pure white noise (x1 = 0, the torques reported as 0): h_hat's std is the
    closed form's (sqrt(2) sigma / Ts unfiltered), to the sampling error of 20000 samples."""
    sigma = 0.1
    ctl = SmcTdeController(SmcTdeParams(tde_filter_tau=tau))
    rng = np.random.default_rng(4)
    nu = rng.normal(0.0, sigma, (20000, 3))
    hh = np.empty_like(nu)
    for k, x2 in enumerate(nu.tolist()):
        ctl.step(k * TS, Z, x2, Z, Z, Z)
        ctl.report_applied(Z)
        hh[k] = ctl.h_hat
    std = hh[200:].std(axis=0)
    np.testing.assert_allclose(std, filtered_difference_noise(sigma, tau), rtol=0.03)


def closed_loop_noise(sigma: float, tau: float | None, *, T: float = 3.0, seed: int = 1,
                      h=(1.0, -0.8, 0.5)) -> dict[str, float]:
    """Regulation at level attitude on the pure-Python plant (tests/test_controller_closed_loop.py)
    under a constant unknown acceleration h [rad/s^2], gyro noise of std sigma [rad/s] on the body
    rates (p, q, r), converted to Euler rates with the measured angles as an autopilot does.

    Returns RMS values over t >= 1 s: h_hat - h per axis averaged [rad/s^2], the angle error [rad],
    the torque [N m].
    """
    from test_controller_closed_loop import J_NOM, rk4_hold

    p = SmcTdeParams(tde_filter_tau=tau)
    ctl = SmcTdeController(p)
    rng = np.random.default_rng(seed)
    ang, rate = [0.05, -0.05, 0.1], [0.0, 0.0, 0.0]
    n = int(round(T / TS))
    k0 = int(round(1.0 / TS))
    dh, err, tq = [], [], []
    for k in range(n):
        pqr = euler_to_body_rates(ang[0], ang[1], rate)
        noisy = [pqr[i] + sigma * float(rng.normal()) for i in range(3)]
        meas = body_to_euler_rates(ang[0], ang[1], noisy)
        u = ctl.step(k * TS, ang, meas, Z, Z, Z)
        if k >= k0:
            dh.append([ctl.h_hat[i] - h[i] for i in range(3)])
            err.append(ctl.e)
            tq.append(u)
        ang, rate = rk4_hold(ang, rate, u, J_NOM, lambda t: h, k * TS, TS)
    rms = lambda v: float(np.sqrt(np.mean(np.square(v))))  # noqa: E731
    return {"h_hat": rms(dh), "e": rms(err), "u": rms(tq)}


def test_closed_loop_gyro_noise_is_divided_by_the_filter():
    """At Ts = 3 ms with 0.1 rad/s of gyro noise (in flight), a 10 ms filter divides h_hat's noise
    by more than 3 and the attitude still holds (error well below 0.01 rad)."""
    raw = closed_loop_noise(0.1, None, T=2.0)
    filt = closed_loop_noise(0.1, 0.01, T=2.0)
    assert raw["h_hat"] > 3.0 * filt["h_hat"]
    assert filt["e"] < 0.01 and raw["e"] < 0.01


def main() -> None:
    """Print the noise tables of docs/controller.md."""
    taus = (None, 0.005, 0.01, 0.02, 0.05)
    print(f"Ts = {TS * 1e3:g} ms; RMS over t in [1, 3] s; sigma = gyro noise on p, q, r")
    print("| sigma [rad/s] | tau [ms] | open-loop std (closed form) [rad/s^2] | closed-loop RMS(h_hat - h) "
          "[rad/s^2] | RMS angle error [mrad] | RMS torque [N m] |")
    print("|---|---|---|---|---|---|")
    for sigma in (0.0, 0.01, 0.1):
        for tau in taus:
            r = closed_loop_noise(sigma, tau)
            t = "off" if tau is None else f"{tau * 1e3:g}"
            print(f"| {sigma:g} | {t} | {filtered_difference_noise(sigma, tau):.3g} | {r['h_hat']:.3g} | "
                  f"{r['e'] * 1e3:.3g} | {r['u']:.3g} |")


if __name__ == "__main__":
    sys.exit(main())

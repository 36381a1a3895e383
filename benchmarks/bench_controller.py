"""Per-step cost of SmcTdeController.step versus a naive numpy implementation of the same law.

    .venv/bin/python benchmarks/bench_controller.py [--steps 20000] [--repeats 7]

Each repeat times ``steps`` consecutive calls with time.perf_counter_ns over a
precomputed, varying input sequence (a tracking trajectory), and reports the
mean per step; the table shows the best and the median repeat, plus the median
of per-call times from one extra repeat timed call by call (that one includes
the ~0.1 us cost of perf_counter_ns itself). The numpy baseline (matrix form,
np.linalg.inv, np.cross, a deque for the TDE history) runs steps // 4 calls.
Not a test: numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import platform
import statistics
import sys
import time
from collections import deque
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402  (baseline only; the controller does not use numpy)

from trirotor_control import SmcTdeController, SmcTdeParams  # noqa: E402


class NaiveNumpySmcTde:
    """The same law, (9)-(15), written the obvious way with numpy 3x3 matrices."""

    def __init__(self, p: SmcTdeParams):
        self.p = p
        self.J = np.diag([p.Ix, p.Iy, p.Iz])
        self.lam = np.array(p.lam)
        self.K = np.array(p.K)
        self.hist: deque = deque(maxlen=p.n + 1)

    @staticmethod
    def W(x1):
        sf, cf, st, ct = np.sin(x1[0]), np.cos(x1[0]), np.sin(x1[1]), np.cos(x1[1])
        return np.array([[1.0, 0.0, -st], [0.0, cf, ct * sf], [0.0, -sf, ct * cf]])

    @staticmethod
    def Wdot(x1, x2):
        sf, cf, st, ct = np.sin(x1[0]), np.cos(x1[0]), np.sin(x1[1]), np.cos(x1[1])
        dp, dt = x2[0], x2[1]
        return np.array(
            [[0.0, 0.0, -ct * dt], [0.0, -sf * dp, -st * dt * sf + ct * cf * dp], [0.0, -cf * dp, -st * dt * cf - ct * sf * dp]]
        )

    def fg(self, x1, x2):
        W = self.W(x1)
        om = W @ x2
        g = np.linalg.inv(self.J @ W)
        f = -g @ (self.J @ self.Wdot(x1, x2) @ x2 + np.cross(om, self.J @ om))
        return f, g

    def step(self, t, x1, x2, x1d, x2d, x2d_dot):
        p = self.p
        x1 = np.asarray(x1, dtype=float)
        x2 = np.asarray(x2, dtype=float)
        e = x1 - np.asarray(x1d)
        ed = x2 - np.asarray(x2d)
        S = ed + self.lam * e
        hh = np.zeros(3)
        n = p.n
        if p.use_tde and len(self.hist) >= n:
            x1o, x2o, uo = self.hist[-n]
            x2n = self.hist[-n + 1][1] if n > 1 else x2
            fo, go = self.fg(x1o, x2o)
            hh = (x2n - x2o) / p.Ts - fo - go @ uo
        if p.switching == "sign":
            sw = np.sign(S)
        elif p.switching == "sat":
            sw = np.clip(S / p.phi_b, -1.0, 1.0)
        else:
            sw = np.tanh(S / p.phi_b)
        f, g = self.fg(x1, x2)
        ginv = np.linalg.inv(g)
        u = ginv @ (np.asarray(x2d_dot) - self.lam * ed - f - hh - self.K * sw)
        self.hist.append((x1, x2, u))
        return u


def make_inputs(p: SmcTdeParams, steps: int):
    """A varying, realistic input sequence (tracking trajectory plus small offsets)."""
    amp = (0.17, -0.17, 0.52)
    out = []
    for k in range(steps):
        t = k * p.Ts
        s, c = math.sin(math.pi * t), math.cos(math.pi * t)
        x1d = tuple(a * s for a in amp)
        x2d = tuple(a * math.pi * c for a in amp)
        x2dd = tuple(-a * math.pi**2 * s for a in amp)
        x1 = tuple(v + 0.01 * math.sin(7.0 * t + i) for i, v in enumerate(x1d))
        x2 = tuple(v + 0.05 * math.cos(5.0 * t + i) for i, v in enumerate(x2d))
        out.append((t, x1, x2, x1d, x2d, x2dd))
    return out


def time_block(make_ctl, inputs):
    """Mean ns per step of one repeat (a fresh controller, the loop timed as a whole)."""
    step = make_ctl().step
    gc.disable()
    try:
        t0 = time.perf_counter_ns()
        for t, x1, x2, x1d, x2d, x2dd in inputs:
            step(t, x1, x2, x1d, x2d, x2dd)
        t1 = time.perf_counter_ns()
    finally:
        gc.enable()
    return (t1 - t0) / len(inputs)


def time_each(make_ctl, inputs):
    """Median ns of individually timed calls (includes one perf_counter_ns call)."""
    step = make_ctl().step
    clock = time.perf_counter_ns
    samples = []
    app = samples.append
    gc.disable()
    try:
        for t, x1, x2, x1d, x2d, x2dd in inputs:
            t0 = clock()
            step(t, x1, x2, x1d, x2d, x2dd)
            app(clock() - t0)
    finally:
        gc.enable()
    return statistics.median(samples)


def loop_overhead(inputs):
    def nop(t, x1, x2, x1d, x2d, x2dd):
        return None

    gc.disable()
    try:
        t0 = time.perf_counter_ns()
        for t, x1, x2, x1d, x2d, x2dd in inputs:
            nop(t, x1, x2, x1d, x2d, x2dd)
        t1 = time.perf_counter_ns()
    finally:
        gc.enable()
    return (t1 - t0) / len(inputs)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=7)
    a = ap.parse_args(argv)

    cases = [
        ("sign, L=Ts", SmcTdeParams()),
        ("tanh, L=Ts", SmcTdeParams(switching="tanh", phi_b=0.05)),
        ("sign, L=2Ts", SmcTdeParams(L=0.006)),
        ("sat, L=Ts", SmcTdeParams(switching="sat", phi_b=0.05)),
    ]
    print(f"python {platform.python_version()} ({platform.python_implementation()}), numpy {np.__version__}, "
          f"{os.cpu_count()} CPUs, {platform.machine()}")
    print(f"{a.steps} steps x {a.repeats} repeats (numpy baseline: {a.steps // 4} steps)\n")
    hdr = f"{'case':<12} {'impl':<14} {'best us':>9} {'median us':>10} {'per-call median us':>19} {'speed-up':>9}"
    print(hdr)
    print("-" * len(hdr))
    for name, p in cases:
        inputs = make_inputs(p, a.steps)
        np_inputs = inputs[: max(1, a.steps // 4)]
        rows = {}
        for impl, make, inp in (
            ("SmcTdeController", lambda p=p: SmcTdeController(p), inputs),
            ("naive numpy", lambda p=p: NaiveNumpySmcTde(p), np_inputs),
        ):
            runs = [time_block(make, inp) for _ in range(a.repeats)]
            rows[impl] = (min(runs), statistics.median(runs), time_each(make, inp))
        fast_med = rows["SmcTdeController"][1]
        for impl, (best, med, each) in rows.items():
            speed = "" if impl == "SmcTdeController" else f"{med / fast_med:8.1f}x"
            print(f"{name:<12} {impl:<14} {best / 1e3:9.2f} {med / 1e3:10.2f} {each / 1e3:19.2f} {speed:>9}")
    print(f"\nempty-loop overhead (call of a no-op with the same 6 arguments): {loop_overhead(inputs) / 1e3:.2f} us/step "
          "(included above)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

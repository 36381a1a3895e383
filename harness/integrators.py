"""Integrators of the plant between two samples, behind one interface: ``advance(k, t, x) -> x``.

``advance`` takes the state x(t_k) at t = t_k = k Ts (a list of 6 floats) and returns x(t_k + Ts),
with the actuator inputs the FMU holds (set by the sample loop) and the disturbance inputs at each
stage. Implementations:

- :class:`Rk4`: classic fixed-step RK4 with ``substeps`` equal steps per Ts (the default);
- :class:`Adaptive`: scipy's DOP853 with the scenario's rtol/atol, for checking.

- :class:`FmuStep`: the FMU's own Co-Simulation step over each Ts.
"""

from __future__ import annotations

import math
from typing import Callable, Protocol, Sequence

from trirotor.plant import NonFiniteState
from trirotor.schedule import InputSchedule

Derivs = Callable[..., list[float]]
Completed = Callable[[float, Sequence[float]], None]


class Integrator(Protocol):
    def advance(self, k: int, t: float, x: list[float]) -> list[float]: ...


class Rk4:
    """Fixed-step RK4, ``m`` steps of h = Ts/m per sample interval.

    Stage times and disturbance values come from the schedule's stage grid t_i = i h/2. After the
    first stage of a run, the FMU already holds the time and disturbances of each step's first
    stage (the previous call was the last stage of the previous step, at the same time), and the
    third stage shares the second's time: neither is set again (14 instead of 21 FMI calls a sample).
    """

    def __init__(self, derivs: Derivs, Ts: float, m: int, schedule: InputSchedule,
                 completed: Completed | None = None) -> None:
        self.advance = self._make(derivs, Ts, m, schedule.stage_values if schedule.varying else None,
                                  completed)

    @staticmethod
    def _make(derivs: Derivs, Ts: float, m: int, stages, completed: Completed | None):
        h = Ts / m
        h2, h6 = 0.5 * h, h / 6.0
        no_stages = [None] * 3
        fresh = False  # True once the FMU holds the time and inputs of the current stage

        def advance(k: int, t: float, x: list[float]) -> list[float]:
            # The hot path, called once a sample: the six state components are written out
            # (the same operations in the same order as x + h/2 k1 ... per component).
            nonlocal fresh
            for j in range(m):
                t0 = t + j * h
                i0 = 2 * (m * k + j)
                s0, s1, s2 = stages[i0:i0 + 3] if stages else no_stages
                x0, x1, x2, x3, x4, x5 = x
                a0, a1, a2, a3, a4, a5 = derivs(t0, x, s0, fresh)
                fresh = True
                b0, b1, b2, b3, b4, b5 = derivs(t0 + h2, [x0 + h2 * a0, x1 + h2 * a1, x2 + h2 * a2,
                                                               x3 + h2 * a3, x4 + h2 * a4, x5 + h2 * a5], s1)
                c0, c1, c2, c3, c4, c5 = derivs(t0 + h2, [x0 + h2 * b0, x1 + h2 * b1, x2 + h2 * b2,
                                                          x3 + h2 * b3, x4 + h2 * b4, x5 + h2 * b5], s1, True)
                d0, d1, d2, d3, d4, d5 = derivs(t0 + h, [x0 + h * c0, x1 + h * c1, x2 + h * c2,
                                                         x3 + h * c3, x4 + h * c4, x5 + h * c5], s2)
                x = [x0 + h6 * (a0 + 2.0 * (b0 + c0) + d0), x1 + h6 * (a1 + 2.0 * (b1 + c1) + d1),
                     x2 + h6 * (a2 + 2.0 * (b2 + c2) + d2), x3 + h6 * (a3 + 2.0 * (b3 + c3) + d3),
                     x4 + h6 * (a4 + 2.0 * (b4 + c4) + d4), x5 + h6 * (a5 + 2.0 * (b5 + c5) + d5)]
                if completed is not None:
                    completed(t0 + h, x)
            return x

        return advance


class Adaptive:
    """scipy's DOP853 over each sample interval, disturbances evaluated exactly at each stage."""

    def __init__(self, derivs: Derivs, Ts: float, schedule: InputSchedule, rtol: float, atol: float,
                 completed: Completed | None = None) -> None:
        self._derivs, self._Ts, self._rtol, self._atol = derivs, Ts, rtol, atol
        self._signals = [schedule.signals[n] for n in schedule.varying]
        self._completed = completed

    def advance(self, k: int, t: float, x: list[float]) -> list[float]:
        from scipy.integrate import solve_ivp

        sigs, derivs = self._signals, self._derivs

        def rhs(tt: float, y) -> list[float]:
            return derivs(tt, y.tolist(), tuple(s.value(tt) for s in sigs))

        sol = solve_ivp(rhs, (t, t + self._Ts), x, method="DOP853", rtol=self._rtol, atol=self._atol)
        if not sol.success:
            raise NonFiniteState(f"scipy integration failed at t={t:.6g} s: {sol.message}")
        x = [float(v) for v in sol.y[:, -1]]
        if self._completed is not None:
            self._completed(t + self._Ts, x)
        return x


class FmuStep:
    """The FMU's Co-Simulation step from t_k to t_k + Ts: the disturbances are set at t_k with
    their first derivatives (used where the FMU interpolates inputs, FMI 2.0; else held over the
    step), the thrusts the loop set are held, and the state is read back after the step."""

    def __init__(self, step: Callable[..., None], states: Callable[[], list[float]], Ts: float,
                 schedule: InputSchedule) -> None:
        import numpy as np

        self._step, self._states, self._Ts = step, states, Ts
        n = len(schedule.x1d)
        t = np.arange(n) * Ts
        self._values = schedule.stage_values[::2] if schedule.varying else [()] * n
        cols = [schedule.signals[name].sample_derivs(t)[1] for name in schedule.varying]
        self._slopes = list(zip(*[c.tolist() for c in cols])) if cols else [()] * n

    def advance(self, k: int, t: float, x: list[float]) -> list[float]:
        self._step(t, self._Ts, self._values[k], self._slopes[k])
        x = self._states()
        if not all(map(math.isfinite, x)):
            raise NonFiniteState(f"the state became non-finite at t={t + self._Ts:.6g} s")
        return x

"""Integrators of the plant between two samples, behind one interface: ``advance(k, t, x) -> x``.

``advance`` takes the state x(t_k) at t = t_k = k Ts (a list of 6 floats) and returns x(t_k + Ts),
with the actuator inputs the FMU holds (set by the sample loop) and the disturbance inputs at each
stage. Implementations:

- :class:`Rk4`: classic fixed-step RK4 with ``substeps`` equal steps per Ts (the default);
- :class:`Adaptive`: scipy's DOP853 with the scenario's rtol/atol, for checking.

- :class:`FmuStep`: the FMU's own Co-Simulation step over each Ts.
"""

from __future__ import annotations

import functools
import math
import textwrap
from typing import Callable, Protocol, Sequence

from trirotor.fmi.plant import NonFiniteState
from trirotor.sim.schedule import InputSchedule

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
                 completed: Completed | None = None, nx: int = 6) -> None:
        self.nx = nx  # the states advance takes and returns (the first nx of the plant's)
        self.advance = self._make(derivs, Ts, m, schedule.stage_values if schedule.varying else None,
                                  completed, nx)

    @staticmethod
    def _make(derivs: Derivs, Ts: float, m: int, stages, completed: Completed | None, nx: int):
        """``advance`` with the nx state components written out: the hot path, called once a sample,
        where a list comprehension over zip costs a quarter of the loop's time. The source is made
        per (nx, m == 1, completed given, inputs varying) (the same operations, in the same order,
        as the textbook per-component RK4): with one substep there is no loop over substeps, without
        a completed call no test for it, without varying inputs no stage lookup. The stages call
        ``derivs.at(t, values, x0, ...)`` and, where time and inputs are those of the previous
        call, ``derivs.same(t, x0, ...)``: the stage state passes as floats, no list is built; a
        derivative function without them is called through adapters that build the list."""
        same_time = getattr(derivs, "same_time", None) or (lambda t, x: derivs(t, x, None, True))
        at = getattr(derivs, "at", None) or (lambda t, values, *x: derivs(t, list(x), values))
        same = getattr(derivs, "same", None) or (lambda t, *x: same_time(t, list(x)))
        code = _rk4_code(nx, m == 1, completed is not None, stages is not None)
        scope = {"at": at, "same": same, "h": Ts / m, "h2": 0.5 * (Ts / m), "h6": (Ts / m) / 6.0,
                 "m": m, "stages": stages, "completed": completed}
        exec(code, scope)  # noqa: S102 - our own generated source, see _rk4_source
        # Out of its own globals: no reference cycle, so the run's stage list goes with the
        # integrator by reference counting (in a cycle it waited for the collector, off in the loop).
        return scope.pop("make")()


@functools.lru_cache(maxsize=None)
def _rk4_code(nx: int, one_substep: bool, with_completed: bool, with_stages: bool):
    """:func:`_rk4_source` compiled, once per process for each variant (a compile per run cost
    about 1 % of a paper_tracking run)."""
    return compile(_rk4_source(nx, one_substep, with_completed, with_stages), f"<rk4 nx={nx}>", "exec")


def _rk4_source(nx: int, one_substep: bool = False, with_completed: bool = True, with_stages: bool = True) -> str:
    """Source of ``make() -> advance(k, t, x)`` for nx states (compiled once: :func:`_rk4_code`)."""
    xs = ", ".join(f"x{i}" for i in range(nx))

    def state(prev: str, coef: str) -> str:
        return ", ".join(f"x{i} + {coef} * {prev}{i}" for i in range(nx))

    a = ", ".join(f"a{i}" for i in range(nx))
    b = ", ".join(f"b{i}" for i in range(nx))
    c = ", ".join(f"c{i}" for i in range(nx))
    d = ", ".join(f"d{i}" for i in range(nx))
    new = "[" + ", ".join(f"x{i} + h6 * (a{i} + 2.0 * (b{i} + c{i}) + d{i})" for i in range(nx)) + "]"
    s0, s1, s2 = ("s0", "s1", "s2") if with_stages else ("None", "None", "None")
    body = ("""\
t0 = t + j * h
i0 = 2 * (m * k + j)
s0, s1, s2 = stages[i0:i0 + 3]
""" if with_stages else "t0 = t + j * h\n") + f"""\
{xs}, = x
if fresh:
    {a}, = same(t0, {xs})
else:
    {a}, = at(t0, {s0}, {xs})
    fresh = True
t2 = t0 + h2
{b}, = at(t2, {s1}, {state("a", "h2")})
{c}, = same(t2, {state("b", "h2")})
{d}, = at(t0 + h, {s2}, {state("c", "h")})
x = {new}
""" + ("completed(t0 + h, x)\n" if with_completed else "")
    loop = "j = 0\n" + textwrap.indent(body, "        ") if one_substep else \
        "for j in range(m):\n" + textwrap.indent(body, "            ")
    return f"""
def make():
    fresh = False

    def advance(k, t, x):
        nonlocal fresh
        {loop}
        return x

    return advance
"""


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

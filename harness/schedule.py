"""The input schedule of a run: references and disturbances, precomputed on the integrator's grid.

References (value, first and second derivative) are needed at the samples t_k = k Ts only; the
disturbance inputs are continuous-time signals that the RK4 integrator evaluates at every stage,
t_i = i h / 2 with h = Ts / substeps. Both are sampled once per run with vectorised numpy, then
handed to the sample loop as lists of tuples (a Python loop indexes those faster than arrays).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trirotor.scenario import AXES, DISTURBANCE_INPUTS, Scenario
from trirotor.signals import BuildContext, Signal


class InputError(RuntimeError):
    """An input signal is not finite where the integrator evaluates it."""


@dataclass(frozen=True)
class InputSchedule:
    """What the sample loop reads; per-sample lists have n_samples + 1 entries."""

    x1d: list[tuple[float, float, float]]  # reference angles [rad]
    x2d: list[tuple[float, float, float]]  # reference rates [rad/s]
    x2d_dot: list[tuple[float, float, float]]  # reference accelerations [rad/s^2]
    at_samples: list[tuple[float, ...]]  # every disturbance input at t_k, in DISTURBANCE_INPUTS order
    constant: dict[str, float]  # disturbance inputs that never change, set once
    varying: tuple[str, ...]  # the other disturbance inputs, set at every stage
    stage_values: list[tuple[float, ...]]  # the varying inputs at t_i = i h / 2
    signals: dict[str, Signal]  # every disturbance signal, for solvers with their own stages


def _references(sc: Scenario, ctx: BuildContext, t_grid: np.ndarray) -> np.ndarray:
    ref = np.zeros((3, 3, len(t_grid)))  # [derivative order, axis, k]
    for i, axis in enumerate(AXES):
        spec = sc.reference.get(axis)
        if spec is not None:
            v, dv, ddv = spec.build(ctx).sample_derivs(t_grid)
            ref[0, i], ref[1, i], ref[2, i] = v, dv, ddv
    return ref


def build_schedule(sc: Scenario, substeps: int) -> InputSchedule:
    """Sample the scenario's references and disturbances for a run with ``substeps`` RK4 steps per Ts."""
    N, Ts = sc.n_samples, sc.Ts
    ctx = BuildContext(base_dir=sc.base_dir, duration=sc.duration + Ts)
    ref = _references(sc, ctx, np.arange(N + 1) * Ts)
    signals = {name: spec.build(ctx) for name, spec in sc.disturbance.items()}
    varying = tuple(n for n in DISTURBANCE_INPUTS if n in signals and not signals[n].is_constant)
    constant = {n: s.value(0.0) for n, s in signals.items() if s.is_constant}
    stage_t = np.arange(2 * substeps * N + 1) * (Ts / substeps / 2)
    cols = {n: signals[n].sample(stage_t) for n in signals if n in varying or n in constant}
    for name, col in cols.items():  # parse_scenario checked the samples; this, every stage
        if not np.all(np.isfinite(col)):
            i = int(np.nonzero(~np.isfinite(col))[0][0])
            raise InputError(f"disturbance.{name} is not finite at t = {stage_t[i]:.6g} s")
    at_samples = np.zeros((N + 1, len(DISTURBANCE_INPUTS)))
    for j, n in enumerate(DISTURBANCE_INPUTS):
        if n in cols:
            at_samples[:, j] = cols[n][:: 2 * substeps]
    stage_values = list(zip(*[cols[n].tolist() for n in varying])) if varying else []
    return InputSchedule(
        x1d=list(zip(*ref[0].tolist())), x2d=list(zip(*ref[1].tolist())), x2d_dot=list(zip(*ref[2].tolist())),
        at_samples=[tuple(r) for r in at_samples.tolist()], constant=constant, varying=varying,
        stage_values=stage_values, signals=signals,
    )

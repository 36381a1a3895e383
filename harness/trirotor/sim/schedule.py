"""The input schedule of a run: references and disturbances, precomputed on the integrator's grid.

References (value, first and second derivative) are needed at the samples t_k = k Ts only; the
disturbance inputs are continuous-time signals that the RK4 integrator evaluates at every stage,
t_i = i h / 2 with h = Ts / substeps. Both are sampled once per run with vectorised numpy
(:func:`sample_inputs`: arrays, which the native engine reads), then handed to the Python sample
loop as lists of tuples (:func:`build_schedule`: a Python loop indexes those faster than arrays).
"""

from __future__ import annotations

import functools
import struct
from dataclasses import dataclass

import numpy as np

from trirotor.spec.scenario import AXES, DISTURBANCE_INPUTS, Scenario
from trirotor.spec.signals import BuildContext, Signal


class InputError(RuntimeError):
    """An input signal is not finite where the integrator evaluates it."""


@dataclass(frozen=True)
class SampledInputs:
    """The schedule as C-contiguous float64 arrays (the native engine reads these directly)."""

    x1d: np.ndarray  # (n_samples + 1, 3) reference angles [rad]
    x2d: np.ndarray  # (n_samples + 1, 3) reference rates [rad/s]
    x2d_dot: np.ndarray  # (n_samples + 1, 3) reference accelerations [rad/s^2]
    at_samples: np.ndarray  # (n_samples + 1, 6) every disturbance input at t_k, DISTURBANCE_INPUTS order
    constant: dict[str, float]  # disturbance inputs that never change, set once
    varying: tuple[str, ...]  # the other disturbance inputs, set at every stage
    stage_values: np.ndarray  # (2 substeps n_samples + 1, len(varying)) the varying inputs at t_i = i h / 2
    signals: dict[str, Signal]  # every disturbance signal, for solvers with their own stages


@dataclass(frozen=True)
class InputSchedule:
    """What the Python sample loop reads; per-sample lists have n_samples + 1 entries (the same
    doubles as :class:`SampledInputs`, as lists of tuples)."""

    x1d: list[tuple[float, float, float]]  # reference angles [rad]
    x2d: list[tuple[float, float, float]]  # reference rates [rad/s]
    x2d_dot: list[tuple[float, float, float]]  # reference accelerations [rad/s^2]
    constant: dict[str, float]  # disturbance inputs that never change, set once
    varying: tuple[str, ...]  # the other disturbance inputs, set at every stage
    stage_values: list[tuple[float, ...]]  # the varying inputs at t_i = i h / 2
    signals: dict[str, Signal]  # every disturbance signal, for solvers with their own stages
    sampled: SampledInputs | None = None  # the arrays these lists were made from (the same doubles)

    @functools.cached_property
    def at_samples(self) -> list[tuple[float, ...]]:
        """Every disturbance input at t_k, in DISTURBANCE_INPUTS order (made when first asked for:
        the sample loop records the disturbances from :attr:`sampled` instead)."""
        return _tuples(self.sampled.at_samples)


def _references(sc: Scenario, ctx: BuildContext, t_grid: np.ndarray) -> np.ndarray:
    """(3, n, 3): reference value, rate and acceleration, each (n, 3) C-contiguous [k, axis]."""
    ref = np.zeros((3, len(t_grid), 3))  # [derivative order, k, axis]
    for i, axis in enumerate(AXES):
        spec = sc.reference.get(axis)
        if spec is not None:
            v, dv, ddv = spec.build(ctx).sample_derivs(t_grid)
            ref[0, :, i], ref[1, :, i], ref[2, :, i] = v, dv, ddv
    return ref


def sample_inputs(sc: Scenario, substeps: int) -> SampledInputs:
    """Sample the scenario's references and disturbances for a run with ``substeps`` RK4 steps
    per Ts; InputError when a disturbance is not finite at a stage."""
    N, Ts = sc.n_samples, sc.Ts
    ctx = BuildContext(base_dir=sc.base_dir, duration=sc.duration + Ts)
    ref = _references(sc, ctx, np.arange(N + 1) * Ts)
    signals = {name: spec.build(ctx) for name, spec in sc.disturbance.items()}
    varying = tuple(n for n in DISTURBANCE_INPUTS if n in signals and not signals[n].is_constant)
    constant = {n: s.value(0.0) for n, s in signals.items() if s.is_constant}
    stage_t = np.arange(2 * substeps * N + 1) * (Ts / substeps / 2)
    stage_values = np.empty((len(stage_t), len(varying)))
    at_samples = np.zeros((N + 1, len(DISTURBANCE_INPUTS)))
    for n, sig in signals.items():
        col = sig.sample(stage_t)
        if not np.all(np.isfinite(col)):  # parse_scenario checked the samples; this, every stage
            i = int(np.nonzero(~np.isfinite(col))[0][0])
            raise InputError(f"disturbance.{n} is not finite at t = {stage_t[i]:.6g} s")
        at_samples[:, DISTURBANCE_INPUTS.index(n)] = col[:: 2 * substeps]
        if n in varying:
            stage_values[:, varying.index(n)] = col
    return SampledInputs(ref[0], ref[1], ref[2], at_samples, constant, varying, stage_values, signals)


def build_schedule(sc: Scenario, substeps: int) -> InputSchedule:
    """:func:`sample_inputs` as the lists of tuples the Python sample loop indexes."""
    s = sample_inputs(sc, substeps)
    return InputSchedule(
        x1d=_tuples(s.x1d), x2d=_tuples(s.x2d), x2d_dot=_tuples(s.x2d_dot), constant=s.constant, varying=s.varying,
        stage_values=_tuples(s.stage_values) if s.varying else [], signals=s.signals, sampled=s,
    )


def _tuples(a: np.ndarray) -> list[tuple[float, ...]]:
    """The rows of a 2-D array as tuples of floats: struct reads each row's doubles from the
    array's buffer in C (the same doubles; a fifth faster than zip over the columns' lists, twice
    as fast as tuple() of each row's list)."""
    if a.shape[1] == 0:
        return [()] * a.shape[0]
    return list(struct.iter_unpack(f"{a.shape[1]}d", np.ascontiguousarray(a, dtype=np.float64)))

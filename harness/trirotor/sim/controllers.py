"""The controller in the loop: whatever the scenario names, seen through one small interface.

:func:`make_controller` returns a :class:`LoopController`: ``step`` (the controller's own step),
``report_applied``, ``output`` ("torque" or "thrust"), ``allocate`` (torques -> thrusts with the
controller's nominal geometry, for thrust actuation), and the telemetry the recorder writes:
``telemetry()`` gives (h_hat, S) as six floats, NaN where the controller has no such quantity, and
``extra()`` the values of any further names the controller declares (columns ``<name>_<axis>``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import attrgetter
from typing import Any, Callable

from trirotor_control import SmcTdeController, torques_to_thrusts
from trirotor_control._build import CBuildError
from trirotor_control.c_binding import CSmcTdeController
from trirotor.fmi.controller_fmu import ControllerFmuMappingError, FmuController, ensure_controller_fmu
from trirotor.errors import EXIT_BUILD, BadInput, TrirotorError
from trirotor.spec.plugins import build_controller
from trirotor.spec.scenario import (
    AXES, FmuControllerSpec, NoControlSpec, PythonControllerSpec, Scenario, SmcTdeSpec, smc_tde_params,
)

_NAN3 = (math.nan, math.nan, math.nan)
#: Telemetry with columns of their own in every run (timeseries.csv); others are appended.
BUILTIN_TELEMETRY = ("h_hat", "S")


class ControllerBuildFailed(TrirotorError):
    """The C controller library could not be compiled (exit code 3, like the FMU)."""

    exit_code = EXIT_BUILD


class ControllerFailed(RuntimeError):
    """The controller raised inside ``step`` or ``report_applied``: the run ends (controller-error)."""


class _ZeroController:
    """Zero torque (controller type 'none')."""

    output = "torque"
    telemetry = ()

    def step(self, t, x1, x2, x1d, x2d, x2d_dot):
        return (0.0, 0.0, 0.0)

    def report_applied(self, tau) -> None:
        pass

    def reset(self) -> None:
        pass


@dataclass(frozen=True)
class LoopController:
    """What the sample loop needs of a controller (see the module docstring)."""

    impl: Any
    step: Callable[..., tuple[float, float, float]]
    report_applied: Callable[[Any], None]
    output: str
    allocate: Callable[[tuple[float, float, float]], tuple[float, float, float]]
    telemetry: Callable[[], tuple[float, ...]]
    extra: Callable[[], tuple[float, ...]] | None
    extra_names: tuple[str, ...]

    @property
    def extra_columns(self) -> tuple[str, ...]:
        return tuple(f"{n}_{a}" for n in self.extra_names for a in AXES)


def _telemetry_reader(impl: Any, names: tuple[str, ...]) -> Callable[[], tuple[float, ...]]:
    """(h_hat, S) as 6 floats; a quantity the controller does not declare is NaN (no data)."""
    if all(n in names for n in BUILTIN_TELEMETRY):
        get = attrgetter(*BUILTIN_TELEMETRY)

        def both() -> tuple[float, ...]:
            h, s = get(impl)
            return (*h, *s)

        return both
    have = [n in names for n in BUILTIN_TELEMETRY]

    def some() -> tuple[float, ...]:
        out: tuple[float, ...] = ()
        for n, ok in zip(BUILTIN_TELEMETRY, have):
            out += tuple(getattr(impl, n)) if ok else _NAN3
        return out

    return some


def _extra_reader(impl: Any, names: tuple[str, ...]) -> Callable[[], tuple[float, ...]] | None:
    if not names:
        return None
    get = attrgetter(*names)

    def extra() -> tuple[float, ...]:
        vals = get(impl)
        return tuple(v for triple in (vals if len(names) > 1 else (vals,)) for v in triple)

    return extra


def _implementation(sc: Scenario) -> tuple[Any, tuple[str, ...]]:
    spec = sc.controller
    if isinstance(spec, SmcTdeSpec):
        if spec.implementation == "c":
            try:  # compiled once into the build folder, then loaded from the cache
                return CSmcTdeController(smc_tde_params(sc)), BUILTIN_TELEMETRY
            except CBuildError as exc:
                raise ControllerBuildFailed(f"could not build the C controller: {exc}") from None
        return SmcTdeController(smc_tde_params(sc)), BUILTIN_TELEMETRY
    if isinstance(spec, NoControlSpec):
        return _ZeroController(), ()
    if isinstance(spec, FmuControllerSpec):
        try:
            path = ensure_controller_fmu(spec.fmi_version) if spec.path is None else sc.base_dir / spec.path
        except Exception as exc:  # noqa: BLE001 - the compiler, an unwritable build folder
            raise ControllerBuildFailed(f"could not build the controller FMU: {exc}") from None
        try:
            impl = FmuController(path, Ts=sc.Ts, params=spec.params, mapping=spec.mapping)
        except ControllerFmuMappingError as exc:
            field = "params" if str(exc).startswith("params:") else "mapping"
            raise BadInput(f"{sc.name}: controller.{field}: {exc}") from None
        return impl, tuple(impl.telemetry)
    assert isinstance(spec, PythonControllerSpec)
    impl = build_controller(spec.class_, spec.params, sc.Ts, sc.base_dir)
    return impl, tuple(getattr(impl, "telemetry", ()))


def make_controller(sc: Scenario) -> LoopController:
    """Build the controller a scenario names (its parameters and class were checked at load)."""
    impl, names = _implementation(sc)
    nom = getattr(sc.controller, "nominal", None)
    geometry = (nom.l1, nom.l2, nom.l3, nom.alpha) if nom is not None else None

    def allocate(tau: tuple[float, float, float]) -> tuple[float, float, float]:
        return torques_to_thrusts(tau, *geometry)

    if geometry is None:  # controller 'none': zero torque is zero thrust
        def allocate(tau: tuple[float, float, float]) -> tuple[float, float, float]:
            return (0.0, 0.0, 0.0)

    extra_names = tuple(n for n in names if n not in BUILTIN_TELEMETRY)
    return LoopController(
        impl=impl, step=impl.step, report_applied=impl.report_applied,
        output=getattr(impl, "output", "torque"), allocate=allocate,
        telemetry=_telemetry_reader(impl, names), extra=_extra_reader(impl, extra_names),
        extra_names=extra_names,
    )

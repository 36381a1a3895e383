"""The controller in the loop: whatever the scenario names, seen through one small interface.

:func:`make_controller` returns a :class:`LoopController`: ``step`` (the controller's own step),
``report_applied``, ``output`` ("torque" or "thrust"), ``allocate`` (torques -> thrusts with the
controller's nominal geometry, for thrust actuation), and the telemetry the recorder writes:
``telemetry()`` gives (h_hat, S) as six floats, NaN where the controller has no such quantity, and
``extra()`` the values of any further names the controller declares (columns ``<name>_<axis>``).

Code we do not own (a Python plugin, a controller FMU) is seen through checked wrappers: whatever
its ``step``, ``report_applied`` or telemetry raises but KeyboardInterrupt (SystemExit included),
and a command or telemetry value that is not three real numbers (finite, within MAX_COMMAND), ends
the run as ``controller-error`` (:class:`ControllerFailed`) before the sample's row is recorded.
:func:`sliding_law` gives what bound (17) needs of the controller (the scenario's smc_tde, a
plugin's ``sliding_law`` declaration, a controller FMU's K, lam, delay_samples parameters).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import sys
from pathlib import Path
from dataclasses import dataclass
from operator import attrgetter
from typing import Any, Callable

from trirotor_control import SmcTdeController, torques_to_thrusts
from trirotor_control.allocation import torques_to_thrusts_map
from trirotor_control.cbuild import CBuildError
from trirotor_control.c_binding import CSmcTdeController
from trirotor.fmi.controller_fmu import ControllerFmuMappingError, FmuController, ensure_controller_fmu
from trirotor.errors import EXIT_BUILD, BadInput, TrirotorError
from trirotor.spec.plugins import (
    MAX_COMMAND, PluginError, SlidingLaw, build_controller, check_command, check_telemetry, plugin_files,
    sliding_law_of,
)
from trirotor.spec.scenario import (
    AXES, FmuControllerSpec, NoControlSpec, PythonControllerSpec, Scenario, SmcTdeSpec, files_read, smc_tde_params,
    tde_delay,
)

_NAN3 = (math.nan, math.nan, math.nan)
#: Telemetry with columns of their own in every run (timeseries.csv); others are appended.
BUILTIN_TELEMETRY = ("h_hat", "S")


class ControllerBuildFailed(TrirotorError):
    """The C controller library could not be compiled (exit code 3, like the FMU)."""

    exit_code = EXIT_BUILD


class ControllerFailed(RuntimeError):
    """The controller raised inside ``step`` or ``report_applied``: the run ends (controller-error)."""


#: How many forks this process descends from (counted in each child): a process that a plugin
#: forked and that returns into the harness would run the rest of the scenario a second time, print
#: a second verdict and write into the same results under the parent's lock.
_FORKS = [0]
if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=lambda: _FORKS.__setitem__(0, _FORKS[0] + 1))


def _stop_forked_child(forks: int, what: str) -> None:
    """In a child that plugin code forked (and that came back here), end the child at once."""
    if _FORKS[0] != forks:
        with contextlib.suppress(Exception):
            print(f"trirotor: a process forked in the controller's {what} returned into the harness "
                  f"(pid {os.getpid()}); it ends here, the run goes on in its parent", file=sys.stderr, flush=True)
        os._exit(70)


def _failure(what: str, exc: BaseException) -> ControllerFailed:
    if isinstance(exc, SystemExit):
        return ControllerFailed(f"{what} called sys.exit({exc.code!r}) (SystemExit): a controller must not "
                                "exit the harness")
    return ControllerFailed(f"{what}: {type(exc).__name__}: {exc}")


def checked_step(raw: Callable[..., Any]) -> Callable[..., tuple[float, float, float]]:
    """``raw`` (a controller's step) with its failures and its return value checked: three real
    numbers, finite and at most MAX_COMMAND in magnitude (:func:`trirotor.spec.plugins.check_command`)."""
    M = MAX_COMMAND
    forks = _FORKS[0]

    def step(t, x1, x2, x1d, x2d, x2d_dot):
        try:
            u = raw(t, x1, x2, x1d, x2d, x2d_dot)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - code we do not own, SystemExit included
            _stop_forked_child(forks, "step")
            raise _failure(f"step (t = {t:.6g} s)", exc) from None
        if _FORKS[0] != forks:
            _stop_forked_child(forks, "step")
        if type(u) is tuple and len(u) == 3:  # the common case, checked without a call
            a, b, c = u
            if type(a) is float and type(b) is float and type(c) is float and -M <= a <= M and \
                    -M <= b <= M and -M <= c <= M:
                return u
        try:
            return check_command(u)
        except ValueError as exc:
            raise ControllerFailed(f"{exc} (t = {t:.6g} s)") from None
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - the returned object's own methods raising
            raise _failure(f"the command step returned (t = {t:.6g} s)", exc) from None

    return step


def _checked_call(raw: Callable[..., Any], what: str) -> Callable[..., Any]:
    forks = _FORKS[0]

    def call(*args):
        try:
            out = raw(*args)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - code we do not own, SystemExit included
            _stop_forked_child(forks, what)
            raise _failure(what, exc) from None
        if _FORKS[0] != forks:
            _stop_forked_child(forks, what)
        return out

    return call


def _checked_get(impl: Any, name: str) -> Callable[[], tuple[float, float, float]]:
    """A reader of telemetry attribute ``name``: three real numbers (NaN: no data), else ControllerFailed."""
    def get() -> tuple[float, float, float]:
        try:
            v = getattr(impl, name)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - a property of the plugin raising
            raise _failure(f"telemetry {name!r}", exc) from None
        if type(v) is tuple and len(v) == 3:
            a, b, c = v
            if type(a) is float and type(b) is float and type(c) is float and \
                    (a - a == 0.0 or a != a) and (b - b == 0.0 or b != b) and (c - c == 0.0 or c != c):
                return v
        try:
            return check_telemetry(name, v)
        except ValueError as exc:
            raise ControllerFailed(f"{exc}; refused before the row was recorded") from None

    return get


def _checked_reader(impl: Any, names: tuple[str, ...]) -> Callable[[], tuple[float, ...]]:
    """The telemetry ``names`` of ``impl`` as one flat tuple, each checked (:func:`_checked_get`);
    the common case (tuples of three finite numbers) is checked at about attrgetter's cost."""
    get, single = attrgetter(*names), len(names) == 1
    slow = [_checked_get(impl, n) for n in names]

    def read() -> tuple[float, ...]:
        try:
            vals = get(impl)
        except KeyboardInterrupt:
            raise
        except BaseException:  # noqa: BLE001 - said by the slow path, which reads them one by one
            vals = None
        if vals is not None:
            flat: tuple | None = vals if single else None
            if not single:
                flat = ()
                for v in vals:
                    if type(v) is not tuple:
                        flat = None
                        break
                    flat += v
            if type(flat) is tuple and len(flat) == 3 * len(names):
                try:
                    total = sum(flat)
                    if total - total == 0.0:  # every value a finite number
                        return flat
                except TypeError:
                    pass
        out: tuple = ()
        for g in slow:
            out += g()
        return out

    return read


def _checked_telemetry(impl: Any, names: tuple[str, ...]) -> Callable[[], tuple[float, ...]]:
    """(h_hat, S) as 6 checked floats; a quantity the controller does not declare is NaN (no data)."""
    have = tuple(n for n in BUILTIN_TELEMETRY if n in names)
    if not have:
        return lambda: _NAN3 + _NAN3
    read = _checked_reader(impl, have)
    if len(have) == 2:
        return read
    if have == ("S",):
        return lambda: _NAN3 + read()
    return lambda: read() + _NAN3


def _checked_extra(impl: Any, names: tuple[str, ...]) -> Callable[[], tuple[float, ...]] | None:
    return _checked_reader(impl, names) if names else None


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
        values = getattr(impl, "telemetry_values", None)  # SmcTdeController: the six in one call
        if values is not None:
            return values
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

    if geometry is not None:  # the same doubles, sin and cos of the tilt taken once
        with contextlib.suppress(ValueError):  # a singular geometry: torques_to_thrusts says so per call
            allocate = torques_to_thrusts_map(*geometry)
    else:  # controller 'none': zero torque is zero thrust
        def allocate(tau: tuple[float, float, float]) -> tuple[float, float, float]:
            return (0.0, 0.0, 0.0)

    extra_names = tuple(n for n in names if n not in BUILTIN_TELEMETRY)
    if isinstance(sc.controller, (PythonControllerSpec, FmuControllerSpec)):  # code we do not own
        if isinstance(sc.controller, PythonControllerSpec):
            sc.cache[("sliding_law", sc.controller.model_dump_json())] = sliding_law_of(impl)
        return LoopController(
            impl=impl, step=checked_step(impl.step),
            report_applied=_checked_call(impl.report_applied, "report_applied"),
            output=getattr(impl, "output", "torque"), allocate=allocate,
            telemetry=_checked_telemetry(impl, names), extra=_checked_extra(impl, extra_names),
            extra_names=extra_names,
        )
    return LoopController(
        impl=impl, step=impl.step, report_applied=impl.report_applied,
        output=getattr(impl, "output", "torque"), allocate=allocate,
        telemetry=_telemetry_reader(impl, names), extra=_extra_reader(impl, extra_names),
        extra_names=extra_names,
    )


# --- what bound (17) needs of the controller -----------------------------------------------------

def sliding_law(sc: Scenario) -> SlidingLaw | None:
    """K, lam, L (and switching, use_tde, model inertias) of the scenario's controller where it is a
    sliding-mode law that states them: ``type = "smc_tde"``; a plugin that declares ``sliding_law``;
    a controller FMU with parameters K_<axis>, lam_<axis> and delay_samples. None otherwise."""
    spec = sc.controller
    if isinstance(spec, SmcTdeSpec):
        nom = spec.nominal
        return SlidingLaw(tuple(spec.K), tuple(spec.lam), tde_delay(sc), spec.switching, spec.use_tde,
                          (nom.Ix, nom.Iy, nom.Iz))
    if isinstance(spec, PythonControllerSpec):
        key = ("sliding_law", spec.model_dump_json())
        if key not in sc.cache:
            try:
                sc.cache[key] = sliding_law_of(build_controller(spec.class_, spec.params, sc.Ts, sc.base_dir))
            except PluginError:
                sc.cache[key] = None
        return sc.cache[key]
    if isinstance(spec, FmuControllerSpec):
        key = ("sliding_law", spec.model_dump_json())
        if key not in sc.cache:
            sc.cache[key] = _fmu_law(sc, spec)
        return sc.cache[key]
    return None


def _fmu_law(sc: Scenario, spec: FmuControllerSpec) -> SlidingLaw | None:
    from fmpy import read_model_description

    try:
        path = ensure_controller_fmu(spec.fmi_version) if spec.path is None else sc.base_dir / spec.path
        md = read_model_description(str(path))
    except Exception:  # noqa: BLE001 - an unreadable FMU: the run itself says why
        return None
    return fmu_sliding_law(md, spec.params, sc.Ts)


def fmu_sliding_law(md: Any, params: dict[str, Any], Ts: float) -> SlidingLaw | None:
    """The SlidingLaw of a controller FMU from its model description (start values) and the
    scenario's ``params`` overrides: K_<axis>, lam_<axis>, delay_samples (L = delay_samples Ts),
    switching, use_tde, Ix/Iy/Iz. None when it lacks any of K, lam."""
    variables = {v.name: v for v in md.modelVariables}

    def value(name: str) -> Any:
        if name in params:
            return params[name]
        v = variables.get(name)
        return None if v is None or v.start is None else v.start

    def real(name: str) -> float | None:
        x = value(name)
        try:
            f = float(x)
        except (TypeError, ValueError):
            return None
        return f if math.isfinite(f) and f > 0 else None

    K = [real(f"K_{a}") for a in AXES]
    lam = [real(f"lam_{a}") for a in AXES]
    if None in K or None in lam:
        return None
    delay = value("delay_samples")
    try:
        L = int(delay) * Ts if delay is not None else Ts
    except (TypeError, ValueError):
        return None
    sw = value("switching")
    switching = {"1": "sign", "2": "sat", "3": "tanh"}.get(str(sw), str(sw)) if sw is not None else "sign"
    tde = value("use_tde")
    use_tde = tde if isinstance(tde, bool) else str(tde).lower() not in ("false", "0")
    inertia = [real(n) for n in ("Ix", "Iy", "Iz")]
    return SlidingLaw(tuple(K), tuple(lam), L, switching, use_tde,
                      None if None in inertia else tuple(inertia))


# --- what made a result ---------------------------------------------------------------------------

_C_SOURCE_DIRS = (Path(__file__).resolve().parents[3] / "controller" / "trirotor_control" / "c",
                  Path(__file__).resolve().parent / "native")


def file_sha256(path: Path) -> str:
    """sha256 of a file's content; an unreadable file is named as such (it still changes the hash)."""
    try:
        with open(path, "rb") as fh:
            return hashlib.file_digest(fh, "sha256").hexdigest()
    except OSError as exc:
        return f"unreadable: {type(exc).__name__}"


def c_library_sha256() -> str:
    """sha256 of what the C libraries (the C controller, the native engine) are compiled from:
    every C source and header of controller/trirotor_control/c and sim/native, with the flags."""
    import trirotor_control
    from trirotor_control.cbuild import C_FLAGS

    dirs = dict.fromkeys([*_C_SOURCE_DIRS, Path(trirotor_control.__file__).resolve().parent / "c"])
    h = hashlib.sha256(" ".join(C_FLAGS).encode())
    for d in dirs:
        for f in sorted(d.glob("*.[ch]")) if d.is_dir() else []:
            h.update(f"{f.name}={file_sha256(f)};".encode())
    return h.hexdigest()


def uses_c_library(sc: Scenario) -> bool:
    """A run of ``sc`` may run compiled C of ours: the C controller or the native engine."""
    return (isinstance(sc.controller, SmcTdeSpec) and sc.controller.implementation == "c") or \
        sc.solver.engine in ("native", "auto")


def run_provenance(sc: Scenario, plant_sha256: str) -> dict[str, Any]:
    """What a run's result depends on, hashed: the scenario as validated, the plant FMU's sha256,
    every file it reads (data files, FMUs given by path), a Python plugin's local import closure
    (its module and every module it imports from outside the Python installation), the controller
    FMU and the C library where the run uses them. ``definition_hash`` is the sha256 of them all."""
    files = {name: file_sha256(path) for name, path in files_read(sc).items()}
    out: dict[str, Any] = {"plant_fmu_sha256": plant_sha256, "files": files}
    spec = sc.controller
    if isinstance(spec, PythonControllerSpec):
        out["controller_files"] = plugin_files(spec.class_, sc.base_dir)
    if isinstance(spec, FmuControllerSpec):
        try:
            path = ensure_controller_fmu(spec.fmi_version) if spec.path is None else sc.base_dir / spec.path
            out["controller_fmu_sha256"] = file_sha256(path)
        except Exception as exc:  # noqa: BLE001 - it could not be built: the run said so
            out["controller_fmu_sha256"] = f"unavailable: {type(exc).__name__}"
    if uses_c_library(sc):
        out["c_library_sha256"] = c_library_sha256()
    blob = {"scenario": sc.model_dump(mode="json", by_alias=True), **out}
    text = json.dumps(blob, sort_keys=True, default=str, separators=(",", ":"))
    return {"definition_hash": hashlib.sha256(text.encode()).hexdigest(), **out,
            "python": sys.version.split()[0]}

"""Controllers written by users: resolve ``"package.module:ClassName"``, check the protocol, build it.

The protocol (docs/controllers.md)::

    class MyController:
        output = "torque"             # or "thrust": what step returns; default "torque"
        telemetry = ("S", "h_hat")    # optional: 3-tuple attributes recorded as <name>_phi, ...
        def __init__(self, *, Ts, **params): ...   # Ts [s] is passed when the signature takes it
        def step(self, t, x1, x2, x1d, x2d, x2d_dot) -> (u1, u2, u3)
        def report_applied(self, tau) -> None      # the torque applied after the last step [N m]
        def reset(self) -> None

A module is imported from the scenario's folder when it is there, else from the installed packages.
Everything that can go wrong before the first step raises :class:`PluginError` naming the scenario
field (``class`` or ``params``), so that a bad reference is bad input (exit 2), found at load time.
"""

from __future__ import annotations

import importlib
import inspect
import re
import sys
from pathlib import Path
from typing import Any

from trirotor.spec.schema import did_you_mean

__all__ = ["OUTPUTS", "PluginError", "build_controller", "check_controller_class", "load_controller_class"]

OUTPUTS = ("torque", "thrust")
_REF_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*:[A-Za-z_][A-Za-z0-9_]*$")
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_METHODS = ("step", "report_applied", "reset")


class PluginError(ValueError):
    """A controller plugin cannot be used; ``field`` is the scenario field at fault."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


def _drop_foreign(top: str, base_dir: Path) -> None:
    """Forget an imported module ``top`` (and its submodules) that is not the one in ``base_dir``."""
    mod = sys.modules.get(top)
    where = getattr(mod, "__file__", None) if mod is not None else None
    if mod is None or (where and Path(where).resolve().is_relative_to(base_dir.resolve())):
        return
    for name in [n for n in sys.modules if n == top or n.startswith(top + ".")]:
        del sys.modules[name]


def _import(module: str, base_dir: Path):
    top = module.split(".")[0]
    local = (base_dir / f"{top}.py").is_file() or (base_dir / top / "__init__.py").is_file()
    if not local:
        return importlib.import_module(module)
    _drop_foreign(top, base_dir)
    sys.path.insert(0, str(base_dir))
    try:
        return importlib.import_module(module)
    finally:
        sys.path.remove(str(base_dir))


def load_controller_class(ref: str, base_dir: Path) -> type:
    """The class named by ``ref`` (``"package.module:ClassName"``), with its protocol checked."""
    if not _REF_RE.match(ref):
        raise PluginError("class", f"{ref!r} is not of the form 'package.module:ClassName'")
    module_name, cls_name = ref.split(":")
    try:
        module = _import(module_name, base_dir)
    except ModuleNotFoundError as exc:
        raise PluginError("class", f"cannot import {module_name!r}: {exc} (looked in {base_dir} and "
                                   "the installed packages)") from None
    except Exception as exc:  # noqa: BLE001 - the user's module failed while importing
        raise PluginError("class", f"importing {module_name!r} failed: {type(exc).__name__}: {exc}") from None
    cls = getattr(module, cls_name, None)
    if not inspect.isclass(cls):
        names = [n for n, v in vars(module).items() if inspect.isclass(v)]
        raise PluginError("class", f"module {module_name!r} has no class {cls_name!r}{did_you_mean(cls_name, names)}")
    _check_protocol(cls, ref)
    return cls


def _check_protocol(cls: type, ref: str) -> None:
    missing = [m for m in _METHODS if not callable(getattr(cls, m, None))]
    if missing:
        raise PluginError("class", f"{ref} does not satisfy the controller protocol: no method "
                                   f"{', '.join(missing)} (see docs/controllers.md)")
    output = getattr(cls, "output", "torque")
    if output not in OUTPUTS:
        raise PluginError("class", f"{ref}.output = {output!r}: must be 'torque' or 'thrust'")
    telemetry = getattr(cls, "telemetry", ())
    if isinstance(telemetry, str) or not all(isinstance(n, str) and _NAME_RE.match(n) for n in telemetry):
        raise PluginError("class", f"{ref}.telemetry = {telemetry!r}: must be a tuple of attribute names")


def _takes_ts(cls: type) -> bool:
    try:
        sig = inspect.signature(cls)
    except (TypeError, ValueError):
        return True
    return "Ts" in sig.parameters or any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())


def build_controller(ref: str, params: dict[str, Any], Ts: float, base_dir: Path) -> Any:
    """An instance of the plugin class, built with ``params`` (and ``Ts`` [s]) as keywords."""
    cls = load_controller_class(ref, base_dir)
    kwargs = dict(params)
    if "Ts" in kwargs:
        raise PluginError("params", "Ts is the scenario's sample time; it is passed by the harness")
    if _takes_ts(cls):
        kwargs["Ts"] = Ts
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise PluginError("params", f"{ref}: {exc}") from None
    except ValueError as exc:  # ParameterError and the like: the class refused a value
        raise PluginError("params", f"{ref}: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - any other failure of the user's constructor
        raise PluginError("class", f"{ref}(...) raised {type(exc).__name__}: {exc}") from None


def check_controller_class(ref: str, params: dict[str, Any], Ts: float, base_dir: Path) -> Any:
    """The plugin built once (PluginError unless it imports, satisfies the protocol and accepts
    ``params``)."""
    return build_controller(ref, params, Ts, base_dir)

"""Controllers written by users: resolve ``"package.module:ClassName"``, check the protocol, build it.

The protocol (docs/controllers.md)::

    class MyController:
        output = "torque"             # or "thrust": what step returns; default "torque"
        telemetry = ("S", "h_hat")    # optional: 3-tuple attributes recorded as <name>_phi, ...
        def __init__(self, *, Ts, **params): ...   # Ts [s] is passed when the signature takes it
        def step(self, t, x1, x2, x1d, x2d, x2d_dot) -> (u1, u2, u3)
        def report_applied(self, tau) -> None      # the torque applied after the last step [N m]
        def reset(self) -> None

A module is imported from the scenario's folder when it is there, else from the current folder
(as ``python -m`` would, without ``PYTHONPATH=.``), else from the installed packages.
Everything that can go wrong before the first step raises :class:`PluginError` naming the scenario
field (``class`` or ``params``), so that a bad reference is bad input (exit 2), found at load time.

The plugin's code is contained: whatever its import, ``__init__``, ``step``, ``report_applied`` or
telemetry raises, ``SystemExit`` included (anything but ``KeyboardInterrupt``), is a controller
error: a PluginError at load, status ``controller-error`` in a run. What ``step`` returns is checked
(:func:`check_command`: three real numbers, finite, at most :data:`MAX_COMMAND` in magnitude), and so
is every telemetry value (:func:`check_telemetry`: three real numbers per declared name) before a
row is recorded. A working directory the plugin changes while it is imported or built is restored.

Bound (17): a plugin whose law is the paper's sliding surface may declare its parameters as the
attribute ``sliding_law`` (a mapping ``{"K": (3 floats), "lam": (3 floats), "L": float [s]}``, with
optional ``"switching"`` (default ``"sign"``) and ``"use_tde"`` (default true)) and record ``S`` in
its telemetry; ``reaching_margin`` is then computed for it as for ``type = "smc_tde"``.
"""

from __future__ import annotations

import ast
import hashlib
import importlib
import importlib.util
import inspect
import math
import os
import re
import sys
import sysconfig
from dataclasses import dataclass
from numbers import Real
from pathlib import Path
from typing import Any, Callable

from trirotor.spec.schema import did_you_mean

__all__ = ["MAX_COMMAND", "OUTPUTS", "RESERVED_TELEMETRY", "PluginError", "SlidingLaw", "build_controller",
           "check_command", "check_controller_class", "check_telemetry", "contained", "load_controller_class",
           "local_import_closure", "plugin_files", "sliding_law_of"]

OUTPUTS = ("torque", "thrust")
#: The largest |command| [N m or N] a step may return: a larger finite value is a controller's bug
#: (the paper's vehicle needs < 10 N m), and 1e308 would overflow the allocation into inf.
MAX_COMMAND = 1e12
#: Telemetry names whose columns ``<name>_phi`` ... the run already records (applied torque, h, tau_d).
RESERVED_TELEMETRY = ("tau", "h", "tau_d")
_REF_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*:[A-Za-z_][A-Za-z0-9_]*$")
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_METHODS = ("step", "report_applied", "reset")


class PluginError(ValueError):
    """A controller plugin cannot be used; ``field`` is the scenario field at fault."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


def _raised(exc: BaseException) -> str:
    """What plugin code raised, as a message: ``SystemExit: sys.exit(0) was called`` for an exit."""
    if isinstance(exc, SystemExit):
        return f"SystemExit: sys.exit({exc.code!r}) was called (a plugin must not exit the harness)"
    return f"{type(exc).__name__}: {exc}"


def contained(what: str, fn: Callable[..., Any], *args: Any, field: str = "class", **kwargs: Any) -> Any:
    """``fn(*args, **kwargs)``: plugin code, run so that anything it raises but KeyboardInterrupt
    (SystemExit included) becomes PluginError(``field``, "<what> raised ..."), and a working
    directory it changes is restored."""
    cwd = os.getcwd()
    try:
        return fn(*args, **kwargs)
    except KeyboardInterrupt:
        raise
    except PluginError:
        raise
    except BaseException as exc:  # noqa: BLE001 - code we do not own: SystemExit, GeneratorExit too
        raise PluginError(field, f"{what} raised {_raised(exc)}") from None
    finally:
        if os.getcwd() != cwd:
            os.chdir(cwd)


def _drop_foreign(top: str, base_dir: Path) -> None:
    """Forget an imported module ``top`` (and its submodules) that is not the one in ``base_dir``."""
    mod = sys.modules.get(top)
    where = getattr(mod, "__file__", None) if mod is not None else None
    if mod is None or (where and Path(where).resolve().is_relative_to(base_dir.resolve())):
        return
    for name in [n for n in sys.modules if n == top or n.startswith(top + ".")]:
        del sys.modules[name]


def _is_local(top: str, base_dir: Path) -> bool:
    return (base_dir / f"{top}.py").is_file() or (base_dir / top / "__init__.py").is_file()


def search_folders(base_dir: Path) -> list[Path]:
    """Where a plugin module is looked for before the installed packages: the scenario's folder,
    then the current folder."""
    folders = [Path(base_dir)]
    cwd = Path.cwd()
    if cwd.resolve() != Path(base_dir).resolve():
        folders.append(cwd)
    return folders


def _import(module: str, base_dir: Path):
    top = module.split(".")[0]
    base_dir = next((d for d in search_folders(base_dir) if _is_local(top, d)), None)
    if base_dir is None:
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
    cwd = os.getcwd()
    try:
        module = _import(module_name, base_dir)
    except KeyboardInterrupt:
        raise
    except ModuleNotFoundError as exc:
        where = ", ".join(str(d) for d in search_folders(base_dir))
        raise PluginError("class", f"cannot import {module_name!r}: {exc} (looked in {where} and "
                                   "the installed packages)") from None
    except BaseException as exc:  # noqa: BLE001 - the user's module failed while importing, sys.exit too
        raise PluginError("class", f"importing {module_name!r} failed: {_raised(exc)}") from None
    finally:
        if os.getcwd() != cwd:
            os.chdir(cwd)
    cls = contained(f"{module_name}.{cls_name}", getattr, module, cls_name, None)
    if not inspect.isclass(cls):
        names = [n for n, v in vars(module).items() if inspect.isclass(v)]
        raise PluginError("class", f"module {module_name!r} has no class {cls_name!r}{did_you_mean(cls_name, names)}")
    contained(ref, _check_protocol, cls, ref)
    return cls


def _check_protocol(cls: type, ref: str) -> None:
    missing = [m for m in _METHODS if not callable(getattr(cls, m, None))]
    if missing:
        raise PluginError("class", f"{ref} does not satisfy the controller protocol: no method "
                                   f"{', '.join(missing)} (see docs/controllers.md)")
    output = getattr(cls, "output", "torque")
    if not isinstance(output, str) or output not in OUTPUTS:
        raise PluginError("class", f"{ref}.output = {output!r}: must be 'torque' or 'thrust'")
    _check_names(getattr(cls, "telemetry", ()), ref)


def _check_names(telemetry: Any, ref: str) -> tuple[str, ...]:
    if isinstance(telemetry, (str, bytes)) or not isinstance(telemetry, (tuple, list)) or \
            not all(isinstance(n, str) and _NAME_RE.match(n) for n in telemetry):
        raise PluginError("class", f"{ref}.telemetry = {telemetry!r}: must be a tuple of attribute names "
                                   "(e.g. (\"S\", \"h_hat\"); a single name needs a trailing comma: (\"e\",))")
    dup = sorted({n for n in telemetry if telemetry.count(n) > 1})
    if dup:
        raise PluginError("class", f"{ref}.telemetry names {', '.join(dup)} twice")
    clash = [n for n in telemetry if n in RESERVED_TELEMETRY]
    if clash:
        raise PluginError("class", f"{ref}.telemetry: {', '.join(clash)} would record columns "
                                   f"{clash[0]}_phi, ... that the run already records; choose another name")
    return tuple(telemetry)


def _takes_ts(cls: type) -> bool:
    try:
        sig = inspect.signature(cls)
    except (TypeError, ValueError):
        return True
    return "Ts" in sig.parameters or any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())


def _construct(cls: type, kwargs: dict[str, Any], ref: str) -> Any:
    cwd = os.getcwd()
    try:
        return cls(**kwargs)
    except KeyboardInterrupt:
        raise
    except (TypeError, ValueError) as exc:  # a bad keyword; ParameterError and the like: a refused value
        raise PluginError("params", f"{ref}: {exc}") from None
    except BaseException as exc:  # noqa: BLE001 - any other failure of the user's constructor
        raise PluginError("class", f"{ref}(...) raised {_raised(exc)}") from None
    finally:
        if os.getcwd() != cwd:
            os.chdir(cwd)


def build_controller(ref: str, params: dict[str, Any], Ts: float, base_dir: Path) -> Any:
    """An instance of the plugin class, built with ``params`` (and ``Ts`` [s]) as keywords; its
    instance telemetry declaration and any telemetry value already set are checked."""
    cls = load_controller_class(ref, base_dir)
    kwargs = dict(params)
    if "Ts" in kwargs:
        raise PluginError("params", "Ts is the scenario's sample time; it is passed by the harness")
    if _takes_ts(cls):
        kwargs["Ts"] = Ts
    impl = _construct(cls, kwargs, ref)
    names = contained(f"{ref}.telemetry", lambda: _check_names(getattr(impl, "telemetry", ()), ref))
    output = contained(f"{ref}.output", getattr, impl, "output", "torque")
    if not isinstance(output, str) or output not in OUTPUTS:
        raise PluginError("class", f"{ref}.output = {output!r}: must be 'torque' or 'thrust'")
    for name in names:  # values set by __init__ are checked now; the others at the first sample
        value = contained(f"{ref}.{name}", getattr, impl, name, _UNSET)
        if value is not _UNSET:
            problem = telemetry_problem(value)
            if problem:
                raise PluginError("class", f"{ref}: telemetry {name!r} = {_short(value)}: {problem}")
    return impl


_UNSET = object()


def check_controller_class(ref: str, params: dict[str, Any], Ts: float, base_dir: Path) -> Any:
    """The plugin built once (PluginError unless it imports, satisfies the protocol and accepts
    ``params``)."""
    return build_controller(ref, params, Ts, base_dir)


# --- what a plugin returns -------------------------------------------------------------------------

def _short(value: Any, limit: int = 80) -> str:
    try:
        text = repr(value)
    except BaseException:  # noqa: BLE001 - a repr of the plugin's own raising
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _real(v: Any) -> bool:
    return isinstance(v, Real) and not isinstance(v, bool)


def _three(value: Any) -> list[Any] | str:
    """The three items of ``value``, or why it is not three items."""
    if isinstance(value, (str, bytes, dict)) or value is None:
        return f"a {type(value).__name__}, not 3 numbers"
    try:
        items = list(value)
    except BaseException:  # noqa: BLE001 - not iterable, or its iterator raised
        return f"a {type(value).__name__}, not 3 numbers"
    if len(items) != 3:
        return f"{len(items)} values, not 3 (one per axis)"
    return items


def check_command(value: Any) -> tuple[float, float, float]:
    """The command ``step`` returned as three floats, or ValueError saying what it is: not three
    values, not numbers, not finite, or finite but beyond :data:`MAX_COMMAND`."""
    items = _three(value)
    if isinstance(items, str):
        raise ValueError(f"step returned {_short(value)}: {items}")
    out = []
    for i, v in enumerate(items):
        if not _real(v):
            raise ValueError(f"step returned {_short(value)}: item {i} is a {type(v).__name__}, not a number")
        f = float(v)
        if not math.isfinite(f):
            raise ValueError(f"step returned a non-finite command {_short(value)} (item {i} is {f!r})")
        if abs(f) > MAX_COMMAND:
            raise ValueError(f"step returned {_short(value)}: item {i} = {f:g} is finite but out of range "
                             f"(|command| <= {MAX_COMMAND:g} N m or N)")
        out.append(f)
    return (out[0], out[1], out[2])


def telemetry_problem(value: Any) -> str | None:
    """None when ``value`` is a telemetry triple (three real numbers, NaN for no data), else why not."""
    items = _three(value)
    if isinstance(items, str):
        return f"must be 3 numbers (one per axis), got {items}"
    for i, v in enumerate(items):
        if not _real(v):
            return f"item {i} is a {type(v).__name__}, not a number"
        if math.isinf(float(v)):
            return f"item {i} is {float(v)!r} (NaN, not inf, says 'no data')"
    return None


def check_telemetry(name: str, value: Any) -> tuple[float, float, float]:
    """A telemetry value as three floats, or ValueError naming ``name`` and what it is."""
    problem = telemetry_problem(value)
    if problem:
        raise ValueError(f"telemetry {name!r} = {_short(value)}: {problem}")
    a, b, c = value
    return (float(a), float(b), float(c))


# --- bound (17) of a plugin -------------------------------------------------------------------------

@dataclass(frozen=True)
class SlidingLaw:
    """The parameters bound (17) needs of a sliding-mode law: gains K [rad/s^2] and lam [1/s] per
    axis, the TDE delay L [s], the switching function and whether the TDE is on; ``Ixyz``: the
    controller's model inertias [kg m^2] where it states them (else the scenario's nominal)."""

    K: tuple[float, float, float]
    lam: tuple[float, float, float]
    L: float
    switching: str = "sign"
    use_tde: bool = True
    Ixyz: tuple[float, float, float] | None = None


def _positive3(v: Any) -> tuple[float, float, float] | None:
    items = [v] * 3 if _real(v) else v
    items = _three(items)
    if isinstance(items, str) or not all(_real(x) and math.isfinite(x) and x > 0 for x in items):
        return None
    return (float(items[0]), float(items[1]), float(items[2]))


def sliding_law_of(impl: Any) -> SlidingLaw | None:
    """The SlidingLaw a plugin instance declares (attribute ``sliding_law``), or None; a
    malformed declaration is None too (the bound is then undefined, said as such)."""
    try:
        decl = getattr(impl, "sliding_law", None)
        if callable(decl):
            decl = decl()
        if not isinstance(decl, dict):
            return None
        K, lam, L = _positive3(decl.get("K")), _positive3(decl.get("lam")), decl.get("L")
        if K is None or lam is None or not (_real(L) and math.isfinite(L) and L > 0):
            return None
        return SlidingLaw(K, lam, float(L), str(decl.get("switching", "sign")), bool(decl.get("use_tde", True)),
                          _positive3(decl["Ixyz"]) if "Ixyz" in decl else None)
    except Exception:  # noqa: BLE001 - the plugin's property raising: no law declared
        return None


# --- what a result depends on: the plugin's local import closure ------------------------------------

def _installation_dirs() -> tuple[Path, ...]:
    dirs = {sys.prefix, sys.base_prefix, sys.exec_prefix}
    for key in ("stdlib", "platstdlib", "purelib", "platlib"):
        p = sysconfig.get_paths().get(key)
        if p:
            dirs.add(p)
    return tuple(Path(d).resolve() for d in dirs)


def _outside_installation(path: Path, inst: tuple[Path, ...]) -> bool:
    try:
        p = path.resolve()
    except OSError:
        return False
    return not any(p.is_relative_to(d) for d in inst)


def _imports_of(path: Path, package: str) -> set[str]:
    """Module names a Python file imports (absolute names; relative ones resolved in ``package``)."""
    try:
        tree = ast.parse(path.read_bytes())
    except (OSError, SyntaxError, ValueError):
        return set()
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".") if package else []
                parts = parts[: len(parts) - (node.level - 1)] if node.level > 1 else parts
                base = ".".join([*parts, base] if base else parts)
            if base:
                names.add(base)
                names.update(f"{base}.{a.name}" for a in node.names if a.name != "*")
    return names


def _spec_file(name: str, base_dir: Path) -> tuple[Path, bool] | None:
    """(file, is_package) of module ``name`` as the plugin would import it, without importing it."""
    top = name.split(".")[0]
    parts = name.split(".")
    local = next((d for d in search_folders(base_dir) if _is_local(top, d)), None)  # as _import finds it
    if local is not None:
        p = local.joinpath(*parts)
        if (p / "__init__.py").is_file():
            return p / "__init__.py", True
        if p.with_suffix(".py").is_file():
            return p.with_suffix(".py"), False
        return None
    mod = sys.modules.get(name)
    f = getattr(mod, "__file__", None) if mod is not None else None
    if f is None:
        try:
            spec = importlib.util.find_spec(name) if "." not in name or name.split(".")[0] in sys.modules else None
        except (ImportError, ValueError, AttributeError):
            spec = None
        f = spec.origin if spec is not None and spec.has_location else None
        if spec is not None and spec.submodule_search_locations is not None and f:
            return Path(f), True
    if not f or not str(f).endswith(".py"):
        return None
    return Path(f), Path(f).name == "__init__.py"


def local_import_closure(module_name: str, base_dir: Path) -> list[Path]:
    """The files of ``module_name`` and of every module it imports, transitively, that live
    outside the Python installation (the plugin's own helpers, an editable install): what a
    result computed with the plugin depends on. Found from the source (``import``/``from``
    statements, relative ones too), not from what happens to be imported."""
    inst = _installation_dirs()
    seen: dict[str, Path] = {}
    todo = [module_name]
    while todo:
        name = todo.pop()
        found = _spec_file(name, base_dir)
        if found is None:
            continue
        path, is_pkg = found
        key = str(path.resolve())
        if key in seen or not _outside_installation(path, inst):
            continue
        seen[key] = path
        package = name if is_pkg else name.rpartition(".")[0]
        parents = [".".join(name.split(".")[:i]) for i in range(1, len(name.split(".")))]
        todo.extend(parents)
        todo.extend(_imports_of(path, package))
    return sorted(seen.values(), key=str)


def plugin_files(ref: str, base_dir: Path) -> dict[str, str]:
    """sha256 of every file in the local import closure of the module of ``ref``, by path
    (relative to ``base_dir`` where it is inside, else absolute)."""
    module = ref.split(":")[0]
    out: dict[str, str] = {}
    for path in local_import_closure(module, base_dir):
        try:
            digest = hashlib.sha256(path.read_bytes()).hexdigest()
        except OSError as exc:
            digest = f"unreadable: {type(exc).__name__}"
        try:
            name = str(path.resolve().relative_to(base_dir.resolve()))
        except ValueError:
            name = str(path.resolve())
        out[name] = digest
    return out

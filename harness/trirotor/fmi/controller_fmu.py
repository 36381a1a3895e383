"""The controller as an FMU: build ``SmcTdeController.fmu`` (FMI 2.0) and ``SmcTdeController-fmi3.fmu``
(FMI 3.0), and run any controller FMU in the loop. (The closed loop as an SSP: :mod:`trirotor.fmi.ssp`
writes the archive, :mod:`trirotor.app.export_ssp` a scenario as one.)

=============================  ================================================================
``build_controller_fmu``       FMI 2.0 (``SmcTdeController.fmu``) or, with ``fmi_version="3.0"``,
                               FMI 3.0 (``SmcTdeController-fmi3.fmu``) Co-Simulation FMU of the
                               SMC+TDE law, compiled from ``fmu_src/controller/`` (the model,
                               ``controller.c``, on the FMI layer of ``fmu_src/fmi/``) and the controller's own C
                               source ``controller/trirotor_control/c/smc_tde.c`` (the one the Python package ships),
                               stamped and written atomically like :mod:`trirotor.fmi.fmu_build` does
``FmuController``              the controller protocol (docs/controllers.md) on an instance of a
                               controller FMU, through a variable mapping (defaults: our names)
=============================  ================================================================

The FMU's sample semantics (docs/controller_fmu.md): after the inputs of t_k are set, the outputs
are u_k (direct feedthrough); ``fmi2DoStep(t_k, Ts)`` / ``fmi3DoStep(t_k, Ts)`` commits the sample
and advances the clock by exactly Ts (another step size is an error).

Layer 1 (simulation): imports trirotor.fmi.fmu_build, trirotor.fmi.plant, trirotor_control and fmpy only.
"""

from __future__ import annotations

import collections
import ctypes
import math
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave

from trirotor.fmi.fmu_build import FMU_SRC, FmuBuildError, add_zip_member, platform_folder
from trirotor.fmi.plant import FmuFileMissing, FmuUnavailable, status_text
from trirotor_control import cbuild
from trirotor_control.cbuild import default_build_dir
from trirotor_control.c_binding import C_SOURCE_DIR

__all__ = [
    "CONTROLLER_FMU",
    "CONTROLLER_FMU3",
    "CONTROLLER_IDENTIFIER",
    "CONTROLLER_SRC",
    "DEFAULT_MAPPING",
    "ControllerFmuCallError",
    "ControllerFmuMappingError",
    "FmuController",
    "build_controller_fmu",
    "ensure_controller_fmu",
]

CONTROLLER_IDENTIFIER = "SmcTdeController"
CONTROLLER_FMU = f"{CONTROLLER_IDENTIFIER}.fmu"
CONTROLLER_FMU3 = f"{CONTROLLER_IDENTIFIER}-fmi3.fmu"
#: The FMU's own C sources (wrapper, machinery, model description); the law is controller/trirotor_control/c/.
CONTROLLER_SRC: Path = FMU_SRC / "controller"

#: Relative to fmu_src/, shipped flat in sources/ (smc_tde.c too: law.c includes it).
_WRAPPER_HEADERS = ("controller/config.h", "fmi/instance.h", "fmi/trig.h")
_STAMP_PREFIX = b"trirotor-controller-fmu-build sha256="


# ---- build -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Variant:
    """One controller FMU: its FMI version, file, model description, wrapper and FMI headers."""

    fmi_version: str
    file_name: str
    model_description: str  # in fmu_src/controller/, shipped as modelDescription.xml
    wrapper_sources: tuple[str, ...]  # relative to fmu_src/
    fmi_headers: tuple[str, ...]

    @property
    def source_names(self) -> tuple[str, ...]:
        return tuple(Path(s).name for s in self.wrapper_sources)

    @property
    def token_attribute(self) -> str:
        return "guid" if self.fmi_version == "2.0" else "instantiationToken"


_VARIANTS: dict[str, _Variant] = {
    "2.0": _Variant("2.0", CONTROLLER_FMU, "modelDescription.xml", ("controller/law.c", "fmi/trig.c", "controller/controller.c", "fmi/instance.c",
                     "fmi/fmi2_wrapper.c"),
                    ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")),
    "3.0": _Variant("3.0", CONTROLLER_FMU3, "modelDescription-fmi3.xml", ("controller/law.c", "fmi/trig.c", "controller/controller.c", "fmi/instance.c",
                     "fmi/fmi3_wrapper.c"),
                    ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")),
}


def _variant(fmi_version: str) -> _Variant:
    try:
        return _VARIANTS[fmi_version]
    except (KeyError, TypeError):
        raise FmuBuildError(f"fmi_version {fmi_version!r}: the controller FMU is built for "
                            f"{' or '.join(map(repr, _VARIANTS))}") from None


def _law_sources() -> tuple[Path, Path]:
    return C_SOURCE_DIR / "smc_tde.c", C_SOURCE_DIR / "smc_tde.h"


def _inputs(v: _Variant) -> list[Path]:
    """Every file the FMU's bytes depend on, in a fixed order."""
    law_c, law_h = _law_sources()
    own = sorted((p for p in CONTROLLER_SRC.rglob("*") if p.is_file() and "__pycache__" not in p.parts
                  and not p.name.startswith(".")), key=lambda p: p.relative_to(CONTROLLER_SRC).as_posix())
    layer = sorted((FMU_SRC / "fmi").glob("*.[ch]"))
    return [law_c, law_h, *own, *layer, *(FMU_SRC / "include" / h for h in v.fmi_headers)]


def _compile_args(v: _Variant, src: Path, law: Path, include: Path) -> tuple[list[Path], dict]:
    """The sources and the arguments of :func:`trirotor_control.cbuild.compile_command` of the
    controller FMU's library (the one C build of the project: $CC, its flag set for an FMU). The law's
    smc_tde.c is not a source of its own: the model's law.c includes it."""
    sources = [src / s for s in v.wrapper_sources]
    return sources, {"include_dirs": (include, src / "controller", src / "fmi", law), "flags": cbuild.FMU_FLAGS}


def _stamp(v: _Variant) -> bytes:
    sources, args = _compile_args(v, Path("SRC"), Path("LAW"), Path("INC"))
    command = cbuild.compile_command(sources, "OUT", **args)
    key = cbuild.digest(((p.name, p) for p in _inputs(v)), Path(__file__).read_bytes(), "\0".join(command))
    return _STAMP_PREFIX + key.encode()


def _check_description(v: _Variant) -> None:
    """The model description and config.h must agree on the GUID (FMI 3.0: instantiation
    token), the identifier and (FMI 2.0) the sources."""
    md = CONTROLLER_SRC / v.model_description
    root = ET.parse(md).getroot()
    config = (CONTROLLER_SRC / "config.h").read_text(encoding="utf-8")
    if root.get("fmiVersion") != v.fmi_version:
        raise FmuBuildError(f"{md}: fmiVersion is {root.get('fmiVersion')!r}, expected {v.fmi_version!r}")
    guid = root.get(v.token_attribute, "")
    if f'#define MODEL_GUID "{guid}"' not in config:
        raise FmuBuildError(f"{md}: {v.token_attribute} {guid!r} is not MODEL_GUID of config.h")
    cs = root.find("CoSimulation")
    if cs is None or cs.get("modelIdentifier") != CONTROLLER_IDENTIFIER:
        raise FmuBuildError(f"{md} must declare CoSimulation with modelIdentifier={CONTROLLER_IDENTIFIER!r}")
    if v.fmi_version == "2.0":
        listed = tuple(f.get("name") for f in cs.findall("SourceFiles/File"))
        if listed != v.source_names:
            raise FmuBuildError(f"{md}: <SourceFiles> lists {listed}, the build compiles "
                                f"{', '.join(v.source_names)}")


def _build_description(v: _Variant) -> bytes:
    """FMI 3.0 ``sources/buildDescription.xml``: written from the list the build compiles, so the
    two cannot disagree."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    config = ET.SubElement(root, "BuildConfiguration", modelIdentifier=CONTROLLER_IDENTIFIER,
                           description=f"{CONTROLLER_IDENTIFIER}, FMI 3.0 Co-Simulation")
    files = ET.SubElement(config, "SourceFileSet", language="C99")
    for name in v.source_names:  # law.c includes smc_tde.c
        ET.SubElement(files, "SourceFile", name=name)
    ET.SubElement(config, "Library", name="m", external="true",
                  description="the C math library: link with -lm where it is separate from the C library")
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def _binary_folder(v: _Variant) -> str:
    return platform_folder(v.fmi_version)



def _compile(v: _Variant, library: Path) -> None:
    sources, args = _compile_args(v, FMU_SRC, C_SOURCE_DIR, FMU_SRC / "include")
    cbuild.compile_shared_library(sources, library, what="the controller FMU", error=FmuBuildError, **args)


def _write_zip(v: _Variant, partial: Path, library: Path, stamp: bytes) -> None:
    with zipfile.ZipFile(partial, "w") as zf:
        add_zip_member(zf, "modelDescription.xml", (CONTROLLER_SRC / v.model_description).read_bytes())
        add_zip_member(zf, f"binaries/{_binary_folder(v)}/{library.name}", library.read_bytes(), 0o755)
        for path in (*_law_sources(), *(FMU_SRC / n for n in (*v.wrapper_sources, *_WRAPPER_HEADERS)),
                     *(FMU_SRC / "include" / h for h in v.fmi_headers)):
            add_zip_member(zf, f"sources/{path.name}", path.read_bytes())
        if v.fmi_version == "3.0":
            add_zip_member(zf, "sources/buildDescription.xml", _build_description(v))
        for path in sorted((CONTROLLER_SRC / "documentation").glob("*")):
            add_zip_member(zf, f"documentation/{path.name}", path.read_bytes())
        zf.comment = stamp


def build_controller_fmu(build_dir: Path | str | None = None, force: bool = False, fmi_version: str = "2.0") -> Path:
    """Compile the controller FMU into ``build_dir`` (default
    :func:`trirotor_control.cbuild.default_build_dir`) and return its path: ``SmcTdeController.fmu``
    (FMI 2.0 Co-Simulation) or, with ``fmi_version="3.0"``, ``SmcTdeController-fmi3.fmu`` (FMI 3.0
    Co-Simulation, the same core and value references).

    Skipped when the FMU there carries the stamp of the current sources (the zip comment: sha256 of
    every source, this module and the compiler command). Raises :class:`FmuBuildError` with the
    compiler's output when compiling fails, or when model description and sources disagree.
    """
    v = _variant(fmi_version)
    if not _platform_supported():
        raise FmuBuildError("building the controller FMU is supported on 64-bit Linux only")
    out_dir = Path(build_dir) if build_dir is not None else default_build_dir()
    fmu = out_dir / v.file_name
    stamp = _stamp(v)
    if not force and fmu.is_file() and _zip_comment(fmu) == stamp:
        return fmu
    _check_description(v)
    with cbuild.staging(out_dir, "controller-fmu", error=FmuBuildError) as tmp:
        library = tmp / f"{CONTROLLER_IDENTIFIER}.so"
        _compile(v, library)
        partial = tmp / f"{v.file_name}.partial"
        _write_zip(v, partial, library, stamp)
        cbuild.publish(partial, fmu)
    return fmu


def _platform_supported() -> bool:
    import platform
    import sys

    return sys.platform.startswith("linux") and sys.maxsize > 2**32 and platform.machine() in ("x86_64", "aarch64")


def _zip_comment(path: Path) -> bytes | None:
    try:
        with zipfile.ZipFile(path) as zf:
            return zf.comment
    except (OSError, zipfile.BadZipFile):
        return None


def ensure_controller_fmu(fmi_version: str = "2.0") -> Path:
    """The controller FMU of ``fmi_version`` ("2.0": ``SmcTdeController.fmu``, "3.0":
    ``SmcTdeController-fmi3.fmu``) in the default build folder, rebuilt first if a source changed."""
    return build_controller_fmu(default_build_dir(), fmi_version=fmi_version)


# ---- the controller protocol on a controller FMU -------------------------------------------------

_AXES = ("phi", "theta", "psi")
#: Protocol name -> FMU variable name. The keys are fixed; the values are this FMU's names.
DEFAULT_MAPPING: dict[str, str] = {
    **{a: a for a in _AXES},
    **{f"{a}_dot": f"{a}_dot" for a in _AXES},
    **{f"{a}_ref": f"{a}_ref" for a in _AXES},
    **{f"{a}_dot_ref": f"{a}_dot_ref" for a in _AXES},
    **{f"{a}_ddot_ref": f"{a}_ddot_ref" for a in _AXES},
    **{f"tau_{a}": f"tau_{a}" for a in _AXES},
    **{f"f{i}": f"f{i}" for i in (1, 2, 3)},
    **{f"S_{a}": f"S_{a}" for a in _AXES},
    **{f"h_hat_{a}": f"h_hat_{a}" for a in _AXES},
    **{f"tau_{a}_applied": f"tau_{a}_applied" for a in _AXES},
    "tau_applied_valid": "tau_applied_valid",
    "Ts": "Ts",
}
_INPUT_KEYS = tuple(DEFAULT_MAPPING)[:15]  # x1, x2, x1d, x2d, x2d_dot: the order of step()'s arguments
_REQUIRED = _INPUT_KEYS[:9]                # the state and the reference angles
_GROUPS = {  # optional groups: all three names or none
    "torque": tuple(f"tau_{a}" for a in _AXES), "thrust": ("f1", "f2", "f3"),
    "S": tuple(f"S_{a}" for a in _AXES), "h_hat": tuple(f"h_hat_{a}" for a in _AXES),
    "x2d": _INPUT_KEYS[9:12], "x2d_dot": _INPUT_KEYS[12:15],
    "applied": (*(f"tau_{a}_applied" for a in _AXES), "tau_applied_valid"),
}


class ControllerFmuMappingError(ValueError):
    """The FMU does not fit the mapping or the parameters (bad input, found before the first step)."""


class ControllerFmuCallError(RuntimeError):
    """An FMI call of the controller FMU returned Discard, Error or Fatal; the message carries its
    log lines."""


def _fresh(dll: ctypes.CDLL, name: str):
    fn = dll._FuncPtr((name, dll))  # a pointer without argtypes: every argument must be a ctypes object
    fn.restype = ctypes.c_int
    return fn


class FmuController:
    """The controller protocol (``step``, ``report_applied``, ``reset``, ``output``, ``telemetry``)
    on one instance of an FMI 2.0 or FMI 3.0 Co-Simulation controller FMU (the same calls in either
    version: ``fmi2SetReal``/``fmi3SetFloat64``, ``fmi2DoStep``/``fmi3DoStep``, ...).

    ``path``: the FMU. ``Ts`` [s]: the sample time; set on the FMU's ``Ts`` parameter (mapping key
    ``"Ts"``) when it has one, and the step of every ``fmi2DoStep``/``fmi3DoStep``. ``params``: start values by FMU
    variable name (Real, Integer, Boolean, or an Enumeration's item name such as ``"sat"``), set
    before initialization. ``mapping``: protocol name -> FMU variable name (keys of
    :data:`DEFAULT_MAPPING`), merged over the defaults; ``None`` as a value says the FMU has no
    such variable. Required: the state and the reference angles, and torque (``tau_*``) or thrust
    (``f1..f3``) outputs; rate and acceleration references, S, h_hat and the applied-torque
    feedback are used when present.

    ``step(t, ...)`` sets the 15 inputs of t_k and reads u_k; the next ``step`` first calls
    ``fmi2DoStep(t_k, t_(k+1) - t_k)``. ``report_applied(tau)`` sets ``tau_*_applied`` and
    ``tau_applied_valid = true`` for that DoStep (and false again after it).
    """

    def __init__(self, path: Path | str, *, Ts: float, params: Mapping[str, Any] | None = None,
                 mapping: Mapping[str, str | None] | None = None) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise FmuFileMissing(f"controller FMU {self.path}: no such file")
        if not (isinstance(Ts, (int, float)) and math.isfinite(Ts) and Ts > 0):
            raise ControllerFmuMappingError(f"Ts = {Ts!r}: must be a finite number > 0 [s]")
        self.Ts = float(Ts)
        self.log: collections.deque[str] = collections.deque(maxlen=64)
        try:
            md = read_model_description(str(self.path))
        except Exception as exc:  # noqa: BLE001 - zip, XML and schema errors alike
            raise FmuUnavailable(f"cannot read the controller FMU {self.path}: {type(exc).__name__}: {exc}") from None
        if md.fmiVersion not in ("2.0", "3.0") or md.coSimulation is None:
            raise ControllerFmuMappingError(f"{self.path}: need an FMI 2.0 or 3.0 Co-Simulation FMU (this one is "
                                            f"FMI {md.fmiVersion}{'' if md.coSimulation else ', no Co-Simulation'})")
        self.fmi3 = md.fmiVersion == "3.0"
        self._vars = {v.name: v for v in md.modelVariables}
        self._resolve(dict(DEFAULT_MAPPING, **(mapping or {})), mapping or {})
        self._params = self._check_params(dict(params or {}))
        self._tmp = Path(tempfile.mkdtemp(prefix="trirotor-controller-fmu-"))
        cwd = os.getcwd()
        try:
            self._instantiate(md)
        except Exception as exc:  # noqa: BLE001 - a binary that does not load, a refused instantiation
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise FmuUnavailable(f"cannot load the controller FMU {self.path}: {type(exc).__name__}: {exc}") from None
        finally:
            os.chdir(cwd)  # fmpy changes into the binary's folder while loading
        self._closed = False
        self._start()

    # -- set-up --------------------------------------------------------------------------------

    def _resolve(self, merged: dict[str, str | None], given: Mapping[str, str | None]) -> None:
        unknown = sorted(set(given) - set(DEFAULT_MAPPING))
        if unknown:
            raise ControllerFmuMappingError(f"mapping: unknown keys {unknown}; the keys are {list(DEFAULT_MAPPING)}")
        present: dict[str, str] = {}
        for key, name in merged.items():
            if name is None:
                continue
            if name in self._vars:
                present[key] = name
            elif key in given:
                raise ControllerFmuMappingError(f"mapping: {key} -> {name!r}: the FMU {self.path.name} has no "
                                                f"variable {name!r}")
        missing = [k for k in _REQUIRED if k not in present]
        if missing:
            raise ControllerFmuMappingError(f"mapping: the FMU {self.path.name} has no input for {missing} "
                                            "(map them to its variable names)")
        have = {g: all(k in present for k in keys) for g, keys in _GROUPS.items()}
        if not (have["torque"] or have["thrust"]):
            raise ControllerFmuMappingError(f"mapping: the FMU {self.path.name} has neither torque outputs "
                                            "(tau_phi, tau_theta, tau_psi) nor thrust outputs (f1, f2, f3)")
        self.output = "torque" if have["torque"] else "thrust"
        self.telemetry = tuple(n for n in ("h_hat", "S") if have[n])
        for key, name in present.items():
            v = self._vars[name]
            want = ("input",) if key in _INPUT_KEYS or key in _GROUPS["applied"] else \
                ("parameter",) if key == "Ts" else ("output",)
            if v.causality not in want:
                raise ControllerFmuMappingError(f"mapping: {key} -> {name!r} is a {v.causality} of the FMU; "
                                                f"it must be an {want[0]}")
        self._in_names = [present.get(k) for k in _INPUT_KEYS]
        self._out_names = [present[k] for k in _GROUPS[self.output]] + \
            [present[k] for g in self.telemetry for k in _GROUPS[g]]
        self._applied = [present[k] for k in _GROUPS["applied"]] if have["applied"] else None
        self._ts_name = present.get("Ts")

    def _check_params(self, params: dict[str, Any]) -> list[tuple[str, str, Any]]:
        """(type, name, value) per parameter, with enumeration items turned into their values."""
        out: list[tuple[str, str, Any]] = []
        for name, value in params.items():
            v = self._vars.get(name)
            if v is None:
                raise ControllerFmuMappingError(f"params: the FMU {self.path.name} has no variable {name!r}")
            if v.causality not in ("parameter", "input"):
                raise ControllerFmuMappingError(f"params: {name!r} is a {v.causality}; only parameters and "
                                                "inputs can be given")
            if name == self._ts_name:
                raise ControllerFmuMappingError(f"params: {name!r} is the sample time, passed as Ts")
            out.append(self._typed(v, value))
        return out

    def _typed(self, v, value: Any) -> tuple[str, str, Any]:
        vtype = {"Float64": "Real", "Int32": "Integer"}.get(v.type, v.type) if self.fmi3 else v.type
        integer = "Int32" if self.fmi3 else "Integer"  # the setter: fmi3SetInt32 or fmi2SetInteger
        if vtype == "Real" and isinstance(value, (int, float)) and not isinstance(value, bool):
            if not math.isfinite(value):
                raise ControllerFmuMappingError(f"params: {v.name} = {value!r} is not a finite number")
            return ("Real", v.name, float(value))
        if vtype == "Boolean" and isinstance(value, bool):
            return ("Boolean", v.name, value)
        if vtype == "Integer" and isinstance(value, int) and not isinstance(value, bool):
            return (integer, v.name, value)
        if vtype == "Enumeration":  # FMI 3.0: an Enumeration is set with fmi3SetInt64 only
            items = {item.name: int(item.value) for item in v.declaredType.items}
            kind = "Int64" if self.fmi3 else "Integer"
            if isinstance(value, str) and value in items:
                return (kind, v.name, items[value])
            if isinstance(value, int) and not isinstance(value, bool) and value in items.values():
                return (kind, v.name, value)
            raise ControllerFmuMappingError(f"params: {v.name} = {value!r}: one of {list(items)}")
        raise ControllerFmuMappingError(f"params: {v.name} = {value!r}: the FMU's variable is {v.type}")

    def _on_log(self, status: int, category: bytes | None, message: bytes | None) -> None:
        # FMI 2.0: the message is a printf format; our FMU escapes '%' as '%%' and '#' as '##'
        # (FMI 3.0: '#' only, a message is not a format)
        text = message.decode("utf-8", "replace") if message else ""
        text = (text if self.fmi3 else text.replace("%%", "%")).replace("##", "#")
        cat = category.decode("utf-8", "replace") if category else ""
        self.log.append(f"[{cat}] {text}" if cat else text)

    def _instantiate(self, md) -> None:
        unzipdir = extract(str(self.path), unzipdir=str(self._tmp))
        if self.fmi3:
            self._instantiate3(md, unzipdir)
        else:
            self._instantiate2(md, unzipdir)
        vr = lambda n: self._vars[n].valueReference  # noqa: E731
        in_idx = [i for i, n in enumerate(self._in_names) if n is not None]
        self._in_pos = in_idx
        self._in_vr = (ctypes.c_uint * len(in_idx))(*(vr(self._in_names[i]) for i in in_idx))
        self._in_buf = (ctypes.c_double * len(in_idx))()
        self._n_in = ctypes.c_size_t(len(in_idx))
        self._out_vr = (ctypes.c_uint * len(self._out_names))(*(vr(n) for n in self._out_names))
        self._out_buf = (ctypes.c_double * len(self._out_names))()
        self._n_out = ctypes.c_size_t(len(self._out_names))
        if self._applied is not None:
            self._app_vr = (ctypes.c_uint * 3)(*(vr(n) for n in self._applied[:3]))
            self._valid_vr = (ctypes.c_uint * 1)(vr(self._applied[3]))

    def _instantiate2(self, md, unzipdir: str) -> None:
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, inst, st, cat, msg: self._on_log(st, cat, msg))
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = callbacks  # kept alive as long as the instance
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName="controller")
        self.fmu.instantiate(callbacks=callbacks, loggingOn=False)
        dll = self.fmu.dll
        self._c = ctypes.c_void_p(self.fmu.component)
        self._do_step, self._set_real = _fresh(dll, "fmi2DoStep"), _fresh(dll, "fmi2SetReal")
        self._get_real, self._set_bool = _fresh(dll, "fmi2GetReal"), _fresh(dll, "fmi2SetBoolean")
        self._fn = lambda name: _fresh(dll, name)
        self._prefix = "fmi2"

    def _instantiate3(self, md, unzipdir: str) -> None:
        """FMI 3.0: the same call signatures as FMI 2.0's (below), so that step() is one code path."""
        self.fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName="controller")
        # FMI 3.0 logs only enabled categories: on, or a refused call would say nothing
        self.fmu.instantiate(loggingOn=True, logMessage=lambda env, st, cat, msg: self._on_log(st, cat, msg))
        dll = self.fmu.dll
        self._c = ctypes.c_void_p(self.fmu.component)
        step, set_f, get_f = _fresh(dll, "fmi3DoStep"), _fresh(dll, "fmi3SetFloat64"), _fresh(dll, "fmi3GetFloat64")
        set_b = _fresh(dll, "fmi3SetBoolean")
        out = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double())
        refs, keep = [ctypes.byref(x) for x in out], ctypes.c_bool(True)
        self._step_out = out
        self._do_step = lambda c, t, h, _no_set_state: step(c, t, h, keep, *refs)
        self._set_real = lambda c, vr, n, buf: set_f(c, vr, n, buf, n)
        self._get_real = lambda c, vr, n, buf: get_f(c, vr, n, buf, n)
        self._set_bool = lambda c, vr, n, ints: set_b(c, vr, n, (ctypes.c_bool * len(ints))(*map(bool, ints)), n)
        self._fn = lambda name: _fresh(dll, name)
        self._prefix = "fmi3"

    def _check(self, what: str, status: int) -> None:
        if status > 1:  # fmi2OK = 0, fmi2Warning = 1
            self._failed = True
            tail = "; ".join(list(self.log)[-3:])
            raise ControllerFmuCallError(f"controller FMU {what} returned {status_text(status)}"
                                         + (f": {tail}" if tail else ""))

    def _set_start(self, kind: str, name: str, value: Any) -> None:
        vr = (ctypes.c_uint * 1)(self._vars[name].valueReference)
        one = ctypes.c_size_t(1)
        if kind == "Real":
            st = self._set_real(self._c, vr, one, (ctypes.c_double * 1)(value))
        elif kind == "Boolean":
            st = self._set_bool(self._c, vr, one, (ctypes.c_int * 1)(int(value)))
        elif kind in ("Int32", "Int64"):
            ct = ctypes.c_int32 if kind == "Int32" else ctypes.c_int64
            st = self._fn(f"fmi3Set{kind}")(self._c, vr, one, (ct * 1)(value), one)
        else:
            st = self._fn("fmi2SetInteger")(self._c, vr, one, (ctypes.c_int * 1)(value))
        if st > 1:
            tail = "; ".join(list(self.log)[-2:])
            raise ControllerFmuMappingError(f"params: the FMU refused {name} = {value!r}: {tail}")

    def _start(self) -> None:
        """Parameters set; initialization waits for the first step (its time is the start time)."""
        self._failed = False
        self._initialized = False
        self._t_prev: float | None = None
        self._reported = False
        if self._ts_name is not None:
            self._set_start("Real", self._ts_name, self.Ts)
        for kind, name, value in self._params:
            self._set_start(kind, name, value)

    def _initialize(self, t0: float) -> None:
        d, no = ctypes.c_double, ctypes.c_int(0)
        if self.fmi3:
            false = ctypes.c_bool(False)
            self._check("fmi3EnterInitializationMode",
                        self._fn("fmi3EnterInitializationMode")(self._c, false, d(0.0), d(t0), false, d(0.0)))
        else:
            self._check("fmi2SetupExperiment", self._fn("fmi2SetupExperiment")(self._c, no, d(0.0), d(t0), no, d(0.0)))
            self._check("fmi2EnterInitializationMode", self._fn("fmi2EnterInitializationMode")(self._c))
        self._check(f"{self._prefix}ExitInitializationMode", self._fn(f"{self._prefix}ExitInitializationMode")(self._c))
        self._initialized = True

    # -- the protocol ------------------------------------------------------------------------------

    def step(self, t: float, x1, x2, x1d, x2d, x2d_dot) -> tuple[float, float, float]:
        """u_k [N m] (or thrusts [N], ``output = "thrust"``) for the inputs of sample t_k [s]."""
        if self._t_prev is None:
            self._initialize(t)
        else:
            st = self._do_step(self._c, ctypes.c_double(self._t_prev), ctypes.c_double(t - self._t_prev), 0)
            if st > 1:
                self._check(f"{self._prefix}DoStep({self._t_prev!r}, {t - self._t_prev!r})", st)
            if self._reported:
                self._set_bool(self._c, self._valid_vr, ctypes.c_size_t(1), (ctypes.c_int * 1)(0))
                self._reported = False
        values = (*x1, *x2, *x1d, *x2d, *x2d_dot)
        buf = self._in_buf
        for j, i in enumerate(self._in_pos):
            buf[j] = values[i]
        st = self._set_real(self._c, self._in_vr, self._n_in, buf)
        if st > 1:
            self._check(f"{self._prefix}Set{'Float64' if self.fmi3 else 'Real'}(inputs)", st)
        st = self._get_real(self._c, self._out_vr, self._n_out, self._out_buf)
        if st > 1:
            self._check(f"{self._prefix}Get{'Float64' if self.fmi3 else 'Real'}(outputs)", st)
        self._t_prev = t
        out = self._out_buf
        return (out[0], out[1], out[2])

    def report_applied(self, tau) -> None:
        """The torque [N m] that really acted after the last step: reported to the FMU's TDE at the
        next DoStep, when the FMU has applied-torque inputs (else ignored, as the protocol allows)."""
        if self._applied is None or self._t_prev is None:
            return
        st = self._set_real(self._c, self._app_vr, ctypes.c_size_t(3), (ctypes.c_double * 3)(*tau))
        if st > 1:
            self._check(f"{self._prefix}Set{'Float64' if self.fmi3 else 'Real'}(tau_applied)", st)
        st = self._set_bool(self._c, self._valid_vr, ctypes.c_size_t(1), (ctypes.c_int * 1)(1))
        if st > 1:
            self._check(f"{self._prefix}SetBoolean(tau_applied_valid)", st)
        self._reported = True

    def reset(self) -> None:
        """Back to the state after construction (fmi2Reset/fmi3Reset, the parameters set again)."""
        self._check(f"{self._prefix}Reset", self._fn(f"{self._prefix}Reset")(self._c))
        self.log.clear()
        self._start()

    def _triple(self, group: str) -> tuple[float, float, float]:
        if group not in self.telemetry:
            raise AttributeError(f"the controller FMU has no {group} outputs")
        j = 3 * (1 + self.telemetry.index(group))
        return (self._out_buf[j], self._out_buf[j + 1], self._out_buf[j + 2])

    @property
    def h_hat(self) -> tuple[float, float, float]:
        """TDE estimate [rad/s^2] of the last step (when the FMU has h_hat outputs)."""
        return self._triple("h_hat")

    @property
    def S(self) -> tuple[float, float, float]:
        """Sliding variable [rad/s] of the last step (when the FMU has S outputs)."""
        return self._triple("S")

    # -- end ---------------------------------------------------------------------------------------

    def close(self) -> None:
        """Free the instance, unload the library, remove the extracted files."""
        if getattr(self, "_closed", True):
            return
        self._closed = True
        try:
            if self._initialized and not self._failed:
                self._fn(f"{self._prefix}Terminate")(self._c)
            self.fmu.freeInstance()
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self) -> "FmuController":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass

"""Build the plant FMUs from the C sources in ``fmu_src/`` (one model core, two FMI versions).

=========  ===============================  ====================================================
variant    file                             contents
=========  ===============================  ====================================================
``fmi2``   ``TriRotorAttitude.fmu``         FMI 2.0, Model Exchange and Co-Simulation
``fmi3``   ``TriRotorAttitude-fmi3.fmu``    FMI 3.0, Model Exchange and Co-Simulation
=========  ===============================  ====================================================

Each FMU is compiled by :mod:`trirotor_control.cbuild` (the one C build of the project: ``$CC``
or ``cc``, its flag set, its digest and atomic write) and zipped as::

    modelDescription.xml
    binaries/<platform>/TriRotorAttitude.<so|dylib>     linux64 / x86_64-linux, ...
    sources/   the C files, their headers, the FMI headers (FMI 3.0: and buildDescription.xml)
    documentation/index.html, documentation/externalDependencies.txt

Builds go to ``build_dir``, by default :func:`trirotor_control.cbuild.default_build_dir`
(``$TRIROTOR_BUILD_DIR``, the checkout's ``build/``, or the per-user cache ``~/.cache/trirotor/<version>``),
never into site-packages or the current folder. In an installed package the C sources are package
data (``trirotor/_fmu_src``); in a checkout they are ``fmu_src/``.

A build is skipped when the FMU already carries the stamp of its inputs: the sha256 of every file
under the sources, of this module, the variant and the compiler command line. The stamp is the zip's
comment, so FMU and stamp can never disagree. The zip is written to a temporary file and renamed into
place, so a process reading the FMU never sees half a file.

This module imports nothing from the rest of ``trirotor`` (only ``trirotor_control.cbuild``).
"""

from __future__ import annotations

import platform as _platform_module
import re
import sys
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

from trirotor_control import cbuild
from trirotor_control.cbuild import default_build_dir

__all__ = [
    "add_zip_member",
    "COMPILE_FLAGS",
    "FMU_SRC",
    "FmuBuildError",
    "FmuVariant",
    "MODEL_IDENTIFIER",
    "VARIANTS",
    "build_all",
    "build_fmu",
    "default_build_dir",
    "ensure_fmu",
    "one_translation_unit",
    "platform_folder",
]


def _find_sources() -> Path:
    """The C sources: package data next to this module when installed, else the checkout's fmu_src/."""
    package = Path(__file__).resolve().parents[1]   # harness/trirotor (or site-packages/trirotor)
    packaged = package / "_fmu_src"
    if (packaged / "model.c").is_file():
        return packaged
    return package.parents[1] / "fmu_src"


FMU_SRC: Path = _find_sources()

MODEL_IDENTIFIER = "TriRotorAttitude"

#: The model core and the machinery shared by every wrapper, in compile order.
#: The FMI layer (fmi/) is shared with the other models (fmu_src/controller/, fmu_src/source/).
CORE_SOURCES = ("model.c", "fmi/trig.c", "cosim.c", "plant.c", "fmi/instance.c")
CORE_HEADERS = ("model.h", "config.h", "fmi/trig.h", "cosim.h", "fmi/instance.h")

#: The flags every FMU is compiled with: the one flag set of trirotor_control.cbuild, for an FMU.
COMPILE_FLAGS = cbuild.FMU_FLAGS

DOCUMENTATION = ("documentation/index.html", "documentation/externalDependencies.txt")

_STAMP_PREFIX = b"trirotor-fmu-build sha256="
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # fixed timestamps: same inputs, same zip


@dataclass(frozen=True)
class FmuVariant:
    """One FMU built from the shared sources: its FMI version, wrapper and files."""

    name: str                 # "fmi2" | "fmi3"
    fmi_version: str          # modelDescription fmiVersion
    file_name: str            # the .fmu in the build folder
    model_description: str    # file in fmu_src/ shipped as modelDescription.xml
    wrapper: str              # the version's wrapper (.c)
    fmi_headers: tuple[str, ...]
    extra_sources: tuple[str, ...] = ()  # further files shipped in sources/

    @property
    def c_sources(self) -> tuple[str, ...]:
        return (*CORE_SOURCES, self.wrapper)

    @property
    def shipped_sources(self) -> tuple[str, ...]:
        """The C files as sources/ holds them (one flat folder) and the model descriptions list them."""
        return tuple(Path(name).name for name in self.c_sources)


VARIANTS: dict[str, FmuVariant] = {
    "fmi2": FmuVariant("fmi2", "2.0", f"{MODEL_IDENTIFIER}.fmu", "modelDescription.xml", "fmi/fmi2_wrapper.c",
                       ("include/fmi2Functions.h", "include/fmi2FunctionTypes.h", "include/fmi2TypesPlatform.h")),
    "fmi3": FmuVariant("fmi3", "3.0", f"{MODEL_IDENTIFIER}-fmi3.fmu", "modelDescription-fmi3.xml", "fmi/fmi3_wrapper.c",
                       ("include/fmi3Functions.h", "include/fmi3FunctionTypes.h", "include/fmi3PlatformTypes.h"),
                       ("buildDescription.xml",)),
}


class FmuBuildError(cbuild.CBuildError):
    """An FMU could not be built. ``output`` holds the compiler's output, if it ran."""


def _variant(name: str) -> FmuVariant:
    try:
        return VARIANTS[name]
    except (KeyError, TypeError):
        raise FmuBuildError(f"unknown FMU variant {name!r}; known: {', '.join(VARIANTS)}") from None


def platform_folder(fmi_version: str) -> str:
    """The FMU's binaries/ folder for this machine in FMI ``fmi_version`` ("2.0": ``linux64``,
    ``darwin64``; "3.0": ``<arch>-<os>``, e.g. ``x86_64-linux``); FmuBuildError where unsupported."""
    is_64bit = sys.maxsize > 2**32
    machine = _platform_module.machine().lower()
    arch = {"amd64": "x86_64", "x86_64": "x86_64", "arm64": "aarch64", "aarch64": "aarch64"}.get(machine, machine)
    system = "linux" if sys.platform.startswith("linux") else "darwin" if sys.platform == "darwin" else None
    if system is None or not is_64bit:
        raise FmuBuildError(f"building the FMU is not supported on {sys.platform!r} "
                            f"({'64' if is_64bit else '32'}-bit)")
    return f"{system}64" if fmi_version.startswith("2") else f"{arch}-{system}"


def _platform(variant: FmuVariant) -> tuple[str, str]:
    """Platform folder of the variant's FMI version and the shared-library suffix."""
    return platform_folder(variant.fmi_version), cbuild.shared_library_suffix(FmuBuildError)


def _compile_args(variant: FmuVariant, src: Path) -> dict:
    """The arguments of :func:`trirotor_control.cbuild.compile_command` for the variant's library."""
    return {"include_dirs": (src / "include", src, src / "fmi"), "flags": cbuild.FMU_FLAGS}


def _source_files(src: Path) -> list[Path]:
    files = [p for p in src.rglob("*") if p.is_file() and "__pycache__" not in p.parts
             and not p.name.startswith(".") and p.suffix != ".pyc"]
    return sorted(files, key=lambda p: p.relative_to(src).as_posix())


def _stamp(variant: FmuVariant, src: Path) -> bytes:
    """Digest of everything that determines the FMU's bytes: every file under the sources, this
    module, the variant and the compiler command (with placeholder paths, so that the stamp does
    not depend on where we build)."""
    placeholder = Path("SRC")
    command = cbuild.compile_command([placeholder / n for n in variant.c_sources], "OUT",
                                     **_compile_args(variant, placeholder))
    files = ((p.relative_to(src).as_posix(), p) for p in _source_files(src))
    key = cbuild.digest(files, Path(__file__).read_bytes(), variant.name, "\0".join(command))
    return _STAMP_PREFIX + key.encode()


def _current_stamp(fmu: Path) -> bytes | None:
    try:
        with zipfile.ZipFile(fmu) as zf:
            return zf.comment
    except (OSError, zipfile.BadZipFile):
        return None


def _read_xml(path: Path) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        raise FmuBuildError(f"cannot read {path}: {e}") from e


def _config_guid(src: Path) -> str:
    config = (src / "config.h").read_text(encoding="utf-8")
    m = re.search(r'#define\s+MODEL_GUID\s+"([^"]+)"', config)
    if m is None:
        raise FmuBuildError(f"{src / 'config.h'} defines no MODEL_GUID")
    return m.group(1)


def _check_description(variant: FmuVariant, src: Path) -> None:
    """The model description and config.h must agree: GUID / instantiation token, identifiers and
    the list of sources a tool compiles (<SourceFiles> in FMI 2.0, buildDescription.xml in FMI 3.0)."""
    xml_path = src / variant.model_description
    root = _read_xml(xml_path)
    guid = _config_guid(src)
    token_attr = "guid" if variant.fmi_version == "2.0" else "instantiationToken"
    if root.get("fmiVersion") != variant.fmi_version:
        raise FmuBuildError(f"{xml_path.name}: fmiVersion is {root.get('fmiVersion')!r}, expected "
                            f"{variant.fmi_version!r}")
    if root.get(token_attr) != guid:
        raise FmuBuildError(f"GUID mismatch: {xml_path.name} has {token_attr}={root.get(token_attr)!r}, "
                            f"config.h has {guid!r}")
    for interface in ("ModelExchange", "CoSimulation"):
        element = root.find(interface)
        if element is None or element.get("modelIdentifier") != MODEL_IDENTIFIER:
            raise FmuBuildError(f"{xml_path.name} must declare {interface} with modelIdentifier="
                                f"{MODEL_IDENTIFIER!r}")
        if variant.fmi_version == "2.0":
            listed = tuple(f.get("name") for f in element.findall("SourceFiles/File"))
            if listed != variant.shipped_sources:
                raise FmuBuildError(f"<{interface}><SourceFiles> lists {listed}, the build compiles "
                                    f"{variant.shipped_sources}")
    if variant.fmi_version == "3.0":
        build = _read_xml(src / "buildDescription.xml")
        listed = tuple(f.get("name") for f in build.findall("BuildConfiguration/SourceFileSet/SourceFile"))
        if listed != variant.shipped_sources:
            raise FmuBuildError(f"buildDescription.xml lists {listed}, the build compiles {variant.shipped_sources}")


def add_zip_member(zf: zipfile.ZipFile, arcname: str, data: bytes, mode: int = 0o644,
                   stored: bool = False) -> None:
    """One file into an FMU or SSP archive, reproducibly: a fixed timestamp, Unix permissions
    ``mode``, deflated (``stored``: as is, for a member that is a zip already)."""
    info = zipfile.ZipInfo(arcname, date_time=_ZIP_DATE)
    info.compress_type = zipfile.ZIP_STORED if stored else zipfile.ZIP_DEFLATED
    info.external_attr = (0o100000 | mode) << 16
    zf.writestr(info, data)


def one_translation_unit(sources: Iterable[Path], folder: Path, name: str) -> Path:
    """A C file in ``folder`` that includes each of ``sources`` (absolute paths, in order), so that
    the compiler sees the library as one translation unit: the FMI layer's small functions are then
    inlined into every FMI call (the C loop of paper_tracking through the FMU 2.51 -> 2.29 ms a
    run). The same flags and the same IEEE arithmetic (-ffp-contract=off): the binary computes the
    numbers that the files compiled one by one compute, as any tool that rebuilds sources/ does."""
    unit = folder / name
    unit.write_text("".join(f'#include "{Path(s).resolve().as_posix()}"\n' for s in sources), encoding="utf-8")
    return unit


def _compile(variant: FmuVariant, src: Path, library: Path) -> None:
    unit = one_translation_unit([src / name for name in variant.c_sources], library.parent, "fmu_all.c")
    cbuild.compile_shared_library([unit], library, what=f"the {variant.name} FMU", error=FmuBuildError,
                                  **_compile_args(variant, src))


def build_fmu(build_dir: Path | str | None = None, force: bool = False, variant: str = "fmi2") -> Path:
    """Compile one FMU (``variant`` "fmi2" or "fmi3") into ``build_dir`` and return its path.

    ``build_dir`` defaults to :func:`default_build_dir`. Unless ``force`` is true, nothing is done
    when the existing FMU was built from the same sources, flags and compiler command. Raises
    :class:`FmuBuildError` for an unknown variant, a compiler that fails (with its output) or is
    missing, or sources that disagree with each other.
    """
    spec = _variant(variant)
    build_dir = Path(build_dir) if build_dir is not None else default_build_dir()
    src = FMU_SRC
    fmu = build_dir / spec.file_name
    platform_dir, suffix = _platform(spec)

    stamp = _stamp(spec, src)
    if not force and fmu.is_file() and _current_stamp(fmu) == stamp:
        return fmu

    _check_description(spec, src)
    with cbuild.staging(build_dir, "fmu", error=FmuBuildError) as tmp:
        library = tmp / f"{MODEL_IDENTIFIER}{suffix}"
        _compile(spec, src, library)
        partial = tmp / f"{spec.file_name}.partial"
        with zipfile.ZipFile(partial, "w") as zf:
            add_zip_member(zf, "modelDescription.xml", (src / spec.model_description).read_bytes())
            add_zip_member(zf, f"binaries/{platform_dir}/{library.name}", library.read_bytes(), 0o755)
            for name in (*spec.c_sources, *CORE_HEADERS, *spec.fmi_headers, *spec.extra_sources):
                add_zip_member(zf, f"sources/{Path(name).name}", (src / name).read_bytes())
            for name in DOCUMENTATION:
                add_zip_member(zf, name, (src / name).read_bytes())
            zf.comment = stamp
        cbuild.publish(partial, fmu)
    return fmu


def build_all(build_dir: Path | str | None = None, force: bool = False,
              names: Iterable[str] | None = None) -> list[Path]:
    """Build the FMUs named in ``names`` (default: every variant, in :data:`VARIANTS` order) and
    return their paths in that order. Unknown names raise :class:`FmuBuildError` before anything
    is built."""
    chosen = list(VARIANTS) if names is None else list(dict.fromkeys(names))
    for name in chosen:
        _variant(name)
    return [build_fmu(build_dir, force=force, variant=name) for name in chosen]


def ensure_fmu(variant: str = "fmi2") -> Path:
    """The FMU of ``variant`` in :func:`default_build_dir`, rebuilt first if any source changed."""
    return build_fmu(default_build_dir(), variant=variant)

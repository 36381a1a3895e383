"""Build ``TriRotorAttitude.fmu`` (FMI 2.0 Model Exchange) from the C sources in ``fmu_src/``.

The FMU is compiled with the system C compiler (``cc``, or ``$CC``) and zipped as::

    modelDescription.xml
    binaries/<platform>/TriRotorAttitude.<so|dylib>
    sources/{model.c, fmi2_wrapper.c, model.h, config.h, fmi2*.h}

A build is skipped when the FMU already carries the stamp of the current inputs: the sha256 of
every file under ``fmu_src/``, of this module and of the compiler command line. The stamp is the
zip's comment, so FMU and stamp can never disagree. The zip is written to a temporary file and
renamed into place, so a process reading the FMU never sees half a file.

This module deliberately imports nothing from the rest of ``trirotor``.
"""

from __future__ import annotations

import hashlib
import os
import re
import shlex
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

__all__ = [
    "COMPILE_FLAGS",
    "DEFAULT_BUILD_DIR",
    "FMU_SRC",
    "FmuBuildError",
    "MODEL_IDENTIFIER",
    "build_fmu",
    "ensure_fmu",
]

REPO_ROOT = Path(__file__).resolve().parents[1]
FMU_SRC: Path = REPO_ROOT / "fmu_src"
DEFAULT_BUILD_DIR: Path = REPO_ROOT / "build"

MODEL_IDENTIFIER = "TriRotorAttitude"

#: Translation units, in the order given to the compiler (also listed in <SourceFiles>).
C_SOURCES = ("model.c", "fmi2_wrapper.c")
#: Headers shipped in ``sources/`` next to the C files (the FMI ones are vendored in include/).
HEADERS = ("model.h", "config.h", "include/fmi2Functions.h", "include/fmi2FunctionTypes.h",
           "include/fmi2TypesPlatform.h")

COMPILE_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror",
                 "-fvisibility=hidden", "-fPIC", "-O2")

_STAMP_PREFIX = b"trirotor-fmu-build sha256="
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # fixed timestamps: same inputs, same zip


class FmuBuildError(RuntimeError):
    """The FMU could not be built. ``output`` holds the compiler's output, if it ran."""

    def __init__(self, message: str, output: str = "") -> None:
        super().__init__(message + (f"\n{output}" if output else ""))
        self.output = output


def _platform() -> tuple[str, str, tuple[str, ...]]:
    """FMI 2.0 platform folder, shared-library suffix and extra link flags for this machine."""
    is_64bit = sys.maxsize > 2**32
    if sys.platform.startswith("linux") and is_64bit:
        return "linux64", ".so", ("-Wl,--no-undefined",)
    if sys.platform == "darwin" and is_64bit:
        return "darwin64", ".dylib", ()
    raise FmuBuildError(f"building the FMU is not supported on {sys.platform!r} "
                        f"({'64' if is_64bit else '32'}-bit)")


def _compiler() -> list[str]:
    cc = os.environ.get("CC", "").strip() or "cc"
    return shlex.split(cc)


def _compile_command(src: Path, output: Path) -> list[str]:
    _, _, link_flags = _platform()
    return [*_compiler(), *COMPILE_FLAGS, "-shared", f"-I{src / 'include'}",
            "-o", str(output), *(str(src / name) for name in C_SOURCES), *link_flags, "-lm"]


def _source_files(src: Path) -> list[Path]:
    files = [p for p in src.rglob("*") if p.is_file() and "__pycache__" not in p.parts
             and not p.name.startswith(".")]
    return sorted(files, key=lambda p: p.relative_to(src).as_posix())


def _stamp(src: Path) -> bytes:
    """Digest of everything that determines the FMU's bytes."""
    h = hashlib.sha256()
    for path in _source_files(src):
        h.update(path.relative_to(src).as_posix().encode() + b"\0")
        h.update(hashlib.sha256(path.read_bytes()).digest())
    h.update(Path(__file__).read_bytes())
    # the command with placeholder paths, so that the stamp does not depend on where we build
    h.update("\0".join(_compile_command(Path("SRC"), Path("OUT"))).encode())
    return _STAMP_PREFIX + h.hexdigest().encode()


def _current_stamp(fmu: Path) -> bytes | None:
    try:
        with zipfile.ZipFile(fmu) as zf:
            return zf.comment
    except (OSError, zipfile.BadZipFile):
        return None


def _check_guid(src: Path) -> None:
    """modelDescription.xml and config.h must carry the same GUID and model identifier."""
    try:
        root = ET.parse(src / "modelDescription.xml").getroot()
    except (OSError, ET.ParseError) as e:
        raise FmuBuildError(f"cannot read {src / 'modelDescription.xml'}: {e}") from e
    config = (src / "config.h").read_text(encoding="utf-8")
    m = re.search(r'#define\s+MODEL_GUID\s+"([^"]+)"', config)
    if m is None:
        raise FmuBuildError(f"{src / 'config.h'} defines no MODEL_GUID")
    if root.get("guid") != m.group(1):
        raise FmuBuildError(f"GUID mismatch: modelDescription.xml has {root.get('guid')!r}, "
                            f"config.h has {m.group(1)!r}")
    me = root.find("ModelExchange")
    if me is None or me.get("modelIdentifier") != MODEL_IDENTIFIER:
        raise FmuBuildError(f"modelDescription.xml must declare ModelExchange with "
                            f"modelIdentifier={MODEL_IDENTIFIER!r}")
    listed = tuple(f.get("name") for f in me.findall("SourceFiles/File"))
    if listed != C_SOURCES:
        raise FmuBuildError(f"<SourceFiles> lists {listed}, the build compiles {C_SOURCES}")


def _add(zf: zipfile.ZipFile, arcname: str, data: bytes, mode: int = 0o644) -> None:
    info = zipfile.ZipInfo(arcname, date_time=_ZIP_DATE)
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = (0o100000 | mode) << 16
    zf.writestr(info, data)


def build_fmu(build_dir: Path | None = None, force: bool = False) -> Path:
    """Compile ``fmu_src/`` into ``<build_dir>/TriRotorAttitude.fmu`` and return its path.

    ``build_dir`` defaults to :data:`DEFAULT_BUILD_DIR`. Unless ``force`` is true, nothing is
    done when the existing FMU was built from the same sources, flags and compiler command.
    Raises :class:`FmuBuildError` when the compiler fails (with its output) or is missing.
    """
    build_dir = Path(build_dir) if build_dir is not None else DEFAULT_BUILD_DIR
    src = FMU_SRC
    fmu = build_dir / f"{MODEL_IDENTIFIER}.fmu"
    platform_dir, suffix, _ = _platform()

    stamp = _stamp(src)
    if not force and fmu.is_file() and _current_stamp(fmu) == stamp:
        return fmu

    _check_guid(src)
    build_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=build_dir, prefix=".fmu-build-") as tmp:
        library = Path(tmp) / f"{MODEL_IDENTIFIER}{suffix}"
        command = _compile_command(src, library)
        try:
            result = subprocess.run(command, capture_output=True, text=True, check=False)
        except OSError as e:
            raise FmuBuildError(f"cannot run the C compiler {command[0]!r} (set CC?): {e}") from e
        output = (result.stdout + result.stderr).strip()
        if result.returncode != 0:
            raise FmuBuildError(f"compiling the FMU failed (exit code {result.returncode}): "
                                f"{shlex.join(command)}", output)

        partial = Path(tmp) / f"{MODEL_IDENTIFIER}.fmu.partial"
        with zipfile.ZipFile(partial, "w") as zf:
            _add(zf, "modelDescription.xml", (src / "modelDescription.xml").read_bytes())
            _add(zf, f"binaries/{platform_dir}/{library.name}", library.read_bytes(), 0o755)
            for name in (*C_SOURCES, *HEADERS):
                _add(zf, f"sources/{Path(name).name}", (src / name).read_bytes())
            zf.comment = stamp
        os.replace(partial, fmu)  # atomic: same directory tree, same file system
    return fmu


def ensure_fmu() -> Path:
    """The FMU in :data:`DEFAULT_BUILD_DIR`, rebuilt first if any source changed."""
    return build_fmu(DEFAULT_BUILD_DIR)

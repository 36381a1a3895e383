"""Where compiled artefacts (FMUs, the C controller library) go: one rule for every build.

1. ``$TRIROTOR_BUILD_DIR`` when set;
2. in a source checkout (this package sits in ``<checkout>/controller/trirotor_control``, ``fmu_src/`` beside ``controller/``):
   ``<checkout>/build`` (git-ignored);
3. otherwise, for an installed package: the per-user cache ``$XDG_CACHE_HOME/trirotor/<version>``
   (``~/.cache/trirotor/<version>`` without XDG_CACHE_HOME), never site-packages or the current folder.

:func:`build_shared_library` compiles C sources into a shared library in that folder, the way
``trirotor.fmi.fmu_build`` builds the FMU: with ``$CC`` (default ``cc``), atomically (compiled to a
temporary file in the same folder, then renamed), and only when needed. The library's file name
carries a digest of everything that determines its bytes (``lib<name>-<digest>.so``): the sources
and headers, the compiler command line, the machine and this module. A changed source or flag thus
gives a new file, never a stale one, and a process that loaded an older build keeps its own copy
(``dlopen`` of a replaced file under the same name would silently return the old code). Older
builds are left in place (a few tens of kB each); delete the folder to clean up.

Standard library only: the controller package has no third-party dependency.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shlex
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

__all__ = ["C_FLAGS", "CBuildError", "build_shared_library", "default_build_dir", "source_checkout"]

#: Flags of every shared-library build. -ffp-contract=off: no fused multiply-add, so the C code
#: computes what the Python code computes, bit for bit.
C_FLAGS = ("-std=c99", "-O2", "-fPIC", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic", "-Werror")

_VERSION = "0.2.0"  # kept equal to trirotor_control.__version__ (a test checks)


def source_checkout() -> Path | None:
    """The root of the source checkout this package runs from, or None when it is installed."""
    root = Path(__file__).resolve().parents[2]   # <checkout>/controller/trirotor_control/_build.py
    if (root / "fmu_src").is_dir() and (root / "controller" / "trirotor_control" / "_build.py").is_file():
        return root
    return None


def default_build_dir() -> Path:
    """The folder builds go to by default (see the module docstring for the rule)."""
    env = os.environ.get("TRIROTOR_BUILD_DIR", "").strip()
    if env:
        return Path(env).expanduser()
    root = source_checkout()
    if root is not None:
        return root / "build"
    cache = os.environ.get("XDG_CACHE_HOME", "").strip() or str(Path.home() / ".cache")
    return Path(cache).expanduser() / "trirotor" / _VERSION


class CBuildError(RuntimeError):
    """A shared library could not be built. ``output`` holds the compiler's output, if it ran."""

    def __init__(self, message: str, output: str = "") -> None:
        super().__init__(message + (f"\n{output}" if output else ""))
        self.output = output


def _compiler() -> list[str]:
    return shlex.split(os.environ.get("CC", "").strip() or "cc")


def _library_suffix() -> tuple[str, tuple[str, ...]]:
    """File suffix and extra link flags of a shared library on this platform."""
    if sys.platform.startswith("linux") or sys.platform.startswith("freebsd"):
        return ".so", ("-Wl,--no-undefined",)
    if sys.platform == "darwin":
        return ".dylib", ()
    raise CBuildError(f"building a shared library with cc is not supported on {sys.platform!r}")


def _command(sources: Sequence[Path], output: Path, flags: Sequence[str]) -> list[str]:
    _, link_flags = _library_suffix()
    includes = dict.fromkeys(f"-I{s.parent}" for s in sources)  # ordered, no duplicates
    return [*_compiler(), *flags, "-shared", *includes, "-o", str(output),
            *(str(s) for s in sources), *link_flags, "-lm"]


def _digest(sources: Sequence[Path], depends: Sequence[Path], flags: Sequence[str]) -> str:
    """sha256 of what determines the library's bytes (paths replaced by names, so that the same
    sources give the same digest wherever they are installed)."""
    h = hashlib.sha256()
    for path in (*sources, *depends):
        h.update(path.name.encode() + b"\0")
        h.update(hashlib.sha256(path.read_bytes()).digest())
    placeholders = [Path("SRC") / s.name for s in sources]
    h.update("\0".join(_command(placeholders, Path("OUT"), flags)).encode())
    h.update(f"{sys.platform}\0{platform.machine()}\0".encode())
    h.update(Path(__file__).read_bytes())
    return h.hexdigest()


def build_shared_library(name: str, sources: Sequence[Path | str], *, depends: Sequence[Path | str] = (),
                         build_dir: Path | str | None = None, flags: Sequence[str] = C_FLAGS,
                         force: bool = False) -> Path:
    """Compile ``sources`` (C files; ``depends``: headers they include) into a shared library.

    Returns ``<build_dir>/lib<name>-<digest16><.so|.dylib>``; ``build_dir`` defaults to
    :func:`default_build_dir`. Nothing is compiled when that file exists already (unless
    ``force``). Raises :class:`CBuildError` with the compiler's output when it fails or is missing.
    """
    srcs = [Path(s).resolve() for s in sources]
    deps = [Path(d).resolve() for d in depends]
    for path in (*srcs, *deps):
        if not path.is_file():
            raise CBuildError(f"C source {path} not found")
    out_dir = Path(build_dir) if build_dir is not None else default_build_dir()
    suffix, _ = _library_suffix()
    library = out_dir / f"lib{name}-{_digest(srcs, deps, flags)[:16]}{suffix}"
    if library.is_file() and not force:
        return library
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise CBuildError(f"cannot create the build folder {out_dir}: {e}") from e
    with tempfile.TemporaryDirectory(dir=out_dir, prefix=f".{name}-build-") as tmp:
        partial = Path(tmp) / library.name
        command = _command(srcs, partial, flags)
        try:
            result = subprocess.run(command, capture_output=True, text=True, check=False)
        except OSError as e:
            raise CBuildError(f"cannot run the C compiler {command[0]!r} (set CC?): {e}") from e
        if result.returncode != 0:
            raise CBuildError(f"compiling {name} failed (exit code {result.returncode}): "
                              f"{shlex.join(command)}", (result.stdout + result.stderr).strip())
        os.replace(partial, library)  # atomic: same folder, same file system
    return library

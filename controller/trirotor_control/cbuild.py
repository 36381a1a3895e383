"""The one C build of the project: every C artefact (the plant FMUs, the controller FMUs, the ctypes
libraries of the controller and the allocator, the native engine) is compiled through this module.

One compiler lookup, one flag set, one digest and one atomic write:

- the compiler is ``$CC`` parsed with :func:`shlex.split` (``CC="ccache gcc -m64"`` works), ``cc``
  when unset or blank (:func:`compiler`);
- every artefact is compiled with :data:`C_FLAGS` (C99, warnings as errors, ``-O2``, and
  ``-ffp-contract=off``: no fused multiply-add, so C computes what the Python code computes, bit for
  bit), plus only preprocessor definitions of the artefact's own (``-DSMC_TDE_MAX_DELAY=32``); an
  FMU adds ``-fvisibility=hidden`` (:data:`FMU_FLAGS`) so that it exports the standard's functions
  only, which its FMI headers mark as exported;
- what determines an artefact's bytes (its inputs by name and content, the compiler command line
  with placeholder paths, the machine, this module) is one sha256 (:func:`digest`);
- an artefact is built in a temporary folder beside its destination and renamed into place
  (:func:`staging`, :func:`publish`), so a reader never sees half a file.

Where builds go (:func:`default_build_dir`), one rule for every artefact:

1. ``$TRIROTOR_BUILD_DIR`` when set;
2. in a source checkout (this package sits in ``<checkout>/controller/trirotor_control``,
   ``fmu_src/`` beside ``controller/``): ``<checkout>/build`` (git-ignored);
3. otherwise, for an installed package: the per-user cache ``$XDG_CACHE_HOME/trirotor/<version>``
   (``~/.cache/trirotor/<version>`` without XDG_CACHE_HOME), never site-packages or the current folder.

:func:`build_shared_library` names a ctypes library by its digest (``lib<name>-<digest16>.so``): a
changed source or definition gives a new file, never a stale one, and a process that loaded an
older build keeps its own copy (``dlopen`` of a replaced file under the same name would silently
return the old code). Older builds are left in place (a few tens of kB each); delete the folder to
clean up. The FMU builds (``trirotor.fmi.fmu_build``, ``trirotor.fmi.controller_fmu``) keep a fixed
file name and carry the digest as the zip's comment instead: rebuilt when a source changes.

Standard library only: the controller package has no third-party dependency.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import platform
import shlex
import subprocess
import sys
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

__all__ = [
    "C_FLAGS",
    "FMU_FLAGS",
    "CBuildError",
    "build_shared_library",
    "compile_command",
    "compile_shared_library",
    "compiler",
    "default_build_dir",
    "digest",
    "publish",
    "shared_library_suffix",
    "source_checkout",
    "staging",
]

#: The flags of every C artefact. -ffp-contract=off: no fused multiply-add, so the C code computes
#: what the Python code computes, bit for bit.
C_FLAGS = ("-std=c99", "-O2", "-fPIC", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic", "-Werror")
#: An FMU's: :data:`C_FLAGS`, and only the functions its FMI headers mark exported are visible.
FMU_FLAGS = (*C_FLAGS, "-fvisibility=hidden")

_VERSION = "0.2.0"  # kept equal to trirotor_control.__version__ (a test checks)


class CBuildError(RuntimeError):
    """A C artefact could not be built. ``output`` holds the compiler's output, if it ran."""

    def __init__(self, message: str, output: str = "") -> None:
        super().__init__(message + (f"\n{output}" if output else ""))
        self.output = output


def source_checkout() -> Path | None:
    """The root of the source checkout this package runs from, or None when it is installed."""
    root = Path(__file__).resolve().parents[2]   # <checkout>/controller/trirotor_control/cbuild.py
    if (root / "fmu_src").is_dir() and (root / "controller" / "trirotor_control" / "cbuild.py").is_file():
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


def compiler() -> list[str]:
    """The C compiler's command: ``$CC`` split as a shell would (shlex), ``["cc"]`` when unset."""
    return shlex.split(os.environ.get("CC", "")) or ["cc"]


def shared_library_suffix(error: type[CBuildError] = CBuildError) -> str:
    """``.so`` or ``.dylib``; ``error`` on a platform this build does not support."""
    if sys.platform.startswith("linux") or sys.platform.startswith("freebsd"):
        return ".so"
    if sys.platform == "darwin":
        return ".dylib"
    raise error(f"building a shared library with cc is not supported on {sys.platform!r}")


def _link_flags() -> tuple[str, ...]:
    if sys.platform == "darwin":
        return ()
    # --no-as-needed: libm stays a DT_NEEDED dependency although a source may refer to it weakly
    return ("-Wl,--no-undefined", "-Wl,--no-as-needed")


def compile_command(sources: Sequence[Path | str], output: Path | str, *, include_dirs: Sequence[Path | str] = (),
                    defines: Sequence[str] = (), flags: Sequence[str] = C_FLAGS) -> list[str]:
    """The command line that compiles ``sources`` into the shared library ``output``.

    ``include_dirs``: -I folders in order (default: the sources' folders); ``defines``: ``NAME`` or
    ``NAME=VALUE`` (each becomes ``-D...``); ``flags``: :data:`C_FLAGS` or :data:`FMU_FLAGS`.
    """
    if tuple(flags) not in (C_FLAGS, FMU_FLAGS):
        raise ValueError("flags must be cbuild.C_FLAGS or cbuild.FMU_FLAGS (one flag set for every artefact)")
    dirs = include_dirs or [Path(s).parent for s in sources]
    includes = dict.fromkeys(f"-I{d}" for d in dirs)  # ordered, no duplicates
    return [*compiler(), *flags, *(f"-D{d}" for d in defines), "-shared", *includes, "-o", str(output),
            *(str(s) for s in sources), *_link_flags(), "-lm"]


def compile_shared_library(sources: Sequence[Path | str], output: Path | str, *, what: str,
                           include_dirs: Sequence[Path | str] = (), defines: Sequence[str] = (),
                           flags: Sequence[str] = C_FLAGS, error: type[CBuildError] = CBuildError) -> None:
    """Run :func:`compile_command`; ``error`` (with the compiler's output) when the compiler fails or
    cannot be run. ``what`` names the artefact in the message."""
    command = compile_command(sources, output, include_dirs=include_dirs, defines=defines, flags=flags)
    try:
        result = subprocess.run(command, capture_output=True, text=True, check=False)
    except OSError as e:
        raise error(f"cannot run the C compiler {command[0]!r} (set CC?): {e}") from e
    if result.returncode != 0:
        raise error(f"compiling {what} failed (exit code {result.returncode}): {shlex.join(command)}",
                    (result.stdout + result.stderr).strip())


def digest(inputs: Iterable[tuple[str, Path]], *parts: str | bytes) -> str:
    """sha256 (hex) of what determines an artefact's bytes: each input file by ``name`` and content,
    the ``parts`` (the command line with placeholder paths, so that the same sources give the same
    digest wherever they lie; the calling module's source), the machine and this module."""
    h = hashlib.sha256()
    for name, path in inputs:
        h.update(name.encode() + b"\0")
        h.update(hashlib.sha256(Path(path).read_bytes()).digest())
    for part in parts:
        h.update((part if isinstance(part, bytes) else part.encode()) + b"\0")
    h.update(f"{sys.platform}\0{platform.machine()}\0".encode())
    h.update(Path(__file__).read_bytes())
    return h.hexdigest()


@contextlib.contextmanager
def staging(out_dir: Path | str, prefix: str, error: type[CBuildError] = CBuildError) -> Iterator[Path]:
    """A temporary folder inside ``out_dir`` (created if needed; ``error`` when it cannot be) to
    build in: same file system, so :func:`publish` is an atomic rename. Removed afterwards."""
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise error(f"cannot create the build folder {out_dir}: {e}") from e
    with tempfile.TemporaryDirectory(dir=out_dir, prefix=f".{prefix}-build-") as tmp:
        yield Path(tmp)


def publish(partial: Path, final: Path) -> Path:
    """Move a finished artefact from its :func:`staging` folder into place, atomically."""
    os.replace(partial, final)
    return final


def build_shared_library(name: str, sources: Sequence[Path | str], *, depends: Sequence[Path | str] = (),
                         build_dir: Path | str | None = None, defines: Sequence[str] = (),
                         force: bool = False) -> Path:
    """Compile ``sources`` (C files; ``depends``: headers they include) into a shared library with
    :data:`C_FLAGS` and the preprocessor ``defines`` (``NAME`` or ``NAME=VALUE``).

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
    placeholders = [Path("SRC") / s.name for s in srcs]
    command = "\0".join(compile_command(placeholders, "OUT", defines=defines))
    key = digest(((p.name, p) for p in (*srcs, *deps)), command)
    library = out_dir / f"lib{name}-{key[:16]}{shared_library_suffix()}"
    if library.is_file() and not force:
        return library
    with staging(out_dir, name) as tmp:
        partial = tmp / library.name
        compile_shared_library(srcs, partial, what=name, defines=defines)
        publish(partial, library)
    return library

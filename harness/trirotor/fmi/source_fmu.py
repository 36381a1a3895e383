"""The signal-source FMU: ``SignalSource.fmu`` (FMI 2.0) or ``SignalSource-fmi3.fmu`` (FMI 3.0),
Co-Simulation, no inputs, 15 real outputs that play a table of sampled values.

=============================  ================================================================
``SOURCE_OUTPUTS``             the outputs, in value-reference order: the controller FMU's
                               reference inputs (``phi_ref`` .. ``psi_ddot_ref``) and the plant
                               FMU's disturbance inputs (``tau_d_*``, ``h_*``), same names, so
                               that they connect one to one
``write_signal_table``         the table as ``resources/signals.csv`` reads it (time, then one
                               column per output; floats as Python's shortest round-trip repr)
``ensure_source_fmu``          an FMU playing a table (rows or a CSV file) at a path of yours;
                               the binary is compiled once into the build folder and reused
=============================  ================================================================

The C model is ``fmu_src/source/source.c`` on the FMI layer of ``fmu_src/fmi/`` (the plant's and
the controller's). The FMU reads the table at instantiation; a bad table refuses the instance
with a log line naming the file and the line (docs/fmu.md, "The signal-source FMU").

Layer: FMU building and loading (imports trirotor.fmi.fmu_build only).
"""

from __future__ import annotations

import hashlib
import math
import os
import platform
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path
from typing import Mapping, Sequence

from trirotor_control import cbuild

from trirotor.fmi.fmu_build import FMU_SRC, FmuBuildError, add_zip_member, default_build_dir

__all__ = ["SOURCE_IDENTIFIER", "SOURCE_OUTPUTS", "SOURCE_SRC", "TABLE_FILE", "ensure_source_fmu",
           "write_signal_table"]

SOURCE_IDENTIFIER = "SignalSource"
#: The FMU's C model and model descriptions; the FMI layer is fmu_src/fmi/.
SOURCE_SRC: Path = FMU_SRC / "source"
#: The table's name inside the FMU's resources/ folder (SOURCE_TABLE_FILE of config.h).
TABLE_FILE = "signals.csv"
_AXES = ("phi", "theta", "psi")
SOURCE_OUTPUTS: tuple[str, ...] = (
    *(f"{a}_ref" for a in _AXES), *(f"{a}_dot_ref" for a in _AXES), *(f"{a}_ddot_ref" for a in _AXES),
    *(f"tau_d_{a}" for a in _AXES), *(f"h_{a}" for a in _AXES),
)
#: FMI version -> (file, model description, wrapper), sources relative to fmu_src/.
_VARIANTS = {
    "2.0": (f"{SOURCE_IDENTIFIER}.fmu", "modelDescription.xml", "fmi/fmi2_wrapper.c", "fmi2"),
    "3.0": (f"{SOURCE_IDENTIFIER}-fmi3.fmu", "modelDescription-fmi3.xml", "fmi/fmi3_wrapper.c", "fmi3"),
}
_HEADERS = ("source/config.h", "fmi/instance.h")
_STAMP_PREFIX = b"trirotor-source-fmu-build sha256="


def _variant(fmi_version: str) -> tuple[str, str, str, str]:
    try:
        return _VARIANTS[fmi_version]
    except (KeyError, TypeError):
        raise FmuBuildError(f"fmi_version {fmi_version!r}: the signal-source FMU is built for "
                            f"{' or '.join(map(repr, _VARIANTS))}") from None


def _sources(fmi_version: str) -> tuple[str, ...]:
    return ("source/source.c", "fmi/instance.c", _variant(fmi_version)[2])


def _binary_folder(fmi_version: str) -> str:
    if not (sys.platform.startswith("linux") and sys.maxsize > 2**32):
        raise FmuBuildError("building the signal-source FMU is supported on 64-bit Linux only")
    return "linux64" if fmi_version == "2.0" else f"{'aarch64' if platform.machine() == 'aarch64' else 'x86_64'}-linux"


def _compile_command(fmi_version: str, output: Path, src: Path) -> list[str]:
    """The one C build's command (trirotor_control.cbuild: $CC, the FMU flag set) for this FMU."""
    return cbuild.compile_command([src / s for s in _sources(fmi_version)], output, flags=cbuild.FMU_FLAGS,
                                  include_dirs=(src / "include", src / "source", src / "fmi"))


def _stamp(fmi_version: str) -> bytes:
    h = hashlib.sha256()
    for path in sorted([*SOURCE_SRC.rglob("*"), *(FMU_SRC / "fmi").glob("*"), *(FMU_SRC / "include").glob("*")]):
        if path.is_file() and "__pycache__" not in path.parts:
            h.update(path.relative_to(FMU_SRC).as_posix().encode() + b"\0" + hashlib.sha256(path.read_bytes()).digest())
    h.update(Path(__file__).read_bytes())
    h.update("\0".join(_compile_command(fmi_version, Path("OUT"), Path("SRC"))).encode())
    return _STAMP_PREFIX + h.hexdigest().encode()



def _build_template(fmi_version: str, build_dir: Path) -> Path:
    """The FMU without its table in ``build_dir`` (compiled when a source changed)."""
    file_name, description, _, _ = _variant(fmi_version)
    template = build_dir / f".template-{file_name}"
    stamp = _stamp(fmi_version)
    try:
        with zipfile.ZipFile(template) as zf:
            if zf.comment == stamp:
                return template
    except (OSError, zipfile.BadZipFile):
        pass
    build_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=build_dir, prefix=".source-fmu-build-") as tmp:
        library = Path(tmp) / f"{SOURCE_IDENTIFIER}.so"
        cbuild.compile_shared_library([FMU_SRC / s for s in _sources(fmi_version)], library,
                                      what="the signal-source FMU", error=FmuBuildError, flags=cbuild.FMU_FLAGS,
                                      include_dirs=(FMU_SRC / "include", FMU_SRC / "source", FMU_SRC / "fmi"))
        partial = Path(tmp) / "template.partial"
        with zipfile.ZipFile(partial, "w") as zf:
            add_zip_member(zf, "modelDescription.xml", (SOURCE_SRC / description).read_bytes())
            add_zip_member(zf, f"binaries/{_binary_folder(fmi_version)}/{library.name}", library.read_bytes(), 0o755)
            for name in (*_sources(fmi_version), *_HEADERS):
                add_zip_member(zf, f"sources/{Path(name).name}", (FMU_SRC / name).read_bytes())
            add_zip_member(zf, "documentation/index.html", (SOURCE_SRC / "documentation" / "index.html").read_bytes())
            zf.comment = stamp
        os.replace(partial, template)
    return template


def write_signal_table(path: Path | str, time: Sequence[float], columns: Mapping[str, Sequence[float]]) -> Path:
    """Write ``time`` [s] and one column per output (names of :data:`SOURCE_OUTPUTS`, every one of
    them, SI units) as the FMU's CSV table; floats as ``repr`` (they read back bit for bit).

    Raises :class:`ValueError` for an unknown or missing column, a column of another length, a
    non-finite value or a time that does not increase strictly: the FMU would refuse the table."""
    names = set(columns)
    if names != set(SOURCE_OUTPUTS):
        raise ValueError(f"signal table: unknown columns {sorted(names - set(SOURCE_OUTPUTS))}, missing "
                         f"{sorted(set(SOURCE_OUTPUTS) - names)} (the FMU's outputs: {', '.join(SOURCE_OUTPUTS)})")
    n = len(time)
    if n == 0:
        raise ValueError("signal table: no rows")
    for name in ("time", *SOURCE_OUTPUTS):
        values = time if name == "time" else columns[name]
        if len(values) != n:
            raise ValueError(f"signal table: column {name!r} has {len(values)} values, time has {n}")
        bad = next((i for i, v in enumerate(values) if not math.isfinite(float(v))), None)
        if bad is not None:
            raise ValueError(f"signal table: {name}[{bad}] = {values[bad]!r} is not finite")
    for i in range(1, n):
        if not float(time[i]) > float(time[i - 1]):
            raise ValueError(f"signal table: time[{i}] = {time[i]!r} is not after time[{i - 1}] = {time[i - 1]!r}")
    lines = [",".join(f'"{c}"' for c in ("time", *SOURCE_OUTPUTS))]
    lines += [",".join(repr(float(v)) for v in (time[i], *(columns[c][i] for c in SOURCE_OUTPUTS)))
              for i in range(n)]
    path = Path(path)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def ensure_source_fmu(table: Path | str | tuple[Sequence[float], Mapping[str, Sequence[float]]], fmu: Path | str,
                      fmi_version: str = "2.0", build_dir: Path | str | None = None) -> Path:
    """Write the signal-source FMU that plays ``table`` to ``fmu`` and return its path.

    ``table`` is a CSV file in the FMU's format (copied as it is; the FMU checks it when it is
    instantiated) or ``(time, columns)`` as :func:`write_signal_table` takes them. The binary
    comes from ``build_dir`` (default :func:`trirotor.fmi.fmu_build.default_build_dir`), compiled
    there when a source changed. The file is written atomically (a temporary in the same folder)."""
    build = Path(build_dir) if build_dir is not None else default_build_dir()
    template = _build_template(fmi_version, build)
    fmu = Path(fmu)
    fmu.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=fmu.parent, prefix=".source-fmu-") as tmp:
        csv = Path(tmp) / TABLE_FILE
        if isinstance(table, (str, Path)):
            shutil.copyfile(table, csv)
        else:
            write_signal_table(csv, *table)
        partial = Path(tmp) / "fmu.partial"
        with zipfile.ZipFile(template) as src, zipfile.ZipFile(partial, "w") as zf:
            for info in src.infolist():
                zf.writestr(info, src.read(info))
            add_zip_member(zf, f"resources/{TABLE_FILE}", csv.read_bytes())
        os.replace(partial, fmu)
    return fmu

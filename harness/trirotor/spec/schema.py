"""What every file schema shares: the strict pydantic base model and the "did you mean" helper."""

from __future__ import annotations

import codecs
import difflib
import os
import re
import stat
from pathlib import Path
from typing import Iterable

from pydantic import BaseModel, ConfigDict

# A name used as a folder under the results folder (scenario and sweep names): no separators, no
# '.' or '..', nothing a file system treats specially.
FOLDER_NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")
#: The longest such name: a file system takes 255 bytes a name, and the results folder adds
#: ``.partial``, ``.previous`` and ``.lock`` beside it (and a sweep ``-<N>.toml``).
MAX_FOLDER_NAME = 128


class StrictModel(BaseModel):
    """Unknown fields are errors, NaN and inf are refused, values are immutable, and no lax
    coercion: ``"0.3"`` is not a number and ``"no"`` is not a bool (an int is a valid float)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True, strict=True)


def did_you_mean(word: object, choices: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices`` to ``word``, or ``""``; a word is
    never suggested for itself."""
    word = str(word)
    close = difflib.get_close_matches(word, sorted({c for c in choices if c != word}), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def check_folder_name(name: str) -> str:
    """``name`` if it can be a folder under the results folder, else ValueError saying why."""
    if "\0" in name or not FOLDER_NAME_RE.match(name) or name in (".", ".."):
        raise ValueError(f"{name!r} is used as a folder name: letters, digits, '_', '-' and '.' only "
                         "(not '.' or '..')")
    if len(name) > MAX_FOLDER_NAME:
        raise ValueError(f"{name[:20]!r}... is used as a folder name: {len(name)} characters, more than the "
                         f"{MAX_FOLDER_NAME} a folder name may have")
    return name


#: Scenario and sweep files are small: a larger one is refused before it is read.
MAX_FILE_BYTES = 4 * 1024 * 1024


class FileProblem(ValueError):
    """A file cannot be read as text; ``str()`` says why without quoting its content."""


def read_text_file(path: Path, limit: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of a regular file (a UTF-8 byte-order mark is dropped). Raises FileProblem for
    a missing, unreadable, special (FIFO, device), oversized, UTF-16 or non-UTF-8 file; it never
    blocks on a FIFO and never echoes the content."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise FileProblem("file not found") from None
    except OSError as exc:  # a symlink loop, a name too long, a permission on a folder
        raise FileProblem(f"cannot read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise FileProblem("is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise FileProblem("is not a regular file (a FIFO, a device or a socket)")
    if st.st_size > limit:
        raise FileProblem(f"is {st.st_size} bytes; such files are limited to {limit} bytes")
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise FileProblem(f"cannot read: {exc.strerror or exc}") from None
    if data.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        raise FileProblem("is UTF-16 text; TOML files must be UTF-8 (convert it, e.g. with "
                          "`iconv -f UTF-16 -t UTF-8`)")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise FileProblem(f"is not UTF-8 text (invalid byte at offset {exc.start})") from None


#: An FMU archive member (a binary, a resource) larger than this is refused before anything is
#: extracted, and so is an archive whose members add up to more than MAX_FMU_TOTAL_BYTES: a zip
#: declares each member's size in its directory, so a decompression bomb is seen unopened.
MAX_FMU_MEMBER_BYTES = 256 * 1024 * 1024
MAX_FMU_TOTAL_BYTES = 1024 * 1024 * 1024
MAX_FMU_MEMBERS = 100_000


class FmuArchiveProblem(ValueError):
    """An FMU file is not an archive that may be extracted; ``str()`` says why."""


def check_fmu_archive(path: Path, member_limit: int = MAX_FMU_MEMBER_BYTES,
                      total_limit: int = MAX_FMU_TOTAL_BYTES) -> None:
    """Raise FmuArchiveProblem unless ``path`` is a zip archive whose members are each at most
    ``member_limit`` bytes, ``total_limit`` together, and none with an absolute or ``..`` name
    (it would be extracted outside its folder). Reads only the archive's directory."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
    except (OSError, zipfile.BadZipFile, ValueError) as exc:
        raise FmuArchiveProblem(f"{path}: not a readable FMU (zip) archive: {exc}") from None
    if len(infos) > MAX_FMU_MEMBERS:
        raise FmuArchiveProblem(f"{path}: the archive has {len(infos)} members; an FMU may have {MAX_FMU_MEMBERS}")
    total = 0
    for info in infos:
        if info.file_size > member_limit:
            raise FmuArchiveProblem(f"{path}: the archive member {info.filename!r} declares {info.file_size} bytes; "
                                    f"an FMU member may have at most {member_limit} bytes (refused before extraction)")
        parts = Path(info.filename).parts
        if info.filename.startswith(("/", "\\")) or ".." in parts:
            raise FmuArchiveProblem(f"{path}: the archive member {info.filename!r} would be extracted outside its folder")
        total += info.file_size
    if total > total_limit:
        raise FmuArchiveProblem(f"{path}: the archive's members declare {total} bytes together; an FMU may have "
                                f"at most {total_limit} bytes (refused before extraction)")

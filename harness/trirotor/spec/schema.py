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

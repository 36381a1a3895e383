"""What every file schema shares: the strict pydantic base model and the "did you mean" helper."""

from __future__ import annotations

import difflib
import re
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

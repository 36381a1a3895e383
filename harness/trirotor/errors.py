"""Exit codes and the errors that carry them (the bottom layer: imports nothing of the harness).

Exit codes of every ``trirotor`` command: 0 all criteria passed, 1 some criteria failed (or a run
ended early), 2 bad input (an invalid scenario or sweep file, a bad argument), 3 the FMU could not be
built or loaded, 4 results could not be written (disk full, permission), 70 an internal error (a bug),
130 interrupted.
"""

from __future__ import annotations

EXIT_PASS, EXIT_FAIL, EXIT_BAD_INPUT, EXIT_BUILD, EXIT_WRITE, EXIT_INTERRUPTED = 0, 1, 2, 3, 4, 130
EXIT_INTERNAL = 70  # a bug of ours (sysexits' EX_SOFTWARE)


class TrirotorError(Exception):
    """An error the command line reports as ``prefix + message``, exiting with ``exit_code``."""

    exit_code = EXIT_BAD_INPUT
    prefix = "error: "  # "" for errors whose message starts with the file at fault


class BadInput(TrirotorError):
    """A bad argument or file, found before anything runs (exit code 2)."""


class WriteError(TrirotorError):
    """Results could not be written (exit code 4): the disk, not the input, is at fault."""

    exit_code = EXIT_WRITE

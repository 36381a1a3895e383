"""Work done in a forked child process beside this one, on a second core: the sweep's histograms
are drawn there while this process draws the rest (matplotlib is single-threaded; after a sweep
its workers have stopped and the cores are free).

A fork costs a few milliseconds (the child shares the parent's imported modules, fonts and data);
a process started afresh would import matplotlib again (about 0.5 s). Where no fork is
available (Windows), only one CPU is ours, or the child fails or does not finish in time, the
caller does the work itself: the result is the same files, and an error is raised where it would
have been without the child.
"""

from __future__ import annotations

import os
import signal
import sys
import time
import warnings
from typing import Callable


def usable_cpus() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def start(work: Callable[[], None]) -> int | None:
    """Fork a child that runs ``work`` and exits (status 0 when it returned, 1 when it raised);
    its pid, or None where no fork is available or useful (fewer than two CPUs)."""
    if not hasattr(os, "fork") or usable_cpus() < 2:
        return None
    for stream in (sys.stdout, sys.stderr):  # nothing buffered is written twice
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    with warnings.catch_warnings():
        # Python 3.12 warns when other threads exist (an idle Dask pool after a sweep): the child
        # runs only ``work``, in its one thread, and leaves with os._exit.
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:  # the child
        status = 1
        try:
            work()
            status = 0
        except BaseException:  # noqa: BLE001 - the parent does the work again and sees the error
            pass
        finally:
            os._exit(status)
    return pid


def stop(pid: int) -> None:
    """Kill the child ``pid`` and reap it (this process's own work failed, or its wait was cut short)."""
    try:
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
    except (ChildProcessError, ProcessLookupError):
        pass


def finish(pid: int, timeout_s: float = 120.0) -> bool:
    """Wait for the child ``pid`` (killed after ``timeout_s``, or when this wait is interrupted):
    True when its work returned; False too when its status cannot be known (SIGCHLD ignored)."""
    deadline = time.monotonic() + timeout_s
    try:
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                return os.waitstatus_to_exitcode(status) == 0
            if time.monotonic() > deadline:
                stop(pid)
                return False
            time.sleep(0.002)
    except ChildProcessError:  # reaped by someone else: its status is lost
        return False
    except BaseException:
        stop(pid)
        raise

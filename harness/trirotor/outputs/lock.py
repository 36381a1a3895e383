"""One writer per results folder: the lock of ``trirotor run``, ``sweep`` and ``compare``.

A folder ``<parent>/<name>`` is written by one process at a time. The writer holds
``<parent>/<name>.lock``: an exclusive ``flock`` on it (which the kernel drops when the process
dies, however it dies) and its pid as the content (for the message of the one that waits). A second
writer refuses at once with :class:`FolderBusy` (exit code 4) naming the holder's pid; a lock whose
holder is gone is taken over. A lock file that holds the pid of a live process but no flock (a
writer of an older version) is respected too: its pid is alive, so the folder is busy.

:class:`ResultsFolder` is a run's folder on top of the lock: written into ``<name>.partial`` and
renamed into place, so that it is never half done, and never written through a symlink.
"""

from __future__ import annotations

import fcntl
import os
import shutil
from pathlib import Path

from trirotor.errors import WriteError

__all__ = ["FolderBusy", "FolderLock", "ResultsFolder", "check_folder_slot"]


class FolderBusy(WriteError):
    """Another live process writes the folder (exit code 4, like any folder that cannot be written)."""


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def _read_pid(fd: int) -> int | None:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        return int(os.read(fd, 64).decode("ascii", "replace").strip())
    except (OSError, ValueError):
        return None


def check_folder_slot(path: Path, what: str = "results folder") -> None:
    """WriteError (exit 4, naming ``path``) when ``path`` is something a folder cannot be written
    as: a regular file or another non-folder. A symlink is never written through: a dangling one is
    removed later by the writer (it holds no result), one that points to a folder is refused."""
    if path.is_symlink():
        if path.exists():
            raise WriteError(f"{path}: the {what} is a symbolic link (to {os.readlink(path)}); results "
                             "are never written through a link: remove it or choose another -o")
        return
    if path.exists() and not path.is_dir():
        raise WriteError(f"{path}: the {what} cannot be created: a file of that name is in the way")


class FolderLock:
    """The lock of ``folder`` (the file ``<folder>.lock`` beside it); see the module docstring."""

    def __init__(self, folder: Path | str) -> None:
        self.folder = Path(folder)
        self.path = self.folder.with_name(self.folder.name + ".lock")
        self._fd: int | None = None
        self._made: list[Path] = []  # the folders acquire() created for the lock, innermost first

    @property
    def held(self) -> bool:
        return self._fd is not None

    def __enter__(self) -> "FolderLock":
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def _busy(self, pid: int | None) -> FolderBusy:
        who = f"pid {pid}" if pid is not None else "pid unknown"
        return FolderBusy(f"{self.folder}: another trirotor process ({who}) is writing these results "
                          f"({self.path} exists); wait for it or choose another -o")

    def acquire(self) -> None:
        """Take the lock at once or raise FolderBusy / WriteError (idempotent for this object)."""
        if self._fd is not None:
            return
        missing = [p for p in (self.folder.parent, *self.folder.parent.parents) if not p.exists()]
        try:
            self.folder.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise WriteError(f"cannot create {self.folder.parent}: {exc}") from None
        self._made = missing
        if self.path.is_symlink() or self.path.is_dir():  # O_NOFOLLOW refuses a link; say what is there
            raise WriteError(f"{self.path}: the lock file cannot be created: a "
                             f"{'symbolic link' if self.path.is_symlink() else 'folder'} of that name is in the way")
        for _ in range(20):  # retried only when the lock file was replaced under us
            fd = self._open()
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                pid = _read_pid(fd)
                os.close(fd)
                raise self._busy(pid) from None
            if not self._same_file(fd):
                os.close(fd)
                continue
            pid = _read_pid(fd)
            if pid is not None and pid != os.getpid() and _pid_alive(pid):
                os.close(fd)  # a live writer without the flock (an older version): respected
                raise self._busy(pid)
            try:
                os.ftruncate(fd, 0)
                os.lseek(fd, 0, os.SEEK_SET)
                os.write(fd, f"{os.getpid()}\n".encode())
            except OSError as exc:
                os.close(fd)
                raise WriteError(f"cannot write the lock {self.path}: {exc}") from None
            self._fd = fd
            return
        raise self._busy(None)

    def _open(self) -> int:
        try:
            return os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise WriteError(f"cannot create the lock {self.path}: {exc.strerror or exc}") from None

    def _same_file(self, fd: int) -> bool:
        """The locked file is still the one at ``path`` (a releasing writer unlinks it)."""
        try:
            a, b = os.fstat(fd), os.stat(self.path, follow_symlinks=False)
        except OSError:
            return False
        return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)

    def release(self) -> None:
        """Remove the lock file and drop the lock (idempotent)."""
        fd, self._fd = self._fd, None
        if fd is None:
            return
        try:
            if self._same_file(fd):
                self.path.unlink(missing_ok=True)
        finally:
            os.close(fd)
        made, self._made = self._made, []
        for p in made:  # created for the lock alone (a command refused before it wrote): not left behind
            try:
                p.rmdir()
            except OSError:
                break  # not empty: the results are in it


class ResultsFolder:
    """One run's results folder ``<parent>/<name>``, written so that it is never half done:

    - ``<name>.lock`` (:class:`FolderLock`): a second process refuses (exit 4) while the writer lives;
    - :meth:`retire` renames an existing ``<name>`` to ``<name>.previous`` before the run starts, so
      that an interrupted run never leaves the old result looking current;
    - the new files go to ``<name>.partial``; :meth:`commit` renames it to ``<name>`` and removes
      ``<name>.previous``. Interrupted: ``<name>.partial`` and ``<name>.previous`` stay, named as what
      they are.

    A symlink is never written through: a dangling one at any of these names is removed (it holds
    no result), one that points somewhere is refused (exit 4); a file where the folder should be is
    refused with its path (exit 4).
    """

    #: Subfolders of a run's folder written by other commands (``trirotor compare``'s): a new run
    #: result takes them over from the one it replaces, so that a rerun does not delete them.
    KEEP = ("compare",)

    def __init__(self, outdir: Path, keep: tuple[str, ...] = KEEP) -> None:
        self.outdir = Path(outdir)
        self.keep = keep
        self._lock = FolderLock(self.outdir)
        self.lock = self._lock.path
        self.partial = self.outdir.with_name(self.outdir.name + ".partial")
        self.previous = self.outdir.with_name(self.outdir.name + ".previous")

    def __enter__(self) -> "ResultsFolder":
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def check(self) -> None:
        """WriteError when the folder (or its .partial / .previous) cannot be written as a folder,
        or when it holds a sweep's results (a run would replace them: names must not collide)."""
        for p in (self.outdir, self.partial, self.previous):
            check_folder_slot(p)
        if (self.outdir / "sweep.json").is_file() and not self.outdir.is_symlink():
            raise WriteError(f"{self.outdir}: holds the results of a sweep (sweep.json); a run's results would "
                             "replace them: give the scenario another name or choose another -o")

    def acquire(self) -> None:
        """Take the lock (idempotent for this object) and check the names it will write."""
        self._lock.acquire()
        try:
            self.check()
        except BaseException:
            self._lock.release()
            raise

    def release(self) -> None:
        self._lock.release()

    def retire(self) -> None:
        """Mark an existing result as not current: ``<name>`` -> ``<name>.previous``."""
        self.check()
        try:
            if self.outdir.is_symlink():  # dangling (check refuses any other): it holds no result
                self.outdir.unlink()
            elif self.outdir.exists():
                remove(self.previous)
                os.replace(self.outdir, self.previous)
        except OSError as exc:
            raise WriteError(f"cannot move the previous results {self.outdir} aside: {exc}") from None

    def stage(self) -> Path:
        """A fresh, empty ``<name>.partial`` to write into."""
        self.check()
        try:
            remove(self.partial)
            self.partial.mkdir(parents=True)
        except OSError as exc:
            raise WriteError(f"cannot create {self.partial}: {exc}") from None
        return self.partial

    def commit(self) -> None:
        """``<name>.partial`` becomes ``<name>`` (with the previous result's ``keep`` subfolders,
        default :attr:`KEEP`); the previous result is removed."""
        self.retire()
        try:
            for name in self.keep:
                kept = self.previous / name
                if kept.is_dir() and not kept.is_symlink() and not (self.partial / name).exists():
                    os.replace(kept, self.partial / name)
            os.replace(self.partial, self.outdir)
            remove(self.previous)
        except OSError as exc:
            raise WriteError(f"cannot move {self.partial} into place: {exc}") from None


def remove(path: Path) -> None:
    """Remove a file, a link (not what it points to) or a folder tree; nothing when absent."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()

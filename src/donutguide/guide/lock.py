"""One guider per run folder: a lock held for as long as the guider runs.

Two guiders on one folder and log would both pulse the mount for every frame. The
lock is an advisory lock on ``RUN_FOLDER/guide.lock`` (``flock`` on Linux and macOS,
``msvcrt.locking`` on Windows, chosen when the lock is taken so that the module imports
everywhere), and the file holds the holder's PID and start time for the message the
second guider gives. The operating system releases the lock when its process ends
however it ends, so the lock left by a guider killed with ``kill -9`` (or a power cut)
is simply taken over. A guider that stops cleanly removes the file.
"""

from __future__ import annotations

import atexit
import importlib
import os
import sys
import time
from pathlib import Path

from donutguide.errors import DonutguideError

__all__ = ["RunFolderLocked", "RunLock"]

_WINDOWS_BYTE = 1 << 20
"""Where the one locked byte lies on Windows: beyond the PID text, which stays readable
(Windows' byte-range locks are mandatory, and may lie past the end of the file)."""


class RunFolderLocked(DonutguideError):
    """Another guider holds the run folder; the message names its PID."""


def _try_lock(descriptor: int) -> bool:
    """Take the exclusive lock on the open file without waiting; False when it is held."""
    if sys.platform == "win32":
        msvcrt = importlib.import_module("msvcrt")
        os.lseek(descriptor, _WINDOWS_BYTE, os.SEEK_SET)
        try:
            msvcrt.locking(descriptor, msvcrt.LK_NBLCK, 1)
        except OSError:
            return False
        finally:
            os.lseek(descriptor, 0, os.SEEK_SET)
        return True
    fcntl = importlib.import_module("fcntl")
    try:
        fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True


def _unlock(descriptor: int) -> None:
    if sys.platform == "win32":
        msvcrt = importlib.import_module("msvcrt")
        os.lseek(descriptor, _WINDOWS_BYTE, os.SEEK_SET)
        msvcrt.locking(descriptor, msvcrt.LK_UNLCK, 1)
    else:
        fcntl = importlib.import_module("fcntl")
        fcntl.flock(descriptor, fcntl.LOCK_UN)


def _same_file(descriptor: int, path: Path) -> bool:
    """Whether ``path`` still names the open file (a guider stopping removes it)."""
    try:
        named = os.stat(path)
    except FileNotFoundError:
        return False
    held = os.fstat(descriptor)
    return (named.st_dev, named.st_ino) == (held.st_dev, held.st_ino)


class RunLock:
    """The lock on a run folder, taken by `acquire` and given back by `release`.

    Parameters
    ----------
    folder : path-like
        The run folder (made when missing).
    """

    def __init__(self, folder: str | os.PathLike) -> None:
        self.path = Path(folder) / "guide.lock"
        self._descriptor: int | None = None

    def acquire(self) -> RunLock:
        """Take the lock, or raise `RunFolderLocked` naming the guider that holds it."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        binary = getattr(os, "O_BINARY", 0)
        for _ in range(20):  # a guider stopping between open and lock removed the file
            descriptor = os.open(self.path, os.O_RDWR | os.O_CREAT | binary, 0o644)
            if not _try_lock(descriptor):
                self._refuse(descriptor)
            if _same_file(descriptor, self.path):
                break
            _unlock(descriptor)
            os.close(descriptor)
        else:
            msg = f"the run folder's lock {self.path} keeps being removed while it is taken"
            raise RunFolderLocked(msg)
        os.ftruncate(descriptor, 0)
        started = time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime())
        os.write(descriptor, f"{os.getpid()} {started}\n".encode())
        os.fsync(descriptor)
        self._descriptor = descriptor
        atexit.register(self.release)  # a start that fails later still gives it back
        return self

    def _refuse(self, descriptor: int) -> None:
        holder = os.read(descriptor, 200).decode("utf-8", "replace").split()
        os.close(descriptor)
        pid = holder[0] if holder else "unknown"
        since = f", guiding since {holder[1]} UTC" if len(holder) > 1 else ""
        msg = (
            f"the run folder {self.path.parent} is in use by another guider (PID {pid}"
            f"{since}); stop it first, or give this one another run.folder"
        )
        raise RunFolderLocked(msg) from None

    def release(self) -> None:
        """Give the lock back and remove the file (a no-op when not held)."""
        if self._descriptor is None:
            return
        descriptor, self._descriptor = self._descriptor, None
        atexit.unregister(self.release)
        if sys.platform != "win32":  # removed while held: nobody takes a file going away
            self.path.unlink(missing_ok=True)
        _unlock(descriptor)
        os.close(descriptor)
        if sys.platform == "win32":  # an open file cannot be removed there
            try:
                self.path.unlink(missing_ok=True)
            except PermissionError:
                pass  # another guider has just opened it to take it

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()

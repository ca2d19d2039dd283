"""One guider per run folder: a lock held for as long as the guider runs.

Two guiders on one folder and log would both pulse the mount for every frame. The
lock is an advisory ``flock`` on ``RUN_FOLDER/guide.lock``, which also holds the
holder's PID and start time for the message the second guider gives. The kernel
releases the lock when its process ends however it ends, so the lock left by a
guider killed with ``kill -9`` (or a power cut) is simply taken over.
"""

from __future__ import annotations

import fcntl
import os
import time
from pathlib import Path

from donutguide.errors import DonutguideError

__all__ = ["RunFolderLocked", "RunLock"]


class RunFolderLocked(DonutguideError):
    """Another guider holds the run folder; the message names its PID."""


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
        descriptor = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(descriptor, 200).decode("utf-8", "replace").split()
            os.close(descriptor)
            pid = holder[0] if holder else "unknown"
            since = f", guiding since {holder[1]} UTC" if len(holder) > 1 else ""
            msg = (
                f"the run folder {self.path.parent} is in use by another guider (PID {pid}"
                f"{since}); stop it first, or give this one another run.folder"
            )
            raise RunFolderLocked(msg) from None
        os.ftruncate(descriptor, 0)
        started = time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime())
        os.write(descriptor, f"{os.getpid()} {started}\n".encode())
        os.fsync(descriptor)
        self._descriptor = descriptor
        return self

    def release(self) -> None:
        """Give the lock back (the file stays, holding the last guider's PID)."""
        if self._descriptor is not None:
            fcntl.flock(self._descriptor, fcntl.LOCK_UN)
            os.close(self._descriptor)
            self._descriptor = None

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()

"""Reading the small files a configuration names, never more than a small file holds.

``camera.calibration = "/dev/zero"`` or a configuration that is a pipe would otherwise be
read until memory runs out.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["MAX_FILE_BYTES", "read_small_file"]

MAX_FILE_BYTES = 1 << 20
"""The largest configuration or calibration file read: 1 MiB (they are a few kB)."""


def read_small_file(path: Path, limit: int = MAX_FILE_BYTES) -> bytes:
    """Return the bytes of regular file ``path`` when it holds at most ``limit`` bytes.

    Raises
    ------
    FileNotFoundError
        When there is no such file.
    ValueError
        When ``path`` is not a regular file (a folder, a device, a pipe) or is larger than
        ``limit``; the message says which.
    OSError
        When the file cannot be opened or read.
    """
    # not blocking on a pipe; Windows has neither the flag nor pipes in its folders
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    descriptor = os.open(path, flags)
    mode = os.fstat(descriptor).st_mode
    if not stat.S_ISREG(mode):
        os.close(descriptor)
        kind = "a folder" if stat.S_ISDIR(mode) else "a device or a pipe"
        msg = f"is {kind}, not a file"
        raise ValueError(msg)
    with os.fdopen(descriptor, "rb") as stream:
        content = stream.read(limit + 1)
    if len(content) > limit:
        msg = f"is larger than {limit // 1024} kB; expected a small text file"
        raise ValueError(msg)
    return content

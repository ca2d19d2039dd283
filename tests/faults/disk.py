"""A small tmpfs mounted (as root) for the full-disk fault, unmounted by the test."""

from __future__ import annotations

import contextlib
import os
import subprocess
from pathlib import Path

import pytest

__all__ = ["fill", "small_disk"]


@contextlib.contextmanager
def small_disk(folder: Path, size: str = "4m"):
    """Mount a tmpfs of ``size`` on ``folder`` for the block; skip, saying why, where it cannot.

    Under ``DONUTGUIDE_NO_SKIP=1`` (CI) the skip fails the run, as every skip does.
    """
    folder.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs for the full-disk fault needs root")
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size},mode=0755", "tmpfs", str(folder)],
        capture_output=True,
        text=True,
        check=False,
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=False)


def fill(folder: Path, name: str = "filler") -> Path:
    """Fill the file system of ``folder`` to the last byte; return the filler file."""
    filler = folder / name
    with open(filler, "wb") as out:
        with contextlib.suppress(OSError):
            while True:
                out.write(bytes(1 << 16))
                out.flush()
    with contextlib.suppress(OSError), open(filler, "ab") as out:  # the last few bytes
        while True:
            out.write(b"\0")
            out.flush()
    return filler

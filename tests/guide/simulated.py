"""`donutguide guide --simulate` in its own process, as a newcomer runs it."""

from __future__ import annotations

import os
import resource
import socket
import subprocess
import sys
from pathlib import Path

from tests.guide.test_real_servers import Guiding

__all__ = ["SimulatedGuiding", "free_port"]


def free_port() -> int:
    """A TCP port free on 127.0.0.1 just now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _limit_files(count: int) -> None:
    resource.setrlimit(resource.RLIMIT_NOFILE, (count, count))


class SimulatedGuiding(Guiding):
    """``guide --simulate --cadence CADENCE --out FOLDER ARGS...``, stopped by its PID."""

    def __init__(self, folder: Path, cadence: float, *args: str, files: int | None = None):
        """``files``: the process's limit of open file descriptors (RLIMIT_NOFILE)."""
        folder.mkdir(parents=True, exist_ok=True)
        self.config = folder / "observatory.toml"
        self.log = folder / "guide.out"
        command = ["guide", "--simulate", "--cadence", str(cadence), "--out", str(folder / "run")]
        with open(self.log, "wb") as out:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "donutguide.cli", *command, *args],
                stdout=out,
                stderr=subprocess.STDOUT,
                env={**os.environ, "PYTHONUNBUFFERED": "1"},
                preexec_fn=None if files is None else lambda: _limit_files(files),
            )
        self.database = folder / "run" / "guide.sqlite"

    def __enter__(self) -> SimulatedGuiding:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

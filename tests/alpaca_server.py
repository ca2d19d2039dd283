"""Run ``alpaca-simulators`` on a free local port for the Alpaca tests.

The server listens on 127.0.0.1 only, runs in a temporary folder (its
``config.yaml`` is written there, not into site-packages or the repository) and
is stopped by its own PID on exit, even when the test fails.

About the simulator (alpaca-simulators 1.3.2): telescope 0 starts parked at
Dec +89 with tracking off (and then its RA drifts at the sidereal rate), guide
rates 0.001 deg/s (0.24 × sidereal) and SideOfPier 0 (pierEast). A pulse moves
the coordinates at once by rate × duration and sets IsPulseGuiding for the
duration; it is refused only while parked (it ignores CanPulseGuide and never
rejects overlapping pulses).
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest

__all__ = ["AlpacaServer", "running_alpaca", "write_config"]

STARTUP_S = 20.0


def _executable() -> str | None:
    beside = Path(sys.executable).parent / "alpaca-simulators"
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    return shutil.which("alpaca-simulators")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def write_config(path: str | Path, **telescope: object) -> Path:
    """Write the simulator's template config with telescope 0's settings overridden.

    ``write_config(path, canpulseguide=False)`` gives a mount that cannot pulse-guide.
    """
    yaml = pytest.importorskip("yaml")
    spec = importlib.util.find_spec("alpaca_simulators")
    if spec is None or not spec.submodule_search_locations:
        pytest.skip("alpaca-simulators not installed (pip install alpaca-simulators)")
    template = Path(next(iter(spec.submodule_search_locations))) / "config" / "template.yaml"
    config = yaml.safe_load(template.read_text(encoding="utf-8"))
    config["devices"]["telescope"][0].update(telescope)
    path = Path(path)
    path.write_text(yaml.safe_dump(config), encoding="utf-8")
    return path


class AlpacaServer:
    """One ``alpaca-simulators`` process on a fixed local port; restartable."""

    def __init__(self, executable: str, workdir: Path, config: Path) -> None:
        self.executable = executable
        self.workdir = workdir
        self.config = config
        self.port = _free_port()
        self.process: subprocess.Popen | None = None
        self._paused = False

    @property
    def address(self) -> str:
        """``"127.0.0.1:PORT"``, as `AlpacaMount` and alpyca take it."""
        return f"127.0.0.1:{self.port}"

    def start(self) -> None:
        """Start the server (again, on the same port) and wait until it answers."""
        if self.process is not None and self.process.poll() is None:
            return
        log = (self.workdir / "server.log").open("ab")
        command = [self.executable, "--host", "127.0.0.1", "--port", str(self.port)]
        command += ["--config", str(self.config)]
        with log:
            self.process = subprocess.Popen(
                command, cwd=self.workdir, stdout=log, stderr=subprocess.STDOUT
            )
        self._paused = False
        deadline = time.monotonic() + STARTUP_S
        while not self._answers():
            if self.process.poll() is not None or time.monotonic() > deadline:
                self.stop()
                tail = (self.workdir / "server.log").read_text(errors="replace")[-2000:]
                msg = f"alpaca-simulators did not come up on {self.address}:\n{tail}"
                raise RuntimeError(msg)
            time.sleep(0.1)

    def stop(self) -> None:
        """Stop the server by its PID: terminate, wait, kill if it lingers."""
        process, self.process = self.process, None
        if process is None or process.poll() is not None:
            return
        if self._paused:
            self.resume(process)
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=10)

    def pause(self) -> None:
        """Freeze the server (SIGSTOP): it accepts connections but never answers."""
        if self.process is not None:
            os.kill(self.process.pid, signal.SIGSTOP)
            self._paused = True

    def resume(self, process: subprocess.Popen | None = None) -> None:
        """Let a paused server run again (SIGCONT)."""
        process = process or self.process
        if process is not None:
            os.kill(process.pid, signal.SIGCONT)
        self._paused = False

    def _answers(self) -> bool:
        try:
            with urllib.request.urlopen(f"http://{self.address}/", timeout=1.0):
                return True
        except urllib.error.HTTPError:
            return True  # it answered, if not with 200
        except OSError:
            return False


@contextlib.contextmanager
def running_alpaca(config: str | Path | None = None) -> Iterator[AlpacaServer]:
    """Run ``alpaca-simulators`` on a free port of 127.0.0.1 for the ``with`` block.

    Parameters
    ----------
    config : str or Path, optional
        A simulator YAML config (see `write_config`); the template's defaults if None.

    Yields
    ------
    AlpacaServer
        With ``.address``, ``.process``, ``stop()``, ``start()``, ``pause()``, ``resume()``.
    """
    executable = _executable()
    if executable is None:
        pytest.skip("alpaca-simulators not installed (pip install alpaca-simulators)")
    with tempfile.TemporaryDirectory(prefix="alpaca-sim-") as tmp:
        workdir = Path(tmp)
        target = workdir / "config.yaml"  # the simulator copies its template here if absent
        if config is not None:
            shutil.copyfile(config, target)
        server = AlpacaServer(executable, workdir, target)
        try:
            server.start()
            yield server
        finally:
            server.stop()

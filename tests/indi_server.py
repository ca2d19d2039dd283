"""A real ``indiserver`` with the telescope simulator, unreachable from the network.

``indiserver`` listens on every interface, so it runs inside a private network
namespace (``unshare -n``, only ``lo``). A bridge process in that namespace
accepts connections on a socket file (files are shared across namespaces) and
passes them to the server's port; the client connects with ``unix:/path``.
The server can be stopped (killed) and started again in the same namespace.

Run as a script (``python indi_server.py SOCKET PORT``) it is the bridge.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

__all__ = ["IndiServer", "running_indi"]

_PORT = 7624


class IndiServer:
    """An indiserver in its own network namespace; ``address`` is for `IndiMount`."""

    def __init__(
        self, folder: Path, driver: str | tuple[str, ...] = "indi_simulator_telescope", path=None
    ):
        self.folder, self.driver = folder, driver
        self.path = path  # a folder put first on the server's PATH (its drivers inherit it)
        self.socket = folder / "indi.sock"
        self.address = f"unix:{self.socket}"
        self.bridge: subprocess.Popen | None = None
        self.server: subprocess.Popen | None = None

    def open(self) -> None:
        with open(self.folder / "bridge.log", "wb") as log:  # the child keeps its own copy
            self.bridge = subprocess.Popen(
                ["unshare", "-n", "--", sys.executable, __file__, str(self.socket), str(_PORT)],
                stdout=subprocess.DEVNULL,
                stderr=log,
            )
        deadline = time.monotonic() + 20
        while not self.socket.exists():
            if self.bridge.poll() is not None or time.monotonic() > deadline:
                log = (self.folder / "bridge.log").read_text(errors="replace")
                raise RuntimeError(f"the INDI namespace bridge did not start: {log}")
            time.sleep(0.05)
        self.start()

    def start(self) -> None:
        """Start indiserver (with its driver) inside the namespace."""
        command = ["nsenter", f"--net=/proc/{self.bridge.pid}/ns/net"]
        drivers = (self.driver,) if isinstance(self.driver, str) else self.driver
        command += ["indiserver", "-p", str(_PORT), *drivers]
        env = {**os.environ, "HOME": str(self.folder)}
        if self.path is not None:
            env["PATH"] = f"{self.path}{os.pathsep}{env.get('PATH', '')}"
        with open(self.folder / "indiserver.log", "ab") as log:
            self.server = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=log, env=env)
        deadline = time.monotonic() + 20
        while not self._answers():
            if self.server.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("indiserver did not start: see indiserver.log")
            time.sleep(0.1)

    def stop(self) -> None:
        """Kill indiserver (its driver ends with it), as a crash would."""
        if self.server is not None and self.server.poll() is None:
            self.server.send_signal(signal.SIGKILL)
            self.server.wait(timeout=10)
        self.server = None

    def pause(self) -> None:
        """Freeze indiserver (SIGSTOP): connections stay open, nothing answers."""
        self.server.send_signal(signal.SIGSTOP)

    def resume(self) -> None:
        self.server.send_signal(signal.SIGCONT)

    def close(self) -> None:
        self.stop()
        if self.bridge is not None and self.bridge.poll() is None:
            self.bridge.terminate()
            try:
                self.bridge.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.bridge.kill()
                self.bridge.wait()

    def _answers(self) -> bool:
        try:
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as probe:
                probe.settimeout(2)
                probe.connect(str(self.socket))
                probe.sendall(b'<getProperties version="1.7"/>')
                return bool(probe.recv(64))
        except OSError:
            return False


@contextlib.contextmanager
def running_indi(driver: str | tuple[str, ...] = "indi_simulator_telescope", path=None):
    """An `IndiServer` running ``driver`` (or several), stopped (by PID) when the block
    ends, even on failure; ``path``: a folder put first on its PATH."""
    drivers = (driver,) if isinstance(driver, str) else driver
    for tool in ("indiserver", *drivers, "unshare", "nsenter", "ip"):
        if shutil.which(tool) is None:
            pytest.skip(f"{tool} not found (Debian packages indi-bin, util-linux, iproute2)")
    if os.geteuid() != 0:
        pytest.skip("the INDI tests run indiserver in a private network namespace: run as root")
    with tempfile.TemporaryDirectory(prefix="donutguide-indi-") as folder:
        server = IndiServer(Path(folder), driver, path)
        try:
            server.open()
            yield server
        finally:
            server.close()


# -- the bridge, run inside the namespace -------------------------------------------------


def _pump(source: socket.socket, target: socket.socket) -> None:
    try:
        while data := source.recv(65536):
            target.sendall(data)
    except OSError:
        pass
    finally:
        for end in (source, target):
            with contextlib.suppress(OSError):
                end.shutdown(socket.SHUT_RDWR)


def _serve(path: str, port: int) -> None:
    subprocess.run(["ip", "link", "set", "lo", "up"], check=True)
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(path)
    listener.listen(8)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    while True:
        client, _ = listener.accept()
        try:
            server = socket.create_connection(("127.0.0.1", port), timeout=5)
            server.settimeout(None)
        except OSError:
            client.close()  # no server: the client sees the connection end at once
            continue
        for a, b in ((client, server), (server, client)):
            threading.Thread(target=_pump, args=(a, b), daemon=True).start()


if __name__ == "__main__":
    _serve(sys.argv[1], int(sys.argv[2]))


def point_west_of_meridian(mount, ra: float, dec: float, hours: float = 3.0) -> None:
    """Slew ``mount`` (an IndiMount on the simulator) to (ra, dec) degrees, with the site's
    longitude set so that the field stands ``hours`` west of the meridian now.

    The simulator chooses its pier side from the hour angle and, on the other side,
    reverses the sense of its Dec pulses; a fixed RA would put the field on either
    side depending on the time of day the tests run.
    """
    days = time.time() / 86400.0 - 10957.5  # days since J2000.0 (UT)
    greenwich = (18.697374558 + 24.06570982441908 * days) % 24.0  # sidereal time, hours
    longitude = ((ra / 15.0 + hours - greenwich) * 15.0) % 360.0
    site = mount.client.vector(mount.device, "GEOGRAPHIC_COORD")
    if site is not None:
        values = {**site.values, "LONG": longitude}
        mount.client.send("Number", mount.device, "GEOGRAPHIC_COORD", values)

        def moved():
            now = mount.client.vector(mount.device, "GEOGRAPHIC_COORD")
            return now is not None and abs(now.values["LONG"] - longitude) < 0.01

        mount.client.wait(moved, "setting the simulator's site")
    mount.goto(ra, dec)

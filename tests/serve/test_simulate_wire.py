"""`guide --simulate` spoken to in raw JSON-RPC and plain HTTP, as careless clients do,
then hung up on (SIGHUP): it answers on, settles as PHD2 tells it, and stops cleanly."""

from __future__ import annotations

import re
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest

from tests.guide.simulated import SimulatedGuiding, free_port
from tests.serve.phd2_wire import Wire


def _until(guiding, condition, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert guiding.process.poll() is None, guiding.output()
        assert time.monotonic() < deadline, guiding.output()
        time.sleep(0.2)


@pytest.fixture
def guiding(tmp_path):
    phd2, monitor = free_port(), free_port()
    args = ("--phd2-port", str(phd2), "--monitor-port", str(monitor))
    with SimulatedGuiding(tmp_path, 1.0, *args) as running:
        running.ports = (phd2, monitor)
        running.wait_ready()
        _until(running, lambda: f":{phd2}" in running.output())
        yield running


def _settling(wire: Wire, timeout: float = 90.0) -> tuple[list[dict], dict]:
    """The Settling events up to SettleDone, and SettleDone."""
    seen = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        message = wire.message(timeout)
        if message.get("Event") == "Settling":
            seen.append(message)
        elif message.get("Event") == "SettleDone":
            return seen, message
    raise AssertionError("no SettleDone")


def _http(port: int, host: str) -> bytes:
    with socket.create_connection(("127.0.0.1", port), timeout=10) as sock:
        sock.sendall(f"GET /api/status HTTP/1.1\r\nHost: {host}\r\n\r\n".encode())
        return sock.recv(4096)


@pytest.mark.parametrize("hang_up", [signal.SIGHUP, signal.SIGQUIT])
def test_raw_clients_are_answered_settling_is_phd2_s_and_sighup_stops_cleanly(guiding, hang_up):
    phd2, monitor = guiding.ports
    wire = Wire(phd2).caught_up()
    try:
        wire.send(b"[" * 1000 + b"\r\n")  # under the 1 kB limit, too deep to parse
        assert wire.answer()["error"]["code"] == -32700
        assert wire.call("get_app_state", request_id=2)["result"] in ("Guiding", "Looping")
        settle = {"pixels": 1.5, "time": 3, "timeout": 60}
        assert wire.call("guide", [settle, False], request_id=3)["result"] == 0
        steps, done = _settling(wire)
    finally:
        wire.close()
    assert done["Status"] == 0, done
    assert steps and all(s["SettleTime"] == 3 for s in steps)  # the settle time asked for
    assert all(0 <= s["Time"] <= 3 + 2.0 for s in steps)  # seconds in range so far
    assert steps[-1]["Time"] >= 1.0  # the frames stayed in range for a while before done
    assert _http(monitor, "[127.0.0.1]").startswith(b"HTTP/1.0 400")
    assert _http(monitor, "127.0.0.1").startswith(b"HTTP/1.0 200")
    guiding.process.send_signal(hang_up)
    try:
        code = guiding.process.wait(timeout=30)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{hang_up.name} did not stop the guider")
    output = guiding.output()
    assert code == 0, output
    assert re.search(r"stopped: \d+ frame\(s\) measured", output), output
    log = Path(re.search(r"PHD2 guide log: (\S+)", output)[1])
    assert log.read_text().rstrip().splitlines()[-1].startswith("Log closed at"), log
    assert "Traceback" not in output

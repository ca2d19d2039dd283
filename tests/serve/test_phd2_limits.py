"""The PHD2-compatible server outlives what its clients send: deep nesting, browsers in
any case, more clients than it serves, and a system out of file descriptors."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from donutguide.guide import events as ev
from donutguide.serve.phd2_server import MAX_REQUEST, Phd2Server
from tests.serve.fake_control import FakeControl
from tests.serve.phd2_wire import Wire, call_once, welcomed

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def server():
    bus = ev.EventBus()
    with Phd2Server(FakeControl(bus), bus, port=0, max_clients=3) as running:
        yield running


def test_a_line_nested_too_deeply_is_a_parse_error_and_the_connection_answers_on(server):
    wire = Wire(server.port).caught_up()
    try:
        wire.send(b"[" * 1000 + b"\r\n")  # under the 1 kB limit, too deep to parse
        assert 1000 < MAX_REQUEST
        refused = wire.answer()
        assert refused["error"]["code"] == -32700 and refused["id"] is None
        assert "nested too deeply" in refused["error"]["message"]
        assert wire.call("get_app_state", request_id=2)["result"] == "Guiding"
    finally:
        wire.close()


@pytest.mark.parametrize(
    "first_line", ["post / http/1.1", "Post /x HTTP/1.0", "get  /  Http/1.1", "OPTIONS * HTTP/2"]
)
def test_a_request_line_of_http_in_any_case_is_closed_unread(server, first_line):
    body = '{"method":"stop_capture","id":1}\r\n'
    with socket.create_connection(("127.0.0.1", server.port), timeout=10) as sock:
        sock.sendall(f"{first_line}\r\nHost: 127.0.0.1\r\n\r\n{body}".encode())
        received = b""
        while chunk := sock.recv(4096):
            received += chunk
    assert b"jsonrpc" not in received
    assert ("stop",) not in server.control.calls
    assert call_once(server.port, "get_app_state")["result"] == "Guiding"


def test_a_client_over_the_limit_is_told_and_closed_and_the_others_served(server):
    wires = [Wire(server.port).caught_up() for _ in range(3)]
    try:
        with socket.create_connection(("127.0.0.1", server.port), timeout=10) as extra:
            told = b""
            while chunk := extra.recv(4096):
                told += chunk
        assert b"too many clients" in told and b"-32603" in told
        assert all(w.call("get_connected", request_id=i)["result"] for i, w in enumerate(wires))
    finally:
        for wire in wires:
            wire.close()
    deadline = time.monotonic() + 10
    while server.clients and time.monotonic() < deadline:
        time.sleep(0.02)
    assert call_once(server.port, "get_app_state")["result"] == "Guiding"


_SERVE_WITH_FEW_DESCRIPTORS = """
import resource, sys, time
from donutguide.guide import events as ev
from donutguide.serve.phd2_server import Phd2Server
from tests.serve.fake_control import FakeControl
resource.setrlimit(resource.RLIMIT_NOFILE, (48, 48))
bus = ev.EventBus()
server = Phd2Server(FakeControl(bus), bus, port=0, max_clients=1000).start()
print(server.port, flush=True)
while True:
    bus.publish(ev.Alert("tick"))
    time.sleep(0.2)
"""


def _connected(port: int) -> bool:
    """Whether a new client is told the version within a few seconds."""
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=3) as sock:
            return b'"Version"' in sock.recv(4096)
    except OSError:
        return False


def test_out_of_file_descriptors_the_server_says_so_once_and_serves_again_after():
    process = subprocess.Popen(
        [sys.executable, "-c", _SERVE_WITH_FEW_DESCRIPTORS],
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), str(ROOT)])},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    clients: list[socket.socket] = []
    try:
        port = int(process.stdout.readline())
        while welcomed(port, clients) and len(clients) < 200:
            pass
        assert len(clients) < 200, "the descriptor limit was never reached"
        first = Wire(port)  # one more waits in the backlog
        time.sleep(1.0)
        for sock in clients:
            sock.close()
        assert first.event("Version", timeout=15)["Event"] == "Version"  # accepted after all
        first.close()
        assert _connected(port)
        assert call_once(port, "get_app_state")["result"] == "Guiding"
    finally:
        for sock in clients:
            sock.close()
        process.send_signal(signal.SIGTERM)
        _, errors = process.communicate(timeout=30)
    assert "Traceback" not in errors
    assert errors.count("cannot accept a connection") == 1, errors
    assert "Too many open files" in errors and "accepting connections again" in errors

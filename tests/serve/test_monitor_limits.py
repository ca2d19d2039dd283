"""The monitor outlives its browsers: odd Host headers, resets, too many at once."""

from __future__ import annotations

import http.client
import json
import socket
import struct
import time

import pytest

from donutguide.guide.events import EventBus
from donutguide.serve.monitor import Monitor, MonitorServer, MonitorState
from tests.serve.night import frame_events, reference_event, shifts


@pytest.fixture
def monitor():
    bus = EventBus()
    with Monitor(bus, port=0, title="limits") as running:
        reference, changed = reference_event()
        for event in [changed, *frame_events(reference, shifts(30))]:
            bus.publish(event)
        deadline = time.monotonic() + 10
        while running.state.status()["last"] < 30 and time.monotonic() < deadline:
            time.sleep(0.02)
        yield running


def _raw(address, request: bytes) -> bytes:
    with socket.create_connection(address, timeout=10) as sock:
        sock.sendall(request)
        received = b""
        while chunk := sock.recv(65536):
            received += chunk
    return received


@pytest.mark.parametrize("host", ["[127.0.0.1]", "[::1", "[nonsense]:8400"])
def test_a_host_header_that_names_no_host_is_a_400_not_a_traceback(monitor, host, capfd):
    request = f"GET /api/status HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"
    answer = _raw(monitor.server.address, request.encode())
    assert answer.startswith(b"HTTP/1.0 400") and b"names no host" in answer
    assert b'"state"' not in answer
    assert "Traceback" not in capfd.readouterr().err


def _reset(address, request: bytes) -> None:
    """Send ``request`` and reset the connection (RST, as a browser killed mid-way)."""
    sock = socket.create_connection(address, timeout=10)
    sock.sendall(request)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    sock.close()


def test_browsers_reset_mid_request_print_nothing_and_the_next_are_served(monitor, capfd):
    address = monitor.server.address
    for _ in range(20):
        _reset(address, b"GET /api/frames?since=0 HTTP/1.1\r\nHost: 127.0.0.1\r\n")  # headers cut
        _reset(address, b"GET /api/frames?since=0 HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
    time.sleep(0.5)
    connection = http.client.HTTPConnection(*address, timeout=10)
    connection.request("GET", "/api/status")
    assert json.loads(connection.getresponse().read())["last"] == 30
    connection.close()
    assert capfd.readouterr().err == ""


def test_the_frames_served_are_the_states_records_made_once(monitor):
    connection = http.client.HTTPConnection(*monitor.server.address, timeout=10)
    connection.request("GET", "/api/frames?since=5")
    served = json.loads(connection.getresponse().read())
    connection.close()
    assert served["since"] == 5 and served["frames"] == monitor.state.frames_since(5)
    assert [f["i"] for f in served["frames"]] == list(range(6, 31))
    assert monitor.state.frames_json(30) == (b"[]", 30)
    assert json.loads(monitor.state.status_json()) == monitor.state.status()


def test_more_requests_at_once_than_the_limit_get_a_503_and_the_rest_are_served():
    with MonitorServer(MonitorState(), port=0, max_clients=2) as server:
        streams = [socket.create_connection(server.address, timeout=10) for _ in range(2)]
        try:
            for sock in streams:  # two event streams hold both places
                sock.sendall(b"GET /api/events HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
                assert b"200" in sock.recv(4096)
            busy = _raw(server.address, b"GET /api/status HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
            assert busy.startswith(b"HTTP/1.0 503") and b"Retry-After" in busy
        finally:
            for sock in streams:
                sock.close()
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            answer = _raw(server.address, b"GET /api/status HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n")
            if answer.startswith(b"HTTP/1.0 200"):
                break
            time.sleep(0.2)
        assert answer.startswith(b"HTTP/1.0 200")

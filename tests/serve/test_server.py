"""The monitor's web server, spoken to over real sockets on 127.0.0.1."""

from __future__ import annotations

import http.client
import io
import json
import re
import shutil
import socket
import subprocess
import time
from importlib import resources

import numpy as np
import pytest
from PIL import Image

from donutguide.guide.events import EventBus, StateChanged
from donutguide.serve.monitor import Monitor, MonitorServer, MonitorState
from donutguide.serve.monitor.png import stretch
from tests.serve.night import frame_events, reference_event, shifts


@pytest.fixture(scope="module")
def events():
    reference, changed = reference_event()
    return [changed, *frame_events(reference, shifts(12))]


@pytest.fixture
def monitor():
    bus = EventBus()
    with Monitor(bus, port=0, title="test night") as running:
        yield bus, running


def _get(address, path, headers=None):
    connection = http.client.HTTPConnection(*address, timeout=10)
    try:
        connection.request("GET", path, headers=headers or {})
        response = connection.getresponse()
        return response.status, response.getheader("Content-Type"), response.read()
    finally:
        connection.close()


def _until(condition, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "the condition did not come true in time"
        time.sleep(0.02)


def _publish_all(bus, monitor, events):
    for event in events:
        bus.publish(event)
    _until(lambda: monitor.state.status()["last"] == len(events) - 1)


def test_the_page_and_its_assets_are_served_from_the_package_and_name_nothing_outside(monitor):
    _, running = monitor
    for path, kind in (
        ("/", "text/html"),
        ("/monitor.js", "text/javascript"),
        ("/monitor.css", "text/css"),
        ("/icon.svg", "image/svg+xml"),
    ):
        status, content_type, body = _get(running.server.address, path)
        assert status == 200 and content_type.startswith(kind), path
        assert body
    folder = resources.files("donutguide.serve.monitor") / "assets"
    for asset in folder.iterdir():
        text = asset.read_text(encoding="utf-8")
        outside = re.findall(r"(?:https?:)?//[\w.-]+\.\w+", text)
        assert outside in ([], ["http://www.w3.org"]), (asset.name, outside)  # SVG's namespace
        assert "@import" not in text and "@font-face" not in text


@pytest.mark.parametrize(
    "path",
    [
        "/../../etc/passwd",
        "/..%2f..%2fetc%2fpasswd",
        "/%2e%2e/%2e%2e/etc/passwd",
        "/%252e%252e/etc/passwd",
        "/..\\..\\etc\\passwd",
        "//etc/passwd",
        "/assets/../state.py",
        "/state.py",
        "/monitor.js/../../../state.py",
        "/index.html%00.js",
    ],
)
def test_a_path_outside_the_apps_assets_is_a_404(monitor, path):
    _, running = monitor
    status, _, body = _get(running.server.address, path)
    assert status == 404
    assert b"root:" not in body and b"import" not in body


def test_the_status_and_frames_endpoints_give_what_the_events_said(monitor, events):
    bus, running = monitor
    _publish_all(bus, running, events)
    status, kind, body = _get(running.server.address, "/api/status")
    assert (status, kind) == (200, "application/json")
    answer = json.loads(body)
    assert (answer["frames"], answer["state_label"]) == (12, "Guiding")
    assert answer["title"] == "test night"
    _, _, body = _get(running.server.address, "/api/frames?since=9")
    frames = json.loads(body)["frames"]
    assert [f["i"] for f in frames] == [10, 11, 12]
    assert frames[-1]["x"] == pytest.approx(events[-1].shift.x)
    status, _, body = _get(running.server.address, "/api/frames?since=ten")
    assert status == 400
    assert json.loads(body)["error"] == (
        "since must be a whole number of frames (0 for all); received 'ten'"
    )


def test_the_latest_frame_is_a_png_of_its_preview_stretched(monitor, events):
    bus, running = monitor
    status, _, _ = _get(running.server.address, "/api/frame.png")
    assert status == 404  # no frame yet
    _publish_all(bus, running, events)
    status, kind, body = _get(running.server.address, "/api/frame.png")
    assert (status, kind) == (200, "image/png")
    image = np.asarray(Image.open(io.BytesIO(body)))
    np.testing.assert_array_equal(image, stretch(events[-1].preview))


def _stream(address):
    """An open /api/events stream: (connection, response)."""
    connection = http.client.HTTPConnection(*address, timeout=10)
    connection.request("GET", "/api/events")
    response = connection.getresponse()
    assert response.status == 200
    assert response.getheader("Content-Type") == "text/event-stream"
    return connection, response


def _next_event(response) -> tuple[str, object, str | None]:
    name, data, event_id = "", "", None
    while True:
        line = response.fp.readline().decode().rstrip("\n")
        if not line:
            if name:
                return name, json.loads(data), event_id
            continue
        field, _, value = line.partition(": ")
        if field == "event":
            name = value
        elif field == "data":
            data = value
        elif field == "id":
            event_id = value


def test_events_are_pushed_to_the_page_as_they_are_published(monitor, events):
    bus, running = monitor
    connection, response = _stream(running.server.address)
    try:
        name, status, _ = _next_event(response)
        assert (name, status["frames"]) == ("status", 0)
        bus.publish(events[1])
        name, frames, event_id = _next_event(response)
        assert name == "frames" and [f["i"] for f in frames] == [1] and event_id == "1"
        name, status, _ = _next_event(response)
        assert (name, status["frames"]) == ("status", 1)
        bus.publish(StateChanged("paused", "guiding"))
        name, status, _ = _next_event(response)
        assert (name, status["state_label"]) == ("status", "Paused")
    finally:
        connection.close()


def test_a_browser_that_stops_reading_stalls_neither_the_guider_nor_other_browsers(monitor, events):
    bus, running = monitor
    stalled = socket.create_connection(running.server.address)
    stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    stalled.sendall(b"GET /api/events HTTP/1.1\r\nHost: x\r\n\r\n")  # and never reads
    try:
        frames = events[1:]
        for round_ in range(100):  # 1200 frames with their previews: far past any buffer
            for event in frames:
                bus.publish(event.__class__(**{**event.__dict__, "number": round_}))
        _until(lambda: running.state.status()["frames"] == 100 * len(frames))
        connection, response = _stream(running.server.address)
        try:
            name, batch, _ = _next_event(response)
            assert name == "frames" and len(batch) == 100 * len(frames)
        finally:
            connection.close()
    finally:
        stalled.close()


def test_it_listens_on_127_0_0_1_only_and_lets_the_port_go_when_stopped():
    server = MonitorServer(MonitorState(), port=0).start()
    host, port = server.address
    try:
        assert host == "127.0.0.1"
        assert shutil.which("ss"), "ss (Debian iproute2) is needed to list the listening sockets"
        listening = subprocess.run(
            ["ss", "-ltnH", f"sport = :{port}"], capture_output=True, text=True, check=True
        ).stdout.split()
        assert [f"127.0.0.1:{port}"] == [w for w in listening if w.endswith(f":{port}")]
    finally:
        server.stop()
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.1", port), timeout=2).close()


def test_a_monitor_that_falls_behind_drops_the_oldest_events_and_says_how_many(events):
    bus = EventBus()
    monitor = Monitor(bus, port=0, queue_size=3)  # not yet reading its queue
    try:
        frames = events[1:]
        for event in frames:
            bus.publish(event)
        monitor.start()
        _until(lambda: monitor.state.status()["last"] == 3)
        status = monitor.state.status()
        assert status["dropped"] == len(frames) - 3
        assert [f["n"] for f in monitor.state.frames_since(0)] == [f.number for f in frames[-3:]]
    finally:
        monitor.stop()


def test_an_event_the_page_cannot_show_is_reported_and_the_next_ones_still_shown(monitor, events):
    bus, running = monitor
    broken = events[1].__class__(**{**events[1].__dict__, "corrections": ("not a correction",)})
    bus.publish(broken)
    bus.publish(events[2])
    _until(lambda: running.state.status()["last"] == 1)
    last = running.state.status()["messages"][-1]
    assert last["level"] == "error"
    assert last["text"].startswith("the monitor could not show a FrameMeasured: ")
    assert running.state.frames_since(0)[0]["n"] == events[2].number


@pytest.mark.parametrize(
    ("host", "status"),
    [("localhost:8400", 200), ("127.0.0.1", 200), ("[::1]:8400", 200), ("evil.example", 421)],
)
def test_on_this_machine_only_a_request_must_name_it(monitor, host, status):
    """A page whose name was made to point at 127.0.0.1 (DNS rebinding) reads nothing."""
    _, running = monitor
    code, _, body = _get(running.server.address, "/api/status", headers={"Host": host})
    assert code == status
    if status == 421:
        assert b"localhost only" in body and b"state" not in body

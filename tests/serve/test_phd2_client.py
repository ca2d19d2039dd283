"""A real PHD2 client (PyPI phd2client) driving `donutguide guide --simulate`."""

from __future__ import annotations

import math
import re
import subprocess
import time

import numpy as np
import pytest

from tests.guide.simulated import SimulatedGuiding, free_port
from tests.serve.phd2_wire import Wire, call_once

Guider = pytest.importorskip(
    "phd2client.guider", reason="phd2client: pip install --ignore-requires-python phd2client"
).Guider
CADENCE = 1.0


def _settle(client: Guider, timeout: float = 90.0):
    """Wait for settling to end; its final progress."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        progress = client.CheckSettling()
        if progress.Done:
            return progress
        time.sleep(0.2)
    raise AssertionError("settling did not end")


def _until(condition, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.2)


@pytest.fixture
def guiding(tmp_path):
    port = free_port()
    with SimulatedGuiding(tmp_path, CADENCE, "--phd2-port", str(port)) as running:
        running.port = port
        running.wait_ready()
        _until(lambda: f":{port}" in running.output())
        yield running


@pytest.fixture
def client(guiding):
    phd2 = Guider("127.0.0.1", instance=guiding.port - 4399)
    phd2.Connect()
    try:
        yield phd2
    finally:
        phd2.Disconnect()


def _dithers(guiding) -> list[tuple[float, float]]:
    found = []
    for (message,) in guiding.rows("SELECT message FROM events WHERE message LIKE 'dither:%'"):
        numbers = re.search(r"\(([-+.\d]+), ([-+.\d]+)\) px", message)
        found.append((float(numbers[1]), float(numbers[2])))
    return found


def test_phd2client_guides_dithers_pauses_and_stops_the_simulated_guider(guiding, client):
    client.Guide(1.5, 3, 60)
    assert _settle(client).Status == 0
    settled = len(guiding.rows("SELECT id FROM frames"))
    _until(lambda: len(guiding.rows("SELECT id FROM frames")) >= settled + 8)
    stats = client.GetStats()
    assert 0 < stats.rms_tot < 0.5, stats
    for n in range(2):
        client.Dither(5, 1.5, 3, 60)
        progress = _settle(client)
        assert (progress.Status, progress.Error) == (0, None), progress
        assert len(_dithers(guiding)) == n + 1
    dx, dy = _dithers(guiding)[-1]
    assert math.hypot(dx, dy) > 0.1  # the lock moved
    last = guiding.rows("SELECT x, y FROM frames WHERE ok = 1 ORDER BY id DESC LIMIT 1")[0]
    assert math.hypot(last[0] - dx, last[1] - dy) < 1.5  # and the stars are back at it
    client.Pause()
    _until(lambda: client.GetStatus()[0] == "Paused")
    assert call_once(guiding.port, "get_app_state")["result"] == "Paused"
    first = len(guiding.rows("SELECT id FROM frames"))
    _until(lambda: len(guiding.rows("SELECT id FROM frames")) >= first + 4)
    sent_paused = guiding.rows(
        "SELECT COUNT(*) FROM corrections JOIN frames ON frames.id = corrections.frame "
        "WHERE frames.state = 'paused' AND corrections.sent_ms > 0"
    )
    paused_frames = guiding.rows("SELECT COUNT(*) FROM frames WHERE state = 'paused'")
    assert paused_frames[0][0] >= 3 and sent_paused[0][0] == 0
    client.Unpause()
    _until(lambda: call_once(guiding.port, "get_app_state")["result"] == "Guiding")
    client.StopCapture(timeoutSeconds=30)
    assert client.GetStatus()[0] == "Stopped"
    assert call_once(guiding.port, "get_app_state")["result"] == "Stopped"
    listening = subprocess.run(["ss", "-ltn"], capture_output=True, text=True, check=True)
    ours = [line for line in listening.stdout.splitlines() if f":{guiding.port} " in line]
    assert ours and all("127.0.0.1:" in line for line in ours)


def test_a_silent_client_and_bad_requests_leave_guiding_unaffected(guiding):
    silent = Wire(guiding.port)  # connects and never reads
    wire = Wire(guiding.port).caught_up()
    try:
        wire.send(b"{not json\r\n")
        assert wire.answer()["error"]["code"] == -32700
        wire.send(b'{"method":"dither","params":["' + b"z" * 1500 + b'"],"id":1}\r\n')
        assert wire.answer()["error"]["code"] == -32600
        assert wire.call("set_paused", ["yes"], 2)["error"]["code"] == -32602
        assert wire.call("no_such_method", None, 3)["error"]["code"] == -32601
        steps = [wire.event("GuideStep", timeout=30) for _ in range(4)]
        assert [s["Frame"] for s in steps] == sorted({s["Frame"] for s in steps})
        xy = np.array([(s["dx"], s["dy"]) for s in steps])
        assert np.abs(xy).max() < 0.5
    finally:
        silent.close()
        wire.close()


def test_nina_and_ekos_drive_the_simulated_guider_their_own_ways(guiding):
    port = guiding.port
    events = Wire(port).caught_up()  # N.I.N.A. keeps one connection for the events
    ekos = Wire(port).caught_up()
    try:
        nina = "8d3c0f6e-4b1a-4c2e-9f7d-2a5b6c7d8e9f"
        _until(lambda: call_once(port, "get_app_state", None, nina)["result"] == "Guiding")
        assert call_once(port, "get_pixel_scale", None, nina)["result"] == 1.0
        settle = {"pixels": 1.5, "time": 2, "timeout": 60}
        answer = call_once(port, "guide", {"settle": settle, "recalibrate": False}, nina)
        assert answer == {"jsonrpc": "2.0", "result": 0, "id": nina}
        assert events.event("SettleDone", timeout=90)["Status"] == 0
        answer = call_once(port, "dither", {"amount": 4, "raOnly": True, "settle": settle}, "d1")
        assert answer["result"] == 0 and answer["id"] == "d1"
        dithered = events.event("GuidingDithered", timeout=30)
        assert math.hypot(dithered["dx"], dithered["dy"]) <= 4.0
        done = events.event("SettleDone", timeout=90)
        assert (done["Status"], done["DroppedFrames"] <= done["TotalFrames"]) == (0, True)
        ekos.send({"jsonrpc": "2.0", "method": "get_exposure", "id": 7})
        # the frames' exposure, as the live PHD2 log's header states it (not the cadence)
        (log,) = guiding.database.parent.glob("PHD2_GuideLog_*.txt")
        stated = re.search(r"^Exposure = (\d+) ms$", log.read_text(), re.M)
        assert ekos.answer() == {"jsonrpc": "2.0", "result": int(stated[1]), "id": 7}
        assert int(stated[1]) != round(CADENCE * 1000)
        frame = ekos.call("get_camera_frame_size", request_id=8)["result"]
        assert frame == [256, 256]
        lock = ekos.call("get_lock_position", request_id=9)["result"]
        assert math.hypot(lock[0] - 127.5, lock[1] - 127.5) <= 4.0
        assert ekos.call("set_paused", [True], 10)["result"] == 0
        assert ekos.event("Paused", timeout=30)["Event"] == "Paused"
        assert ekos.call("set_paused", [False], 11)["result"] == 0
        assert ekos.event("Resumed", timeout=30)["Event"] == "Resumed"
        step = ekos.event("GuideStep", timeout=30)
        assert {"RADistanceRaw", "DECDistanceRaw", "AvgDist", "StarMass", "SNR"} <= set(step)
    finally:
        events.close()
        ekos.close()

"""The PHD2-compatible event server against a stand-in guider, over raw sockets."""

from __future__ import annotations

import json
import socket
import subprocess
import threading
import time

import pytest

from donutguide.guide import events as ev
from donutguide.guide.settle import Settle
from donutguide.measure.shift import Shift
from donutguide.serve.phd2_server import MAX_REQUEST, Phd2Server
from tests.serve.fake_control import FakeControl
from tests.serve.phd2_wire import Wire, call_once


@pytest.fixture
def bus():
    return ev.EventBus()


@pytest.fixture
def control(bus):
    return FakeControl(bus)


@pytest.fixture
def server(control, bus):
    with Phd2Server(control, bus, port=0) as running:
        yield running


@pytest.fixture
def wire(server):
    """A client connected to ``server``, past the catch-up events."""
    connection = Wire(server.port)
    try:
        yield connection.caught_up()
    finally:
        connection.close()


def _until(condition, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


def test_a_client_is_told_the_version_then_the_catch_up_events_then_the_state(server):
    wire = Wire(server.port)
    try:
        lines = [wire.raw_line() for _ in range(6)]
    finally:
        wire.close()
    assert all(line.endswith(b"\r\n") and b"\r\n" not in line[:-2] for line in lines)
    messages = [json.loads(line) for line in lines]
    assert all(b", " not in line and b": " not in line for line in lines)  # compact
    names = [m["Event"] for m in messages]
    assert names == [
        "Version",
        "LockPositionSet",
        "StarSelected",
        "CalibrationComplete",
        "StartGuiding",
        "AppState",
    ]
    version = messages[0]
    assert {"PHDVersion", "PHDSubver", "OverlapSupport", "MsgVersion"} <= set(version)
    assert version["MsgVersion"] == 1 and version["OverlapSupport"] is True
    assert all({"Event", "Timestamp", "Host", "Inst"} <= set(m) for m in messages)
    assert messages[1]["X"] == 127.5 and messages[-1]["State"] == "Guiding"


def test_nina_talks_with_a_new_connection_per_call_string_ids_and_named_params(server, control):
    state = call_once(server.port, "get_app_state", request_id="5f0c2d1e-aa")
    assert state == {"jsonrpc": "2.0", "result": "Guiding", "id": "5f0c2d1e-aa"}
    settle = {"pixels": 1.5, "time": 10, "timeout": 40}
    answer = call_once(
        server.port, "dither", {"amount": 5, "raOnly": False, "settle": settle}, "b7"
    )
    assert answer == {"jsonrpc": "2.0", "result": 0, "id": "b7"}
    assert control.calls[-1] == ("dither", 5, False, Settle(1.5, 10, 40))
    assert call_once(server.port, "set_paused", {"paused": True}, "c1")["result"] == 0
    assert call_once(server.port, "get_paused", None, "c2")["result"] is True
    scale = call_once(server.port, "get_pixel_scale", None, "c3")
    assert scale["result"] == pytest.approx(1.24)
    assert _until(lambda: server.clients == 0)  # each call's connection is gone


def test_ekos_keeps_one_connection_with_integer_ids_and_sees_the_events(wire, control):
    wire.send({"jsonrpc": "2.0", "method": "get_exposure", "id": 1})
    assert wire.answer() == {"jsonrpc": "2.0", "result": 2000, "id": 1}
    wire.send(
        {
            "jsonrpc": "2.0",
            "method": "guide",
            "params": [{"pixels": 2, "time": 5, "timeout": 30}, False],
            "id": 2,
        }
    )
    assert wire.answer()["result"] == 0
    assert control.calls[-1] == ("guide", Settle(2, 5, 30), False)
    assert wire.event("SettleBegin")["Event"] == "SettleBegin"
    assert wire.call("get_camera_frame_size", request_id=3)["result"] == [256, 256]
    assert wire.call("get_exposure_durations", request_id=4)["result"] == [2000]
    assert wire.call("get_profile", request_id=5)["result"]["name"] == "observatory.toml"
    assert wire.call("get_lock_position", request_id=6)["result"] == [127.5, 127.5]
    assert wire.call("get_algo_param_names", ["ra"], 7)["result"] == ["Proportional"]
    assert wire.call("set_algo_param", ["dec", "Proportional", 0.3], 8)["result"] == 0
    assert control.params["dec"]["Proportional"] == 0.3
    assert wire.call("set_dec_guide_mode", ["north"], 9)["result"] == 0
    assert wire.call("get_dec_guide_mode", request_id=10)["result"] == "North"
    assert wire.call("get_lock_shift_enabled", request_id=11)["result"] is False


def test_bad_requests_get_clear_errors_and_the_connection_goes_on(wire, control):
    wire.send(b'{"method": "get_app_state", "id": \r\n')
    parse = wire.answer()
    assert parse["error"]["code"] == -32700 and parse["id"] is None
    assert "invalid JSON" in parse["error"]["message"]
    wire.send(b'{"method":"get_app_state","params":["' + b"x" * 2000 + b'"],"id":2}\r\n')
    long = wire.answer()
    assert long["error"]["code"] == -32600 and str(MAX_REQUEST) in long["error"]["message"]
    bad = wire.call("dither", {"amount": "five"}, 3)
    assert bad["error"]["code"] == -32602
    assert "amount" in bad["error"]["message"] and "'five'" in bad["error"]["message"]
    assert "a finite number" in bad["error"]["message"]
    settle = wire.call("guide", [{"pixels": -1, "time": 1, "timeout": 5}], 4)
    assert settle["error"]["code"] == -32602 and "pixels" in settle["error"]["message"]
    unknown = wire.call("make_coffee", None, 5)
    assert unknown["error"]["code"] == -32601 and "make_coffee" in unknown["error"]["message"]
    wire.send({"method": "set_paused", "params": [True]})  # no id: no answer
    assert wire.call("get_paused", request_id=6) == {"jsonrpc": "2.0", "result": True, "id": 6}
    control.app_state = "Looping"
    refused = wire.call("dither", [3.0], 7)
    assert refused["error"]["code"] == 1 and "not guiding" in refused["error"]["message"]
    assert wire.call("get_app_state", request_id=8)["result"] == "Looping"


def test_a_line_over_1_kb_sent_in_pieces_is_refused_once(wire):
    for _ in range(4):
        wire.send(b"y" * 1000)
        time.sleep(0.05)
    wire.send(b"\r\n")
    refused = wire.answer()
    assert refused["error"]["code"] == -32600 and "too long" in refused["error"]["message"]
    assert wire.call("get_connected", request_id=9)["result"] is True


def test_a_client_that_never_reads_is_dropped_and_the_others_get_every_event(control, bus):
    with Phd2Server(control, bus, port=0, client_queue=500) as server:
        stalled = socket.socket()
        reader = Wire(server.port)
        try:
            stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            stalled.connect(("127.0.0.1", server.port))
            reader.event("AppState")
            assert _until(lambda: server.clients == 2)
            seen: list[str] = []
            listening = threading.Thread(
                target=lambda: seen.extend(
                    reader.event("Alert", timeout=30)["Msg"].split()[0] for _ in range(3000)
                )
            )
            listening.start()
            for n in range(3000):
                bus.publish(ev.Alert(f"{n} {'x' * 500}"))
                if n % 20 == 0:
                    time.sleep(0.001)  # a guider publishes at its own pace
            listening.join(timeout=60)
            assert seen == [str(n) for n in range(3000)]
            assert _until(lambda: server.clients == 1)
        finally:
            stalled.close()
            reader.close()


def test_the_server_listens_on_this_computer_only(server):
    listening = subprocess.run(["ss", "-ltn"], capture_output=True, text=True, check=True)
    ours = [line for line in listening.stdout.splitlines() if f":{server.port} " in line]
    assert ours and all("127.0.0.1:" in line for line in ours)


def test_a_guide_step_carries_the_distance_from_the_dithered_lock(wire, bus):
    bus.publish(ev.ReferenceChanged("f1.fits", "this frame", "T", (256, 256), lock=(100.0, 80.0)))
    bus.publish(ev.Dithered(2.0, -1.0))
    shift = Shift(2.25, -0.5, significance_x=40.0, significance_y=30.0, flux_ratio=0.9)
    corrections = (
        ev.Correction("ra", "pid", 120.0, 120.0, 120.0, "W", guide_px=0.3),
        ev.Correction("dec", "pid", 0.0),
    )
    frame = ev.FrameMeasured(
        7,
        9,
        "f9.fits",
        1000.0,
        2.0,
        "guiding",
        shift,
        ra_px=0.3,
        dec_px=0.4,
        corrections=corrections,
        star=ev.GuideStar(mass=51234.6, snr=87.456, hfd=3.2149),
        dx=0.25,  # the guider's distance from the lock in effect
        dy=0.5,
    )
    bus.publish(frame)
    first = wire.event("LockPositionSet")
    assert (first["X"], first["Y"]) == (100.0, 80.0)
    dithered = wire.event("GuidingDithered")
    assert (dithered["dx"], dithered["dy"]) == (2.0, -1.0)
    moved = wire.event("LockPositionSet")
    assert (moved["X"], moved["Y"]) == (102.0, 79.0)
    step = wire.event("GuideStep")
    assert step["Frame"] == 7 and step["Mount"] == "Mount"
    assert (step["dx"], step["dy"]) == (0.25, 0.5)  # from the lock, not the reference
    assert (step["RADistanceRaw"], step["DECDistanceRaw"]) == (0.3, 0.4)
    assert (step["RADuration"], step["RADirection"]) == (120, "West")
    assert "DECDuration" not in step and step["RADistanceGuide"] == 0.3
    assert step["AvgDist"] > 0  # PHD2's rounding: StarMass whole, SNR and HFD to 0.01
    assert (step["StarMass"], step["SNR"], step["HFD"]) == (51235, 87.46, 3.21)


def test_states_become_phd2_events_and_a_refused_frame_is_a_star_lost(wire, bus):
    bus.publish(ev.StateChanged("paused", "guiding"))
    assert wire.event("Paused")["Event"] == "Paused"
    assert wire.event("AppState")["State"] == "Paused"
    bus.publish(ev.StateChanged("guiding", "paused"))
    assert wire.event("Resumed")["Event"] == "Resumed"
    assert wire.event("AppState")["State"] == "Guiding"
    bus.publish(ev.FrameRefused(3, 4, "f4.fits", 10.0, "guiding", "clouds: 2 % of the light"))
    lost = wire.event("StarLost")
    assert lost["Status"] == "clouds: 2 % of the light" and "AvgDist" in lost
    bus.publish(ev.SettleDone(1, "timed out", 12, 2))
    done = wire.event("SettleDone")
    assert (done["Status"], done["Error"], done["TotalFrames"], done["DroppedFrames"]) == (
        1,
        "timed out",
        12,
        2,
    )
    bus.publish(ev.Settling(float("nan"), 4.0, 0.0, False))
    settling = wire.event("Settling")
    assert settling["Distance"] == 0.0 and settling["StarLocked"] is False
    bus.publish(ev.StateChanged("stopped", "guiding"))
    assert wire.event("GuidingStopped")["Event"] == "GuidingStopped"
    assert wire.event("AppState")["State"] == "Stopped"
    bus.publish(ev.FrameMeasured(5, 6, "f6.fits", 12.0, 2.0, "stopped", Shift(0.1, 0.2)))
    bus.publish(ev.Alert("after the frame"))
    assert wire.message()["Event"] == "Alert"  # a stopped guider tells no frame


def test_a_browsers_request_is_closed_before_its_body_is_read(server, control):
    """A web page can have a browser post to the port: its JSON body must not stop guiding."""
    body = json.dumps({"method": "stop_capture", "id": 1}) + "\r\n"
    request = (
        "POST / HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: text/plain\r\n"
        f"Content-Length: {len(body)}\r\n\r\n{body}"
    )
    with socket.create_connection(("127.0.0.1", server.port), timeout=10) as sock:
        sock.sendall(request.encode())
        received = b""
        while chunk := sock.recv(4096):  # the server closes the connection
            received += chunk
    assert b"jsonrpc" not in received  # no answer to anything in it
    assert ("stop",) not in control.calls
    assert call_once(server.port, "get_app_state")["result"] == "Guiding"  # still guiding

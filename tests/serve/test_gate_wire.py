"""Raw JSON-RPC against `donutguide guide --simulate`: requests outside sane ranges are
refused with -32602 naming the limit and the events keep coming; an RA-only dither
sends the mount no Dec pulse; clear_calibration answers; guide from Paused as PHD2."""

from __future__ import annotations

import math
import time

import pytest

from tests.guide.simulated import SimulatedGuiding, free_port
from tests.serve.phd2_wire import Wire, call_once

CADENCE = 1.0
SETTLE = {"pixels": 1.5, "time": 1, "timeout": 60}


def _until(condition, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.2)


@pytest.fixture(scope="module")
def guiding(tmp_path_factory):
    port = free_port()
    folder = tmp_path_factory.mktemp("gate")
    with SimulatedGuiding(folder, CADENCE, "--phd2-port", str(port)) as running:
        running.port = port
        running.wait_ready()
        _until(lambda: f":{port}" in running.output())
        _until(lambda: call_once(port, "get_app_state")["result"] == "Guiding")
        yield running
    assert "Traceback" not in running.output(), running.output()


@pytest.fixture
def wire(guiding):
    connection = Wire(guiding.port).caught_up()
    yield connection
    connection.close()


def _refused(answer: dict, limit: str) -> None:
    assert "result" not in answer, answer
    assert answer["error"]["code"] == -32602, answer
    assert limit in answer["error"]["message"], answer


def test_huge_dithers_and_lock_positions_are_refused_and_events_keep_coming(guiding, wire):
    for amount in (1e6, 1e308):
        answer = wire.call("dither", {"amount": amount, "raOnly": False, "settle": SETTLE})
        _refused(answer, "max_dither = 20 px")
    x, y = wire.call("get_lock_position")["result"]
    _refused(wire.call("set_lock_position", [1e308, y, True]), "outside the frame")
    _refused(wire.call("set_lock_position", [x + 117.0, y, True]), "max_shift = 50 px")
    assert wire.call("get_lock_position")["result"] == [x, y]
    steps = [wire.event("GuideStep", timeout=30) for _ in range(4)]
    assert all(math.isfinite(s["dx"]) and abs(s["dx"]) < 2 and abs(s["dy"]) < 2 for s in steps)
    assert guiding.rows("SELECT MAX(sent_ms) FROM corrections")[0][0] <= 3000.0
    assert not guiding.rows("SELECT id FROM events WHERE message LIKE 'dither:%'")


def test_an_ra_only_dither_after_a_normal_one_sends_the_mount_no_dec(guiding, wire):
    assert wire.call("dither", {"amount": 3, "raOnly": False, "settle": SETTLE})["result"] == 0
    assert wire.event("SettleDone", timeout=90)["Status"] == 0
    (before,) = guiding.rows("SELECT MAX(id) FROM corrections")[0]
    assert wire.call("dither", {"amount": 3, "raOnly": True, "settle": SETTLE})["result"] == 0
    assert wire.event("SettleDone", timeout=90)["Status"] == 0
    moved = guiding.rows(
        f"SELECT axis, sent_ms, applied_ms FROM corrections WHERE id > {before} "
        "AND source = 'dither'"
    )
    assert moved and all(axis == "ra" and sent > 0 for axis, sent, _ in moved), moved
    (said,) = guiding.rows(
        "SELECT message FROM events WHERE message LIKE 'dither:%' ORDER BY id DESC LIMIT 1"
    )[0]
    assert said.endswith("Dec +0 ms"), said


def test_clear_calibration_answers_and_guide_from_paused_stays_paused(guiding, wire):
    assert wire.call("clear_calibration", ["both"]) == {"jsonrpc": "2.0", "result": 0, "id": 1}
    assert wire.call("set_paused", [True])["result"] == 0
    assert wire.call("get_app_state")["result"] == "Paused"
    assert wire.call("guide", {"settle": SETTLE, "recalibrate": False})["result"] == 0
    assert wire.event("SettleBegin", timeout=30)
    (last,) = guiding.rows("SELECT MAX(id) FROM frames")[0]
    _until(lambda: guiding.rows("SELECT MAX(id) FROM frames")[0][0] >= last + 3)
    assert wire.call("get_app_state")["result"] == "Paused"
    assert wire.call("get_paused")["result"] is True
    sent = guiding.rows(
        "SELECT COUNT(*) FROM corrections JOIN frames ON frames.id = corrections.frame "
        f"WHERE frames.id > {last} AND corrections.sent_ms > 0"
    )
    assert sent[0][0] == 0
    assert wire.call("set_paused", [False])["result"] == 0
    assert wire.event("SettleDone", timeout=90)["Status"] == 0  # settled once resumed
    assert wire.call("get_app_state")["result"] == "Guiding"


def test_a_stopped_guider_stays_stopped_and_sends_nothing_until_asked(guiding, wire):
    assert wire.call("stop_capture")["result"] == 0
    assert wire.call("get_app_state")["result"] == "Stopped"
    (last,) = guiding.rows("SELECT MAX(id) FROM frames")[0]
    _until(lambda: guiding.rows("SELECT MAX(id) FROM frames")[0][0] >= last + 4)
    assert wire.call("get_app_state")["result"] == "Stopped"
    (sent,) = guiding.rows(
        "SELECT COUNT(*) FROM corrections JOIN frames ON frames.id = corrections.frame "
        f"WHERE frames.id > {last} AND corrections.sent_ms > 0"
    )[0]
    assert sent == 0
    assert wire.call("guide", {"settle": SETTLE, "recalibrate": False})["result"] == 0
    assert wire.event("SettleDone", timeout=90)["Status"] == 0
    assert wire.call("get_app_state")["result"] == "Guiding"

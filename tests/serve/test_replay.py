"""A finished run's log served as the monitor: the demo's night, whole."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import urllib.request

import pytest

from donutguide import InputError
from donutguide.serve.monitor import MonitorServer, find_log, replay
from donutguide.serve.monitor.state import MonitorState
from tests.guide.test_loop import _rig, _run
from tests.helpers import run_cli


@pytest.fixture(scope="module")
def demo_log(tmp_path_factory):
    """The guide log of `donutguide demo`'s default night, as a user runs it."""
    folder = tmp_path_factory.mktemp("demo")
    result = run_cli("demo", "--out", folder, "--json")
    assert result.returncode == 0, result.stderr
    return folder / "default" / "guide.sqlite"


def _log_rows(log):
    connection = sqlite3.connect(log)
    try:
        return connection.execute(
            "SELECT file, t_start, x, y, ok FROM frames WHERE reason IS NOT 'reference' ORDER BY id"
        ).fetchall()
    finally:
        connection.close()


def test_the_whole_night_of_the_demo_is_replayed(demo_log):
    rows = _log_rows(demo_log)
    state = replay(demo_log.parent.parent)  # the demo's folder: its one log is found
    records = state.frames_since(0)
    assert len(records) == len(rows) >= 280
    assert [r["file"] for r in records] == [row[0] for row in rows]
    assert (records[0]["t"], records[-1]["t"]) == (rows[0][1], rows[-1][1])
    assert records[-1]["t"] - records[0]["t"] >= 2 * 3600  # the 2.5 h night, end to end
    refused = [r for r in records if r["refused"]]
    assert len(refused) == sum(1 for row in rows if not row[4]) > 0  # the cloud passage
    assert all(r["reason"] for r in refused)
    status = state.status()
    assert (status["mode"], status["state_label"]) == ("replay", "Stopped")
    assert status["rms"]["all"]["total_xy"] < 0.15  # the demo's guided night
    assert any(r["ra_ms"] != 0.0 for r in records)  # its corrections, per axis


def test_ra_and_dec_are_the_same_motion_turned_onto_the_mounts_axes(demo_log):
    records = [r for r in replay(demo_log).frames_since(0) if not r["refused"]]
    for r in records:
        assert r["ra"] ** 2 + r["dec"] ** 2 == pytest.approx(r["x"] ** 2 + r["y"] ** 2, rel=1e-6)


def test_donutguide_monitor_serves_the_log_on_127_0_0_1(demo_log):
    process = subprocess.Popen(
        [sys.executable, "-m", "donutguide.cli", "monitor", str(demo_log), "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = process.stdout.readline()
        assert "frames" in line, process.stderr.read()
        url = line.split(" at ")[1].split()[0]
        assert url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(url + "api/status", timeout=10) as answer:
            status = json.load(answer)
        assert status["frames"] + status["refused"] == len(_log_rows(demo_log))
        with urllib.request.urlopen(url, timeout=10) as answer:
            assert b'id="graph"' in answer.read()
    finally:
        os.kill(process.pid, signal.SIGTERM)
        process.wait(timeout=10)
        process.stdout.close()
        process.stderr.close()
    assert process.returncode == 0


def test_a_missing_or_wrong_log_is_one_clear_message(tmp_path):
    result = run_cli("monitor", tmp_path / "nowhere")
    assert result.returncode == 2
    assert "no guide log at" in result.stderr and "guide.sqlite" in result.stderr
    junk = tmp_path / "guide.sqlite"
    junk.write_text("not a database")
    result = run_cli("monitor", tmp_path)
    assert result.returncode == 2
    assert "is not a donutguide guide log" in result.stderr


def test_a_run_the_log_does_not_hold_is_named_with_the_ones_it_does(demo_log):
    with pytest.raises(InputError, match=r"has no run 7; its runs are 1"):
        replay(demo_log, run=7)


def test_a_folder_of_several_logs_asks_which(tmp_path, demo_log):
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "guide.sqlite").write_bytes(demo_log.read_bytes())
    with pytest.raises(InputError, match="holds 2 guide logs"):
        find_log(tmp_path)


def test_the_replayed_page_is_served_like_the_live_one(demo_log):
    with MonitorServer(replay(demo_log), port=0) as server:
        with urllib.request.urlopen(server.url + "api/frames?since=0", timeout=10) as answer:
            frames = json.load(answer)["frames"]
    assert len(frames) == len(_log_rows(demo_log))


def test_the_field_turn_is_replayed_and_a_log_older_than_it_still_is(tmp_path, demo_log):
    connection = sqlite3.connect(demo_log)
    try:
        logged = connection.execute(
            "SELECT rotation, scale FROM frames WHERE reason IS NOT 'reference' ORDER BY id"
        ).fetchall()
    finally:
        connection.close()
    records = replay(demo_log).frames_since(0)
    assert len(records) == len(logged)
    trusted = [(r["rotation"], r["scale"]) for r in records if not r["refused"]]
    assert trusted and all(rotation is not None and scale > 0 for rotation, scale in trusted)
    assert [(r["rotation"], r["scale"]) for r in records] == logged  # each frame's own values
    older = tmp_path / "guide.sqlite"
    older.write_bytes(demo_log.read_bytes())
    with sqlite3.connect(older) as connection:
        connection.execute("ALTER TABLE frames DROP COLUMN rotation")
        connection.execute("ALTER TABLE frames DROP COLUMN scale")
    connection.close()
    records = replay(older).frames_since(0)
    assert len(records) == len(_log_rows(demo_log))
    assert all(r["rotation"] is None and r["scale"] is None for r in records)


def test_a_night_with_a_pier_flip_is_replayed_as_it_was_seen(tmp_path):
    """RA and Dec come from the calibration of each frame's pointing (the pier side
    flips them) and its lock position, as the live monitor shows them."""
    mount, camera, guider = _rig(tmp_path)
    live = MonitorState()
    guider.events.subscribe(live.apply)
    _run(camera, guider, 8)
    mount.flip()
    _run(camera, guider, 10)
    guider.store.close()
    seen = [r for r in live.frames_since(0) if not r["refused"]]
    replayed = [r for r in replay(tmp_path / "guide.sqlite").frames_since(0) if not r["refused"]]
    assert guider.calibration.pier_side == "east" and len(replayed) == len(seen) >= 15
    for ours, theirs in zip(replayed, seen, strict=True):
        assert (ours["ra"], ours["dec"]) == pytest.approx((theirs["ra"], theirs["dec"]), abs=1e-9)

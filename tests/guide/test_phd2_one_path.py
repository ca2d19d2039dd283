"""One PHD2 guide log, one code path: a `guide --simulate` run's live PHD2 log and the
export of its SQLite log are the same bytes; settling is recorded once (its events); a
lock position set by a client is logged as PHD2 logs it; ``get_exposure`` answers the
exposure the log's header states."""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from donutguide.guide.phd2 import export_phd2
from donutguide.guide.store import Store
from donutguide.guide.stored import settling_rows
from tests.guide.simulated import SimulatedGuiding, free_port
from tests.serve.phd2_wire import Wire

_SETTLE = {"pixels": 1.5, "time": 1.0, "timeout": 30.0}


def _connect(port: int, guiding: SimulatedGuiding) -> Wire:
    deadline = time.monotonic() + 60.0
    while True:
        try:
            return Wire(port)
        except OSError:
            assert guiding.process.poll() is None, guiding.output()
            assert time.monotonic() < deadline, guiding.output()
            time.sleep(0.2)


_LOCK = (129.5, 126.25)  # 2 px right of and 1.25 px above the frame centre


def _call(wire: Wire, method: str, params, number: int):
    wire.send({"method": method, "params": params, "id": number})
    answer = wire.answer()
    assert "error" not in answer, answer
    return answer["result"]


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> tuple[Path, dict]:
    """A simulated night with a dither and its settling, a lock position set, stopped as a
    service is; the export of its log (``export.txt`` beside it) and what the wire said."""
    folder = tmp_path_factory.mktemp("one-path")
    said: dict = {}
    port = free_port()
    with SimulatedGuiding(folder, 0.5, "--phd2-port", str(port), "--monitor-port", "0") as g:
        wire = _connect(port, g)
        try:
            g.wait_for(8)
            dither = {"amount": 3.0, "raOnly": False, "settle": _SETTLE}
            assert _call(wire, "dither", dither, 1) == 0
            assert wire.event("SettleDone", timeout=60.0)["Status"] == 0
            said["exposure"] = _call(wire, "get_exposure", [], 2)
            wire.events = [e for e in wire.events if e["Event"] != "LockPositionSet"]
            assert _call(wire, "set_lock_position", [*_LOCK, True], 3) == 0
            said["lock"] = wire.event("LockPositionSet")
        finally:
            wire.sock.close()
        settled = len(g.rows("SELECT id FROM frames"))
        g.wait_for(settled + 4)
        assert g.stop() == 0, g.output()
    assert "Traceback" not in g.output()
    exported = folder / "export.txt"
    command = ["log", "export", str(g.database), "--phd2", str(exported)]
    done = subprocess.run(
        [sys.executable, "-m", "donutguide.cli", *command], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    return folder, said


def test_the_live_log_and_the_export_of_one_run_are_the_same_bytes(run):
    run, _ = run
    (live,) = (run / "run").glob("PHD2_GuideLog_*.txt")
    made = (run / "export.txt").read_bytes()
    assert live.read_bytes() == made
    text = made.decode()
    # what only the live log said before: the frame size, the lock, the guide star
    assert "full size = 256 x 256" in text and "Lock position = 127.500, 127.500" in text
    rows = [line.split(",") for line in text.splitlines() if line[:1].isdigit()]
    assert len(rows) >= 12 and all(float(row[15]) > 0 and float(row[16]) > 0 for row in rows)
    assert "INFO: DITHER by " in text and "Settling complete" in text


def test_a_lock_position_set_by_a_client_is_logged_as_phd2_logs_it(run):
    run, said = run
    assert (said["lock"]["X"], said["lock"]["Y"]) == _LOCK
    (live,) = (run / "run").glob("PHD2_GuideLog_*.txt")
    line = f"INFO: SET LOCK POSITION, new lock pos = {_LOCK[0]:.3f}, {_LOCK[1]:.3f}"
    assert line in live.read_text().splitlines()
    with sqlite3.connect(run / "run" / "guide.sqlite") as connection:
        rows = connection.execute("SELECT data FROM events WHERE kind = 'LockPositionSet'")
        (data,) = [json.loads(row[0]) for row in rows]
    assert (data["x"], data["y"], data["dx"], data["dy"]) == (*_LOCK, 2.0, -1.25)


def test_get_exposure_answers_the_exposure_the_log_header_states(run):
    run, said = run
    text = (run / "export.txt").read_text()
    (header,) = [line for line in text.splitlines() if line.startswith("Exposure = ")]
    assert header == f"Exposure = {said['exposure']} ms"
    assert said["exposure"] != 500  # the frames' exposure, not the 0.5 s cadence


def test_settling_is_recorded_by_its_events_only(run):
    run, _ = run
    database = run / "run" / "guide.sqlite"
    with sqlite3.connect(database) as connection:
        flags = {row[0] for row in connection.execute("SELECT settling FROM frames")}
        kinds = [row[0] for row in connection.execute("SELECT kind FROM events")]
    assert flags == {None}
    assert kinds.count("SettleBegin") == kinds.count("SettleDone") == 1
    store = Store(database)
    try:
        frames, notes = store.rows("frames", 1), store.rows("events", 1)
        settling = settling_rows(frames, notes)
        used = {f["id"] for f in frames if f["used"]}
        assert settling & used
        assert store.summary()["guided"] == len(used - settling)
    finally:
        store.close()


_BEFORE_STAR_COLUMNS = """
CREATE TABLE runs (id INTEGER PRIMARY KEY, started REAL NOT NULL, settings TEXT NOT NULL);
CREATE TABLE frames (
    id INTEGER PRIMARY KEY, run INTEGER NOT NULL REFERENCES runs(id),
    file TEXT, t_start REAL, exposure REAL, x REAL, y REAL, ok INTEGER NOT NULL,
    reason TEXT, state TEXT, reference TEXT, ra_px REAL, dec_px REAL, dx REAL, dy REAL,
    used INTEGER, settling INTEGER
);
CREATE TABLE events (
    id INTEGER PRIMARY KEY, run INTEGER NOT NULL REFERENCES runs(id), t REAL, wall REAL,
    state TEXT, message TEXT, kind TEXT, data TEXT
);
INSERT INTO runs VALUES (1, 1.7e9, '{"calibration": {"matrix": [[0.005, 0.0], [0.0, 0.005]]},
    "optics": {"plate_scale": 1.0}}');
INSERT INTO frames VALUES (1, 1, 'a', 1.7e9, 5.0, 0.3, 0.1, 1, '', 'guiding', 'r', 0.3, 0.1,
    0.3, 0.1, 1, 0);
INSERT INTO frames VALUES (2, 1, 'b', 1.7e9 + 5, 5.0, 2.0, 0.1, 1, '', 'guiding', 'r', 2.0, 0.1,
    2.0, 0.1, 1, 1);
INSERT INTO frames VALUES (3, 1, 'c', 1.7e9 + 10, 5.0, 0.1, 0.3, 1, '', 'guiding', 'r', 0.1, 0.3,
    0.1, 0.3, 1, 0);
INSERT INTO events VALUES (1, 1, 1.7e9 + 4, 1.7e9 + 4, 'guiding', 'SETTLING STATE CHANGE',
    'SettleBegin', '{"pixels": 1.5, "time": 10.0, "timeout": 60.0}');
"""


def test_a_log_from_before_the_star_columns_opens_and_keeps_its_settling_flags(tmp_path):
    path = tmp_path / "guide.sqlite"
    with sqlite3.connect(path) as old:
        old.executescript(_BEFORE_STAR_COLUMNS)
    store = Store(path)
    try:
        frames = store.rows("frames", 1)
        assert {"star_mass", "star_snr", "star_hfd"} <= set(frames[0].keys())
        assert "after_frame" in store.rows("events", 1)[0].keys()
        assert "ended" in store.rows("runs")[0].keys()
        # its frames said settling themselves: frame 2 only, not 3 (no SettleDone was kept)
        assert settling_rows(frames, store.rows("events", 1)) == {2}
        assert store.summary()["guided"] == 2
        assert export_phd2(store, tmp_path / "phd2.txt") == 3
        text = (tmp_path / "phd2.txt").read_text()
        assert "Settling started" in text and ",0,0.00,0" in text  # no star was kept then
    finally:
        store.close()

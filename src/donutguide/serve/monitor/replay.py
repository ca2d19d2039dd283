"""A finished run's log (``guide.sqlite``) replayed into the monitor's state.

The log's rows are turned back into the guider's events (frames, corrections,
state changes; `donutguide.guide.stored`, as the PHD2 export does) and applied in
the order the guider told them, so a night looked back at is shown by
the same code as a night watched live. The log is opened read-only.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sqlite3
from pathlib import Path

import numpy as np

from donutguide.errors import InputError
from donutguide.guide.events import Dithered, SettleBegin, SettleDone, StateChanged
from donutguide.guide.preview import preview
from donutguide.guide.stored import event_of, frame_event, in_order, settling_rows
from donutguide.io import read_frame
from donutguide.serve.monitor.state import MonitorState

__all__ = ["find_log", "replay"]


def find_log(run: str | Path) -> Path:
    """The ``guide.sqlite`` of a run: the file itself, or the one in the folder given
    (or, when there is exactly one, in a folder below it, as the demo writes)."""
    path = Path(run)
    if path.is_file():
        return path
    if path.is_dir():
        if (path / "guide.sqlite").is_file():
            return path / "guide.sqlite"
        found = sorted(path.rglob("guide.sqlite"))
        if len(found) == 1:
            return found[0]
        if found:
            names = ", ".join(str(p) for p in found)
            msg = f"{path} holds {len(found)} guide logs ({names}); name one of them"
            raise InputError(msg)
    msg = f"no guide log at {path}: expected a guide.sqlite file or a run folder holding one"
    raise InputError(msg)


def _open(path: Path) -> sqlite3.Connection:
    try:
        connection = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
        connection.row_factory = sqlite3.Row
        connection.execute("SELECT id, started, settings FROM runs LIMIT 1").fetchall()
    except sqlite3.DatabaseError as error:
        msg = f"{path} is not a donutguide guide log (an SQLite file with a runs table): {error}"
        raise InputError(msg) from error
    return connection


def _axes(settings: dict):
    """A function from a pixel shift to (ra_px, dec_px), from the run's calibration (for a
    log older than its frames' ra_px and dec_px columns: no lock offset, no pier flip)."""
    try:
        matrix = np.array(settings["calibration"]["matrix"], dtype=float).reshape(2, 2)
        scales = np.linalg.norm(matrix, axis=0)  # px per ms along each axis
        np.linalg.inv(matrix)
    except (KeyError, TypeError, ValueError, np.linalg.LinAlgError):
        return lambda x, y: (math.nan, math.nan)

    def along(x: float, y: float) -> tuple[float, float]:
        ra_ms, dec_ms = -np.linalg.solve(matrix, [x, y])  # the pulses that would undo it
        return float(ra_ms * scales[0]), float(dec_ms * scales[1])

    return along


def _last_picture(frames: list[sqlite3.Row], folder: Path) -> tuple[int, np.ndarray] | None:
    """The last measured frame whose file is still on disk, and its small picture."""
    for row in reversed(frames[-20:]):
        name = row["file"]
        if not name or not row["ok"]:
            continue
        for candidate in (Path(name), folder / name, folder / "frames" / Path(name).name):
            if candidate.is_file():
                try:
                    return row["id"], preview(read_frame(candidate).data)
                except (InputError, OSError, ValueError):
                    break
    return None


def _run_id(connection: sqlite3.Connection, run: int | None, path: Path) -> int:
    runs = [r["id"] for r in connection.execute("SELECT id FROM runs ORDER BY id")]
    if not runs:
        msg = f"{path} holds no run yet"
        raise InputError(msg)
    if run is None:
        return runs[-1]
    if run not in runs:
        msg = f"{path} has no run {run}; its runs are {', '.join(map(str, runs))}"
        raise InputError(msg)
    return run


def _read(connection: sqlite3.Connection, run: int):
    """The run's settings, frames (the reference's own row left out), corrections by
    frame and events, oldest first."""
    text = connection.execute("SELECT settings FROM runs WHERE id = ?", (run,)).fetchone()[0]
    settings = json.loads(text or "{}")
    rows = connection.execute("SELECT * FROM frames WHERE run = ? ORDER BY id", (run,))
    frames = [row for row in rows if row["reason"] != "reference"]
    corrections: dict[int, list[sqlite3.Row]] = {}
    for row in connection.execute(
        "SELECT c.* FROM corrections c JOIN frames f ON c.frame = f.id WHERE f.run = ? "
        "ORDER BY c.id",
        (run,),
    ):
        corrections.setdefault(row["frame"], []).append(row)
    notes = list(connection.execute("SELECT * FROM events WHERE run = ? ORDER BY id", (run,)))
    return settings, frames, corrections, notes


def replay(
    log: str | Path, *, run: int | None = None, plate_scale: float | None = None
) -> MonitorState:
    """A `MonitorState` holding one run of a guide log (default: its last run).

    Parameters
    ----------
    log : path
        A ``guide.sqlite`` file or a run folder (see `find_log`).
    run : int, optional
        Which run of the log.
    plate_scale : float, optional
        Arcseconds per pixel (the log keeps pixels), for the page's arcsecond view.
    """
    path = find_log(log)
    connection = _open(path)
    try:
        run = _run_id(connection, run, path)
        settings, frames, corrections, notes = _read(connection, run)
    finally:
        connection.close()
    if plate_scale is None:  # the run's own, when it logged one
        plate_scale = (settings.get("optics") or {}).get("plate_scale")
    state = MonitorState(mode="replay", title=f"{path} (run {run})", plate_scale=plate_scale)
    along = _axes(settings)
    last = _last_picture(frames, path.parent)
    settling = settling_rows(frames, notes)
    previous, number, was_settling = "waiting", 0, False
    for is_frame, row in in_order(frames, notes):
        if not is_frame:
            event = event_of(row)
            if isinstance(event, (SettleBegin, SettleDone)):
                continue  # told with the frames below (an older log: by their own flag)
            if not isinstance(event, (Dithered, StateChanged)):
                current = row["state"] or previous
                message = row["message"] or ""
                event = StateChanged(current, previous, message, wall=row["wall"] or 0.0)
            previous = event.state if isinstance(event, StateChanged) else previous
            state.apply(event)
            continue
        number += 1
        now = row["id"] in settling
        if now != was_settling:
            state.apply(SettleBegin(0.0, 0.0, 0.0) if now else SettleDone(0))
            was_settling = now
        event = frame_event(row, corrections.get(row["id"], []), number, along)
        if last is not None and row["id"] == last[0]:
            event = dataclasses.replace(event, preview=last[1])
        state.apply(event)
    state.apply(StateChanged("stopped", previous, "the end of the log"))
    return state

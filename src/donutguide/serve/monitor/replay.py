"""A finished run's log (``guide.sqlite``) replayed into the monitor's state.

The log's rows are turned back into the guider's events (frames, corrections,
state changes) and applied in order, so a night looked back at is shown by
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
from donutguide.guide.events import (
    Correction,
    Dithered,
    Event,
    FrameMeasured,
    FrameRefused,
    SettleBegin,
    SettleDone,
    StateChanged,
)
from donutguide.guide.preview import preview
from donutguide.io import read_frame
from donutguide.measure.shift import Shift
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


_MEASURED = ("x", "y", "sigma_x", "sigma_y", "rotation", "scale")
_MARKS = {kind.__name__: kind for kind in (Dithered, SettleBegin, SettleDone)}


def _logged(row: sqlite3.Row, column: str) -> float:
    """A frame row's ``column``, NaN where the log (older than it) or the frame lacks it."""
    value = row[column] if column in row.keys() else None
    return math.nan if value is None else value


def _frame_event(row: sqlite3.Row, corrections: list[sqlite3.Row], number: int, along) -> Event:
    shift = None
    # a frame measured, even where its shift is not a number (its row holds NULL there,
    # as the live monitor shows it)
    if any(column in row.keys() and row[column] is not None for column in _MEASURED):
        shift = Shift(
            _logged(row, "x"),
            _logged(row, "y"),
            ok=bool(row["ok"]),
            reason=row["reason"] or "",
            sigma_x=_logged(row, "sigma_x"),
            sigma_y=_logged(row, "sigma_y"),
            rotation=_logged(row, "rotation"),
            scale=_logged(row, "scale"),
            flux_ratio=_logged(row, "flux_ratio"),
            significance_x=_logged(row, "significance_x"),
            significance_y=_logged(row, "significance_y"),
        )
    common = {"number": number, "row": row["id"], "file": row["file"] or "", "wall": 0.0}
    common.update(t_start=row["t_start"] or 0.0, state=row["state"] or "")
    if not row["ok"] or shift is None:
        return FrameRefused(**common, reason=row["reason"] or "not measured", shift=shift)
    ra_px, dec_px = _logged(row, "ra_px"), _logged(row, "dec_px")
    if math.isnan(ra_px) or math.isnan(dec_px):  # a log older than these columns
        ra_px, dec_px = along(shift.x, shift.y)
    decided = tuple(
        Correction(
            axis=c["axis"],
            mode=c["mode"] or "",
            requested_ms=c["requested_ms"] or 0.0,
            sent_ms=c["sent_ms"] or 0.0,
            applied_ms=c["applied_ms"] or 0.0,
            direction=c["direction"] or "",
            clamped=bool(c["clamped"]),
            note=c["note"] or "",
        )
        for c in corrections
    )
    reason = row["reason"] or ""
    used = _logged(row, "used")
    if math.isnan(used):  # a log older than the column: corrected from in these states
        used = not reason and (row["state"] or "") in ("guiding", "pull-in")
    dx, dy = _logged(row, "dx"), _logged(row, "dy")
    if math.isnan(dx) or math.isnan(dy):  # an older log: the lock was the reference's
        dx, dy = shift.x, shift.y
    return FrameMeasured(
        **common,
        exposure=row["exposure"] or 0.0,
        shift=shift,
        used=bool(used),
        reason=reason,
        ra_px=ra_px,
        dec_px=dec_px,
        dx=dx,
        dy=dy,
        corrections=decided,
    )


def _settle(row: sqlite3.Row, settling: bool) -> tuple[Event | None, bool]:
    """The settle event to apply before a frame row (as the live run told it), if any."""
    now = "settling" in row.keys() and bool(row["settling"])
    if now == settling:
        return None, settling
    return (SettleBegin(0.0, 0.0, 0.0) if now else SettleDone(0)), now


def _mark(row: sqlite3.Row) -> Event | None:
    """The dither or settling an events row records (None for any other row)."""
    kind = row["kind"] if "kind" in row.keys() else None
    if kind not in _MARKS:
        return None
    try:
        return _MARKS[kind](**json.loads(row["data"] or "{}"), wall=row["wall"] or 0.0)
    except (TypeError, ValueError):
        return None  # a row this version cannot read: shown as its words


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
    timeline = [(row["t"] or 0.0, 0, i, row) for i, row in enumerate(notes)]
    timeline += [(row["t_start"] or 0.0, 1, i, row) for i, row in enumerate(frames)]
    previous, number, settling = "waiting", 0, False
    # settling as the live run told it: the frame rows' own flag where the log has it
    by_rows = bool(frames) and "settling" in frames[0].keys()
    for _, kind, _, row in sorted(timeline, key=lambda item: item[:3]):
        mark = _mark(row) if kind == 0 else None
        if mark is not None:
            if by_rows and isinstance(mark, (SettleBegin, SettleDone)):
                continue
            event = mark
        elif kind == 0:
            current = row["state"] or previous
            event = StateChanged(current, previous, row["message"] or "", wall=row["wall"] or 0.0)
            previous = current
        else:
            number += 1
            settle, settling = _settle(row, settling)
            if settle is not None:
                state.apply(settle)
            event = _frame_event(row, corrections.get(row["id"], []), number, along)
            if last is not None and row["id"] == last[0]:
                event = dataclasses.replace(event, preview=last[1])
        state.apply(event)
    state.apply(StateChanged("stopped", previous, "the end of the log"))
    return state

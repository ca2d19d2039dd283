"""The guide log's rows told again as the guider's events, in the order it told them.

What reads a finished run (the PHD2 export, the monitor's replay) feeds these
events through the same code a live run's events go through, so that both say
the same. A frame row becomes a `FrameMeasured` or `FrameRefused` (its corrections
and guide star with it); an events row whose ``kind`` this module knows becomes that
event again from its ``data``; a row of an older log without a kind becomes an
`Alert` with its words. Rows are ordered by ``after_frame`` (the last frame row
written before the event) where the log has it, else by time.

Settling is told by the ``SettleBegin`` and ``SettleDone`` events only; `settling_rows`
derives from them which frame rows were taken while settling (a log older than that
said it in each frame row's ``settling``, which is read where it is set).
"""

from __future__ import annotations

import dataclasses
import json
import math
import sqlite3
from collections.abc import Callable, Iterable, Sequence

from donutguide.guide import events as ev
from donutguide.guide.events import Alert, Correction, Event, FrameMeasured, FrameRefused
from donutguide.measure.shift import Shift

__all__ = [
    "KINDS",
    "column",
    "event_data",
    "event_of",
    "frame_event",
    "in_order",
    "settling_rows",
]

_TOLD_AGAIN = ("Alert", "Dithered", "LockPositionSet", "MountBack", "MountLost")
_TOLD_AGAIN += ("ReferenceChanged", "SettleBegin", "SettleDone", "StateChanged")
KINDS: dict[str, type[Event]] = {name: getattr(ev, name) for name in _TOLD_AGAIN}
"""The events kept with their fields in the events table, so that they can be told again."""

_MEASURED = ("x", "y", "sigma_x", "sigma_y", "rotation", "scale")
_NOT_DATA = ("wall", "t", "message", "preview")


def event_data(event: Event) -> str:
    """The JSON of ``event``'s fields that the events row keeps beside its time and words."""
    fields = {f.name: getattr(event, f.name) for f in dataclasses.fields(event)}
    return json.dumps({k: v for k, v in fields.items() if k not in _NOT_DATA}, default=float)


def column(row: sqlite3.Row, name: str):
    """A row's ``name``, None where the log is older than the column."""
    return row[name] if name in row.keys() else None


def _logged(row: sqlite3.Row, name: str) -> float:
    value = column(row, name)
    return math.nan if value is None else value


def event_of(row: sqlite3.Row) -> Event | None:
    """The event an events row records; None for one told otherwise (a refused frame's
    words: its frame row tells it) or that this version cannot read."""
    kind, message = column(row, "kind"), row["message"] or ""
    when = {"wall": row["wall"] or 0.0, "t": row["t"]}
    if kind is None:  # words only (an older log's): said as they are
        return Alert(message, **when) if message else None
    if kind not in KINDS:
        return None
    try:
        data = json.loads(column(row, "data") or "{}")
        fields = {f.name for f in dataclasses.fields(KINDS[kind])}
        if "message" in fields:
            data["message"] = message
        return KINDS[kind](**data, **when)
    except (TypeError, ValueError):
        return None


def _shift(row: sqlite3.Row) -> Shift | None:
    """The frame's measurement; None when nothing was measured (a measurement that was
    not a number has NULL columns but its ``used`` set)."""
    measured = any(column(row, name) is not None for name in _MEASURED)
    if not measured and column(row, "used") is None:
        return None
    return Shift(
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


def _star(row: sqlite3.Row) -> ev.GuideStar | None:
    mass, snr, hfd = (column(row, f"star_{name}") for name in ("mass", "snr", "hfd"))
    return None if mass is None else ev.GuideStar(mass, snr or 0.0, hfd or 0.0)


def _correction(c: sqlite3.Row) -> Correction:
    return Correction(
        axis=c["axis"],
        mode=c["mode"] or "",
        requested_ms=c["requested_ms"] or 0.0,
        sent_ms=c["sent_ms"] or 0.0,
        applied_ms=c["applied_ms"] or 0.0,
        direction=c["direction"] or "",
        clamped=bool(c["clamped"]),
        note=c["note"] or "",
        source=column(c, "source") or "guide",
    )


def frame_event(
    row: sqlite3.Row,
    corrections: Sequence[sqlite3.Row],
    number: int,
    along: Callable[[float, float], tuple[float, float]],
) -> FrameMeasured | FrameRefused:
    """The event a frame row records; ``along`` maps a shift onto the mount's axes for a
    log older than its ``ra_px`` and ``dec_px`` columns."""
    shift = _shift(row)
    common = {"number": number, "row": row["id"], "file": row["file"] or ""}
    common.update(t_start=row["t_start"] or 0.0, state=row["state"] or "", star=_star(row))
    common.update(wall=0.0, t=row["t_start"], reference=row["reference"] or "")
    if not row["ok"] or shift is None or math.isnan(shift.x):
        return FrameRefused(
            **common,
            reason=row["reason"] or "not measured",
            shift=shift,
            exposure=row["exposure"],
        )
    ra_px, dec_px = _logged(row, "ra_px"), _logged(row, "dec_px")
    if math.isnan(ra_px) or math.isnan(dec_px):  # a log older than these columns
        ra_px, dec_px = along(shift.x, shift.y)
    reason = row["reason"] or ""
    used = column(row, "used")
    if used is None:  # a log older than the column: corrected from in these states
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
        corrections=tuple(_correction(c) for c in corrections),
    )


def in_order(
    frames: Iterable[sqlite3.Row], notes: Iterable[sqlite3.Row]
) -> list[tuple[bool, sqlite3.Row]]:
    """A run's frame rows and events rows, merged in the order the guider told them:
    ``(is_frame, row)``. By ``after_frame`` where every events row has it, else (an older
    log) by time, an event before a frame of the same time."""
    frames, notes = list(frames), list(notes)
    if all(column(n, "after_frame") is not None for n in notes):
        keyed = [((f["id"], 0, 0), True, f) for f in frames]
        keyed += [((n["after_frame"], 1, n["id"]), False, n) for n in notes]
    else:
        keyed = [((f["t_start"] or 0.0, 1, f["id"]), True, f) for f in frames]
        keyed += [((n["t"] or 0.0, 0, n["id"]), False, n) for n in notes]
    return [(is_frame, row) for _, is_frame, row in sorted(keyed, key=lambda item: item[0])]


def settling_rows(frames: Iterable[sqlite3.Row], notes: Iterable[sqlite3.Row]) -> set[int]:
    """The frame rows taken while settling: between a ``SettleBegin`` and its ``SettleDone``
    (an older log: its frame rows' own ``settling``)."""
    frames, notes = list(frames), list(notes)
    if any(column(f, "settling") is not None for f in frames):
        return {f["id"] for f in frames if column(f, "settling")}
    settling, rows = False, set()
    for is_frame, row in in_order(frames, notes):
        if is_frame and settling:
            rows.add(row["id"])
        elif not is_frame and column(row, "kind") in ("SettleBegin", "SettleDone"):
            settling = row["kind"] == "SettleBegin"
    return rows

"""The SQLite guide log exported as PHD2's guide log (see `phd2_log`).

The run's rows are told again as the guider's events (`donutguide.guide.stored`) and
fed to `phd2_record.PHD2Record`, the code the live log is written by: one section
per field guided, a row per frame, the run's events as ``INFO:`` lines, so the
export of a run says what its live log said. A log older than the events' kinds
(no ``ReferenceChanged`` rows) gets a section wherever its frames' reference
changes, with the calibration of its pointing and no lock or frame size (0).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

from donutguide.guide.events import Event, FrameMeasured, FrameRefused, ReferenceChanged
from donutguide.guide.phd2_log import GuideLogWriter
from donutguide.guide.phd2_record import DEC_MODES, PHD2Record, section_of
from donutguide.guide.store import Store
from donutguide.guide.stored import column, event_of, frame_event, in_order

__all__ = ["DEC_MODES", "export_phd2", "section_of"]


def _calibration(data: dict) -> dict:
    """A logged calibration (logs of old runs say neither declination nor pier side)."""
    return {"declination": 0.0, "pier_side": "unknown", **data}


class _References:
    """An older log's `ReferenceChanged` events (it kept none): one wherever its frames'
    reference changes, from its reference row's time when it has one, with the
    calibration of the pointing in use then."""

    def __init__(self, store: Store, run):
        self.base = _calibration(json.loads(run["settings"]).get("calibration", {}))
        self.changes = [
            (row["t"], _calibration(json.loads(row["calibration"])))
            for row in store.rows("pointings", run["id"])
            if row["t"] is not None
        ]
        self.reference: str | None = None

    def told(self, row) -> ReferenceChanged | None:
        """The event before frame ``row`` (a reference row names its own), if any."""
        name = row["reference"] or (row["file"] if row["reason"] == "reference" else None)
        if self.reference is not None and (not name or name == self.reference):
            return None
        self.reference = name or ""
        before = [c for t, c in self.changes if t <= row["t_start"]]
        calibration = before[-1] if before else self.base
        t = row["t_start"]
        return ReferenceChanged(
            self.reference, "", self.reference, (0, 0), calibration=calibration, t=t
        )


def _told(store: Store, run, corrections: dict) -> list[Event]:
    """One run's events as the guider told them."""
    frames = [f for f in store.rows("frames", run["id"]) if f["t_start"] is not None]
    if not frames:
        return []
    notes = store.rows("events", run["id"])
    older = not any(column(n, "kind") == "ReferenceChanged" for n in notes)
    references = _References(store, run) if older else None
    told: list[Event] = []
    number = 0
    for is_frame, row in in_order(frames, notes):
        events: list[Event | None] = []
        if is_frame and references is not None:
            events.append(references.told(row))
        if is_frame and row["reason"] != "reference":
            number += 1
            rows = corrections.get(row["id"], [])
            events.append(frame_event(row, rows, number, lambda x, y: (math.nan, math.nan)))
        elif not is_frame:
            events.append(event_of(row))
        told.extend(filter(None, events))
    return told


def export_phd2(
    store: Store,
    path: str | Path,
    *,
    plate_scale: float | None = None,
    focal_length: float | None = None,
) -> int:
    """Write every run of ``store`` as a PHD2 guide log; return the frame rows written.

    ``plate_scale`` (arcsec/px) and ``focal_length`` (mm) replace what the run
    recorded; the plate scale is needed when the run did not record it.
    """
    corrections: dict = {}
    for row in store.rows("corrections"):
        if row["frame"]:
            corrections.setdefault(row["frame"], []).append(row)
    runs = store.rows("runs")
    written, closed = 0, time.time()
    with open(path, "w", encoding="utf-8") as stream:
        writer = GuideLogWriter(stream)
        writer.open(runs[0]["started"] if runs else closed)
        for run in runs:
            told = _told(store, run, corrections)
            frames = [e for e in told if isinstance(e, (FrameMeasured, FrameRefused))]
            if not frames:
                continue
            settings = json.loads(run["settings"])
            given = {"plate_scale": plate_scale, "focal_length": focal_length}
            record = PHD2Record(writer, settings, run["started"], **given)
            for event in told:
                record(event)
            ended = run["ended"] if "ended" in run.keys() else None
            last = frames[-1]
            closed = record.at(ended or last.when + (last.exposure or 0.0))
            writer.end(closed)
            written += record.frames
        writer.close(closed)
    return written

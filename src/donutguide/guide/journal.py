"""The guide log as the first subscriber of the guider's events.

`Journal` turns each event into the log's records: a measured or refused frame
into its frame row with its corrections (one transaction), pulses not tied to a
frame (`PulsesSent`: a dither's move) into correction rows of their own, a new reference taken
from a frame into that frame's row, and every event with a message, every state change,
dither and settling into a row of the events table, named by its kind and with its
fields (`donutguide.guide.stored` tells them again). Settling is recorded there only:
the frame rows do not repeat it.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import replace

from donutguide.guide.events import (
    Alert,
    Correction,
    Dithered,
    Event,
    FrameMeasured,
    FrameRefused,
    GuideStar,
    LockPositionSet,
    MountBack,
    MountLost,
    PulsesSent,
    ReferenceChanged,
    SettleBegin,
    SettleDone,
    StateChanged,
)
from donutguide.guide.phd2_log import settling_words
from donutguide.guide.records import CorrectionRecord, EventRecord, FrameRecord, PointingRecord
from donutguide.guide.store import Store
from donutguide.guide.stored import KINDS, event_data
from donutguide.measure.shift import Shift

__all__ = ["Journal", "correction_record"]

_MARKS = (Dithered, SettleBegin, SettleDone)  # in PHD2's words
_SAID = (Alert, FrameRefused, LockPositionSet, MountBack, MountLost, ReferenceChanged)


def correction_record(correction: Correction) -> CorrectionRecord:
    """The log's row of one axis's correction (its frame's row is set when written)."""
    given = dataclasses.asdict(correction)
    columns = {
        f.name: given[f.name] for f in dataclasses.fields(CorrectionRecord) if f.name in given
    }
    return CorrectionRecord(**{**columns, "frame": 0, "clamped": int(correction.clamped)})


def _words(event: Event) -> str:
    """The events row's words: a dither or settling in PHD2's, others their message."""
    if isinstance(event, Dithered):
        return f"DITHER, new lock pos = {event.dx:.3f}, {event.dy:.3f} px from the original"
    if isinstance(event, SettleBegin):
        return settling_words(True)
    if isinstance(event, SettleDone):
        return settling_words(False, event.status, event.error)
    return event.message if isinstance(event, (*_SAID, StateChanged)) else ""


def _row(run: int, event: Event, state: str) -> EventRecord | None:
    """The events row of ``event`` (None for one the table does not keep)."""
    words = _words(event)
    if not words and not isinstance(event, (*_MARKS, StateChanged)):
        return None
    kind = type(event).__name__
    data = event_data(event) if kind in KINDS else None
    return EventRecord(run, event.when, event.wall, state, words, kind, data)


def _measured(shift: Shift | None) -> dict:
    """The frame row's columns of a measurement (none without one)."""
    if shift is None:
        return {}
    numbers = shift.as_dict()
    names = ("x", "y", "sigma_x", "sigma_y", "flux_ratio", "similarity", "rotation", "scale")
    names += ("significance_x", "significance_y")
    return {name: numbers[name] for name in names}


def _star(star: GuideStar | None) -> dict:
    """The frame row's columns of the guide star (none when it was not found)."""
    if star is None:
        return {}
    return {"star_mass": star.mass, "star_snr": star.snr, "star_hfd": star.hfd}


class Journal:
    """Writes the guider's events into a `Store`; ``state()`` is the guider's state now."""

    def __init__(self, store: Store, state: Callable[[], str]):
        self.store, self.state = store, state

    def __call__(self, event: Event) -> None:
        if isinstance(event, FrameMeasured):
            along = {"ra_px": event.ra_px, "dec_px": event.dec_px, "dx": event.dx}
            along.update(dy=event.dy, used=int(event.used))
            self._frame(event, 1, event.exposure, event.shift, event.corrections, along)
        elif isinstance(event, FrameRefused):
            along = {"used": 0} if event.shift is not None else {}
            self._frame(event, 0, event.exposure, event.shift, (), along)
        elif isinstance(event, PulsesSent):
            rows = [replace(correction_record(c), t=event.when) for c in event.corrections]
            self.store.write_pulses(rows)
        record = _row(self.store.run, event, self.state())
        if record is not None:
            self.store.write_event(record)
        if isinstance(event, ReferenceChanged) and event.calibration:
            calibration = json.dumps(event.calibration)
            self.store.write_pointing(PointingRecord(self.store.run, event.when, calibration))
        if isinstance(event, ReferenceChanged) and event.row:
            record = FrameRecord(
                run=self.store.run,
                file=event.file,
                t_start=event.t,
                ok=1,
                reason="reference",
                state=event.state,
                reference=event.file,
            )
            self.store.write_frame(record, row=event.row)

    def _frame(self, event, ok: int, exposure, shift, corrections, along=None) -> None:
        record = FrameRecord(
            run=self.store.run,
            file=event.file,
            t_start=event.t_start,
            exposure=exposure,
            ok=ok,
            reason=event.reason,
            state=event.state,
            reference=event.reference or None,
            **_measured(shift),
            **(along or {}),
            **_star(event.star),
        )
        rows = [correction_record(c) for c in corrections]
        self.store.write_frame(record, rows, row=event.row)

"""PHD2's guide log written live, as a subscriber of the guider's event stream.

`LivePHD2Log` opens ``PHD2_GuideLog_YYYY-MM-DD_HHMMSS.txt`` in the run folder
and turns each event into the same records `phd2.export_phd2` writes from the
SQLite log: a section per field (begun when its first frame arrives, so that
the header states the exposure), a row per frame, ``INFO:`` lines for dithers,
settling, reference changes, pauses and the mount's comings and goings. Times
are the night's times of the events (a frame's: its exposure start), as in the
export.

It runs on the loop's thread (`EventBus.subscribe`): each record is one short
write. A failing disk (full, gone) is said with one warning and never stops the
guider (the SQLite log stays the record of the night); the log is opened again at
each later record and, once that works, goes on after an ``INFO:`` line saying how
many records were lost. Rows take the stars' distance from the lock in effect as
the guider measured it (the event's ``dx``, ``dy``) and the guide star's mass and
SNR; the header the frame size of the field's reference.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import replace
from pathlib import Path

from donutguide.errors import DonutguideWarning, InputError
from donutguide.guide import events as ev
from donutguide.guide.calibration import Calibration
from donutguide.guide.phd2 import section_of
from donutguide.guide.phd2_log import (
    STAR_ERROR,
    STAR_LOWSNR,
    GuideLogWriter,
    Section,
    file_name,
    settling_words,
)

__all__ = ["LivePHD2Log"]


class LivePHD2Log:
    """A PHD2 guide log in ``folder``, fed by the guider's events.

    Parameters
    ----------
    folder : path
        The run folder; the file is named as PHD2 names its logs.
    settings : dict
        The run's settings as logged (``control``, ``optics``).

    Raises
    ------
    InputError
        When the settings do not give the plate scale (PHD2's header needs it).
    """

    def __init__(self, folder: str | Path, settings: dict):
        if settings.get("optics", {}).get("plate_scale") is None:
            msg = (
                "a PHD2 guide log needs the plate scale (camera.plate_scale, arcsec per "
                f"pixel); the run's optics are {settings.get('optics', {})}"
            )
            raise InputError(msg)
        opened = time.time()
        self.path = Path(folder) / file_name(opened)
        self.settings = settings
        self._stream = open(self.path, "a", encoding="utf-8")
        self.writer = GuideLogWriter(self._stream)
        self.writer.open(opened)
        self._field: str | None = None
        self._pending: tuple[ev.ReferenceChanged, Calibration] | None = None
        self._lock = (0.0, 0.0)  # the lock position's offset from the reference's (dither)
        self._number = 0
        self._lost = 0  # records not written since the log failed (0: it works)
        self._guided = False  # a section was begun: the file holds a night

    def __call__(self, event: ev.Event) -> None:
        """Write what ``event`` means in the log (never raises for a failing disk)."""
        try:
            if self._lost:
                self._reopen()
            self._record(event)
        except Exception as error:  # this log must never disturb the guiding
            if not self._lost:
                message = (
                    f"the PHD2 guide log {self.path} cannot be written: "
                    f"{type(error).__name__}: {error}; it goes on once it can"
                )
                warnings.warn(message, DonutguideWarning, stacklevel=2)
            self._lost += 1

    def _reopen(self) -> None:
        """Open the file again after a failure and say what was lost (raises while it
        still cannot be written)."""
        try:
            self._stream.close()
        except (OSError, ValueError):
            pass
        self._stream = open(self.path, "a", encoding="utf-8")
        self.writer.stream = self._stream
        lost, self._lost = self._lost, 0
        self.writer.info(f"the log could not be written: {lost} record(s) lost")

    def _record(self, event: ev.Event) -> None:
        if isinstance(event, ev.ReferenceChanged):
            self._reference(event)
        elif isinstance(event, (ev.FrameMeasured, ev.FrameRefused)):
            self._frame(event)
        elif self.writer.section is not None:
            text = _info(event, self._lock, self.writer.section.lock)
            if isinstance(event, ev.Dithered):
                self._lock = (event.dx, event.dy)
            if text:
                self.writer.info(text)

    def _reference(self, event: ev.ReferenceChanged) -> None:
        if event.field == self._field and self.writer.section is not None:
            self.writer.info(f"new reference from {event.source} ({event.file})")
            return
        self.writer.end(event.when)
        self._field, self._lock, self._number = event.field, (0.0, 0.0), 0
        self._pending = (event, Calibration.from_dict(event.calibration))

    def _begin(self, exposure: float) -> Section | None:
        if self._pending is not None:
            reference, calibration = self._pending
            self._pending = None
            section = section_of(reference.when, calibration, self.settings, exposure)
            lock = tuple(float(v) for v in reference.lock)
            size = (int(reference.shape[1]), int(reference.shape[0]))
            self.writer.begin(replace(section, lock=lock, frame_size=size))
            self._guided = True
            self.writer.info(f"new reference from {reference.source} for {reference.field}")
        return self.writer.section

    def _frame(self, event: ev.FrameMeasured | ev.FrameRefused) -> None:
        section = self._begin(getattr(event, "exposure", 0.0))
        if section is None:
            return  # no field yet: nothing is guided
        self._number += 1
        at = event.when - section.started
        if isinstance(event, ev.FrameRefused):
            error = STAR_LOWSNR if event.shift is not None else STAR_ERROR
            self.writer.drop(self._number, at, event.reason, error)
            return
        sent = {p.axis: (p.sent_ms if p.direction else 0.0, p.direction) for p in event.corrections}
        row = section.axes.row(self._number, at, event.dx, event.dy, sent)
        if event.star is not None:
            row = replace(row, mass=event.star.mass, snr=event.star.snr)
        self.writer.step(row)

    def close(self) -> None:
        """End the open section, write ``Log closed at`` and close the file.

        A log that never began a section (a start that failed, a night with no frame)
        holds only its version line: it is removed rather than left for a viewer to open.
        """
        try:
            if self._lost:
                self._reopen()
            self.writer.close(time.time())
        except (OSError, ValueError):
            pass
        try:
            self._stream.close()
        except (OSError, ValueError):
            pass
        if not self._guided and not self._lost:
            self.path.unlink(missing_ok=True)


def _info(event: ev.Event, offset: tuple[float, float], lock: tuple[float, float]) -> str:
    """PHD2's INFO text for an event ('' for those it does not log); ``offset`` is the
    lock's from the reference's before the event, ``lock`` the reference's (px)."""
    if isinstance(event, ev.Dithered):  # PHD2: the move, then where the lock now is
        return (
            f"DITHER by {event.dx - offset[0]:.3f}, {event.dy - offset[1]:.3f}, "
            f"new lock pos = {lock[0] + event.dx:.3f}, {lock[1] + event.dy:.3f}"
        )
    if isinstance(event, ev.SettleBegin):
        return settling_words(True)
    if isinstance(event, ev.SettleDone):
        return settling_words(False, event.status, event.error)
    if isinstance(event, ev.MountLost):
        return f"MOUNT LOST: {event.message}"
    if isinstance(event, ev.MountBack):
        return f"MOUNT BACK after {event.away:.0f} s: {event.message}"
    if isinstance(event, ev.StateChanged):
        return f"state {event.previous} -> {event.state}" + (
            f": {event.message}" if event.message else ""
        )
    if isinstance(event, ev.Alert):  # the line says INFO already
        return event.message if event.level == "info" else f"{event.level.upper()}: {event.message}"
    return ""

"""The guider's events turned into PHD2 guide-log records: the one code path of both logs.

`PHD2Record` takes events in the order the guider told them and writes through a
`GuideLogWriter`: a section per field (begun when its first frame arrives, so that
the header states the exposure, the frame size and the lock of the field's
reference), a row per frame (the stars' distance from the lock in effect, the pulses
sent, the guide star's mass and SNR), ``INFO:`` lines for dithers, settling, reference
changes, state changes, alerts and the mount's comings and goings. Times are the
night's times of the events (a frame's: its exposure start).

The live log (`phd2_live.LivePHD2Log`) feeds it the guider's events as they come; the
export (`phd2.export_phd2`) feeds it the same events told again from the SQLite log
(`donutguide.guide.stored`), so that both files say the same for the same run.
"""

from __future__ import annotations

from dataclasses import replace

from donutguide.errors import InputError
from donutguide.guide import events as ev
from donutguide.guide.calibration import Calibration
from donutguide.guide.phd2_log import (
    STAR_ERROR,
    STAR_LOWSNR,
    GuideLogWriter,
    Section,
    axes_of,
    settling_words,
)

__all__ = ["DEC_MODES", "PHD2Record", "section_of"]

_SIMULATED = 1e8  # times below this count from the start of a simulated night
DEC_MODES = {"both": "Auto", "north": "North", "south": "South", "off": "Off"}


def section_of(
    started: float, calibration: Calibration, settings: dict, exposure: float, **given
) -> Section:
    """The header of a guiding period from the run's settings and the calibration in use."""
    optics = {**settings.get("optics", {}), **{k: v for k, v in given.items() if v is not None}}
    if optics.get("plate_scale") is None:
        msg = "the run does not record its plate scale: give it (--plate-scale, arcsec per pixel)"
        raise InputError(msg)
    control = settings.get("control", {})
    longest = float(control.get("max_pulse_ms", 0.0))
    return Section(
        started=started,
        axes=axes_of(calibration),
        plate_scale=float(optics["plate_scale"]),
        focal_length=float(optics.get("focal_length") or 0.0),
        exposure_ms=exposure * 1000.0,
        declination=calibration.declination,
        pier_side=calibration.pier_side,
        binning=calibration.binning,
        mount=str(optics.get("mount") or "donutguide"),
        camera=str(optics.get("camera") or "science camera"),
        min_move_ms=float(control.get("deadband_ms", 0.0)),
        max_ms=(longest, longest),
        dec_mode=DEC_MODES.get(control.get("dec_guiding", "both"), "Auto"),
        search_region=float(settings.get("max_shift") or 0.0),
    )


class PHD2Record:
    """Writes what each event means in a PHD2 guide log.

    Parameters
    ----------
    writer : GuideLogWriter
        Where the records go (its version line written by the caller).
    settings : dict
        The run's settings as logged (``control``, ``optics``, ``max_shift``).
    started : float
        When the run started (unix s): times before 1e8 s (a simulated night's, counted
        from 0) are taken from it.
    **given
        Optics that replace the run's (``plate_scale``, ``focal_length``; None: the run's).
    """

    def __init__(self, writer: GuideLogWriter, settings: dict, started: float = 0.0, **given):
        self.writer, self.settings, self.given = writer, settings, given
        self.started = started
        self._field: str | None = None
        self._pending: tuple[ev.ReferenceChanged, Calibration] | None = None
        self._lock = (0.0, 0.0)  # the lock position's offset from the reference's (dither)
        self._number = 0
        self.frames = 0  # frame rows written
        self.guided = False  # a section was begun

    def __call__(self, event: ev.Event) -> None:
        """Write what ``event`` means (nothing for an event PHD2 does not log)."""
        event = self.moved(event)
        if isinstance(event, ev.ReferenceChanged):
            self._reference(event)
        elif isinstance(event, (ev.FrameMeasured, ev.FrameRefused)):
            self._frame(event)
        elif self.writer.section is not None:
            text = _info(event, self._lock, self.writer.section.lock)
            if isinstance(event, (ev.Dithered, ev.LockPositionSet)):
                self._lock = (event.dx, event.dy)
            if text:
                self.writer.info(text)

    def at(self, when: float) -> float:
        """The night's time ``when`` (a simulated night's counted from the run start)."""
        return when + self.started if when < _SIMULATED else when

    def moved(self, event: ev.Event) -> ev.Event:
        """``event`` at the night's time (see `at`)."""
        return replace(event, t=self.at(event.when)) if event.when < _SIMULATED else event

    def close(self, when: float) -> None:
        """End any open section and write ``Log closed at`` (``when`` as in `at`)."""
        self.writer.close(self.at(when))

    def _reference(self, event: ev.ReferenceChanged) -> None:
        if event.field == self._field and self.writer.section is not None:
            self.writer.info(f"new reference from {event.source} ({event.file})")
            return
        self.writer.end(event.when)
        self._field, self._lock, self._number = event.field, (0.0, 0.0), 0
        self._pending = (event, Calibration.from_dict(event.calibration))

    def _begin(self, exposure: float | None) -> Section | None:
        if self._pending is not None:
            reference, calibration = self._pending
            self._pending = None
            section = section_of(
                reference.when, calibration, self.settings, exposure or 0.0, **self.given
            )
            lock = tuple(float(v) for v in reference.lock)
            size = (int(reference.shape[1]), int(reference.shape[0]))
            self.writer.begin(replace(section, lock=lock, frame_size=size))
            self.guided = True
            if reference.source:  # "": an older log's, known by its frames only
                self.writer.info(f"new reference from {reference.source} for {reference.field}")
        return self.writer.section

    def _frame(self, event: ev.FrameMeasured | ev.FrameRefused) -> None:
        section = self._begin(event.exposure)
        if section is None:
            return  # no field yet: nothing is guided
        self._number += 1
        self.frames += 1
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
    if isinstance(event, ev.LockPositionSet):  # PHD2: where the lock now is
        return event.message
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

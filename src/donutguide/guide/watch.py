"""Guiding from a folder: each new science frame the camera software saves is measured
and, when it can be trusted, turned into pulses.

A frame is measured and logged but not used for a correction when it was
exposed before guiding started, or while the mount was still moving (it started
before the last pulse ended plus the settle time), or when it arrived after a
frame that started later. Calibration frames and unreadable files are logged and
skipped.

A guider that falls behind its camera (frames coming faster than it measures them)
says so once (an alert, and the console) and measures the newest frames: a frame
that ended more than two cadences and `_BEHIND_LEAST` s ago is stale (newer ones
are waiting), skipped unmeasured, never corrected from. It says when it has caught up
(`_CAUGHT_UP` frames in a row in time), not at every fresh frame between stale ones.
"""

from __future__ import annotations

import dataclasses
import math
import os
import threading
import time
from collections import deque
from collections.abc import Callable

import numpy as np

from donutguide.guide.loop import Guider, Step
from donutguide.sources.folder import Arrival, FolderSource

__all__ = ["exposure_start", "guide_folder"]

_CLOCK_TOLERANCE = 60.0  # s: a header time further than this from the file's is not believed
_CADENCE_FRAMES = 5
_QUIET_CADENCES = 5  # no file for this many cadences (and at least _QUIET_LEAST s) is said
_QUIET_LEAST = 60.0
_BEHIND_LEAST = 2.0  # s of lag beyond two cadences before a frame is too old to measure
_CAUGHT_UP = 5  # frames in a row measured in time: the guider has caught up (said once)


def _file_start(arrival: Arrival) -> float:
    """When the exposure started by the file's time: written at its end."""
    exposure = arrival.exposure or 0.0
    try:
        return arrival.path.stat().st_mtime - exposure
    except OSError:
        return time.time() - exposure


def exposure_start(arrival: Arrival) -> float:
    """When the exposure started (unix s): the header's time, else the file's time."""
    written = _file_start(arrival)
    if arrival.t_start is not None and abs(arrival.t_start - written) < _CLOCK_TOLERANCE:
        return arrival.t_start
    return written


class _Night:
    """What guiding from a folder remembers between frames."""

    def __init__(self, guider: Guider, settle: float, folder, tell, quiet: float):
        self.guider, self.settle, self.folder, self.tell = guider, settle, folder, tell
        self.quiet = quiet
        self.started = time.time()
        self.quiet_since = -math.inf  # exposures before this saw the mount move
        self.latest: float | None = None
        self.intervals: deque[float] = deque(maxlen=_CADENCE_FRAMES)
        self.clock_told = False
        self.heard = self.started  # when the last file came (or guiding started)
        self.any_file = False
        self.folder_there = True
        self.silence_told = False
        self.stale = 0  # frames skipped since the guider fell behind
        self.fresh = 0  # frames in a row measured in time
        self.behind_told = False
        self.on_quiet: Callable[[float], None] = lambda t: None  # a camera waits till then

    def say(self, message: str) -> None:
        """Log an event of the night and tell the observer."""
        self.guider.note(time.time(), message)
        self.tell(message)

    def idle(self) -> None:
        """While no file comes: pass on the driver's warnings, say when the folder goes
        or comes back, and once when no file has come for ``quiet`` s (0: several
        cadences, a minute at least); run what other threads asked of the guider."""
        self.guider.serve()
        self.guider.relay()
        there = os.path.isdir(self.folder)
        if there != self.folder_there:
            self.folder_there = there
            self.say(
                f"the watched folder {self.folder} is back"
                if there
                else f"the watched folder {self.folder} is gone (deleted, or its disk or share "
                "unmounted): waiting for it to come back"
            )
        quiet = time.time() - self.heard
        limit = self.quiet or max(_QUIET_CADENCES * self.guider.cadence, _QUIET_LEAST)
        if self.silence_told or quiet < limit:
            return
        self.silence_told = True
        since = "since the last one" if self.any_file else "since guiding started"
        self.say(
            f"no new FITS file in {self.folder} for {quiet:.0f} s {since} (frames expected "
            f"every {self.guider.cadence:.0f} s): is the camera still saving into this folder?"
        )

    def heard_from(self) -> None:
        """A file came: say so if the silence had been reported."""
        now = time.time()
        if self.silence_told:
            self.say(f"files arrive again after {now - self.heard:.0f} s without one")
        self.heard, self.silence_told, self.any_file = now, False, True

    def unusable(self, arrival: Arrival) -> None:
        """Log a skipped or unreadable file (an unreadable one as a frame not trusted)."""
        now = time.time()
        what = "skipped" if arrival.status == "skipped" else "not readable"
        reason = arrival.reason.replace(str(arrival.path), arrival.path.name)
        self.guider.note(now, f"{arrival.path.name} {what}: {reason}")
        if arrival.status == "error":
            self.guider.unreadable(now, str(arrival.path), reason)

    def start_of(self, arrival: Arrival) -> float:
        """The exposure's start; says once when the header's clock cannot be believed."""
        start = exposure_start(arrival)
        if arrival.t_start is not None and start != arrival.t_start and not self.clock_told:
            self.clock_told = True
            self.say(
                f"{arrival.path.name}: its DATE-OBS is {arrival.t_start - start:+.0f} s from the "
                "file's time; using the file times (is the camera computer's clock right?)"
            )
        return start

    def hold(self, arrival: Arrival, start: float) -> str:
        """Why this frame must not be corrected from, or ''."""
        if start + (arrival.exposure or 0.0) < self.started:
            return "it was exposed before guiding started"
        if arrival.late:
            return "it arrived after a frame that started later"
        if start < self.quiet_since:
            return "exposed while the mount was moving"
        return ""

    def learn_cadence(self, start: float) -> None:
        """The time between exposures: the median of the last few intervals."""
        if self.latest is not None and start > self.latest:
            self.intervals.append(start - self.latest)
            self.guider.cadence = float(np.median(self.intervals))
        self.latest = start if self.latest is None else max(self.latest, start)

    def take(self, arrival: Arrival, report) -> None:
        """One file: logged if unusable, else measured (and corrected from, unless held)."""
        self.heard_from()
        if arrival.status != "frame":
            self.unusable(arrival)
            report(arrival, None)
            return
        start = self.start_of(arrival)
        lag = self.too_old(arrival, start)
        if lag:
            reason = f"stale: it ended {lag:.0f} s ago and newer frames wait; not measured"
            report(dataclasses.replace(arrival, frame=None, status="skipped", reason=reason), None)
            return
        hold = self.hold(arrival, start)
        if not arrival.late:
            self.learn_cadence(start)
        step = self.guider.step(arrival.frame, start, arrival.exposure or 0.0, hold=hold)
        self.after(step)
        report(arrival, step)

    def too_old(self, arrival: Arrival, start: float) -> float:
        """How long ago the frame ended when so long that newer ones wait (the guider
        fell behind its camera), else 0; said once (a warning: the console shows it),
        and when the guider has caught up again."""
        end = start + (arrival.exposure or 0.0)
        lag, cadence = time.time() - end, self.guider.cadence
        if end < self.started or lag <= 2.0 * cadence + _BEHIND_LEAST:  # before: held
            self.fresh += 1
            if self.behind_told and self.fresh >= _CAUGHT_UP:
                self.say(
                    f"caught up with the camera: {self.stale} stale frame(s) were skipped; "
                    f"measuring every frame again ({lag:.1f} s behind)"
                )
                self.behind_told, self.stale = False, 0
            return 0.0
        self.stale, self.fresh = self.stale + 1, 0
        if not self.behind_told:
            self.behind_told = True
            message = (
                f"the guider is {lag:.0f} s behind its camera (frames every {cadence:.1f} s "
                "come faster than they are measured): measuring the newest frames, skipping "
                "the stale ones"
            )
            self.guider.note(time.time(), message, "warning")
        return lag

    def failed(self, arrival: Arrival, error: Exception) -> None:
        """A file that an error stopped: said, and its row written unless it has one."""
        reason = f"skipped: {type(error).__name__}: {error}"
        try:
            self.say(f"{arrival.path.name} {reason}")
            if not self.guider.store.has_file(str(arrival.path)):
                self.guider.unreadable(time.time(), str(arrival.path), reason)
        except Exception as failure:  # the log itself failed: the console still hears it
            self.tell(f"{arrival.path.name} {reason} (and it could not be logged: {failure})")

    def after(self, step: Step) -> None:
        """Wait for the pulses sent to end; exposures count again after the settle time."""
        applied = [p.applied_ms for p in step.pulses if p is not None and p.applied_ms > 0]
        if not applied:
            return
        mount = self.guider.mount
        if not mount.wait_pulses(max(applied) / 1000 + 10.0):
            self.guider.note(time.time(), "the mount still reports a pulse running")
        self.quiet_since = time.time() + self.settle
        self.on_quiet(self.quiet_since)


def guide_folder(
    guider: Guider,
    source: FolderSource,
    *,
    settle: float = 1.0,
    stop: threading.Event | None = None,
    report: Callable[[Arrival, Step | None], None] | None = None,
    tell: Callable[[str], None] | None = None,
    quiet: float = 0.0,
) -> None:
    """Guide from the frames of ``source`` until ``stop`` is set.

    Parameters
    ----------
    guider : Guider
    source : FolderSource or CameraSource
        Where the frames come from; a source with ``not_before(t)`` (a guide camera)
        is told when the mount has settled after pulses, to expose only from then.
    settle : float
        Seconds after a pulse ends before a new exposure counts.
    stop : threading.Event or None
    report : callable(arrival, step) or None
        Told of every file (``step`` is None for a skipped or unreadable one).
    tell : callable(message) or None
        Told what the night notices besides files (no file for a long time, a camera
        clock off); it is in the log too.
    quiet : float
        Seconds without a new file before that is said; 0: five cadences, at least 60 s.
    """
    report = report or (lambda arrival, step: None)
    night = _Night(guider, settle, source.folder, tell or (lambda message: None), quiet)
    night.on_quiet = getattr(source, "not_before", night.on_quiet)
    for arrival in source.arrivals(stop, idle=night.idle):
        try:
            night.take(arrival, report)
        except Exception as error:  # nothing but a deliberate stop ends the night
            night.failed(arrival, error)

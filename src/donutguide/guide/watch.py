"""Guiding from a folder: each new science frame the camera software saves is measured
and, when it can be trusted, turned into pulses.

A frame is measured and logged but not used for a correction when it was
exposed while the mount was still moving (it started before the last pulse
ended plus the settle time), or when it arrived after a frame that started
later. Calibration frames and unreadable files are logged and skipped.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

from donutguide.config import KeywordConfig
from donutguide.frames import Frame
from donutguide.guide.loop import Guider, Step
from donutguide.sources.folder import Arrival, FolderSource

__all__ = ["exposure_start", "guide_folder", "normalise"]

_CLOCK_TOLERANCE = 3600.0  # a header time further than this from the file's is not believed


def normalise(frame: Frame, keywords) -> Frame:
    """The frame with a header under the names the guider knows.

    ``keywords`` names the header keywords the camera software writes (a
    `donutguide.config.KeywordConfig`).
    """
    header = frame.header if frame.header is not None else {}
    names = {
        "OBJECT": keywords.field,
        "FILTER": keywords.filter,
        "XBINNING": keywords.binning,
        "PIERSIDE": keywords.pier_side,
        "EXPTIME": keywords.exposure,
    }
    values = {ours: header.get(theirs) for ours, theirs in names.items()}
    return Frame(frame.data, {k: v for k, v in values.items() if v is not None}, frame.path)


def exposure_start(arrival: Arrival) -> float:
    """When the exposure started (unix s): the header's time, else the file's time."""
    exposure = arrival.exposure or 0.0
    try:
        written = arrival.path.stat().st_mtime - exposure
    except OSError:
        written = time.time() - exposure
    if arrival.t_start is not None and abs(arrival.t_start - written) < _CLOCK_TOLERANCE:
        return arrival.t_start
    return written


def guide_folder(
    guider: Guider,
    source: FolderSource,
    *,
    keywords=None,
    settle: float = 1.0,
    stop: threading.Event | None = None,
    report: Callable[[Arrival, Step | None], None] | None = None,
) -> None:
    """Guide from the frames of ``source`` until ``stop`` is set.

    Parameters
    ----------
    guider : Guider
    source : FolderSource
    keywords : KeywordConfig or None
        The header keywords of the camera software (default: the usual ones).
    settle : float
        Seconds after a pulse ends before a new exposure counts.
    stop : threading.Event or None
    report : callable(arrival, step) or None
        Told of every file (``step`` is None for a skipped or unreadable one).
    """
    report = report or (lambda arrival, step: None)
    keywords = keywords or KeywordConfig()
    mount = guider.mount
    quiet_since = -math.inf
    last_start = None
    for arrival in source.arrivals(stop):
        now = time.time()
        if arrival.status != "frame":
            what = "skipped" if arrival.status == "skipped" else "not readable"
            guider.note(now, f"{arrival.path.name} {what}: {arrival.reason}")
            if arrival.status == "error":
                guider.store.frame(
                    file=str(arrival.path),
                    t_start=now,
                    ok=0,
                    reason=arrival.reason,
                    state=guider.state.value,
                )
            report(arrival, None)
            continue
        t_start = exposure_start(arrival)
        exposure = arrival.exposure or 0.0
        hold = ""
        if arrival.late:
            hold = "it arrived after a frame that started later"
        elif t_start < quiet_since:
            hold = "exposed while the mount was moving"
        if last_start is not None and t_start > last_start and not arrival.late:
            guider.cadence = t_start - last_start
        last_start = t_start if last_start is None else max(last_start, t_start)
        frame = normalise(arrival.frame, keywords)
        step = guider.step(frame, t_start, exposure, hold=hold)
        if any(p is not None and p.applied_ms > 0 for p in step.pulses):
            longest = max(p.applied_ms for p in step.pulses if p is not None) / 1000.0
            if hasattr(mount, "wait_pulses") and not mount.wait_pulses(longest + 10.0):
                guider.note(time.time(), "the mount still reports a pulse running")
            quiet_since = time.time() + settle
        report(arrival, step)

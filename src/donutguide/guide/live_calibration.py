"""The measured calibration on the sky: pulse the real mount, measure the real frames.

The camera software keeps exposing into the watched folder. The first frame
is the reference; after each pulse the mount is waited for, and the first
frame that started after the pulse ended (plus the settle time) gives the star
position. `calibrate` does the pulsing pattern and the checks. The pulses pass the
`Gate` like every other: a step longer than the mount's maximum pulse is sent as
several pulses, one after the other, each told to ``report`` and published as
`PulsesSent` (source ``"calibration"``: the log's `Journal` writes each as a correction
row of the run, as it does the guider's).
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from donutguide.guide.calibration import Calibration, CalibrationError, calibrate
from donutguide.guide.events import Correction, Event, PulsesSent
from donutguide.guide.gate import Gate, GateLimits
from donutguide.guide.watch import exposure_start
from donutguide.mounts.base import SIDEREAL_ARCSEC_PER_S, Direction, Mount
from donutguide.reference import Reference
from donutguide.sources.folder import Arrival, FolderSource

__all__ = ["calibrate_from_folder", "suggested_pulse_ms"]

_PULSE_GRACE = 30.0  # s a pulse may outlast its length before waiting for it stops


class _Frames:
    """The folder's new frames, fetched in the background, taken one at a time."""

    def __init__(self, source: FolderSource, timeout: float):
        self.timeout = timeout
        self.stop = threading.Event()
        self.queue: queue.Queue[Arrival] = queue.Queue()
        arrivals = source.arrivals(self.stop, existing=False)
        self.thread = threading.Thread(target=self._pump, args=(arrivals,), daemon=True)
        self.thread.start()

    def _pump(self, arrivals) -> None:
        for arrival in arrivals:
            self.queue.put(arrival)

    def next(self, after: float = float("-inf")) -> Arrival:
        """The next science frame whose exposure started at or after ``after`` (unix s)."""
        deadline = time.monotonic() + self.timeout
        while True:
            left = deadline - time.monotonic()
            try:
                arrival = self.queue.get(timeout=max(left, 0.01))
            except queue.Empty:
                msg = (
                    f"no new science frame arrived in the watched folder within "
                    f"{self.timeout:g} s: is the camera software saving frames there?"
                )
                raise CalibrationError(msg) from None
            if arrival.status == "frame" and exposure_start(arrival) >= after:
                return arrival

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=5.0)


def suggested_pulse_ms(
    plate_scale: float, guide_rates: tuple[float, float], pulses: int, walk_px: float = 15.0
) -> float:
    """A pulse length that walks the stars ``walk_px`` in Dec over ``pulses`` pulses.

    Far enough to measure the speed well, not so far that the stars leave the
    search (or the frame); between 50 ms and 5 s, in steps of 10 ms.
    """
    px_per_ms = guide_rates[1] * SIDEREAL_ARCSEC_PER_S / 1000.0 / plate_scale
    return float(np.clip(round(walk_px / (pulses * px_per_ms), -1), 50.0, 5000.0))


def _told(report: Callable[[str], None], publish: Callable[[Event], None]):
    """What the gate tells of a step's pulses: ``report`` lines, and `PulsesSent` published."""

    def tell(source: str, corrections: tuple[Correction, ...]) -> None:
        publish(PulsesSent(source, corrections))
        for c in corrections:
            report(
                f"  {source} pulse {c.direction or '-'} {c.sent_ms:.0f} ms sent, "
                f"{c.applied_ms:.0f} applied"
            )

    return tell


def _stepper(gate: Gate, frames: _Frames, reference: Reference, settle: float, report):
    """The calibration's step: pulse, wait for the next frame, return where the stars are."""

    def step(direction: Direction, milliseconds: float) -> tuple[float, float]:
        signed = direction.sign * milliseconds
        move = (signed, 0.0) if direction.axis == "ra" else (0.0, signed)
        pulses = gate.move(move, source="calibration")
        applied = sum(c.applied_ms for c in pulses)
        if applied <= 0:
            notes = "; ".join(c.note for c in pulses if c.note)
            raise CalibrationError(f"the mount did not apply a {direction.name} pulse: {notes}")
        gate.mount.wait_pulses(max(c.applied_ms for c in pulses) / 1000.0 + _PULSE_GRACE)
        arrival = frames.next(after=time.time() + settle)
        shift = reference.measure(arrival.frame)
        if not shift.ok:
            raise CalibrationError(f"{arrival.path.name} could not be measured: {shift.reason}")
        report(
            f"{direction.name.lower():5s} {milliseconds:.0f} ms -> "
            f"x {shift.x:+8.2f}  y {shift.y:+8.2f} px  ({arrival.path.name})"
        )
        return shift.x, shift.y

    return step


def calibrate_from_folder(
    mount: Mount,
    source: FolderSource,
    *,
    duration_ms: float = 1000.0,
    steps: int = 6,
    backlash_steps: int = 2,
    settle: float = 1.0,
    frame_timeout: float = 120.0,
    measure_options: dict | None = None,
    guide_rates: tuple[float, float] | None = None,
    binning_keyword: str = "XBINNING",
    report: Callable[[str], None] | None = None,
    max_pulse_ms: float = 3000.0,
    publish: Callable[[Event], None] | None = None,
) -> Calibration:
    """Measure the calibration with ``mount`` and the frames arriving in ``source``.

    Parameters
    ----------
    mount : Mount
    source : FolderSource
    duration_ms, steps, backlash_steps
        The pulsing pattern (see `donutguide.guide.calibrate`).
    settle : float
        Seconds after a pulse ends before an exposure counts.
    frame_timeout : float
        Longest wait for a frame, seconds.
    measure_options : dict or None
        Keyword arguments of `donutguide.Reference`.
    guide_rates : (float, float) or None
        Guide rates to check the result against (default: ask the mount).
    binning_keyword : str
        Header keyword of the binning (the calibration is saved for it).
    report : callable(str) or None
        Told of each step and of each pulse sent.
    max_pulse_ms : float
        The longest pulse the mount is sent (``control.max_pulse_ms``); a longer step
        goes out as several pulses.
    publish : callable(Event) or None
        Given a `PulsesSent` for each step's pulses (an `EventBus`'s ``publish``, with the
        log's `Journal` subscribed: the run's correction rows).

    Raises
    ------
    CalibrationError
        When the mount refuses pulses, no frames come, a frame cannot be
        measured, or the result fails its checks.
    """
    report = report or (lambda message: None)
    gate = Gate(mount, lambda: GateLimits(max_pulse_ms), _told(report, publish or (lambda e: None)))
    frames = _Frames(source, frame_timeout)
    try:
        first = frames.next()
        reference = Reference(first.frame, **(measure_options or {}))
        report(f"reference frame {first.path.name}")
        measured = calibrate(
            _stepper(gate, frames, reference, settle, report),
            duration_ms=duration_ms,
            steps=steps,
            backlash_steps=backlash_steps,
            expected_rates=guide_rates or mount.guide_rates(),
            declination=mount.declination(),
            pier_side=mount.pier_side(),
        )
        return replace(measured, binning=int((first.frame.header or {}).get(binning_keyword) or 1))
    finally:
        frames.close()

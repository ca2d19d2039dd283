"""The guider's event stream: typed facts of the night, published to subscribers.

One producer (the guide loop), many consumers: the log, the console, the
PHD2-compatible server, the web monitor. A consumer on the loop's own thread
(`EventBus.subscribe`) is called in order as each event is published; it is
part of the loop (the log is one) and must be quick. A consumer on another
thread (`EventBus.queue`) reads from a bounded queue of its own: the loop never
waits for it, and when it falls behind the oldest events are dropped and
counted, never the loop stalled.

Times are unix seconds (``wall``: when the event was published; ``t``: the night's
time the event is about, e.g. the frame's exposure start, None when it is ``wall``).
An event with a non-empty ``message`` is a line of the log's events table.
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from donutguide.measure.shift import Shift

__all__ = [
    "PREVIEW_SIZE",
    "Alert",
    "Correction",
    "Dithered",
    "Event",
    "EventBus",
    "FrameMeasured",
    "FrameRefused",
    "GuideStar",
    "LockPositionSet",
    "MountBack",
    "MountLost",
    "PulsesSent",
    "ReferenceChanged",
    "SettleBegin",
    "SettleDone",
    "Settling",
    "StarLost",
    "StateChanged",
    "Subscription",
]


PREVIEW_SIZE = 256
"""The longest side of an event's ``preview`` image, px (small enough for a web page)."""


@dataclass(frozen=True)
class Event:
    """Something that happened; ``wall`` is when (unix s), ``t`` the night's time."""

    wall: float = field(default_factory=time.time, kw_only=True)
    t: float | None = field(default=None, kw_only=True)

    @property
    def when(self) -> float:
        """The night's time of the event: ``t``, else ``wall``."""
        return self.wall if self.t is None else self.t


@dataclass(frozen=True)
class Correction:
    """One axis's decision for a frame, and what the mount really did.

    ``axis`` is ``"ra"`` or ``"dec"``; ``requested_ms`` is signed (+ West / + North);
    ``sent_ms`` and ``applied_ms`` are magnitudes; ``direction`` is ``"N"``, ``"S"``,
    ``"E"``, ``"W"`` or ``""`` when no pulse was sent; ``guide_px`` is the star motion
    the request stands for along that axis (px, signed as the error it corrects:
    ``requested_ms`` times the calibration's px per ms along the axis); ``source`` is
    what asked for the pulse: ``"guide"`` (the control), ``"dither"``, ``"calibration"``...
    """

    axis: str
    mode: str
    requested_ms: float
    sent_ms: float = 0.0
    applied_ms: float = 0.0
    direction: str = ""
    clamped: bool = False
    note: str = ""
    guide_px: float = 0.0
    source: str = "guide"


@dataclass(frozen=True)
class GuideStar:
    """The guide star in one frame, as PHD2 tells it: ``mass`` (its light above the sky,
    ADU), ``snr`` and ``hfd`` (half-flux diameter, px); see `donutguide.guide.guide_star`."""

    mass: float
    snr: float
    hfd: float


@dataclass(frozen=True)
class FrameMeasured(Event):
    """A science frame measured and trusted (``used`` False: held back, see ``reason``).

    ``number`` counts the frames measured in this run from 1 (PHD2's ``Frame``);
    ``row`` is the frame's row in the log. ``ra_px`` and ``dec_px`` are the star
    motion along the mount's axes (px; + where a West / North pulse moves the stars
    back: a full correction has ``guide_px`` equal to them). ``preview`` is a small
    8-bit image of the frame (at most ``PREVIEW_SIZE`` px a side) or None.
    ``dx`` and ``dy`` are the stars' distance from the lock position in effect (the
    reference's, moved by the dithers; px, as PHD2's ``GuideStep``).
    ``reason`` is the log's reason (``"not used: ..."`` for a held frame; empty when
    used, or not used because guiding is paused); ``reference`` names the reference
    it was measured against; ``star`` the guide star's numbers, None when it was not
    found.
    """

    number: int
    row: int
    file: str
    t_start: float
    exposure: float
    state: str
    shift: Shift
    used: bool = True
    reason: str = ""
    ra_px: float = 0.0
    dec_px: float = 0.0
    corrections: tuple[Correction, ...] = ()
    preview: np.ndarray | None = field(default=None, compare=False, repr=False)
    reference: str = ""
    star: GuideStar | None = None
    dx: float | None = None
    dy: float | None = None

    def __post_init__(self) -> None:
        if self.dx is None or self.dy is None:  # not told: the lock is the reference's
            object.__setattr__(self, "dx", self.shift.x)
            object.__setattr__(self, "dy", self.shift.y)


@dataclass(frozen=True)
class FrameRefused(Event):
    """A frame that could not be used: not trusted, unreadable, or skipped by an error.

    ``shift`` is the measurement when there was one (its numbers kept for the log);
    ``message`` is what the log's events table says of it (a frame skipped by an
    error), or empty; ``star`` the guide star's numbers when a star was found.
    """

    number: int
    row: int
    file: str
    t_start: float
    state: str
    reason: str
    shift: Shift | None = None
    preview: np.ndarray | None = field(default=None, compare=False, repr=False)
    exposure: float | None = None
    reference: str = ""
    message: str = ""
    star: GuideStar | None = None


@dataclass(frozen=True)
class StateChanged(Event):
    """The guider went from ``previous`` to ``state`` (`GuiderState` values)."""

    state: str
    previous: str
    message: str = ""


@dataclass(frozen=True)
class ReferenceChanged(Event):
    """A new reference: from ``file`` or the library; ``stars`` are its brightest
    stars' (x, y) pixels; ``lock`` is the guide point (x, y) the stars are held at.

    ``source`` is ``"this frame"`` or ``"library"``; ``field`` describes the key in
    words; ``row`` is the frame's row in the log when the frame itself became the
    reference (0 for one from the library); ``message`` is the log's line;
    ``calibration`` is the one the field is guided with (`Calibration.as_dict`).
    """

    file: str
    source: str
    field: str
    shape: tuple[int, int]
    stars: tuple[tuple[float, float], ...] = ()
    lock: tuple[float, float] = (0.0, 0.0)
    row: int = 0
    state: str = ""
    message: str = ""
    calibration: dict = field(default_factory=dict, compare=False)


@dataclass(frozen=True)
class Dithered(Event):
    """The lock position moved by (``dx``, ``dy``) px from the original one."""

    dx: float
    dy: float
    ra_only: bool = False


@dataclass(frozen=True)
class LockPositionSet(Event):
    """A client set the lock position: (``x``, ``y``) px in the frame, (``dx``, ``dy``) px
    from the reference's lock; the mount is not moved (the control brings the stars)."""

    x: float
    y: float
    dx: float
    dy: float
    message: str = ""


@dataclass(frozen=True)
class PulsesSent(Event):
    """Pulses not tied to a frame (a dither's move...), one `Correction` each, by ``source``."""

    source: str
    corrections: tuple[Correction, ...] = ()


@dataclass(frozen=True)
class StarLost(Event):
    """The stars of a reference confirmed tonight are gone from ``frames`` frames in a row;
    ``policy`` is what the guider does (``"wait"`` or ``"reacquire"``). ``number`` is the
    frame (PHD2's ``Frame``) they were found lost in, exposed from ``t_start``; ``star``
    the guide star's numbers there (None: none found)."""

    message: str
    frames: int = 0
    policy: str = "reacquire"
    number: int = 0
    t_start: float | None = None
    star: GuideStar | None = None


@dataclass(frozen=True)
class SettleBegin(Event):
    """Settling starts: in range within ``pixels`` for ``time`` s, give up at ``timeout``."""

    pixels: float
    time: float
    timeout: float


@dataclass(frozen=True)
class Settling(Event):
    """One frame while settling: ``distance`` px from the lock position, ``time`` s in
    range so far, ``settle_time`` the settle time asked for (PHD2's ``Settling``)."""

    distance: float
    time: float
    settle_time: float
    star_locked: bool


@dataclass(frozen=True)
class SettleDone(Event):
    """Settling ended: ``status`` 0 settled, 1 failed (``error`` says why)."""

    status: int
    error: str = ""
    total_frames: int = 0
    dropped_frames: int = 0


@dataclass(frozen=True)
class MountLost(Event):
    """The mount stopped answering."""

    message: str


@dataclass(frozen=True)
class MountBack(Event):
    """The mount answers again after ``away`` s."""

    message: str
    away: float = 0.0


@dataclass(frozen=True)
class Alert(Event):
    """What the guider tells the observer; ``level`` is ``"info"``, ``"warning"`` or
    ``"error"``; ``source`` is ``"guider"`` or ``"mount"`` (the mount or its driver)."""

    message: str
    level: str = "info"
    source: str = "guider"


class Subscription:
    """A consumer's own bounded queue of events, read from its own thread.

    When it holds ``maxsize`` events the oldest is dropped (``dropped`` counts
    them): the publisher never waits.
    """

    def __init__(self, bus: EventBus, maxsize: int):
        self._bus = bus
        self._events: collections.deque[Event] = collections.deque(maxlen=maxsize)
        self._ready = threading.Condition()
        self.dropped = 0
        self.closed = False

    def put(self, event: Event) -> None:
        with self._ready:
            if len(self._events) == self._events.maxlen:
                self.dropped += 1
            self._events.append(event)
            self._ready.notify_all()

    def get(self, timeout: float | None = None) -> Event | None:
        """The next event, or None when none came within ``timeout`` s or it is closed."""
        with self._ready:
            if not self._events and not self.closed:
                self._ready.wait(timeout)
            return self._events.popleft() if self._events else None

    def close(self) -> None:
        """Stop receiving (and wake a reader waiting in `get`)."""
        self._bus.unsubscribe(self)
        with self._ready:
            self.closed = True
            self._ready.notify_all()


class EventBus:
    """Publishes events to the loop's own consumers and to queued ones."""

    def __init__(self) -> None:
        self._inline: list[Callable[[Event], None]] = []
        self._queues: list[Subscription] = []
        self._lock = threading.Lock()
        self._local = threading.local()  # this thread's events published while delivering

    def subscribe(self, handler: Callable[[Event], None]) -> None:
        """Call ``handler(event)`` on the publishing thread, in order, for every event."""
        with self._lock:
            self._inline.append(handler)

    def queue(self, maxsize: int = 1000) -> Subscription:
        """A queue of every event from now on, for a consumer on another thread."""
        subscription = Subscription(self, maxsize)
        with self._lock:
            self._queues.append(subscription)
        return subscription

    def unsubscribe(self, consumer: Callable[[Event], None] | Subscription) -> None:
        """Stop delivering to ``consumer`` (a handler or a `Subscription`)."""
        with self._lock:
            if consumer in self._inline:
                self._inline.remove(consumer)
            if consumer in self._queues:
                self._queues.remove(consumer)

    def publish(self, event: Event) -> None:
        """Deliver ``event``: to the queues (never blocking), then to the inline handlers
        (an error in one propagates). An event an inline handler publishes in turn (a
        frame's ``Settling``) is delivered once every handler has had the event that
        caused it: every consumer, the log and the PHD2 log alike, sees the events in
        one order."""
        waiting = getattr(self._local, "waiting", None)
        if waiting is not None:  # published by a handler: after the event being delivered
            waiting.append(event)
            return
        self._local.waiting = waiting = collections.deque([event])
        try:
            while waiting:
                self._deliver(waiting.popleft())
        finally:
            self._local.waiting = None

    def _deliver(self, event: Event) -> None:
        with self._lock:
            inline, queues = list(self._inline), list(self._queues)
        for subscription in queues:
            subscription.put(event)
        for handler in inline:
            handler(event)

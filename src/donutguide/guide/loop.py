"""The guide loop: a state machine that turns each new frame into pulses.

States: ``waiting`` (no reference yet) -> ``pull-in`` (a few frames after a new
reference) -> ``guiding``; ``paused``, ``looping`` and ``stopped`` (as an imaging
program asks) measure and log but send nothing. The stars are held at the lock
position: the reference's, moved by a dither (`lock_offset`). A frame
of another field, filter, binning, size or pier side switches reference (from the
library when known). Any error with one frame is logged and the loop goes on;
nothing is sent on a frame that is not trusted, nor on one held back.

One frame's path: its `FrameFacts` give the reference key -> the reference
measures a `Shift` -> the controller decides -> the mount pulses -> the events
(`donutguide.guide.events`) tell the log, the console and whoever listens.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Callable

from donutguide.errors import InputError
from donutguide.frames import Frame
from donutguide.guide.calibration import Calibration
from donutguide.guide.control import AxisDecision, Controller
from donutguide.guide.correct import correct, px_per_ms
from donutguide.guide.dither import LockOffset
from donutguide.guide.events import (
    Alert,
    Event,
    EventBus,
    FrameMeasured,
    FrameRefused,
    MountBack,
    MountLost,
    ReferenceChanged,
    StateChanged,
)
from donutguide.guide.guide_star import guide_star
from donutguide.guide.journal import Journal
from donutguide.guide.mismatch import FieldCheck
from donutguide.guide.preview import preview
from donutguide.guide.references import ReferenceLibrary
from donutguide.guide.requests import Requests
from donutguide.guide.store import Store
from donutguide.guide.turn import TurnWatch
from donutguide.measure.shift import Shift, frame_centre
from donutguide.mounts.base import Mount, MountError, MountNotice, Pulse
from donutguide.reference import Reference
from donutguide.settings import GuideSettings
from donutguide.sources.facts import describe_key, frame_facts

__all__ = ["Guider", "GuiderState", "Step"]

_MIN_REFERENCE_SNR = 1.0  # a first frame fainter than this waits for a better one
_REFERENCE_STARS = 10  # brightest stars of a reference told with it


class GuiderState(enum.Enum):
    WAITING = "waiting"
    PULL_IN = "pull-in"
    GUIDING = "guiding"
    PAUSED = "paused"
    LOOPING = "looping"
    STOPPED = "stopped"


_NOT_CORRECTING = {
    GuiderState.PAUSED: "paused",
    GuiderState.LOOPING: "looping: measured, not corrected",
    GuiderState.STOPPED: "stopped: measured, not corrected",
}


@dataclasses.dataclass(frozen=True)
class Step:
    """What happened with one frame."""

    state: GuiderState
    shift: Shift | None
    decisions: tuple[AxisDecision, ...] = ()
    pulses: tuple[Pulse | None, ...] = ()
    message: str = ""


class Guider:
    """Guides a mount from science frames.

    Parameters
    ----------
    mount : Mount
    calibration : Calibration
    store : Store
        The run's log.
    library : ReferenceLibrary
        Where references are kept between runs.
    settings : GuideSettings
        Control, cadence, largest shift searched for and the measure options, made
        once (`donutguide.config.Config.guide_settings`, or by the caller).

    Notes
    -----
    **Events.** ``guider.events`` is the `EventBus` the guider publishes on:
    `FrameMeasured`, `FrameRefused`, `StateChanged`, `ReferenceChanged`,
    `MountLost`, `MountBack` and `Alert`. The log (`Journal`) is its first
    subscriber. Subscribe on the loop's thread with ``guider.events.subscribe(f)``
    (quick handlers only), or from another thread with ``guider.events.queue()``.

    **Requests.** Only the loop's thread touches the mount and the log. Another
    thread asks the guider to act with ``future = guider.request(action)``:
    ``action(guider)`` runs on the loop's thread at the start of the next frame,
    or within about a second while no frame comes (`serve`, called by the folder
    loop's idle hook); the `concurrent.futures.Future` holds its result or error.
    """

    def __init__(
        self,
        mount: Mount,
        calibration: Calibration,
        store: Store,
        library: ReferenceLibrary,
        settings: GuideSettings | None = None,
    ):
        settings = settings or GuideSettings()
        if not isinstance(settings, GuideSettings):
            msg = f"settings must be a GuideSettings, got {type(settings).__name__}"
            raise TypeError(msg)
        self.settings = settings
        self.mount = mount
        self.base_calibration = calibration
        self.store = store
        self.library = library
        self.controller = Controller(settings.control)
        self.cadence = settings.cadence  # learned from the frames as they come
        self.state = GuiderState.WAITING
        self._resume_to = GuiderState.WAITING
        self.reference: Reference | None = None
        self.reference_name = ""
        self.fields = FieldCheck(_MIN_REFERENCE_SNR)
        self.turns = TurnWatch(settings.control.max_rotation)
        self.key: dict | None = None
        self.calibration = calibration
        self._connections = mount.connections
        self._header_dec: float | None = None  # the last frame's DEC, when the mount is mute
        self._frames = 0  # frames told in this run
        self._requests = Requests(self)
        self.lock_offset = LockOffset()  # the lock position, from the reference's
        self.output_enabled = True  # False: measure and decide nothing, send nothing
        self.hold_until = -math.inf  # frames started before this saw the mount move
        self.idle_hooks: list[Callable[[], None]] = []
        self.events = EventBus()
        self.store.start_run(
            {
                "control": dataclasses.asdict(settings.control),
                "calibration": calibration.as_dict(),
                "max_shift": settings.max_shift,
                "optics": dict(settings.optics),
            }
        )
        self.events.subscribe(Journal(store, lambda: self.state.value))
        mount.listen(self._heard)

    # -- what other threads ask --------------------------------------------------------

    def request(self, action: Callable[[Guider], object]):
        """Run ``action(guider)`` on the loop's thread soon; return its `Future`."""
        return self._requests.put(action)

    def serve(self) -> int:
        """Run the ``idle_hooks`` and the requests waiting (on the loop's thread only, at
        every frame and while waiting for one); return how many requests ran."""
        for hook in self.idle_hooks:
            hook()
        return self._requests.run()

    def enter(self, state: GuiderState, t: float, message: str = "") -> None:
        """Go to ``state`` as asked from outside (stop, loop, guide), telling it."""
        self._enter(state, t, message)

    # -- telling ---------------------------------------------------------------------

    def _publish(self, event: Event) -> None:
        self.events.publish(event)

    def _enter(self, state: GuiderState, t: float, message: str = "") -> None:
        """Go to ``state``; ``message`` is the log's line for it."""
        previous, self.state = self.state, state
        if previous is not state:
            self._publish(StateChanged(state.value, previous.value, message, t=t))
        elif message:
            self._publish(Alert(message, t=t))

    def _number(self) -> int:
        self._frames += 1
        return self._frames

    def note(self, t: float, message: str, level: str = "info") -> None:
        """Log an event of the night (a skipped file, the mount lost...)."""
        self._publish(Alert(message, level, t=t))

    def _heard(self, notice: MountNotice) -> None:
        """What the mount said: lost, back, or its driver's words."""
        if notice.kind == "lost":
            self._publish(MountLost(notice.message))
        elif notice.kind == "back":
            self._publish(MountBack(notice.message, notice.away))
        else:
            level = "warning" if notice.kind == "said" else "info"
            self._publish(Alert(notice.message, level, "mount"))

    def relay(self) -> None:
        """Pass on what the mount's driver said lately (its warnings and errors)."""
        self.mount.relay()

    def pause(self, t: float = 0.0) -> None:
        """Keep measuring and logging, but send no pulses."""
        self._resume_to = self.state if self.state is not GuiderState.PAUSED else self._resume_to
        self._enter(GuiderState.PAUSED, t, "paused")

    def resume(self, t: float = 0.0) -> None:
        """Send pulses again (after a pause the controller starts afresh)."""
        if self.state is GuiderState.PAUSED:
            self.controller.reset()
            self._enter(self._resume_to, t, "resumed")

    def unreadable(self, t: float, file: str, reason: str) -> None:
        """Log a frame that could not be read: a row of its own, never trusted."""
        row = self.store.reserve_frame()
        event = FrameRefused(self._number(), row, file, t, self.state.value, reason, t=t)
        self._publish(event)

    # -- one frame -------------------------------------------------------------------

    def step(self, frame: Frame, t_start: float, exposure: float, *, hold: str = "") -> Step:
        """Process one frame that started at ``t_start`` and lasted ``exposure`` s.

        ``hold``: a reason to measure and log the frame but send nothing (it was
        exposed while the mount moved, or arrived after a later frame).
        """
        try:
            self.serve()
            if t_start < self.hold_until and not hold:
                hold = "exposed while the mount moved to a dither position"
            self.relay()
            facts = frame.facts or frame_facts(frame.header)
            key = facts.reference_key(frame.data.shape)
            self._header_dec = facts.declination
            if not key["pier_side"]:  # the header does not say: the mount may
                side = self._reading(self.mount.pier_side, "unknown")
                key["pier_side"] = side if side in ("east", "west") else ""
            if self.key is None or key != self.key:
                return self._new_reference(frame, key, t_start, exposure, hold)
            return self._guide(frame, t_start, exposure, hold)
        except Exception as error:  # one bad frame must never stop the night
            return self._skipped(frame, t_start, exposure, error)

    def _skipped(self, frame: Frame, t_start: float, exposure: float, error: Exception) -> Step:
        """Log a frame that an error stopped: its row, and the error in words."""
        known = isinstance(error, (InputError, MountError))
        reason = f"skipped: {'' if known else f'{type(error).__name__}: '}{error}"
        message = f"{frame.name} {reason}"
        try:
            row = self.store.reserve_frame()
            self._publish(
                FrameRefused(
                    self._number(),
                    row,
                    frame.name,
                    t_start,
                    self.state.value,
                    reason,
                    exposure=exposure,
                    reference=self.reference_name,
                    message=message,
                    t=t_start,
                )
            )
        except Exception as failure:  # the log itself failed: say it, and go on
            message = f"{message} (and it could not be logged: {failure})"
        return Step(self.state, None, message=message)

    def _new_reference(self, frame: Frame, key: dict, t: float, exposure: float, hold: str) -> Step:
        stored = self.library.load(key)
        source = "library" if stored is not None else "this frame"
        image = stored if stored is not None else frame.data
        candidate = Reference(image, **self.settings.reference_options())
        if stored is None and candidate.signal_to_noise < _MIN_REFERENCE_SNR:
            message = (
                f"{frame.name} has too little starlight to be a reference "
                f"(signal/noise {candidate.signal_to_noise:.2f}); waiting"
            )
            self._enter(GuiderState.WAITING, t, message)
            return Step(self.state, None, message=message)
        calibration = self._calibration_for(key, t)
        if stored is None:
            self.library.save(key, frame.data)
        self.key, self.calibration = key, calibration
        name = frame.name if stored is None else f"library ({frame.name})"
        self._adopt(candidate, name, from_library=stored is not None, t=t)
        message = f"new reference from {source} for {describe_key(key)}"
        row = self.store.reserve_frame() if stored is None else 0
        self._announce(frame, source, candidate, row, message, t)
        if stored is None:
            return Step(self.state, None, message=message)
        return self._guide(frame, t, exposure, hold)

    def _adopt(self, candidate: Reference, name: str, *, from_library: bool, t: float) -> None:
        """Guide on ``candidate`` from now on: the control, the lock and the watches start
        afresh; pull-in follows unless the guider is paused (then after it), looping or
        stopped."""
        self.reference, self.reference_name = candidate, name
        self.controller.reset()
        self.lock_offset = LockOffset()
        if self.state is GuiderState.PAUSED:
            self._resume_to = GuiderState.PULL_IN
        elif self.state not in _NOT_CORRECTING:  # looping or stopped stay so
            self._enter(GuiderState.PULL_IN, t)
        self.fields.reset(from_library=from_library)
        self.turns.reset()

    def _announce(
        self, frame: Frame, source: str, candidate: Reference, row: int, message: str, t: float
    ) -> None:
        """Tell of the reference now in use (``row``: the frame's row, 0 for none)."""
        height, width = frame.data.shape
        self._publish(
            ReferenceChanged(
                frame.name,
                source,
                describe_key(self.key),
                (height, width),
                candidate.stars(_REFERENCE_STARS),
                frame_centre((height, width)),
                row=row,
                state=self.state.value,
                message=message,
                calibration=self.calibration.as_dict(),
                t=t,
            )
        )

    def _acquire_anew(self, frame: Frame, t: float, reason: str) -> Step:
        """The frame shows a new field under the same key: it becomes the reference."""
        candidate = Reference(frame.data, **self.settings.reference_options())
        self.library.save(self.key, frame.data)
        self._adopt(candidate, frame.name, from_library=False, t=t)
        message = (
            f"{frame.name} holds stars but does not match the reference for "
            f"{describe_key(self.key)} ({reason}): a new field; it becomes the reference"
        )
        self._announce(frame, "this frame", candidate, self.store.reserve_frame(), message, t)
        return Step(self.state, None, message=message)

    def _after_reconnection(self, t: float) -> None:
        """The mount came back (maybe restarted, maybe re-pointed): start the control afresh."""
        connections = self.mount.check()
        if connections == self._connections:
            return
        self._connections = connections
        if self.key is not None:
            self.calibration = self._calibration_for(self.key, t)
        self.controller.reset()
        if self.state is GuiderState.GUIDING:
            self._enter(GuiderState.PULL_IN, t)
        self.note(t, "mount connected: the control starts afresh")

    @staticmethod
    def _reading(read, fallback):
        """``read()`` (a mount's reading), or ``fallback`` when the mount cannot say."""
        try:
            return read()
        except MountError:
            return fallback

    def _calibration_for(self, key: dict, t: float) -> Calibration:
        """The calibration moved to this field's declination, pier side and binning."""
        side = self._reading(self.mount.pier_side, "unknown")
        if side == "unknown" and key["pier_side"] in ("east", "west"):
            side = key["pier_side"]
        declination = self._reading(self.mount.declination, None)
        if declination is None and self._header_dec is not None:
            declination = self._header_dec
            self.note(
                t,
                f"the mount does not give its declination: RA pulses sized for the frame "
                f"header's Dec {declination:+.1f}",
                "warning",
            )
        elif declination is None:
            declination = self.base_calibration.declination
            self.note(
                t,
                f"the mount's declination is unknown: RA pulses sized for Dec {declination:.0f} "
                "until it answers",
                "warning",
            )
        return self.base_calibration.for_pointing(declination, side, int(key["binning"]))

    def _guide(self, frame: Frame, t_start: float, exposure: float = 0.0, hold: str = "") -> Step:
        shift = self.reference.measure(frame)
        if self.fields.new_field(shift, frame.data, self.settings.reference_options()):
            return self._acquire_anew(frame, t_start, shift.reason)
        state, number = self.state, self._number()
        facts = {"file": frame.name, "t_start": t_start, "state": state.value, "t": t_start}
        facts["star"] = guide_star(frame.data, self.reference.stars(1), shift)
        picture = preview(frame.data)
        if not shift.ok:
            self._publish(
                FrameRefused(
                    number,
                    self.store.reserve_frame(),
                    reason=shift.reason,
                    shift=shift,
                    preview=picture,
                    exposure=exposure,
                    reference=self.reference_name,
                    **facts,
                )
            )
            return Step(self.state, shift, message=f"no correction: {shift.reason}")
        held = _NOT_CORRECTING.get(state) or hold or self._output_held()
        error = self.lock_offset.error((shift.x, shift.y))
        decisions, pulses, corrections = (), (), ()
        if not held:
            self._after_reconnection(t_start)
            timing = (t_start, exposure, self.cadence)
            sigma = (shift.sigma_x, shift.sigma_y)
            decisions, pulses, corrections = correct(
                self.controller, self.calibration, self.mount, error, timing, sigma
            )
        back = -self.calibration.to_mount(error) * px_per_ms(self.calibration)
        self._publish(
            FrameMeasured(
                number,
                self.store.reserve_frame(),
                exposure=exposure,
                shift=shift,
                used=not held,
                reason=f"not used: {hold}" if hold else "",
                ra_px=float(back[0]),
                dec_px=float(back[1]),
                dx=float(error[0]),
                dy=float(error[1]),
                corrections=corrections,
                preview=picture,
                reference=self.reference_name,
                **facts,
            )
        )
        turned = self.turns.check(frame.name, shift.rotation)
        if turned:
            self.note(t_start, turned, "warning")
        if state is GuiderState.PAUSED:
            return Step(self.state, shift, message="paused: no correction")
        if held:
            return Step(self.state, shift, message=f"no correction: {held}")
        self._pulled_in(t_start)
        return Step(self.state, shift, decisions, pulses)

    def _output_held(self) -> str:
        return "" if self.output_enabled else "guide output disabled"

    def _pulled_in(self, t: float) -> None:
        if self.state is GuiderState.PULL_IN and self.controller.axes[0].frames >= (
            self.controller.settings.pull_in_frames
        ):
            self._enter(GuiderState.GUIDING, t, "pull-in done: guiding")

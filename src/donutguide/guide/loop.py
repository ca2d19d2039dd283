"""The guide loop: each new frame, from its facts to its pulses, in order.

One frame's path: its `FrameFacts` give the reference key -> the reference
(`ReferenceKeeping`) measures a `Shift` -> the controller decides -> the pulses pass
the `Gate` to the mount -> the events (`donutguide.guide.events`) tell the log, the
console and whoever listens. The state changes only through the table of
`donutguide.guide.states`; pause is a flag beside it; `Guider.hold_reason` is the
one answer to "may pulses go out now". The stars are held at the lock position:
the reference's, moved by a dither or a client (`lock_offset`). Any error with one
frame is logged and the loop goes on; nothing is sent on a frame that is not
trusted, nor on one held back.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

from donutguide.errors import InputError
from donutguide.frames import Frame
from donutguide.guide.calibration import Calibration
from donutguide.guide.control import AxisDecision, Controller
from donutguide.guide.controls import GuiderControls
from donutguide.guide.correct import correct, px_per_ms
from donutguide.guide.dither import LockOffset
from donutguide.guide.events import (
    Alert,
    Correction,
    Event,
    EventBus,
    FrameMeasured,
    FrameRefused,
    PulsesSent,
    ReferenceChanged,
    StarLost,
)
from donutguide.guide.gate import Gate
from donutguide.guide.guide_star import guide_star
from donutguide.guide.journal import Journal
from donutguide.guide.keeping import ReferenceKeeping
from donutguide.guide.mount_watch import MountWatch
from donutguide.guide.preview import preview
from donutguide.guide.references import ReferenceLibrary
from donutguide.guide.requests import Requests
from donutguide.guide.states import Cause, GuiderState, StateMachine
from donutguide.guide.store import Store
from donutguide.measure.shift import Shift, frame_centre
from donutguide.mounts.base import Mount, MountError, Pulse
from donutguide.reference import Reference
from donutguide.settings import GuideSettings
from donutguide.sources.facts import describe_key, frame_facts

__all__ = ["Guider", "GuiderState", "Step"]

_REFERENCE_STARS = 10  # brightest stars of a reference told with it


@dataclasses.dataclass(frozen=True)
class Step:
    """What happened with one frame (``state`` and ``paused`` after it)."""

    state: GuiderState
    shift: Shift | None
    decisions: tuple[AxisDecision, ...] = ()
    pulses: tuple[Pulse | None, ...] = ()
    message: str = ""
    paused: bool = False


class Guider(GuiderControls):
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
    `FrameMeasured`, `FrameRefused`, `StateChanged`, `ReferenceChanged`, `PulsesSent`,
    `StarLost`, `MountLost`, `MountBack` and `Alert`. The log (`Journal`) is its first
    subscriber. Subscribe on the loop's thread with ``guider.events.subscribe(f)``
    (quick handlers only), or from another thread with ``guider.events.queue()``.

    **Requests.** Only the loop's thread touches the mount and the log. Another
    thread asks the guider to act with ``future = guider.request(action)``:
    ``action(guider)`` runs on the loop's thread at the start of the next frame,
    or within about a second while no frame comes (`serve`, called by the folder
    loop's idle hook); the `concurrent.futures.Future` holds its result or error.
    What another part may change goes through the guider's methods (`guide`, `loop`,
    `stop`, `pause`, `resume`, `move_lock`, `set_lock`, `set_output`, `set_control`,
    `set_calibration`).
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
        self.settings, self.store = settings, store
        self.controller = Controller(settings.control)
        self.cadence = settings.cadence  # learned from the frames as they come
        self.machine = StateMachine()
        self.keeping = ReferenceKeeping(library, settings)
        self.calibration = calibration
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
        self.events.subscribe(Journal(store, lambda: self.machine.label))
        self.watch = MountWatch(mount, calibration, self._publish)
        self.gate = Gate(mount, self._limits, self._sent)

    # -- what the guider is ----------------------------------------------------------

    @property
    def state(self) -> GuiderState:
        """The state (`GuiderState`); pause is `paused`, beside it."""
        return self.machine.state

    @property
    def mount(self) -> Mount:
        """The mount; given another, the watch and the gate use it too."""
        return self.watch.mount

    @mount.setter
    def mount(self, mount: Mount) -> None:
        self.watch.mount = self.gate.mount = mount

    @property
    def paused(self) -> bool:
        return self.machine.paused

    @property
    def reference(self) -> Reference | None:
        return self.keeping.reference

    @property
    def reference_name(self) -> str:
        return self.keeping.name

    @property
    def key(self) -> dict | None:
        return self.keeping.key

    @property
    def library(self) -> ReferenceLibrary:
        return self.keeping.library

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

    # -- telling ---------------------------------------------------------------------

    def _publish(self, event: Event) -> None:
        self.events.publish(event)

    def _sent(self, source: str, corrections: tuple[Correction, ...]) -> None:
        self._publish(PulsesSent(source, corrections))

    def _number(self) -> int:
        self._frames += 1
        return self._frames

    def note(self, t: float, message: str, level: str = "info") -> None:
        """Log an event of the night (a skipped file, the mount lost...)."""
        self._publish(Alert(message, level, t=t))

    def relay(self) -> None:
        """Pass on what the mount's driver said lately (its warnings and errors)."""
        self.watch.relay()

    def unreadable(self, t: float, file: str, reason: str) -> None:
        """Log a frame that could not be read: a row of its own, never trusted."""
        row = self.store.reserve_frame()
        event = FrameRefused(self._number(), row, file, t, self.machine.label, reason, t=t)
        self._publish(event)

    # -- one frame -------------------------------------------------------------------

    def step(self, frame: Frame, t_start: float, exposure: float, *, hold: str = "") -> Step:
        """Process one frame that started at ``t_start`` and lasted ``exposure`` s.

        ``hold``: a reason to measure and log the frame but send nothing (it was
        exposed while the mount moved, or arrived after a later frame).
        """
        try:
            self.serve()
            hold = hold or self._moving(t_start)
            self.relay()
            facts = frame.facts or frame_facts(frame.header)
            key = facts.reference_key(frame.data.shape)
            self.watch.header_dec = facts.declination
            key["pier_side"] = self.watch.pier_side(key["pier_side"])
            if self.keeping.is_new_key(key):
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
                    self.machine.label,
                    reason,
                    exposure=exposure,
                    reference=self.reference_name,
                    message=message,
                    t=t_start,
                )
            )
        except Exception as failure:  # the log itself failed: say it, and go on
            message = f"{message} (and it could not be logged: {failure})"
        return self._step(None, message=message)

    def _new_reference(self, frame: Frame, key: dict, t: float, exposure: float, hold: str) -> Step:
        candidate, stored = self.keeping.candidate(frame, key)
        if not stored and self.keeping.too_faint(candidate):
            message = (
                f"{frame.name} has too little starlight to be a reference "
                f"(signal/noise {candidate.signal_to_noise:.2f}); waiting"
            )
            self._fire(Cause.FAINT, t, message)
            return self._step(None, message=message)
        self.calibration = self.watch.calibration_for(key, t)
        name = f"library ({frame.name})" if stored else frame.name
        self._adopt(candidate, name, key, None if stored else frame, t)
        source = "library" if stored else "this frame"
        message = f"new reference from {source} for {describe_key(key)}"
        row = 0 if stored else self.store.reserve_frame()
        self._announce(frame, source, candidate, row, message, t)
        if not stored:
            return self._step(None, message=message)
        return self._guide(frame, t, exposure, hold)

    def _adopt(
        self, candidate: Reference, name: str, key: dict, frame: Frame | None, t: float
    ) -> None:
        """Guide on ``candidate`` from now on: the control, the lock and the watches start
        afresh; pull-in follows where guiding is asked for (the table says)."""
        self.keeping.adopt(candidate, name, key, None if frame is None else frame.data)
        self.controller.reset()
        self.lock_offset = LockOffset()
        self._fire(Cause.REFERENCE, t)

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
                state=self.machine.label,
                message=message,
                calibration=self.calibration.as_dict(),
                t=t,
            )
        )

    def _field_changed(self, frame: Frame, shift: Shift, t: float) -> Step | None:
        """A frame that shows another field: taken as the reference, or (tonight's stars
        lost, ``star_lost = "wait"``) waited past; None when the field is the same."""
        changed, lost = self.keeping.new_field(shift, frame)
        if not changed:
            return None
        policy = self.controller.settings.star_lost
        if lost and not self.keeping.lost:
            self.keeping.lost = True
            then = (
                "waiting for them to come back (star_lost = wait)"
                if policy == "wait"
                else "the frame becomes the reference (star_lost = reacquire)"
            )
            message = f"the stars of the reference are lost ({shift.reason}): {then}"
            star = guide_star(frame.data, self.reference.stars(1), shift)
            in_a_row, number = self.keeping.fields.in_a_row, self._frames + 1
            self._publish(StarLost(message, in_a_row, policy, number, t, star, t=t))
            self._publish(Alert(message, "warning", t=t))
        if lost and policy == "wait":
            return None
        return self._acquire_anew(frame, t, shift.reason)

    def _acquire_anew(self, frame: Frame, t: float, reason: str) -> Step:
        """The frame shows a new field under the same key: it becomes the reference."""
        candidate = self.keeping.from_frame(frame)
        self._adopt(candidate, frame.name, self.key, frame, t)
        message = (
            f"{frame.name} holds stars but does not match the reference for "
            f"{describe_key(self.key)} ({reason}): a new field; it becomes the reference"
        )
        self._announce(frame, "this frame", candidate, self.store.reserve_frame(), message, t)
        return self._step(None, message=message)

    def _after_reconnection(self, t: float) -> None:
        """The mount came back (maybe restarted, maybe re-pointed): start the control afresh."""
        if not self.watch.reconnected():
            return
        if self.key is not None:
            self.calibration = self.watch.calibration_for(self.key, t)
        self.controller.reset()
        self._fire(Cause.MOUNT_BACK, t)
        self.note(t, "mount connected: the control starts afresh")

    def _guide(self, frame: Frame, t_start: float, exposure: float = 0.0, hold: str = "") -> Step:
        shift = self.reference.measure(frame)
        changed = self._field_changed(frame, shift, t_start)
        if changed is not None:
            return changed
        label, number = self.machine.label, self._number()
        facts = {"file": frame.name, "t_start": t_start, "state": label, "t": t_start}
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
            return self._step(shift, message=f"no correction: {shift.reason}")
        held = self.hold_reason(t_start, hold)
        error = self.lock_offset.error((shift.x, shift.y))
        decisions, pulses, corrections = (), (), ()
        if not held:
            self._after_reconnection(t_start)
            timing = (t_start, exposure, self.cadence)
            sigma = (shift.sigma_x, shift.sigma_y)
            decisions, pulses, corrections = correct(
                self.controller, self.calibration, self.gate, error, timing, sigma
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
        turned = self.keeping.turned(frame.name, shift.rotation)
        if turned:
            self.note(t_start, turned, "warning")
        if held:
            said = "paused: no correction" if held == "paused" else f"no correction: {held}"
            return self._step(shift, message=said)
        self._pulled_in(t_start)
        return self._step(shift, decisions, pulses)

    def _step(self, shift: Shift | None, *results, message: str = "") -> Step:
        return Step(self.state, shift, *results, message=message, paused=self.paused)

    def _pulled_in(self, t: float) -> None:
        if self.state is GuiderState.PULL_IN and self.controller.axes[0].frames >= (
            self.controller.settings.pull_in_frames
        ):
            self._fire(Cause.PULLED_IN, t, "pull-in done: guiding")

"""The guide loop: a state machine that turns each new frame into pulses.

States: ``waiting`` (no reference yet) -> ``pull-in`` (a few frames after a new
reference) -> ``guiding``; ``paused`` measures and logs but sends nothing. A frame
of another field, filter, binning, size or pier side switches reference (from the
library when known). Any error with one
frame is logged and the loop goes on; nothing is sent on a frame that is not
trusted.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from donutguide.errors import InputError
from donutguide.frames import Frame
from donutguide.guide.calibration import Calibration
from donutguide.guide.control import AxisDecision, Controller, ControlSettings
from donutguide.guide.mismatch import FieldCheck
from donutguide.guide.references import ReferenceLibrary, describe_key, reference_key
from donutguide.guide.store import Store
from donutguide.mounts.base import Direction, Mount, MountError, Pulse
from donutguide.reference import Reference
from donutguide.sources.headers import declination

__all__ = ["Guider", "GuiderState", "Step"]

_MIN_REFERENCE_SNR = 1.0


class GuiderState(enum.Enum):
    WAITING = "waiting"
    PULL_IN = "pull-in"
    GUIDING = "guiding"
    PAUSED = "paused"


@dataclass(frozen=True)
class Step:
    """What happened with one frame."""

    state: GuiderState
    shift: object | None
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
    control : ControlSettings
    max_shift : float
        Largest star motion searched for (px); guiding needs no more.
    cadence : float
        Seconds from one exposure start to the next (for prediction), if the
        frames do not tell.
    """

    def __init__(
        self,
        mount: Mount,
        calibration: Calibration,
        store: Store,
        library: ReferenceLibrary,
        control: ControlSettings | None = None,
        *,
        max_shift: float = 50.0,
        cadence: float = 25.0,
        measure_options: dict | None = None,
    ):
        self.mount = mount
        self.base_calibration = calibration
        self.store = store
        self.library = library
        self.controller = Controller(control or ControlSettings())
        self.max_shift = max_shift
        self.cadence = cadence
        self.measure_options = measure_options or {}
        self.state = GuiderState.WAITING
        self._resume_to = GuiderState.WAITING
        self.reference: Reference | None = None
        self.reference_name = ""
        self.fields = FieldCheck(_MIN_REFERENCE_SNR)
        self.key: dict | None = None
        self.calibration = calibration
        self._connections = getattr(mount, "connections", None)
        self._header_dec: float | None = None  # the last frame's DEC, when the mount is mute
        self.store.start_run(
            {
                "control": (control or ControlSettings()).__dict__,
                "calibration": calibration.as_dict(),
                "max_shift": max_shift,
            }
        )

    def pause(self, t: float = 0.0) -> None:
        """Keep measuring and logging, but send no pulses."""
        self._resume_to = self.state if self.state is not GuiderState.PAUSED else self._resume_to
        self.state = GuiderState.PAUSED
        self._event(t, "paused")

    def resume(self, t: float = 0.0) -> None:
        """Send pulses again (after a pause the controller starts afresh)."""
        if self.state is GuiderState.PAUSED:
            self.state = self._resume_to
            self.controller.reset()
            self._event(t, "resumed")

    def _event(self, t: float, message: str) -> None:
        self.store.event(t, self.state.value, message)

    def _new_reference(self, frame: Frame, key: dict, t: float, exposure: float, hold: str) -> Step:
        stored = self.library.load(key)
        source = "library" if stored is not None else "this frame"
        image = stored if stored is not None else frame.data
        candidate = Reference(image, **self._options())
        if stored is None and candidate.signal_to_noise < _MIN_REFERENCE_SNR:
            self.state = GuiderState.WAITING
            message = (
                f"{frame.name} has too little starlight to be a reference "
                f"(signal/noise {candidate.signal_to_noise:.2f}); waiting"
            )
            self._event(t, message)
            return Step(self.state, None, message=message)
        calibration = self._calibration_for(key, t)
        if stored is None:
            self.library.save(key, frame.data)
        self.reference, self.key, self.calibration = candidate, key, calibration
        self.controller.reset()
        self.fields.reset(from_library=stored is not None)
        self.state = GuiderState.PULL_IN
        self.reference_name = frame.name if stored is None else f"library ({frame.name})"
        message = f"new reference from {source} for {describe_key(key)}"
        self._event(t, message)
        if stored is None:
            self.store.frame(
                file=frame.name,
                t_start=t,
                ok=1,
                reason="reference",
                state=self.state.value,
                reference=frame.name,
            )
            return Step(self.state, None, message=message)
        return self._guide(frame, t, exposure, hold)

    def step(self, frame: Frame, t_start: float, exposure: float, *, hold: str = "") -> Step:
        """Process one frame that started at ``t_start`` and lasted ``exposure`` s.

        ``hold``: a reason to measure and log the frame but send nothing (it was
        exposed while the mount moved, or arrived after a later frame).
        """
        try:
            self.relay()
            key = reference_key(frame.header, frame.data.shape)
            self._header_dec = declination(frame.header, "DEC")  # normalise puts it there
            if not key["pier_side"]:  # the header does not say: the mount may
                side = self._mount_reading("pier_side", "unknown")
                key["pier_side"] = side if side in ("east", "west") else ""
            if self.key is None or key != self.key:
                return self._new_reference(frame, key, t_start, exposure, hold)
            return self._guide(frame, t_start, exposure, hold)
        except Exception as error:  # one bad frame must never stop the night
            kind = (
                "" if isinstance(error, (InputError, MountError)) else f"{type(error).__name__}: "
            )
            message = f"{frame.name} skipped: {kind}{error}"
            try:
                self._event(t_start, message)
                if not self.store.has_file(frame.name):  # every frame gets its row
                    reason = f"skipped: {kind}{error}"
                    self.store.frame(
                        file=frame.name,
                        t_start=t_start,
                        ok=0,
                        reason=reason,
                        state=self.state.value,
                    )
            except Exception as failure:  # the log itself failed: say it, and go on
                message = f"{message} (and it could not be logged: {failure})"
            return Step(self.state, None, message=message)

    def _after_reconnection(self, t: float) -> None:
        """The mount came back (maybe restarted, maybe re-pointed): start the control afresh."""
        connections = self.mount.check() if hasattr(self.mount, "check") else None
        if connections == self._connections:
            return
        self._connections = connections
        if self.key is not None:
            self.calibration = self._calibration_for(self.key, t)
        self.controller.reset()
        if self.state is GuiderState.GUIDING:
            self.state = GuiderState.PULL_IN
        self._event(t, "mount connected: the control starts afresh")

    def _mount_reading(self, name: str, fallback):
        """``mount.<name>()``, or ``fallback`` when the mount cannot say."""
        try:
            return getattr(self.mount, name)()
        except MountError:
            return fallback

    def _calibration_for(self, key: dict, t: float) -> Calibration:
        """The calibration moved to this field's declination, pier side and binning."""
        side = self._mount_reading("pier_side", "unknown")
        if side == "unknown" and key["pier_side"] in ("east", "west"):
            side = key["pier_side"]
        declination = self._mount_reading("declination", None)
        if declination is None and self._header_dec is not None:
            declination = self._header_dec
            self._event(
                t,
                f"the mount does not give its declination: RA pulses sized for the frame "
                f"header's Dec {declination:+.1f}",
            )
        elif declination is None:
            declination = self.base_calibration.declination
            self._event(
                t,
                f"the mount's declination is unknown: RA pulses sized for Dec {declination:.0f} "
                "until it answers",
            )
        return self.base_calibration.for_pointing(declination, side, int(key["binning"]))

    def relay(self) -> None:
        """Pass on what the mount's driver said lately (its warnings and errors)."""
        if hasattr(self.mount, "relay"):
            self.mount.relay()

    def note(self, t: float, message: str) -> None:
        """Log an event of the night (a skipped file, the mount lost...)."""
        self._event(t, message)

    def unreadable(self, t: float, file: str, reason: str) -> None:
        """Log a frame that could not be read: a row of its own, never trusted."""
        self.store.frame(file=file, t_start=t, ok=0, reason=reason, state=self.state.value)

    def _options(self) -> dict:
        return {"max_shift": self.max_shift, **self.measure_options}

    def _acquire_anew(self, frame: Frame, t: float, reason: str) -> Step:
        """The frame shows a new field under the same key: it becomes the reference."""
        self.reference = Reference(frame.data, **self._options())
        self.library.save(self.key, frame.data)
        self.reference_name = frame.name
        self.controller.reset()
        self.fields.reset(from_library=False)
        self.state = GuiderState.PULL_IN
        message = (
            f"{frame.name} holds stars but does not match the reference for "
            f"{describe_key(self.key)} ({reason}): a new field; it becomes the reference"
        )
        self._event(t, message)
        self.store.frame(
            file=frame.name,
            t_start=t,
            ok=1,
            reason="reference (a new field under the same key)",
            state=self.state.value,
            reference=frame.name,
        )
        return Step(self.state, None, message=message)

    def _guide(self, frame: Frame, t_start: float, exposure: float = 0.0, hold: str = "") -> Step:
        shift = self.reference.measure(frame)
        if self.fields.new_field(shift, frame.data, self._options()):
            return self._acquire_anew(frame, t_start, shift.reason)
        frame_id = self.store.frame(
            file=frame.name,
            t_start=t_start,
            exposure=exposure,
            x=shift.x,
            y=shift.y,
            ok=int(shift.ok),
            reason=shift.reason or (f"not used: {hold}" if hold else ""),
            sigma_x=shift.sigma_x,
            sigma_y=shift.sigma_y,
            flux_ratio=shift.flux_ratio,
            similarity=shift.similarity,
            state=self.state.value,
            reference=self.reference_name,
        )
        if not shift.ok:
            return Step(self.state, shift, message=f"no correction: {shift.reason}")
        if self.state is GuiderState.PAUSED:
            return Step(self.state, shift, message="paused: no correction")
        if hold:
            return Step(self.state, shift, message=f"no correction: {hold}")
        self._after_reconnection(t_start)
        errors = self.calibration.to_mount((shift.x, shift.y))
        next_start = t_start + self.cadence
        decisions = self.controller.decide(
            errors, t_start + 0.5 * exposure, next_start, next_start + exposure
        )
        pulses = []
        for axis, (name, decision) in enumerate(zip(("ra", "dec"), decisions, strict=True)):
            pulse = None
            if decision.requested_ms != 0.0:
                direction = Direction.of(name, decision.requested_ms)
                pulse = self.mount.pulse_guide(direction, abs(decision.requested_ms))
                self.controller.axes[axis].applied(direction.sign * pulse.applied_ms)
            self.store.correction(
                frame=frame_id,
                axis=name,
                mode=decision.mode,
                requested_ms=decision.requested_ms,
                sent_ms=abs(decision.requested_ms) if pulse is not None and pulse.sent else 0.0,
                applied_ms=pulse.applied_ms if pulse else 0.0,
                direction=pulse.direction.value if pulse else "",
                clamped=int(decision.clamped),
                note="; ".join(n for n in (decision.note, pulse.note if pulse else "") if n),
            )
            pulses.append(pulse)
        if self.state is GuiderState.PULL_IN and self.controller.axes[0].frames >= (
            self.controller.settings.pull_in_frames
        ):
            self.state = GuiderState.GUIDING
            self._event(t_start, "pull-in done: guiding")
        return Step(self.state, shift, decisions, tuple(pulses))

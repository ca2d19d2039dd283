"""What may change the guider, as its methods: the state (through the transition
table), the pause flag, the one `hold_reason`, the lock position, the guide output, the
control settings and the calibration. Other parts (the PHD2-compatible control, the
monitor) call these on the loop's thread (`Guider.request`), never write its fields.
"""

from __future__ import annotations

import dataclasses
import math

from donutguide.guide.calibration import Calibration
from donutguide.guide.control import Controller
from donutguide.guide.dither import LockOffset, dither_move
from donutguide.guide.events import Alert, LockPositionSet, StateChanged
from donutguide.guide.gate import Gate, GateLimits
from donutguide.guide.states import Cause, StateMachine
from donutguide.reference import Reference

__all__ = ["MOVING", "GuiderControls"]

MOVING = "exposed while the mount moved to a dither position"


class GuiderControls:
    """The guider's methods that change it (a base of `donutguide.guide.Guider`, which
    holds the fields named here and publishes with ``_publish``)."""

    machine: StateMachine
    controller: Controller
    calibration: Calibration
    gate: Gate
    lock_offset: LockOffset
    output_enabled: bool = True
    hold_until: float = -math.inf
    reference: Reference | None

    def hold_reason(self, t_start: float, hold: str = "") -> str:
        """Why no pulse may go out for a frame that started at ``t_start`` ('' when they
        may): the state, the pause, the frame's own ``hold``, a dither's move, the output."""
        if not self.machine.state.corrects:
            return f"{self.machine.state.value}: measured, not corrected"
        if self.machine.paused:
            return "paused"
        output = "" if self.output_enabled else "guide output disabled"
        return hold or self._moving(t_start) or output

    def _moving(self, t_start: float) -> str:
        return MOVING if t_start < self.hold_until else ""

    def _limits(self) -> GateLimits:
        s = self.controller.settings
        return GateLimits(s.max_pulse_ms, s.dec_guiding, enabled=self.output_enabled)

    def guide(self, t: float, message: str = "guiding asked for") -> None:
        """Guide (from stopped or looping: afresh, in pull-in once there is a reference)."""
        if not self.machine.state.corrects:
            self.controller.reset()
        cause = Cause.GUIDE if self.reference is not None else Cause.GUIDE_BEFORE_REFERENCE
        self._fire(cause, t, message)

    def loop(self, t: float, message: str = "looping: measuring only") -> None:
        """Measure every frame, correct none."""
        self._fire(Cause.LOOP, t, message)

    def stop(self, t: float, message: str = "stopped: measuring, not correcting") -> None:
        """Stop correcting (frames are still measured and logged)."""
        self._fire(Cause.STOP, t, message)

    def pause(self, t: float = 0.0) -> None:
        """Keep measuring and logging, but send no pulses (not while stopped)."""
        before, after = self.machine.pause()
        if before != after:
            self._told(before, after, t, "paused")

    def resume(self, t: float = 0.0) -> None:
        """Send pulses again (after a pause the controller starts afresh)."""
        if self.machine.paused:
            self.controller.reset()
            self._told(*self.machine.resume(), t, "resumed")

    def move_lock(self, offset: LockOffset, t: float, *, source: str = "dither") -> tuple:
        """Move the lock position to ``offset`` and the mount there at once (through the
        gate, split into pulses within the maximum); the frames started before the move
        ends (``t``: when it starts) are held. Returns the move's `Correction` rows."""
        moves = dither_move(self.calibration, self.lock_offset, offset)
        corrections = self.gate.move((float(moves[0]), float(moves[1])), source=source)
        self.lock_offset = offset
        axes = {c.axis for c in corrections}
        took = max((sum(c.applied_ms for c in corrections if c.axis == a) for a in axes), default=0)
        self.hold_until = t + took / 1000.0
        return corrections

    def set_lock(self, offset: LockOffset, at: tuple[float, float], t: float) -> None:
        """Hold the stars at ``offset`` from the reference's lock, (``at``: x, y px in the
        frame) from ``t`` (the control moves them; told as PHD2 logs it)."""
        self.lock_offset = offset
        x, y = at
        message = f"SET LOCK POSITION, new lock pos = {x:.3f}, {y:.3f}"
        self._publish(LockPositionSet(x, y, offset.dx, offset.dy, message, t=t))

    def set_output(self, enabled: bool) -> None:
        """Send pulses (True) or only measure and decide (False)."""
        self.output_enabled = bool(enabled)

    def set_control(self, **changes) -> None:
        """New control settings (`ControlSettings` fields), the learned history kept."""
        settings = dataclasses.replace(self.controller.settings, **changes)
        self.controller.settings = settings
        for axis in self.controller.axes:
            axis.settings = settings

    def set_calibration(self, calibration: Calibration) -> None:
        """Guide with ``calibration`` from now on (a flip asked by a client)."""
        self.calibration = calibration

    def _fire(self, cause: Cause, t: float, message: str = "") -> None:
        """Change the state by ``cause`` (the transition table); ``message``: the log's line."""
        self._told(*self.machine.fire(cause), t, message)

    def _told(self, before: str, after: str, t: float, message: str) -> None:
        if before != after:
            self._publish(StateChanged(after, before, message, t=t))
        elif message:
            self._publish(Alert(message, t=t))

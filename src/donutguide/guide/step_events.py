"""The guider's events from the steps of the guide loop: what each frame did, as the
typed events of `donutguide.guide.events`, published on a bus.

Called on the loop's thread after every frame; it also tells when the state
changed or a new reference was taken.
"""

from __future__ import annotations

import numpy as np

from donutguide.guide import events as ev
from donutguide.guide.loop import Guider, Step

__all__ = ["StepEvents"]


class StepEvents:
    """Publishes on ``bus`` the events of each step of ``guider``."""

    def __init__(self, guider: Guider, bus: ev.EventBus):
        self.guider, self.bus = guider, bus
        self.frames = 0
        self.state = guider.state.value
        self.reference = guider.reference

    def state_changed(self, message: str = "") -> None:
        """Publish the state when it is not the one last published."""
        state = self.guider.state.value
        if state != self.state:
            self.bus.publish(ev.StateChanged(state, self.state, message))
            self.state = state

    def after(self, file: str, t_start: float, exposure: float, step: Step) -> None:
        """Publish what the step of the frame ``file`` (started at ``t_start``) did."""
        guider = self.guider
        if guider.reference is not self.reference and guider.reference is not None:
            self.reference = guider.reference
            height, width = guider.reference.shape
            self.bus.publish(
                ev.ReferenceChanged(
                    file,
                    guider.reference_name,
                    str(guider.key),
                    (height, width),
                    lock=((width - 1) / 2, (height - 1) / 2),
                )
            )
        self.state_changed(step.message)
        shift = step.shift
        if shift is None:
            return
        self.frames += 1
        common = {"number": self.frames, "row": self.frames, "file": file, "t_start": t_start}
        if not shift.ok:
            self.bus.publish(
                ev.FrameRefused(**common, state=step.state.value, reason=shift.reason, shift=shift)
            )
            return
        ra_px, dec_px = self._axes(shift)
        self.bus.publish(
            ev.FrameMeasured(
                **common,
                exposure=exposure,
                state=step.state.value,
                shift=shift,
                used=bool(step.decisions),
                reason="" if step.decisions else step.message,
                ra_px=ra_px,
                dec_px=dec_px,
                corrections=self._corrections(step),
            )
        )

    def _lengths(self) -> np.ndarray:
        """Px of star motion per ms of pulse along RA and Dec."""
        return np.linalg.norm(self.guider.calibration.matrix, axis=0)

    def _axes(self, shift) -> tuple[float, float]:
        """The distance from the lock along the mount's axes, px."""
        error = self.guider.lock_offset.error((shift.x, shift.y))
        ra, dec = self.guider.calibration.to_mount(error) * self._lengths()
        return float(ra), float(dec)

    def _corrections(self, step: Step) -> tuple[ev.Correction, ...]:
        if not step.decisions:
            return ()
        lengths = self._lengths()
        out = []
        for axis, (name, decision, pulse) in enumerate(
            zip(("ra", "dec"), step.decisions, step.pulses, strict=True)
        ):
            sent = pulse is not None and pulse.sent
            out.append(
                ev.Correction(
                    name,
                    decision.mode,
                    decision.requested_ms,
                    sent_ms=abs(decision.requested_ms) if sent else 0.0,
                    applied_ms=pulse.applied_ms if pulse is not None else 0.0,
                    direction=pulse.direction.value if sent else "",
                    clamped=decision.clamped,
                    note=decision.note,
                    guide_px=-decision.requested_ms * float(lengths[axis]),
                )
            )
        return tuple(out)

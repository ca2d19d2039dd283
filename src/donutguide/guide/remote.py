"""The guider driven from outside (an imaging program through the PHD2-compatible
server): guide, loop, stop, pause, dither and settle, and what the guider knows.

Reading calls answer at once from the guider's attributes. Acting calls go
through `Guider.request` and run on the guide loop's thread (at the next frame,
or while it waits for one), the caller waiting for them; so nothing changes
under the loop's feet. Settling is judged on the frames that follow (the
guider's events, heard on the loop's thread); a dither moves the lock position
from the original one, and the mount there at once.
"""

from __future__ import annotations

import concurrent.futures
import math
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from donutguide.errors import DonutguideError
from donutguide.guide import events as ev
from donutguide.guide.control import Controller
from donutguide.guide.dither import LockOffset, dither_move, dither_offset
from donutguide.guide.loop import Guider, GuiderState
from donutguide.guide.settle import Settle, SettleTracker
from donutguide.measure.shift import frame_centre
from donutguide.mounts.base import Direction

__all__ = ["PHD2_STATES", "GuiderControl", "RemoteError"]

_GUIDING = (GuiderState.PULL_IN, GuiderState.GUIDING)
_DEC_MODES = {"Auto": "both", "North": "north", "South": "south", "Off": "off"}
_GAINS = {"Proportional": "proportional", "Integral": "integral", "Derivative": "derivative"}
PHD2_STATES = {
    "stopped": "Stopped",
    "looping": "Looping",
    "waiting": "Looping",
    "pull-in": "Guiding",
    "guiding": "Guiding",
    "paused": "Paused",
}
"""The guider's states (`GuiderState` values) as PHD2's application states."""


class RemoteError(DonutguideError):
    """The guider cannot do what was asked now; the message says why."""


class GuiderControl:
    """What an imaging program may ask of ``guider``; events go to ``bus``.

    Parameters
    ----------
    guider : Guider
        Its ``events`` carry what this control publishes too.
    pixel_scale : float or None
        Arcsec per px, from the configuration.
    profile : str
        The configuration's name (the one profile).
    equipment : dict
        Names of the ``camera`` and the ``mount``.
    seed : int or None
        Of the dithers' random offsets.
    wait : float
        Seconds an action may wait for the loop to take it.
    clock : callable
        Now, on the frames' clock (unix s; a simulation's own time in tests).
    """

    def __init__(
        self,
        guider: Guider,
        *,
        pixel_scale: float | None = None,
        profile: str = "observatory.toml",
        equipment: dict | None = None,
        seed: int | None = None,
        wait: float = 120.0,
        clock: Callable[[], float] = time.time,
    ):
        self.guider, self.bus = guider, guider.events
        self._pixel_scale, self._profile = pixel_scale, profile
        self._equipment = equipment or {"camera": "watched folder", "mount": "mount"}
        self.rng = np.random.default_rng(seed)
        self.wait, self.clock = wait, clock
        self.tracker: SettleTracker | None = None
        self.since_dither = 0
        self.output = True
        self.shape: tuple[int, int] | None = None
        self.lock = (0.0, 0.0)
        self.star: tuple[float, float] | None = None
        guider.idle_hooks.append(self.idle)
        guider.events.subscribe(self._heard)

    # -- the loop's side -------------------------------------------------------------

    def idle(self) -> None:
        """At every frame and while none comes: end a settle whose timeout has passed."""
        if self.tracker is not None:
            expired = self.tracker.expired(self.clock())
            if expired is not None:
                self._settling(expired, report=False)

    def _heard(self, event: ev.Event) -> None:
        """Follow the frames (on the loop's thread); nothing here may stop the night."""
        try:
            if isinstance(event, ev.ReferenceChanged):
                self.shape = (event.shape[1], event.shape[0])
                self.lock = event.lock
            elif isinstance(event, (ev.FrameMeasured, ev.FrameRefused)):
                self._follow(event)
        except Exception as error:
            self.guider.note(self.clock(), f"remote control: {type(error).__name__}: {error}")

    def _follow(self, event: ev.FrameMeasured | ev.FrameRefused) -> None:
        """Settling and ``dither_every`` after a frame."""
        guider, shift = self.guider, event.shift
        trusted = isinstance(event, ev.FrameMeasured)
        held = trusted and not event.used  # held back, or not guiding
        moving = trusted and bool(event.reason)  # held back: exposed while the mount moved...
        if trusted:
            self.star = (self.lock[0] + shift.x, self.lock[1] + shift.y)
        if self.tracker is not None:
            error = guider.lock_offset.error((shift.x, shift.y)) if trusted else None
            distance = None if error is None else math.hypot(*error)
            self._settling(self.tracker.frame(self.clock(), distance, moving=moving))
        settings = guider.controller.settings
        if trusted and not held and guider.state in _GUIDING:
            self.since_dither += 1
            due = settings.dither_every and self.since_dither >= settings.dither_every
            if due and self.tracker is None:
                self._dither(settings.dither_amount, False, Settle(settings.settle_pixels))

    def _settling(self, progress, report: bool = True) -> None:
        if report:
            self.bus.publish(
                ev.Settling(
                    progress.distance, progress.time, progress.settle_time, progress.star_locked
                )
            )
        if progress.done:
            self.tracker = None
            self.bus.publish(
                ev.SettleDone(
                    progress.status,
                    progress.error,
                    progress.total_frames,
                    progress.dropped_frames,
                )
            )

    def _settle(self, settle: Settle) -> None:
        if self.tracker is not None:
            self.bus.publish(ev.SettleDone(1, "superseded by a new request"))
        self.tracker = SettleTracker(settle, self.clock())
        self.bus.publish(ev.SettleBegin(settle.pixels, settle.time, settle.timeout))

    def _act(self, action: Callable[[], Any]) -> Any:
        """Run ``action`` on the loop's thread and return its result (or raise)."""
        future = self.guider.request(lambda guider: action())
        try:
            return future.result(timeout=self.wait)
        except concurrent.futures.TimeoutError:
            future.cancel()
            msg = f"the guide loop did not take the request within {self.wait:.0f} s"
            raise RemoteError(msg) from None

    def _set_state(self, state: GuiderState, message: str) -> None:
        self.guider.enter(state, self.clock(), message)

    # -- what a client reads ---------------------------------------------------------

    def state(self) -> str:
        return PHD2_STATES.get(self.guider.state.value, "Looping")

    def connected(self) -> bool:
        return True

    def paused(self) -> bool:
        return self.guider.state is GuiderState.PAUSED

    def settling(self) -> bool:
        return self.tracker is not None

    def lock_position(self) -> tuple[float, float] | None:
        if self.shape is None:
            return None
        offset = self.guider.lock_offset
        return ((self.shape[0] - 1) / 2 + offset.dx, (self.shape[1] - 1) / 2 + offset.dy)

    def star_position(self) -> tuple[float, float] | None:
        return self.star

    def calibrated(self) -> bool:
        return True

    def dec_guide_mode(self) -> str:
        mode = self.guider.controller.settings.dec_guiding
        return {v: k for k, v in _DEC_MODES.items()}[mode]

    def output_enabled(self) -> bool:
        return self.output

    def algo_params(self, axis: str) -> dict[str, float]:
        index = 0 if axis == "ra" else 1
        settings = self.guider.controller.settings
        return {name: getattr(settings, field)[index] for name, field in _GAINS.items()}

    def pixel_scale(self) -> float | None:
        return self._pixel_scale

    def exposure_ms(self) -> int:
        return round(self.guider.cadence * 1000)

    def frame_size(self) -> tuple[int, int] | None:
        return self.shape

    def search_region(self) -> int:
        return round(self.guider.settings.max_shift)

    def profile_name(self) -> str:
        return self._profile

    def equipment(self) -> dict[str, str]:
        return dict(self._equipment)

    # -- what a client asks for (run on the loop's thread) ---------------------------

    def set_connected(self, connected: bool) -> None:
        if not connected:
            self.stop()

    def guide(self, settle: Settle, recalibrate: bool) -> None:
        self._act(lambda: self._guide(settle, recalibrate))

    def _guide(self, settle: Settle, recalibrate: bool) -> None:
        guider = self.guider
        if recalibrate:
            guider.note(self.clock(), "recalibration asked: the configured calibration is kept")
        if guider.state is GuiderState.PAUSED:
            guider.resume(self.clock())
        if guider.state in (GuiderState.STOPPED, GuiderState.LOOPING):
            guider.controller.reset()
            ready = guider.reference is not None
            self._set_state(
                GuiderState.PULL_IN if ready else GuiderState.WAITING, "guiding asked for"
            )
        self._settle(settle)

    def dither(self, amount: float, ra_only: bool, settle: Settle) -> None:
        self._act(lambda: self._dither(amount, ra_only, settle))

    def _dither(self, amount: float, ra_only: bool, settle: Settle) -> None:
        guider = self.guider
        if guider.state not in _GUIDING or guider.reference is None:
            msg = f"cannot dither while {self.state()}: start guiding first"
            raise RemoteError(msg)
        old = guider.lock_offset
        new = dither_offset(amount, guider.calibration, self.rng, ra_only=ra_only)
        moves = dither_move(guider.calibration, old, new)
        longest = 0.0
        for name, milliseconds in zip(("ra", "dec"), moves, strict=True):
            if self.output and abs(milliseconds) >= 1.0:
                direction = Direction.of(name, milliseconds)
                pulse = guider.mount.pulse_guide(direction, abs(milliseconds))
                longest = max(longest, pulse.applied_ms)
        guider.lock_offset = new
        guider.hold_until = self.clock() + longest / 1000.0
        self.since_dither = 0
        guider.note(
            self.clock(),
            f"dither: lock position moved to ({new.dx:+.2f}, {new.dy:+.2f}) px from the "
            f"original one; mount moved RA {moves[0]:+.0f} ms, Dec {moves[1]:+.0f} ms",
        )
        self.bus.publish(ev.Dithered(new.dx, new.dy, ra_only))
        self._settle(settle)

    def loop(self) -> None:
        self._act(lambda: self._set_state(GuiderState.LOOPING, "looping: measuring only"))

    def stop(self) -> None:
        self._act(self._stop)

    def _stop(self) -> None:
        if self.tracker is not None:
            self.tracker = None
            self.bus.publish(ev.SettleDone(1, "guiding was stopped"))
        self._set_state(GuiderState.STOPPED, "stopped: measuring, not correcting")

    def set_paused(self, paused: bool) -> None:
        def pause() -> None:
            if paused and self.guider.state is not GuiderState.STOPPED:
                self.guider.pause(self.clock())
            elif not paused:
                self.guider.resume(self.clock())

        self._act(pause)

    def set_lock_position(self, x: float, y: float, exact: bool) -> None:
        def lock() -> None:
            if self.shape is None:
                raise RemoteError("no lock position before the first frame")
            width, height = self.shape
            centre_x, centre_y = frame_centre((height, width))
            self.guider.lock_offset = LockOffset(x - centre_x, y - centre_y)

        self._act(lock)

    def clear_calibration(self) -> None:
        self.guider.note(self.clock(), "clear calibration asked: the configured one is kept")

    def flip_calibration(self) -> None:
        def flip() -> None:
            c = self.guider.calibration
            other = "east" if c.pier_side == "west" else "west"
            self.guider.calibration = c.for_pointing(c.declination, other, c.binning)

        self._act(flip)

    def set_dec_guide_mode(self, mode: str) -> None:
        self._act(lambda: self._change(dec_guiding=_DEC_MODES[mode]))

    def set_output_enabled(self, enabled: bool) -> None:
        def output() -> None:
            self.output = enabled
            self.guider.output_enabled = enabled

        self._act(output)

    def set_algo_param(self, axis: str, name: str, value: float) -> None:
        if name not in _GAINS:
            msg = f"no parameter {name!r} (the parameters: {', '.join(_GAINS)})"
            raise RemoteError(msg)
        if value < 0:
            raise RemoteError(f"{name} must be zero or more, got {value}")
        field = _GAINS[name]
        gains = list(getattr(self.guider.controller.settings, field))
        gains[0 if axis == "ra" else 1] = float(value)
        self._act(lambda: self._change(**{field: tuple(gains)}))

    def _change(self, **settings) -> None:
        """New control settings, the learned history kept."""
        controller: Controller = self.guider.controller
        controller.settings = replace(controller.settings, **settings)
        for axis in controller.axes:
            axis.settings = controller.settings

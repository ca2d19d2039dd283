"""The guider driven from outside (an imaging program through the PHD2-compatible
server): guide, loop, stop, pause, dither and settle, and what the guider knows.

Reading calls answer at once from the guider's attributes. Acting calls go
through `Guider.request` and run on the guide loop's thread (at the next frame,
or while it waits for one), the caller waiting for them, and change the guider
through its methods only; so nothing changes under the loop's feet. Settling is
judged on the frames that follow (the guider's events, heard on the loop's thread);
a dither moves the lock position from the original one (an RA-only dither keeps
the Dec offset in force), and the mount there at once, through the guider's gate.
Requests outside sane ranges are refused (`InputError`: JSON-RPC's invalid
parameters) naming the limit: a dither above ``control.max_dither``, a lock position
outside the frame or beyond ``max_shift`` of the reference's, a number not finite.
"""

from __future__ import annotations

import concurrent.futures
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from donutguide.errors import DonutguideError, InputError
from donutguide.guide import events as ev
from donutguide.guide.dither import LockOffset, dither_offset
from donutguide.guide.loop import Guider, GuiderState
from donutguide.guide.settle import Settle, SettleTracker
from donutguide.measure.shift import frame_centre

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


def _finite(name: str, value: float) -> float:
    """``value`` as a float, or `InputError` when it is not a finite number."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        msg = f"{name} must be a finite number, got {value!r}"
        raise InputError(msg)
    return float(value)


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
    camera : CameraSource or None
        The guide camera the guider exposes (None: frames come from a folder): the
        exposure, binning and frame size are its own, and ``set_exposure`` sets it.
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
        camera=None,
    ):
        self.guider, self.bus = guider, guider.events
        self.camera = camera
        self._pixel_scale, self._profile = pixel_scale, profile
        self._equipment = equipment or {"camera": "watched folder", "mount": "mount"}
        self.rng = np.random.default_rng(seed)
        self.wait, self.clock = wait, clock
        self.tracker: SettleTracker | None = None
        self.since_dither = 0
        self.shape: tuple[int, int] | None = None
        self.lock = (0.0, 0.0)
        self.star: tuple[float, float] | None = None
        self.exposure: float | None = None  # s, of the last frame that said it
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
                self.exposure = event.exposure or self.exposure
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
        if self.tracker is not None and not guider.paused:  # as PHD2: no progress while paused
            error = guider.lock_offset.error((shift.x, shift.y)) if trusted else None
            distance = None if error is None else math.hypot(*error)
            self._settling(self.tracker.frame(self.clock(), distance, moving=moving))
        settings = guider.controller.settings
        if trusted and not held and guider.state in _GUIDING and not guider.paused:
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

    # -- what a client reads ---------------------------------------------------------

    def state(self) -> str:
        return PHD2_STATES.get(self.guider.machine.label, "Looping")

    def connected(self) -> bool:
        return True

    def paused(self) -> bool:
        return self.guider.paused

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
        return self.guider.output_enabled

    def algo_params(self, axis: str) -> dict[str, float]:
        index = 0 if axis == "ra" else 1
        settings = self.guider.controller.settings
        return {name: getattr(settings, field)[index] for name, field in _GAINS.items()}

    def pixel_scale(self) -> float | None:
        return self._pixel_scale

    def exposure_ms(self) -> int:
        if self.camera is not None:
            return round(self.camera.exposure * 1000)
        if self.exposure:  # the frames' own, as the PHD2 log's header says it
            return round(self.exposure * 1000)
        return round(self.guider.cadence * 1000)

    def frame_size(self) -> tuple[int, int] | None:
        if self.camera is not None and self.camera.shape is not None:
            return self.camera.shape[1], self.camera.shape[0]
        return self.shape

    def camera_binning(self) -> int:
        return 1 if self.camera is None else self.camera.binning

    def set_exposure(self, milliseconds: int) -> None:
        """The guide camera's exposure from the next frame on."""
        if self.camera is None:
            msg = "there is no guide camera to set the exposure of: frames come from a folder"
            raise RemoteError(msg)
        if not 0 < milliseconds <= 3_600_000:
            msg = f"an exposure of {milliseconds} ms; expected 1 ms to 1 hour"
            raise RemoteError(msg)

        def exposure() -> None:
            self.camera.exposure = milliseconds / 1000.0

        self._act(exposure)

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
        """As PHD2: guiding goes on or starts; a pause stays until ``set_paused(false)``."""
        guider = self.guider
        if recalibrate:
            guider.note(self.clock(), "recalibration asked: the configured calibration is kept")
        if guider.paused:
            guider.note(self.clock(), "guide asked while paused: paused until resumed")
        guider.guide(self.clock())
        self._settle(settle)

    def dither(self, amount: float, ra_only: bool, settle: Settle) -> None:
        self._act(lambda: self._dither(amount, ra_only, settle))

    def _dither(self, amount: float, ra_only: bool, settle: Settle) -> None:
        guider = self.guider
        amount = _finite("dither amount", amount)
        largest = guider.controller.settings.max_dither
        if abs(amount) > largest:
            msg = (
                f"dither amount {amount:g} px is above the largest allowed, "
                f"control.max_dither = {largest:g} px"
            )
            raise InputError(msg)
        if guider.state not in _GUIDING or guider.reference is None or guider.paused:
            msg = f"cannot dither while {self.state()}: start guiding first"
            raise RemoteError(msg)
        if guider.controller.settings.dec_guiding == "off":
            ra_only = True  # north or south: the gate lets a dither's Dec move go, as PHD2
        old = guider.lock_offset
        new = dither_offset(abs(amount), guider.calibration, self.rng, ra_only=ra_only, keep=old)
        moved = guider.move_lock(new, self.clock())
        self.since_dither = 0
        sent = {c.axis: 0.0 for c in moved}
        for c in moved:
            sent[c.axis] += (1 if c.requested_ms >= 0 else -1) * c.sent_ms
        guider.note(
            self.clock(),
            f"dither: lock position moved to ({new.dx:+.2f}, {new.dy:+.2f}) px from the "
            f"original one; mount moved RA {sent.get('ra', 0.0):+.0f} ms, "
            f"Dec {sent.get('dec', 0.0):+.0f} ms",
        )
        self.bus.publish(ev.Dithered(new.dx, new.dy, ra_only))
        self._settle(settle)

    def loop(self) -> None:
        self._act(lambda: self.guider.loop(self.clock()))

    def stop(self) -> None:
        self._act(self._stop)

    def _stop(self) -> None:
        if self.tracker is not None:
            self.tracker = None
            self.bus.publish(ev.SettleDone(1, "guiding was stopped"))
        self.guider.stop(self.clock())

    def set_paused(self, paused: bool) -> None:
        def pause() -> None:
            if paused:
                self.guider.pause(self.clock())
            else:
                self.guider.resume(self.clock())

        self._act(pause)

    def set_lock_position(self, x: float, y: float, exact: bool) -> None:
        x, y = _finite("lock position x", x), _finite("lock position y", y)
        self._act(lambda: self._lock(x, y))

    def _lock(self, x: float, y: float) -> None:
        if self.shape is None:
            raise RemoteError("no lock position before the first frame")
        width, height = self.shape
        if not (0 <= x <= width - 1 and 0 <= y <= height - 1):
            msg = (
                f"lock position ({x:g}, {y:g}) is outside the frame "
                f"(x from 0 to {width - 1}, y from 0 to {height - 1})"
            )
            raise InputError(msg)
        centre_x, centre_y = frame_centre((height, width))
        offset = LockOffset(x - centre_x, y - centre_y)
        largest = self.guider.settings.max_shift
        if max(abs(offset.dx), abs(offset.dy)) > largest:
            msg = (
                f"lock position ({x:g}, {y:g}) is ({offset.dx:+.1f}, {offset.dy:+.1f}) px from "
                f"the reference's: beyond max_shift = {largest:g} px, its stars would be lost"
            )
            raise InputError(msg)
        self.guider.set_lock(offset, (x, y), self.clock())

    def clear_calibration(self) -> None:
        self._act(
            lambda: self.guider.note(
                self.clock(), "clear calibration asked: the configured one is kept"
            )
        )

    def flip_calibration(self) -> None:
        def flip() -> None:
            c = self.guider.calibration
            other = "east" if c.pier_side == "west" else "west"
            self.guider.set_calibration(c.for_pointing(c.declination, other, c.binning))

        self._act(flip)

    def set_dec_guide_mode(self, mode: str) -> None:
        self._act(lambda: self.guider.set_control(dec_guiding=_DEC_MODES[mode]))

    def set_output_enabled(self, enabled: bool) -> None:
        self._act(lambda: self.guider.set_output(enabled))

    def set_algo_param(self, axis: str, name: str, value: float) -> None:
        if name not in _GAINS:
            msg = f"no parameter {name!r} (the parameters: {', '.join(_GAINS)})"
            raise RemoteError(msg)
        value = _finite(name, value)
        if value < 0:
            raise RemoteError(f"{name} must be zero or more, got {value}")
        field = _GAINS[name]
        gains = list(getattr(self.guider.controller.settings, field))
        gains[0 if axis == "ra" else 1] = float(value)
        self._act(lambda: self.guider.set_control(**{field: tuple(gains)}))

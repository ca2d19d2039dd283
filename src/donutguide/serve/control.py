"""What the PHD2-compatible server needs from the guider: the `Control` protocol.

The server answers its clients through these calls. Reading calls (``state``,
``lock_position``...) must answer at once from what the guider last knew;
acting calls (``guide``, ``dither``, ``set_paused``...) may wait for the guide
loop's thread to take them, and raise a `DonutguideError` (such as
`ControlError`) when the guider cannot do what was asked: the client gets its
message (an `InputError` answers as invalid parameters).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from donutguide.errors import DonutguideError
from donutguide.guide.settle import Settle

__all__ = ["APP_STATES", "DEC_GUIDE_MODES", "Control", "ControlError"]

APP_STATES = ("Stopped", "Selected", "Calibrating", "Guiding", "LostLock", "Paused", "Looping")
"""PHD2's application states, the values of ``Control.state()``."""

DEC_GUIDE_MODES = ("Off", "Auto", "North", "South")
"""PHD2's Dec guide modes (``Auto``: both directions)."""


class ControlError(DonutguideError):
    """The guider cannot do what a client asked; the message says why."""


@runtime_checkable
class Control(Protocol):
    """The guider as the event server sees it."""

    def state(self) -> str:
        """The application state, one of `APP_STATES`."""

    def connected(self) -> bool:
        """Whether the camera (the watched folder) and the mount are in use."""

    def set_connected(self, connected: bool) -> None:
        """Take the equipment into use, or out of it (guiding stops)."""

    def guide(self, settle: Settle, recalibrate: bool) -> None:
        """Start guiding (or go on) and settle; ``recalibrate`` asks for a new calibration."""

    def dither(self, amount: float, ra_only: bool, settle: Settle) -> None:
        """Move the lock position by a random offset of up to ``amount`` px, then settle."""

    def loop(self) -> None:
        """Measure every frame, correct nothing."""

    def stop(self) -> None:
        """Stop measuring and correcting (the state becomes Stopped)."""

    def paused(self) -> bool:
        """Whether corrections are paused."""

    def set_paused(self, paused: bool) -> None:
        """Pause (measure, send no pulse) or resume."""

    def settling(self) -> bool:
        """Whether a settle (after ``guide`` or ``dither``) is under way."""

    def lock_position(self) -> tuple[float, float] | None:
        """The lock position (x, y px in the frame), None before a reference."""

    def set_lock_position(self, x: float, y: float, exact: bool) -> None:
        """Hold the stars at (x, y); ``exact`` False: at the nearest star."""

    def star_position(self) -> tuple[float, float] | None:
        """Where the guide point's stars are now (x, y px), None when unknown."""

    def calibrated(self) -> bool:
        """Whether pixels can be turned into pulses."""

    def clear_calibration(self) -> None:
        """Forget the calibration (a new one is made before guiding)."""

    def flip_calibration(self) -> None:
        """Turn the calibration over for the other side of the pier."""

    def dec_guide_mode(self) -> str:
        """One of `DEC_GUIDE_MODES`."""

    def set_dec_guide_mode(self, mode: str) -> None:
        """Set the Dec guide mode (one of `DEC_GUIDE_MODES`)."""

    def output_enabled(self) -> bool:
        """Whether pulses are sent to the mount."""

    def set_output_enabled(self, enabled: bool) -> None:
        """Send pulses, or keep them back."""

    def algo_params(self, axis: str) -> dict[str, float]:
        """The control's parameters for ``axis`` (``"ra"`` or ``"dec"``), by name."""

    def set_algo_param(self, axis: str, name: str, value: float) -> None:
        """Change one control parameter of ``axis``."""

    def pixel_scale(self) -> float | None:
        """Arcsec per pixel, None when not known."""

    def exposure_ms(self) -> int:
        """The exposure duration, ms, as PHD2's ``get_exposure`` answers (its requested
        exposure): the guide camera's; without one, the exposure of the last frame (its
        header, as the PHD2 log's header says it), or the cadence before any frame."""

    def frame_size(self) -> tuple[int, int] | None:
        """The frames' (width, height) px, None before the first frame."""

    def search_region(self) -> int:
        """The largest star motion searched for, px."""

    def profile_name(self) -> str:
        """The name of the configuration in use (the one profile)."""

    def equipment(self) -> dict[str, str]:
        """The names of the ``camera`` and the ``mount`` in use."""

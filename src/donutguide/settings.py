"""The guider's settings, as plain frozen data: read by `donutguide.config` from a
file, used by `donutguide.guide`; this module depends on neither.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "DEC_GUIDING",
    "DEFAULT_CADENCE",
    "DEFAULT_MAX_SHIFT",
    "STAR_LOST",
    "ControlSettings",
    "GuideSettings",
]

DEFAULT_CADENCE = 60.0  # s between exposure starts until the frames tell (a typical exposure)
DEFAULT_MAX_SHIFT = 50.0  # px of star motion searched for: guiding never needs more

DEC_GUIDING = ("both", "north", "south", "off")
STAR_LOST = ("reacquire", "wait")


@dataclass(frozen=True)
class ControlSettings:
    """Gains and limits (per axis: RA first, Dec second).

    Parameters
    ----------
    proportional, integral, derivative : (float, float)
        PID gains (the original deployment used P 0.7 / 0.5 and I 0.02).
    deadband_ms : float
        Corrections shorter than this are not sent; a predicted one of half as
        long, on an error growing the same way, is sent this long (a slow drift
        then swings about the lock position instead of trailing it).
    noise_deadband : float
        An error within this many sigmas of its measurement's uncertainty is not
        corrected (pull-in and PID; the predictor weighs many frames): a faint
        frame's correction would move the mount by its noise (0: never held for it).
    max_pulse_ms : float
        The largest pulse sent; longer requests are clamped (and logged as such).
    pull_in_frames : int
        Frames after a new reference with a plain proportional gain of 1.
    outlier_factor : float
        A shift this many times the recent scatter away from the expectation
        is held back once; if the next frame agrees it is accepted.
    outlier_floor_ms : float
        Deviations smaller than this are never outliers.
    predictive : bool
        Learn and predict the mount's error (drift, periodic error).
    pe_period : float or None
        Known periodic-error period (s); None: found from the data.
    seeing_min_move : float
        A predicted correction smaller than this fraction of the seeing measured on the
        night (the error's frame-to-frame scatter) is not sent.
    dec_reversal : float
        With Dec backlash, a predicted Dec correction against the last Dec pulse goes out
        at once only when it is this many times the seeing; otherwise once a second
        frame asks for it too.
    dec_backlash_ms : float
        Dec backlash, ms of pulse: added to a Dec pulse that reverses the last one (0:
        none; the guiding assistant measures it).
    dec_guiding : str
        ``"both"``, ``"north"`` or ``"south"`` (pulses in that direction only, for a
        mount with Dec backlash guided against its drift), or ``"off"``.
    dither_every : int
        Frames between dithers when no imaging program asks for them (0: never).
    dither_amount : float
        The largest dither offset along each mount axis, px.
    settle_pixels : float
        After the guider's own dithers (``dither_every``), the distance from the lock
        within which a frame counts as settled, px (an imaging program gives its own).
    max_dither : float
        The largest dither amount a client may ask for, px; a larger one is refused.
    star_lost : str
        When the stars of a reference taken tonight are gone from several frames in a
        row: ``"reacquire"`` takes the frame as the new reference (with a warning),
        ``"wait"`` waits for them to come back. Either way it is said.
    max_rotation : float
        Degrees the field may turn since the reference before the guider says so
        (again at twice as much, four times..., and when it is back); 0: never.
    """

    proportional: tuple[float, float] = (0.7, 0.5)
    integral: tuple[float, float] = (0.02, 0.02)
    derivative: tuple[float, float] = (0.0, 0.0)
    deadband_ms: float = 10.0
    noise_deadband: float = 1.0
    max_pulse_ms: float = 3000.0
    pull_in_frames: int = 2
    outlier_factor: float = 15.0
    outlier_floor_ms: float = 500.0
    predictive: bool = True
    pe_period: float | None = None
    seeing_min_move: float = 0.2
    dec_reversal: float = 3.0
    dec_backlash_ms: float = 0.0
    dec_guiding: str = "both"
    dither_every: int = 0
    dither_amount: float = 5.0
    settle_pixels: float = 1.5
    max_rotation: float = 0.5
    max_dither: float = 20.0
    star_lost: str = "reacquire"

    def __post_init__(self) -> None:
        for name, allowed in (("dec_guiding", DEC_GUIDING), ("star_lost", STAR_LOST)):
            if getattr(self, name) not in allowed:
                given = getattr(self, name)
                msg = f"{name} must be one of {', '.join(allowed)}, not {given!r}"
                raise ValueError(msg)


@dataclass(frozen=True)
class GuideSettings:
    """Everything the guide loop is set with, made once (by the configuration or a
    caller) and handed to `donutguide.guide.Guider` whole.

    Parameters
    ----------
    control : ControlSettings
        Gains and limits.
    cadence : float
        Seconds from one exposure start to the next until the frames tell.
    max_shift : float
        Largest star motion searched for, px.
    measure : mapping
        Options of `donutguide.Reference` other than ``max_shift`` (the pixels to use:
        ``region``, ``mask``, ``border``; and `donutguide.MeasureOptions` fields).
    optics : mapping
        What the run's log records of the equipment, for PHD2's guide log:
        ``plate_scale`` (arcsec/px), ``focal_length`` (mm), ``camera``, ``mount`` (names).
    """

    control: ControlSettings = field(default_factory=ControlSettings)
    cadence: float = DEFAULT_CADENCE
    max_shift: float = DEFAULT_MAX_SHIFT
    measure: Mapping[str, Any] = field(default_factory=dict)
    optics: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if "max_shift" in self.measure:
            msg = "give max_shift as GuideSettings.max_shift, not among the measure options"
            raise ValueError(msg)
        for name in ("cadence", "max_shift"):
            value = getattr(self, name)
            if not value > 0:
                msg = f"{name} must be a positive number, got {value!r}"
                raise ValueError(msg)

    def reference_options(self) -> dict[str, Any]:
        """Keyword arguments of `donutguide.Reference` for the guider's references."""
        return {**self.measure, "max_shift": self.max_shift}

"""The guider's settings, as plain frozen data: read by `donutguide.config` from a
file, used by `donutguide.guide`; this module depends on neither.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DEC_GUIDING", "ControlSettings"]

DEC_GUIDING = ("both", "north", "south", "off")


@dataclass(frozen=True)
class ControlSettings:
    """Gains and limits (per axis: RA first, Dec second).

    Parameters
    ----------
    proportional, integral, derivative : (float, float)
        PID gains (the original deployment used P 0.7 / 0.5 and I 0.02).
    deadband_ms : float
        Corrections shorter than this are not sent.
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
    dec_guiding : str
        ``"both"``, ``"north"`` or ``"south"`` (pulses in that direction only, for a
        mount with Dec backlash guided against its drift), or ``"off"``.
    """

    proportional: tuple[float, float] = (0.7, 0.5)
    integral: tuple[float, float] = (0.02, 0.02)
    derivative: tuple[float, float] = (0.0, 0.0)
    deadband_ms: float = 10.0
    max_pulse_ms: float = 3000.0
    pull_in_frames: int = 2
    outlier_factor: float = 6.0
    outlier_floor_ms: float = 500.0
    predictive: bool = True
    pe_period: float | None = None
    dec_guiding: str = "both"

    def __post_init__(self) -> None:
        if self.dec_guiding not in DEC_GUIDING:
            msg = f"dec_guiding must be one of {', '.join(DEC_GUIDING)}, not {self.dec_guiding!r}"
            raise ValueError(msg)

"""No mount: a dry run that measures and logs the pulses it would send, and sends none."""

from __future__ import annotations

from dataclasses import dataclass

from donutguide.mounts.base import Direction, MountBase, Pulse

__all__ = ["DryRunMount"]


@dataclass
class DryRunMount(MountBase):
    """Answers like a mount; every pulse is logged as not applied.

    Parameters
    ----------
    rates : (float, float)
        Guide rates to assume (x sidereal).
    dec : float or None
        Declination to assume, degrees; None: unknown (the guider then sizes RA
        pulses by the frames' header).
    side : str
        Pier side to assume.
    """

    rates: tuple[float, float] = (0.5, 0.5)
    dec: float | None = None
    side: str = "unknown"

    def __str__(self) -> str:
        return "no mount (dry run: corrections are logged, not sent)"

    def pulse_guide(self, direction: Direction, duration_ms: float) -> Pulse:
        return Pulse(direction, duration_ms, 0.0, "dry run: not sent", sent=False)

    def guide_rates(self) -> tuple[float, float]:
        return self.rates

    def declination(self) -> float | None:
        return self.dec

    def pier_side(self) -> str:
        return self.side

    def is_pulse_guiding(self) -> bool:
        return False

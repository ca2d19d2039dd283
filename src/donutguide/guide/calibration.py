"""From pixels to mount axes: the calibration matrix, given or measured.

`Calibration.matrix` maps guide pulse durations (ms; +RA = West, +Dec = North)
to the star motion they cause in pixels: ``shift = matrix @ [ra_ms, dec_ms]``.
Its inverse turns a measured shift into the pulses that undo it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from donutguide.errors import DonutguideError
from donutguide.mounts.base import SIDEREAL_ARCSEC_PER_S, Direction

__all__ = ["Calibration", "CalibrationError", "calibrate"]


class CalibrationError(DonutguideError):
    """A measured calibration failed its checks."""


@dataclass(frozen=True)
class Calibration:
    """Pixels of star motion per millisecond of pulse, per axis.

    Attributes
    ----------
    matrix : ndarray, shape (2, 2)
        Columns: the star motion (x, y) for 1 ms West and for 1 ms North.
    declination : float
        Declination at which it was made (RA rates scale with cos dec).
    pier_side : str
        Pier side at which it was made.
    binning : int
        Binning at which it was made.
    """

    matrix: np.ndarray
    declination: float = 0.0
    pier_side: str = "west"
    binning: int = 1

    @classmethod
    def from_optics(
        cls,
        *,
        plate_scale: float,
        angle: float,
        guide_rates: tuple[float, float],
        declination: float,
        parity: int = 1,
        pier_side: str = "west",
        binning: int = 1,
    ) -> Calibration:
        """The matrix from plate scale (arcsec/px), camera angle (deg) and guide rates."""
        a = math.radians(angle)
        rotation = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        per_ms = SIDEREAL_ARCSEC_PER_S / 1000.0
        rates = np.diag(
            [
                guide_rates[0] * per_ms * math.cos(math.radians(declination)),
                guide_rates[1] * per_ms,
            ]
        )
        matrix = -rotation @ np.diag([1.0, float(parity)]) @ rates / plate_scale
        return cls(matrix, declination, pier_side, binning)

    def for_pointing(self, declination: float, pier_side: str, binning: int = 1) -> Calibration:
        """This calibration moved to another declination, pier side and binning.

        RA scales with cos dec; a pier flip turns the camera 180° on the sky;
        binning by b makes each pixel b times larger.
        """
        matrix = self.matrix.copy()
        old, new = math.cos(math.radians(self.declination)), math.cos(math.radians(declination))
        if old > 1e-3:
            matrix[:, 0] *= new / old
        if pier_side != self.pier_side and "unknown" not in (pier_side, self.pier_side):
            matrix = -matrix
        if pier_side == "unknown":
            pier_side = self.pier_side  # not told: it stays where it was made
        matrix *= self.binning / binning
        return Calibration(matrix, declination, pier_side, binning)

    def to_mount(self, shift) -> np.ndarray:
        """A pixel shift expressed in mount milliseconds (the pulses that would cause it)."""
        return np.linalg.solve(self.matrix, np.asarray(shift, dtype=float))

    def angle_between_axes(self) -> float:
        """Angle between the RA and Dec directions on the detector, degrees (ideally 90)."""
        ra, dec = self.matrix[:, 0], self.matrix[:, 1]
        cosine = np.dot(ra, dec) / (np.linalg.norm(ra) * np.linalg.norm(dec))
        return math.degrees(math.acos(np.clip(cosine, -1.0, 1.0)))

    def camera_angle(self) -> float:
        """Direction of star motion for a West pulse, degrees from +x (minus 180)."""
        ra = -self.matrix[:, 0]
        return math.degrees(math.atan2(ra[1], ra[0]))

    def parity(self) -> int:
        """+1 when Dec is 90° counter-clockwise from RA on the detector, else -1."""
        ra, dec = self.matrix[:, 0], self.matrix[:, 1]
        return 1 if ra[0] * dec[1] - ra[1] * dec[0] > 0 else -1

    def as_dict(self) -> dict:
        return {
            "matrix": self.matrix.tolist(),
            "declination": self.declination,
            "pier_side": self.pier_side,
            "binning": self.binning,
        }

    @classmethod
    def from_dict(cls, data: dict) -> Calibration:
        return cls(
            np.array(data["matrix"], dtype=float),
            data["declination"],
            data["pier_side"],
            data.get("binning", 1),
        )


_RATE_TOLERANCE = 0.2  # the measured RA/Dec speed ratio may differ this much from the rates


def _walk(step, direction: Direction, duration_ms: float, steps: int) -> np.ndarray:
    """Pulse ``steps`` times and return the star positions after each (px)."""
    return np.array([step(direction, duration_ms) for _ in range(steps)])


def calibrate(
    step,
    *,
    duration_ms: float = 1000.0,
    steps: int = 8,
    backlash_steps: int = 3,
    expected_rates: tuple[float, float] | None = None,
    declination: float = 0.0,
    pier_side: str = "west",
    min_orthogonality: float = 10.0,
) -> Calibration:
    """Measure the calibration, PHD2-style, by pulsing each direction in turn.

    Parameters
    ----------
    step : callable(direction, duration_ms) -> (x, y)
        Pulses the mount, takes a frame, and returns the star position (px)
        relative to the position before calibration.
    duration_ms, steps : float, int
        Pulse length and number of pulses per direction.
    backlash_steps : int
        North pulses made first to take up Dec backlash (not used in the fit).
    expected_rates : (ra, dec) or None
        Guide rates the mount reports; the measured RA/Dec ratio is checked
        against them (within 20 %).
    min_orthogonality : float
        How far from 90° the axes may be, degrees.

    Raises
    ------
    CalibrationError
        When a direction does not move the stars, or the checks fail.
    """
    _walk(step, Direction.NORTH, duration_ms, backlash_steps)
    vectors = [
        _axis_motion(step, forward, back, duration_ms, steps)
        for forward, back in ((Direction.WEST, Direction.EAST), (Direction.NORTH, Direction.SOUTH))
    ]
    calibration = Calibration(np.column_stack(vectors), declination, pier_side)
    _check(calibration, expected_rates, min_orthogonality)
    return calibration


def _axis_motion(step, forward: Direction, back: Direction, duration_ms: float, steps: int):
    """Star motion (px per ms) for pulses ``forward``: the mean of out and back."""
    out = _walk(step, forward, duration_ms, steps)
    returned = _walk(step, back, duration_ms, steps)
    times = np.arange(1, steps + 1) * duration_ms
    slope = np.array([np.polyfit(times, out[:, k] - out[0, k] + 0.0, 1)[0] for k in (0, 1)])
    back_slope = np.array([np.polyfit(times, returned[:, k], 1)[0] for k in (0, 1)])
    speed = np.linalg.norm(slope)
    if speed * duration_ms * steps < 1.0:
        msg = (
            f"{forward.name.lower()} pulses moved the stars by only "
            f"{speed * duration_ms * steps:.2f} px in {steps} x {duration_ms:g} ms: "
            "check the mount connection and the guide rate, or pulse longer"
        )
        raise CalibrationError(msg)
    return 0.5 * (slope - back_slope)


def _check(calibration: Calibration, expected_rates, min_orthogonality: float) -> None:
    """Raise `CalibrationError` when the axes are not square or the speeds disagree
    with the guide rates (by more than 20 %)."""
    off = abs(calibration.angle_between_axes() - 90.0)
    if off > min_orthogonality:
        msg = f"the RA and Dec directions are {90 - off:.0f}° or {90 + off:.0f}° apart, not 90°"
        raise CalibrationError(msg)
    if expected_rates is None:
        return
    ra, dec = calibration.matrix[:, 0], calibration.matrix[:, 1]
    measured = np.linalg.norm(ra) / np.linalg.norm(dec)
    cos_dec = math.cos(math.radians(calibration.declination))
    expected = expected_rates[0] * cos_dec / expected_rates[1]
    if abs(measured / expected - 1.0) > _RATE_TOLERANCE:
        msg = (
            f"the RA/Dec speed ratio is {measured:.2f} but the guide rates and declination "
            f"say {expected:.2f}: a rate or the declination is wrong"
        )
        raise CalibrationError(msg)

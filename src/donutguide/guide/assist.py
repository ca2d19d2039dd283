"""The guiding assistant's analysis: what the star does with guide output off.

From a stretch of open-loop positions along the mount axes (px) it measures what
PHD2's guiding assistant measures: the high-pass RMS per axis (PHD2's one-pole filter),
the drift per axis (a fitted line), the polar alignment error from the Dec drift
(``3.8197 |Dec drift px/min| scale / cos Dec`` arcmin, Barrett's rule as PHD2 applies
it), the RA periodic error (period and amplitude of its fundamental, only when at least
two periods were held) and its peak to peak; given a backlash measurement
(`donutguide.guide.backlash_test`), the Dec backlash. It recommends min-moves from the
seeing (PHD2's rule: the smallest drift-corrected Dec scatter over sliding two-minute
windows, times 1.28 below 1.5"/px or 1.65 above, rounded up to 0.05 px; RA 65 % of it,
at least 0.1 px) and a backlash compensation (the backlash rounded down to 10 ms, when it
is 100-3000 ms; beyond that, guiding Dec one way).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from donutguide.errors import InputError
from donutguide.guide.backlash_test import BacklashResult
from donutguide.guide.motion_stats import (
    PeriodicTerm,
    drift_per_minute,
    high_pass_rms,
    periodic_term,
)

__all__ = ["Assessment", "assess", "backlash_advice", "min_moves"]

_WINDOW = 120.0  # s: PHD2's window for the seeing estimate
_MIN_FRAMES = 20
_LARGEST_BACKLASH = 3000.0  # ms: beyond this, compensation is not advised


@dataclass(frozen=True)
class Assessment:
    """What the assistant measured (px along the mount axes unless named otherwise)."""

    frames: int
    span_s: float
    exposure: float
    plate_scale: float
    declination: float | None
    rms_ra: float
    rms_dec: float
    drift_ra: float  # px per minute
    drift_dec: float
    polar_error_arcmin: float
    ra_peak_to_peak: float
    periodic: PeriodicTerm | None
    backlash_ms: float | None
    min_move_ra: float
    min_move_dec: float
    backlash_compensation_ms: float
    advice: tuple[str, ...]

    def as_dict(self) -> dict:
        """The assessment as plain JSON-ready data."""
        out = asdict(self)
        out["periodic"] = None if self.periodic is None else asdict(self.periodic)
        out["advice"] = list(self.advice)
        return out


def _window_sigmas(times: np.ndarray, dec: np.ndarray) -> list[float]:
    """Per sliding two-minute window (starts a minute apart), the Dec scatter: the
    drift-corrected one when it is smaller than the plain one."""
    if times[-1] - times[0] <= 1.2 * _WINDOW:
        starts = [times[0]]
    else:
        starts = list(np.arange(times[0], times[-1] - 0.8 * _WINDOW, _WINDOW / 2))
    sigmas = []
    for start in starts:
        inside = (times >= start) & (times < start + _WINDOW)
        if inside.sum() < 3:
            continue
        t, d = times[inside], dec[inside]
        fit = np.polyfit(t - t[0], d, 1)
        corrected = float(np.std(d - np.polyval(fit, t - t[0]), ddof=1))
        sigmas.append(min(corrected, float(np.std(d, ddof=1))))
    return sigmas


def min_moves(times: np.ndarray, dec: np.ndarray, plate_scale: float) -> tuple[float, float]:
    """PHD2's seeing-based min-moves (RA, Dec) in px (see the module's note)."""
    best = min(_window_sigmas(np.asarray(times, float), np.asarray(dec, float)))
    multiplier = 1.28 if plate_scale < 1.5 else 1.65
    unit = 0.05
    dec_move = max(round(best * multiplier / unit + 0.5) * unit, unit)
    if plate_scale * dec_move > 1.25:  # PHD2's sanity limit: no min-move above 1.25"
        dec_move = max(unit, math.floor(1.25 / plate_scale / unit) * unit)
    return max(0.1, 0.65 * dec_move), dec_move


def backlash_advice(backlash_ms: float | None, drift_dec: float) -> tuple[float, str]:
    """The compensation to set (ms, 0: none) and a sentence saying why."""
    if backlash_ms is None:
        return 0.0, "Dec backlash not measured (it needs North and South pulses on a mount)"
    if backlash_ms < 100.0:
        return 0.0, f"Dec backlash is small ({backlash_ms:.0f} ms): no compensation needed"
    if backlash_ms > _LARGEST_BACKLASH:
        way = "South" if drift_dec >= 0 else "North"
        return 0.0, (
            f"Dec backlash is {backlash_ms:.0f} ms (> {_LARGEST_BACKLASH:.0f} ms): guide Dec "
            f"in one direction only ({way}, against the drift)"
        )
    compensation = max(10.0, math.floor(backlash_ms / 10.0) * 10.0)
    return compensation, f"set a Dec backlash compensation of {compensation:.0f} ms"


def _check(times: np.ndarray, ra: np.ndarray, dec: np.ndarray, plate_scale: float) -> None:
    if not (times.shape == ra.shape == dec.shape and times.ndim == 1):
        msg = f"times, ra and dec must be 1-D and alike, got {times.shape}, {ra.shape}, {dec.shape}"
        raise InputError(msg)
    if times.size < _MIN_FRAMES or not np.all(np.isfinite([times, ra, dec])):
        msg = f"{times.size} frames (or some not finite); the assistant needs {_MIN_FRAMES}+"
        raise InputError(msg)
    if not plate_scale > 0:
        msg = f"plate scale must be positive (arcsec/px), got {plate_scale!r}"
        raise InputError(msg)


def assess(
    times: np.ndarray,
    ra: np.ndarray,
    dec: np.ndarray,
    *,
    plate_scale: float,
    declination: float | None,
    exposure: float,
    backlash: BacklashResult | None = None,
) -> Assessment:
    """Measure a stretch of unguided positions and recommend settings.

    Parameters
    ----------
    times : ndarray
        Seconds, per frame.
    ra, dec : ndarray
        The star's position along the mount's RA and Dec axes, px (open loop).
    plate_scale : float
        Arcsec per px.
    declination : float or None
        Dec of the pointing, degrees (None: taken as 0, as PHD2 does).
    exposure : float
        Seconds per frame (sets the high-pass filter, as in PHD2).
    backlash : BacklashResult or None
        A North-then-South measurement, if one was made.
    """
    times, ra, dec = (np.asarray(a, dtype=float) for a in (times, ra, dec))
    _check(times, ra, dec, plate_scale)
    drift_ra, drift_dec = drift_per_minute(times, ra), drift_per_minute(times, dec)
    cos_dec = math.cos(math.radians(declination or 0.0))
    polar = 3.8197 * abs(drift_dec) * plate_scale / max(cos_dec, 1e-3)
    periodic = periodic_term(times, ra)
    ra_move, dec_move = min_moves(times, dec, plate_scale)
    backlash_ms = None if backlash is None else backlash.backlash_ms
    compensation, backlash_words = backlash_advice(backlash_ms, drift_dec)
    advice = [
        f"set the RA min-move to {ra_move:.2f} px and the Dec min-move to {dec_move:.2f} px",
        backlash_words,
    ]
    if polar > 5.0:
        advice.append(f"polar alignment is off by {polar:.1f}': align the mount better")
    detrended = ra - np.polyval(np.polyfit(times, ra, 1), times)
    return Assessment(
        frames=int(times.size),
        span_s=float(times[-1] - times[0]),
        exposure=exposure,
        plate_scale=plate_scale,
        declination=declination,
        rms_ra=high_pass_rms(ra, exposure),
        rms_dec=high_pass_rms(dec, exposure),
        drift_ra=drift_ra,
        drift_dec=drift_dec,
        polar_error_arcmin=polar,
        ra_peak_to_peak=float(np.ptp(detrended)),
        periodic=periodic,
        backlash_ms=backlash_ms,
        min_move_ra=ra_move,
        min_move_dec=dec_move,
        backlash_compensation_ms=compensation,
        advice=tuple(advice),
    )

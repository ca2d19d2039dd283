"""What a FITS header says about an exposure: when it started, how long, what kind.

Camera programs disagree on spelling: NINA writes ``DATE-OBS = '2024-05-01T21:03:04.123'``,
older MaxIm and ACP files split the date and the time (``DATE-OBS = '2024-05-01'`` with
``TIME-OBS``, ``UT-OBS`` or ``UT``), the exposure may be ``EXPTIME`` or ``EXPOSURE``, and the
image type ``'LIGHT'``, ``'Light Frame'`` or ``'Dark Frame'``. These helpers read them all
and return None rather than raise when a value is missing or unreadable.
"""

from __future__ import annotations

import calendar
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

__all__ = [
    "HeaderKeywords",
    "declination",
    "exposure_time",
    "image_type",
    "is_calibration",
    "start_time",
]

_DATE = re.compile(r"(\d{4})-(\d{2})-(\d{2})(?:[T ](.+))?")
_TIME = re.compile(r"(\d{1,2}):(\d{2}):(\d{2}(?:\.\d*)?)(?:Z|([+-])(\d{2}):?(\d{2}))?")
_DAY = 86400.0
_JULIAN = (("MJD-OBS", 40587.0), ("MJD", 40587.0), ("JD", 2440587.5))  # the day of 1970-01-01
_NOISE_WORDS = {"frame", "field", "master", "image"}
_SEXAGESIMAL = re.compile(
    r"([+-]?)\s*(\d{1,3})\s*[\s:d*°]\s*(\d{1,2}(?:\.\d*)?)"  # degrees and minutes
    r"\s*(?:[\s:m']\s*(\d{1,2}(?:\.\d*)?)\s*[\"s]?|[m'])?\s*",  # seconds, or none
    re.IGNORECASE,
)


@dataclass(frozen=True)
class HeaderKeywords:
    """The FITS header keywords the camera software writes, one per fact."""

    exposure: str = "EXPTIME"
    filter: str = "FILTER"
    field: str = "OBJECT"
    binning: str = "XBINNING"
    pier_side: str = "PIERSIDE"
    date: str = "DATE-OBS"
    image_type: str = "IMAGETYP"
    declination: str = "OBJCTDEC"


def _get(header: Any, keyword: str) -> Any:
    if header is None:
        return None
    value = header.get(keyword)
    return value.strip() if isinstance(value, str) else value


def _seconds_of_day(text: str) -> float | None:
    match = _TIME.fullmatch(text.strip())
    if match is None:
        return None
    hours, minutes, seconds = int(match[1]), int(match[2]), float(match[3])
    if hours > 23 or minutes > 59 or seconds >= 61:
        return None
    ahead = 0.0  # a local time's offset east of UTC (``+0100``), seconds
    if match[4]:
        ahead = (int(match[5]) * 3600.0 + int(match[6]) * 60.0) * (1 if match[4] == "+" else -1)
    return hours * 3600.0 + minutes * 60.0 + seconds - ahead


def start_time(header: Any, keyword: str = "DATE-OBS") -> float | None:
    """Start of the exposure in unix seconds, read as UTC, or None when unknown.

    Parameters
    ----------
    header : mapping or None
        FITS header (astropy ``Header`` or a dict).
    keyword : str
        Keyword holding ``YYYY-MM-DDThh:mm:ss[.fff]`` (a trailing ``Z``, or an offset
        from UTC such as ``+0100``, is allowed).
        When it holds only the date, the time is taken from ``TIME-OBS``, ``UT-OBS`` or ``UT``;
        when it is absent, from ``MJD-OBS``, ``MJD`` or ``JD``.
        A number is taken as unix seconds already (as the simulated camera writes).
    """
    value = _get(header, keyword)
    if value is None:
        return _julian_start(header)
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value) if math.isfinite(value) else None
    match = _DATE.fullmatch(str(value))
    if match is None:
        return None
    time_text = match[4]
    if time_text is None:
        time_text = _get(header, "TIME-OBS") or _get(header, "UT-OBS") or _get(header, "UT")
        if not isinstance(time_text, str):
            return None
    seconds = _seconds_of_day(time_text)
    if seconds is None:
        return None
    year, month, day = int(match[1]), int(match[2]), int(match[3])
    if not (1 <= month <= 12 and 1 <= day <= calendar.monthrange(year, month)[1]):
        return None
    return calendar.timegm((year, month, day, 0, 0, 0)) + seconds


def _julian_start(header: Any) -> float | None:
    """Unix seconds from ``MJD-OBS``, ``MJD`` or ``JD`` (days), or None."""
    for keyword, zero in _JULIAN:
        value = _get(header, keyword)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if math.isfinite(value):
                return (float(value) - zero) * _DAY
    return None


def exposure_time(header: Any, keyword: str = "EXPTIME") -> float | None:
    """Exposure in seconds from ``keyword``, else ``EXPOSURE``; None when unknown."""
    for name in (keyword, "EXPOSURE"):
        value = _get(header, name)
        if isinstance(value, bool) or value is None:
            continue
        try:
            seconds = float(value)
        except (TypeError, ValueError):
            continue
        if math.isfinite(seconds) and seconds >= 0:
            return seconds
    return None


def declination(header: Any, keyword: str = "OBJCTDEC") -> float | None:
    """Declination in degrees from ``keyword``, else ``DEC``; None when unknown.

    Degrees as a number (``DEC = 45.2083``) or sexagesimal text (MaxIm and NINA's
    ``OBJCTDEC = '+45 12 30'``, also ``+45:12:30``, ``+45*12:30``, ``45d12m30s``,
    ``45°12'30"`` or ``+45 12.5``).
    """
    for name in (keyword, "DEC"):
        value = _get(header, name)
        if isinstance(value, bool) or value is None:
            continue
        degrees = _degrees(value)
        if degrees is not None and -90.0 <= degrees <= 90.0:
            return degrees
    return None


def _degrees(value: Any) -> float | None:
    try:
        return float(value)
    except (TypeError, ValueError):
        pass
    match = _SEXAGESIMAL.fullmatch(str(value))
    if match is None:
        return None
    sign, whole, minutes, seconds = match.groups()
    if float(minutes) >= 60 or (seconds is not None and float(seconds) >= 60):
        return None
    magnitude = int(whole) + float(minutes) / 60.0 + float(seconds or 0.0) / 3600.0
    return -magnitude if sign == "-" else magnitude


def image_type(header: Any, keyword: str = "IMAGETYP") -> str | None:
    """The image type in plain words: lower case, without 'frame', 'master' and the like.

    ``'Dark Frame'`` → ``'dark'``, ``'Master Flat'`` → ``'flat'``, ``'SKY_FLAT'`` →
    ``'sky flat'``; None when the keyword is absent or not text.
    """
    value = _get(header, keyword)
    if not isinstance(value, str) or not value:
        return None
    words = re.split(r"[\s_\-]+", value.lower())
    kept = [word for word in words if word and word not in _NOISE_WORDS]
    return " ".join(kept or [word for word in words if word])


def is_calibration(kind: str | None, skip_types: Iterable[str]) -> bool:
    """Whether image type ``kind`` (from `image_type`) is one of ``skip_types``.

    Spaces do not count: ``'skyflat'``, ``'sky flat'`` and ``'SKY_FLAT'`` are one type.
    """
    if kind is None:
        return False
    wanted = {(image_type({"T": name}, "T") or "").replace(" ", "") for name in skip_types}
    return kind.replace(" ", "") in wanted

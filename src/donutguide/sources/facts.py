"""`FrameFacts`: what one file's header says about its exposure, read once.

Made by `frame_facts` when a file is read, carried with its `Frame`, and used by
the guider and the series aligner alike; `FrameFacts.reference_key` is the one
definition of "the same field": frames that can share a reference.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from donutguide.sources.headers import (
    HeaderKeywords,
    declination,
    exposure_time,
    image_type,
    start_time,
)

__all__ = ["FrameFacts", "describe_key", "frame_facts"]

_PIER_SIDES = ("east", "west")
_ORIGIN_KEYWORDS = ("XORGSUBF", "YORGSUBF")  # the sub-frame's first pixel on the sensor


@dataclass(frozen=True)
class FrameFacts:
    """One exposure, as its header tells it.

    Attributes
    ----------
    start : float or None
        Start of the exposure, unix seconds (UTC).
    exposure : float or None
        Exposure, seconds.
    filter, field : str
        The filter and the field (``OBJECT``) names; ``""`` when not said.
    binning : int
        The binning, a whole number >= 1 (1 when not said or not readable).
    pier_side : str
        ``"east"``, ``"west"`` or ``""`` when not said.
    declination : float or None
        Declination of the pointing, degrees.
    image_type : str or None
        The image type in plain words (``"light"``, ``"dark"``...).
    origin : (int, int)
        The sub-frame's first pixel (x, y) on the sensor, in binned pixels.
    """

    start: float | None = None
    exposure: float | None = None
    filter: str = ""
    field: str = ""
    binning: int = 1
    pier_side: str = ""
    declination: float | None = None
    image_type: str | None = None
    origin: tuple[int, int] = (0, 0)

    def reference_key(self, shape: tuple[int, ...]) -> dict:
        """What a frame of ``shape`` must share with a reference: field, filter, binning,
        size, pier side, and the sub-frame origin when it is not the sensor's corner.

        The key names the reference library's files, so it keeps this form.
        """
        key = {
            "field": self.field,
            "filter": self.filter,
            "binning": str(self.binning),
            "shape": [int(n) for n in shape],
            "pier_side": self.pier_side,
        }
        if self.origin != (0, 0):
            key["origin"] = list(self.origin)
        return key


def describe_key(key: dict) -> str:
    """A reference key in words: ``field M13, filter V, bin 1, 2048x2048, pier west``."""
    height, width = key["shape"]
    parts = [
        f"field {key['field'] or '(unnamed)'}",
        f"filter {key['filter'] or '(none)'}",
        f"bin {key['binning']}",
        f"{width}x{height}",
    ]
    if key.get("origin"):
        parts.append("at ({}, {})".format(*key["origin"]))
    if key["pier_side"]:
        parts.append(f"pier {key['pier_side']}")
    return ", ".join(parts)


def _text(header: Any, keyword: str) -> str:
    value = header.get(keyword) if header is not None else None
    return str(value).strip() if value not in (None, "") else ""


def _whole(header: Any, keyword: str, fallback: int, least: int) -> int:
    """A header's whole number (2, '2', 2.0); ``fallback`` when absent, odd or < ``least``."""
    try:
        value = int(float(header.get(keyword)))
    except (AttributeError, TypeError, ValueError, OverflowError):
        return fallback
    return value if value >= least else fallback


def frame_facts(header: Any, keywords: HeaderKeywords | None = None) -> FrameFacts:
    """The facts of one exposure from its FITS header (astropy ``Header``, dict or None).

    ``keywords`` names the keywords the camera software writes (default: the usual
    ones). Nothing raises: a missing or unreadable value is left unknown.
    """
    keywords = keywords or HeaderKeywords()
    side = _text(header, keywords.pier_side).lower()
    origin = tuple(_whole(header, name, 0, 0) for name in _ORIGIN_KEYWORDS)
    return FrameFacts(
        start=start_time(header, keywords.date),
        exposure=exposure_time(header, keywords.exposure),
        filter=_text(header, keywords.filter),
        field=_text(header, keywords.field),
        binning=_whole(header, keywords.binning, 1, 1),
        pier_side=side if side in _PIER_SIDES else "",
        declination=declination(header, keywords.declination),
        image_type=image_type(header, keywords.image_type),
        origin=(origin[0], origin[1]),
    )

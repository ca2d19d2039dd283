"""Distances on the sky given in pixels or in arcseconds (dither, settle).

PHD2 and N.I.N.A. users think in arcseconds: ``dither_amount = "2.5 arcsec"`` is taken
as well as ``dither_amount = 5`` (pixels, or ``"5 px"``), and turned into pixels with
``camera.plate_scale`` once the whole file is read.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from donutguide.config.checks import Bad, Bound, Key, _real, show

__all__ = ["Arcsec", "distance", "to_pixels"]

_WRITTEN = re.compile(r"^\s*([-+]?[0-9.]+(?:[eE][-+]?[0-9]+)?)\s*(px|pixels?|arcsec|\"|'')\s*$")


@dataclass(frozen=True)
class Arcsec:
    """A distance given in arcseconds, waiting for the plate scale."""

    value: float
    written: str


def _distance(value, bound: Bound) -> float | Arcsec:
    if not isinstance(value, str):
        return _real(value, bound)
    match = _WRITTEN.match(value)
    if match is None:
        raise Bad('is not a distance (write 5, "5 px" or "2.5 arcsec")')
    try:
        number = _real(float(match[1]), bound)
    except ValueError:
        raise Bad('is not a distance (write 5, "5 px" or "2.5 arcsec")') from None
    return number if match[2].startswith("p") else Arcsec(number, value)


def distance(bound: Bound) -> Key:
    """A distance ``bound`` in pixels (a number or ``"N px"``) or ``"N arcsec"``."""
    expected = f'a number of pixels {bound.text} or a string "N arcsec"'
    return Key(lambda v: _distance(v, bound), expected)


def to_pixels(table: dict, name: str, plate_scale: float | None, problems: list[str]) -> dict:
    """``table`` with its key ``name`` in pixels (a problem when arcsec has no scale)."""
    value = table.get(name)
    if not isinstance(value, Arcsec):
        return table
    if plate_scale is None or not math.isfinite(plate_scale) or plate_scale <= 0:
        problems.append(
            f"control.{name} = {show(value.written)} is in arcsec: it needs "
            "camera.plate_scale (arcsec per pixel) to be turned into pixels"
        )
        return {**table, name: value.value}
    return {**table, name: value.value / plate_scale}

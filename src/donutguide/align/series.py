"""Finding the frames of a series, putting them in time order, and sorting out
frames of different fields, filters, binnings or sizes into groups.
"""

from __future__ import annotations

import glob
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from astropy.io import fits
from astropy.time import Time
from astropy.utils.exceptions import AstropyWarning

from donutguide.sources.headers import start_time

__all__ = ["FITS_SUFFIXES", "Group", "Member", "discover", "group_frames"]

_UNIX_MJD = 40587.0  # MJD of 1970-01-01T00:00:00 UTC
FITS_SUFFIXES = (".fits", ".fit", ".fts", ".fits.gz", ".fit.gz", ".fts.gz", ".fits.fz", ".fz")


def _is_fits(path: Path) -> bool:
    return path.name.lower().endswith(FITS_SUFFIXES)


def discover(inputs: list[str]) -> list[Path]:
    """Files, globs and folders (not recursive) -> FITS files, each once."""
    found: list[Path] = []
    for item in inputs:
        path = Path(item)
        if path.is_dir():
            found += sorted(p for p in path.iterdir() if p.is_file() and _is_fits(p))
        elif any(ch in item for ch in "*?["):
            found += sorted(Path(p) for p in glob.glob(item) if _is_fits(Path(p)))
        else:
            found.append(path)
    unique = dict.fromkeys(os.path.abspath(p) for p in found)
    return [Path(p) for p in unique]


@dataclass(frozen=True)
class Member:
    """One file: where it is, when it was taken, and what it is (or why unreadable)."""

    path: Path
    time: float = math.nan  # MJD
    exposure: float = math.nan
    filter: str = ""
    key: tuple = ()
    error: str = ""


@dataclass
class Group:
    """Frames that can share a reference."""

    key: tuple
    members: list[Member] = field(default_factory=list)

    @property
    def label(self) -> str:
        target, band, binning, shape = self.key
        name = target or "field"
        return f"{name} {band or '-'} bin{binning} {shape[1]}x{shape[0]}"


def _mjd(header) -> float:
    """MJD of the exposure's start: DATE-OBS (with TIME-OBS, UT-OBS or UT) first, since
    camera programs write it to the millisecond while MJD-OBS often has 3 decimals (86 s)."""
    seconds = start_time(header)
    if seconds is None and isinstance(header.get("UT-OBS"), str):
        seconds = start_time({"DATE-OBS": header.get("DATE-OBS"), "TIME-OBS": header["UT-OBS"]})
    if seconds is not None:
        return _UNIX_MJD + seconds / 86400.0
    for keyword in ("MJD-OBS", "MJD"):
        if isinstance(header.get(keyword), (int, float)):
            return float(header[keyword])
    if isinstance(header.get("JD"), (int, float)):
        return float(header["JD"]) - 2400000.5
    value = header.get("DATE-OBS")
    if value:
        text = str(value)
        try:
            if len(text) > 19 and text[-5] in "+-" and ":" not in text[-5:]:
                offset = (int(text[-4:-2]) * 60 + int(text[-2:])) * (1 if text[-5] == "+" else -1)
                return Time(text[:-5], format="isot", scale="utc").mjd - offset / 1440.0
            return Time(text, scale="utc").mjd
        except ValueError:
            return math.nan
    return math.nan


def _member(path: Path) -> Member:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", AstropyWarning)
            with fits.open(path) as hdus:
                index = next(
                    i for i, h in enumerate(hdus) if h.is_image and h.header.get("NAXIS", 0) == 2
                )
                header = hdus[index].header
                shape = (int(header["NAXIS2"]), int(header["NAXIS1"]))
    except StopIteration:
        return Member(path, error=f"{path} holds no 2-D image")
    except Exception as error:
        return Member(path, error=f"could not read {path} ({type(error).__name__}: {error})")
    binning = header.get("XBINNING", header.get("BINNING", 1))
    band = str(header.get("FILTER", "") or "").strip()
    target = str(header.get("OBJECT", "") or "").strip()
    exposure = header.get("EXPTIME", header.get("EXPOSURE", math.nan))
    return Member(
        path,
        _mjd(header),
        float(exposure) if exposure is not None else math.nan,
        band,
        (target, band, str(binning), shape),
    )


def group_frames(paths: list[Path]) -> tuple[list[Group], list[Member]]:
    """Read the headers; return groups in order of their first frame, and the unreadable."""
    members = [_member(p) for p in paths]
    bad = [m for m in members if m.error]
    groups: dict[tuple, Group] = {}
    ordered = sorted(
        (m for m in members if not m.error), key=lambda m: (math.isnan(m.time), m.time, str(m.path))
    )
    for member in ordered:
        groups.setdefault(member.key, Group(member.key)).members.append(member)
    return list(groups.values()), bad

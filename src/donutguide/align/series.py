"""Finding the frames of a series, putting them in time order, and sorting out
frames of different fields, filters, binnings or sizes into groups (by the guider's own
rule, `FrameFacts.reference_key`, less the pier side: the measurement takes the half
turn of a meridian flip, so one reference serves the frames of both sides).
"""

from __future__ import annotations

import glob
import json
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from astropy.io import fits
from astropy.utils.exceptions import AstropyWarning

from donutguide.sources.facts import describe_key, frame_facts

__all__ = ["FITS_SUFFIXES", "Group", "Member", "discover", "group_frames"]

_DAY = 86400.0
_MJD_OF_1970 = 40587.0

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
    """One file: where it is, when it was taken, and what it is (or why unreadable).

    ``key`` is its `FrameFacts.reference_key` as text, the pier side left out: the
    frames that share it can share a reference.
    """

    path: Path
    time: float = math.nan  # MJD
    exposure: float = math.nan
    filter: str = ""
    key: str = ""
    error: str = ""


@dataclass
class Group:
    """Frames that can share a reference."""

    key: str
    members: list[Member] = field(default_factory=list)

    @property
    def label(self) -> str:
        """The group's key in words, as the guider says it (`describe_key`)."""
        return describe_key(json.loads(self.key))


def _mjd(start: float | None) -> float:
    """Unix seconds as a modified Julian date (NaN when unknown)."""
    return math.nan if start is None else start / _DAY + _MJD_OF_1970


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
                facts = frame_facts(header)
    except StopIteration:
        return Member(path, error=f"{path} holds no 2-D image")
    except Exception as error:
        return Member(path, error=f"could not read {path} ({type(error).__name__}: {error})")
    exposure = facts.exposure if facts.exposure is not None else math.nan
    key = json.dumps(dict(facts.reference_key(shape), pier_side=""), sort_keys=True)
    return Member(path, _mjd(facts.start), exposure, facts.filter, key)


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

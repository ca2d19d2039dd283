"""A stand-in for the Guide Star Catalogue's ``gsc`` program, for the INDI CCD simulator.

The simulator runs ``gsc -c RA DEC -r RADIUS -m 0 LIMIT -n COUNT`` (degrees, arcmin)
and reads one star a line, 12 fields: id (at most 10 characters), RA, Dec (deg),
position error, magnitude, magnitude error, band, class, plate, origin, distance (a
number), direction. The stars here are
a fixed synthetic sky: each 0.1 x 0.1 deg cell of RA and Dec holds the same stars
whenever it is asked for (its random generator is seeded by the cell), so the field
the camera sees moves only when the telescope does.

Run as ``python gsc_standin.py -c RA DEC -r RADIUS ...``; `install` writes a ``gsc``
that runs it into a folder meant for the server's PATH.
"""

from __future__ import annotations

import math
import os
import random
import stat
import sys
from pathlib import Path

__all__ = ["install", "stars"]

_CELL = 0.1  # deg
_PER_CELL = 6  # stars in each cell (about 600 a square degree)


def stars(ra: float, dec: float, radius_deg: float, limit: float):
    """(id, ra, dec, magnitude) of the sky's stars within ``radius_deg`` of (ra, dec)."""
    found = []
    cos_dec = max(math.cos(math.radians(dec)), 1e-3)
    reach = radius_deg / cos_dec
    for i in range(
        math.floor((dec - radius_deg) / _CELL), math.floor((dec + radius_deg) / _CELL) + 1
    ):
        for j in range(math.floor((ra - reach) / _CELL), math.floor((ra + reach) / _CELL) + 1):
            rng = random.Random(i * 100003 + j)
            for k in range(_PER_CELL):
                star_dec = (i + rng.random()) * _CELL
                star_ra = ((j + rng.random()) * _CELL) % 360.0
                magnitude = 9.0 + 5.0 * rng.random()
                off_ra = ((star_ra - ra + 180.0) % 360.0 - 180.0) * cos_dec
                if magnitude <= limit and math.hypot(off_ra, star_dec - dec) <= radius_deg:
                    found.append(
                        (f"S{abs(i * 7919 + j) % 10**7:07d}{k}", star_ra, star_dec, magnitude)
                    )
    return found


def install(folder: Path) -> Path:
    """Write an executable ``gsc`` into ``folder`` that runs this stand-in."""
    folder.mkdir(parents=True, exist_ok=True)
    program = folder / "gsc"
    program.write_text(f'#!/bin/sh\nexec "{sys.executable}" "{Path(__file__).resolve()}" "$@"\n')
    program.chmod(program.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return program


def _main(argv: list[str]) -> None:
    ra, dec = float(argv[argv.index("-c") + 1]), float(argv[argv.index("-c") + 2])
    radius = float(argv[argv.index("-r") + 1]) / 60.0
    limit = float(argv[argv.index("-m") + 2]) if "-m" in argv else 20.0
    lines = [
        f"{name} {star_ra:.7f} {star_dec:.7f} 0.2 {mag:.2f} 0.2 0 0 SYN0 0 0.0 0"
        for name, star_ra, star_dec, mag in stars(ra, dec, radius, limit)
    ]
    try:
        sys.stdout.write("\n".join(lines) + "\n")
        sys.stdout.flush()
    except BrokenPipeError:
        os._exit(0)


if __name__ == "__main__":
    _main(sys.argv[1:])

"""What `donutguide align` writes: the table, the plot, the aligned frames."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np
from astropy.io import fits
from astropy.table import Table

from donutguide import __version__
from donutguide.align.motion import Similarity
from donutguide.align.resample import aligned_pixels
from donutguide.align.run import Row, motion
from donutguide.align.wcs import move_wcs
from donutguide.errors import InputError
from donutguide.frames import Frame
from donutguide.io import read_frame

__all__ = ["aligned_hdu", "aligned_pixels", "write_aligned", "write_table"]


def write_table(rows: list[Row], path: Path) -> None:
    """One row per frame; the format from the suffix (.ecsv, .csv, .json)."""
    suffix = path.suffix.lower()
    records = [asdict(r) for r in rows]
    if suffix == ".json":
        clean = [
            {
                k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in r.items()
            }
            for r in records
        ]
        path.write_text(json.dumps(clean, indent=1))
        return
    if suffix not in (".ecsv", ".csv"):
        msg = f"cannot write a table to {path}: use a .ecsv, .csv or .json file name"
        raise InputError(msg)
    table = Table(rows=[tuple(r.values()) for r in records], names=list(records[0]))
    for name in ("x", "y", "sigma_x", "sigma_y"):
        table[name].unit = "pix"
    table["rotation"].unit = "deg"
    table["time"].description = "MJD of the start of the exposure"
    table["x"].description = "star motion along columns at the frame centre"
    table["y"].description = "star motion along rows at the frame centre"
    table["rotation"].description = "turn of the stars about the frame centre, +x toward +y"
    table["scale"].description = "star separations over the reference's"
    table.write(path, format="ascii.ecsv" if suffix == ".ecsv" else "ascii.csv", overwrite=True)


def aligned_hdu(frame: Frame, similarity: Similarity) -> fits.PrimaryHDU:
    """The frame moved onto its reference, float32, its WCS moved with it.

    Integer pixels are scaled by the header's BSCALE and BZERO first; checksums
    of the input are removed (they are recomputed when written with
    ``checksum=True``); a HISTORY line says what was done.
    """
    header = fits.Header(frame.header) if frame.header is not None else fits.Header()
    data = frame.data
    if data.dtype.kind in "iu":
        data = data * float(header.get("BSCALE", 1.0)) + float(header.get("BZERO", 0.0))
    moved = aligned_pixels(data, similarity).astype(np.float32)
    for keyword in ("BSCALE", "BZERO", "BLANK", "CHECKSUM", "DATASUM", "ZHECKSUM", "ZDATASUM"):
        header.remove(keyword, ignore_missing=True)
    header = move_wcs(header, similarity)
    header["DG_SHX"] = (-similarity.x, "x shift applied to align (px)")
    header["DG_SHY"] = (-similarity.y, "y shift applied to align (px)")
    header["DG_ROT"] = (-similarity.rotation, "rotation applied to align (deg)")
    header["DG_SCL"] = (1.0 / similarity.scale, "scale applied to align")
    header["DG_METH"] = (
        "fourier" if similarity.is_shift else "spline3",
        "fourier: band-limited shift, zero-padded",
    )
    for line in (
        f"donutguide {__version__}: aligned onto its reference",
        f"undone: star motion ({similarity.x:+.4f}, {similarity.y:+.4f}) px",
        f"undone: rotation {similarity.rotation:+.5f} deg, scale {similarity.scale:.7f}",
        "WCS moved with the pixels; pixels outside the frame set to NaN",
    ):
        header.add_history(line)
    return fits.PrimaryHDU(moved, header=header)


def write_aligned(rows: list[Row], folder: Path, hdu: int | str | None = None) -> int:
    """Write each trusted frame moved onto its reference; return how many were written.

    ``hdu`` is the one the frames were measured from (None: the first with an image).
    """
    folder.mkdir(parents=True, exist_ok=True)
    written = 0
    for row in rows:
        if not row.ok:
            continue
        frame = read_frame(row.file, hdu)
        name = Path(row.file).name.split(".")[0] + "-aligned.fits"
        hdu_out = aligned_hdu(frame, motion(row, frame.data.shape))
        hdu_out.writeto(folder / name, overwrite=True, checksum=True)
        written += 1
    return written

"""What `donutguide align` writes: the table, the plot, the aligned frames."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

import numpy as np
from astropy.io import fits
from astropy.table import Table

from donutguide.align.run import Row
from donutguide.errors import InputError
from donutguide.io import read_frame
from donutguide.measure import shift_image

__all__ = ["write_aligned", "write_plot", "write_table"]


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
    table["time"].description = "MJD of the start of the exposure"
    table["x"].description = "star motion along columns relative to the reference"
    table.write(path, format="ascii.ecsv" if suffix == ".ecsv" else "ascii.csv", overwrite=True)


def write_plot(rows: list[Row], path: Path) -> None:
    """x and y against time, one panel per group; rejected frames marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = sorted({r.group for r in rows})
    figure, axes = plt.subplots(
        len(groups), 1, figsize=(9, 3.2 * len(groups)), squeeze=False, constrained_layout=True
    )
    for axis, group in zip(axes[:, 0], groups, strict=True):
        mine = [r for r in rows if r.group == group]
        t = np.array([r.time for r in mine])
        t = (t - np.nanmin(t)) * 24.0 if np.isfinite(t).any() else np.arange(len(mine))
        for name, colour in (("x", "tab:blue"), ("y", "tab:orange")):
            values = np.array([getattr(r, name) for r in mine])
            good = np.array([r.ok for r in mine])
            axis.plot(t[good], values[good], ".", color=colour, label=name)
            axis.plot(t[~good], values[~good], "x", color="tab:red", ms=5)
        axis.set(title=group, xlabel="hours since the first frame", ylabel="shift (px)")
        axis.grid(alpha=0.3)
        axis.legend(loc="best")
    figure.savefig(path, dpi=100)
    plt.close(figure)


def write_aligned(rows: list[Row], folder: Path) -> int:
    """Each trusted frame moved onto its reference, as float32 FITS with the shift noted."""
    folder.mkdir(parents=True, exist_ok=True)
    written = 0
    for row in rows:
        if not row.ok:
            continue
        frame = read_frame(row.file)
        header = fits.Header(frame.header) if frame.header is not None else fits.Header()
        scale = header.get("BSCALE", 1.0)
        zero = header.get("BZERO", 0.0)
        data = (
            frame.data * float(scale) + float(zero) if frame.data.dtype.kind in "iu" else frame.data
        )
        moved = shift_image(data, -row.x, -row.y).astype(np.float32)
        for keyword in ("BSCALE", "BZERO", "BLANK"):
            header.remove(keyword, ignore_missing=True)
        header["DG_SHX"] = (-row.x, "x shift applied to align (px)")
        header["DG_SHY"] = (-row.y, "y shift applied to align (px)")
        header["DG_METH"] = ("fourier", "donutguide band-limited shift, zero-padded")
        name = Path(row.file).name.split(".")[0] + "-aligned.fits"
        fits.PrimaryHDU(moved, header=header).writeto(folder / name, overwrite=True)
        written += 1
    return written

"""Table 4: the reference in good seeing, comparisons blurred by +20 % ... +125 % FWHM."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter

from donutguide.paper.frames import crop_pair, load
from donutguide.paper.plots import figure
from donutguide.paper.report import Section
from donutguide.reference import Reference

__all__ = ["run"]

_PAPER = ((1.32, 0.18, 0.11, 0), (1.58, 0.18, 0.10, 20), (2.97, 0.18, 0.11, 125))


def run(out: Path, quick: bool, real: Path) -> Section:
    image = load(real, "kepler-ffi/kplr-ffi_ch01_test.fits")
    if image is None:
        return Section("Table 4: changes in seeing", "Kepler FFI frame not found.", ("-",))
    image = np.where(np.isfinite(image), image, np.nanmedian(image))  # blur cannot take NaN
    count = 20 if quick else 200
    fwhm = 1.6  # the Kepler FFI's stars (MANIFEST)
    rng = np.random.default_rng(21)
    rows, residuals = [], []
    for growth in (0, 20, 40, 60, 80, 100, 125):
        wider = fwhm * (1 + growth / 100)
        blur = np.sqrt(max(wider**2 - fwhm**2, 0.0)) / 2.3548
        errors, rejected = [], 0
        for dx, dy in rng.integers(-20, 21, (count, 2)):
            reference, frame = crop_pair(image, int(dx), int(dy), 20)
            frame = gaussian_filter(frame, blur) if blur > 0 else frame
            shift = Reference(reference, max_shift=25).measure(frame)
            if shift.ok:
                errors.append((shift.x - dx, shift.y - dy))
            else:
                rejected += 1
        errors = np.abs(np.array(errors))
        residuals.append(errors.mean(axis=0))
        rows.append(
            (
                f"{wider:.2f}",
                float(errors[:, 0].mean()),
                float(errors[:, 1].mean()),
                growth,
                rejected,
            )
        )
    rows += [(f"paper {f:.2f}", x, y, g, "-") for f, x, y, g in _PAPER]

    def draw(axes):
        growths = [0, 20, 40, 60, 80, 100, 125]
        values = np.array(residuals)
        axes.plot(growths, values[:, 0], "o-", label="x")
        axes.plot(growths, values[:, 1], "s-", label="y")
        axes.set(xlabel="FWHM increase (%)", ylabel="mean |residual| (px)", title="Table 4")
        axes.legend(fontsize=8)

    worst = float(np.max(residuals))
    return Section(
        "Table 4: changes in seeing",
        f"Kepler FFI crop (under-sampled, FWHM 1.6 px) as the reference; comparisons are the "
        f"same frame offset by whole pixels and blurred by a Gaussian to +20 % ... +125 % FWHM "
        f"(as the paper did); {count} shifts within +-20 px at each step.",
        ("FWHM (px)", "mean abs res x", "mean abs res y", "increase %", "refused"),
        rows,
        figure(out / "table4.png", draw),
        [
            "means over the trusted measurements; 'refused' counts the frames the measurement "
            "itself flagged (a dense under-sampled field shifted by up to 20 px)"
        ],
        {"residual < 0.2 px at every seeing": worst < 0.2},
    )

"""Table 1: a real frame shifted by known amounts within +-40 px, measured back."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from donutguide.paper.frames import SOURCES, crop_pair, load
from donutguide.paper.plots import figure
from donutguide.paper.report import Section
from donutguide.reference import Reference

__all__ = ["run"]

_PAPER = {
    "INT WFC": (0.01, 0.00, 6.2),
    "NGTS-P": (0.16, 0.07, 1.3),
    "WHT AG2": (0.01, 0.00, 1.0),
    "NGTS-1": (0.17, 0.12, 2.0),
}


def run(out: Path, quick: bool, real: Path) -> Section:
    count = 20 if quick else 200
    rng = np.random.default_rng(11)
    rows, spreads = [], {}
    for label, psf, name in SOURCES:
        image = load(real, name)
        if image is None:
            rows.append((label, psf, "-", "-", "frame not found", "-", "-"))
            continue
        reach = min(40, min(image.shape) // 5)
        shifts = rng.integers(-reach, reach + 1, (count, 2))
        errors, seconds = [], []
        for dx, dy in shifts:
            reference, frame = crop_pair(image, int(dx), int(dy), reach)
            engine = Reference(reference, max_shift=reach + 5)
            start = time.perf_counter()
            shift = engine.measure(frame)
            seconds.append(time.perf_counter() - start)
            if shift.ok:
                errors.append((shift.x - dx, shift.y - dy))
        errors = np.abs(np.array(errors).reshape(-1, 2))
        spreads[label] = errors
        rows.append(
            (
                label,
                psf,
                float(errors[:, 0].mean()),
                float(errors[:, 1].mean()),
                f"{1e3 * np.median(seconds):.1f}",
                f"+-{reach}",
                count - len(errors),
            )
        )
    rows += [(f"paper: {k}", "", v[0], v[1], f"{v[2]:.1f}", "+-40", "-") for k, v in _PAPER.items()]

    def draw(axes):
        for label, errors in spreads.items():
            axes.hist(np.hypot(errors[:, 0], errors[:, 1]), bins=30, histtype="step", label=label)
        axes.set(
            xlabel="abs residual (px)", ylabel="shifts", title="Table 1 residuals", yscale="log"
        )
        axes.legend(fontsize=8)

    worst = max((max(r[2], r[3]) for r in rows if isinstance(r[2], float)), default=np.nan)
    return Section(
        "Table 1: known shifts of real frames",
        f"Two windows of the same real frame, the second offset by a whole number of pixels "
        f"(exact, no interpolation: the paper used IRAF imshift), {count} random shifts within "
        "+-40 px (less for small frames); mean |residual| per axis and the time per measurement.",
        ("frame", "PSF", "mean abs res x", "mean abs res y", "ms", "shifts", "refused"),
        rows,
        figure(out / "table1.png", draw),
        [
            "whole-pixel shifts of one frame carry no sub-pixel test: that is Table 4's and the "
            "rendered-truth benchmarks' job"
        ],
        {"mean residual < 0.2 px (paper's claim)": worst < 0.2},
    )

"""Table 1: a real frame shifted by known amounts within +-40 px, measured back."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from donutguide.paper import original
from donutguide.paper.frames import SOURCES, crop_pair, load, means
from donutguide.paper.plots import figure
from donutguide.paper.report import Section
from donutguide.reference import Reference

__all__ = ["PAPER", "run"]

# The paper's means over its 200 shifts (section 3 text), and t_calc from its Table 1.
PAPER = {
    "INT WFC": (0.01, 0.01, 6.2),
    "NGTS-P": (0.16, 0.11, 1.3),
    "WHT AG2": (0.006, 0.005, 1.0),
    "NGTS-1": (0.18, 0.11, 2.0),
}


def _measure(image: np.ndarray, shifts: np.ndarray, reach: int, peer: bool) -> dict:
    """Residuals (|measured - applied|) and times of donutguide and, if asked, the original."""
    reference, _ = crop_pair(image, 0, 0, reach)  # the same window for every shift
    engine = Reference(reference, max_shift=reach + 5)
    theirs = original.Original(reference) if peer else None
    ours, seconds, peer_errors, peer_seconds = [], [], [], []
    for dx, dy in shifts:
        _, frame = crop_pair(image, int(dx), int(dy), reach)
        start = time.perf_counter()
        shift = engine.measure(frame)
        seconds.append(time.perf_counter() - start)
        if shift.ok:
            ours.append((shift.x - dx, shift.y - dy))
        if theirs is not None:
            buffer = theirs.prepare(frame)
            start = time.perf_counter()
            x, y = theirs.measure(buffer)
            peer_seconds.append(time.perf_counter() - start)
            peer_errors.append((x - dx, y - dy))
    return {
        "ours": np.abs(np.array(ours).reshape(-1, 2)),
        "seconds": seconds,
        "peer": np.abs(np.array(peer_errors).reshape(-1, 2)),
        "peer_seconds": peer_seconds,
        "settings": theirs.settings.describe() if theirs is not None else "",
    }


def _row(label: str, psf: str, result: dict, reach: int, count: int, peer: bool) -> tuple:
    ours = result["ours"]
    row = (
        label,
        psf,
        *means(ours),
        f"{1e3 * np.median(result['seconds']):.1f}",
        f"+-{reach}",
        count - len(ours),
    )
    if peer:
        theirs = result["peer"]
        row += (
            *means(theirs),
            int(np.sum(theirs.max(axis=1) > 1.0)),
            f"{1e3 * np.median(result['peer_seconds']):.1f}",
        )
    return row


def run(out: Path, quick: bool, real: Path) -> Section:
    count = 10 if quick else 200
    peer = original.available()
    rng = np.random.default_rng(11)
    header = ("frame", "PSF", "mean abs res x", "mean abs res y", "ms", "shifts", "refused")
    if peer:
        header += tuple(f"{original.LABEL} {name}" for name in ("res x", "res y", "> 1 px", "ms"))
    blank = ("-",) * (len(header) - 7)
    rows, spreads, settings = [], {}, []
    for label, psf, name in SOURCES:
        image = load(real, name)
        if image is None:
            rows.append((label, psf, "-", "-", "frame not found", "-", "-", *blank))
            continue
        reach = min(40, min(image.shape) // 5)
        shifts = rng.integers(-reach, reach + 1, (count, 2))
        result = _measure(image, shifts, reach, peer)
        spreads[label] = result["ours"]
        rows.append(_row(label, psf, result, reach, count, peer))
        if peer:
            settings.append(f"{label}: {result['settings']}")
    rows += [
        (f"paper: {k}", "", v[0], v[1], f"{v[2]:.1f}", "+-40", "-", *blank)
        for k, v in PAPER.items()
    ]

    def draw(axes):
        for label, errors in spreads.items():
            axes.hist(np.hypot(errors[:, 0], errors[:, 1]), bins=30, histtype="step", label=label)
        axes.set(
            xlabel="abs residual (px)", ylabel="shifts", title="Table 1 residuals", yscale="log"
        )
        axes.legend(fontsize=8)

    notes = [
        "whole-pixel shifts of one frame carry no sub-pixel test: that is Table 4's and the "
        "rendered-truth benchmarks' job",
        "the paper's rows are its means over all 200 shifts (section 3 text) with t_calc from "
        "its Table 1; its frames (INT, NGTS, WHT) are not public, so ours are other cameras "
        "with similar PSFs",
    ]
    if peer:
        notes.append(
            f"{original.LABEL}: the same windows as arrays, its residuals over every shift (it "
            "flags nothing; '> 1 px' counts its misses by more than a pixel), its correction "
            "turned into star motion; "
            + "; ".join(settings)
            + "; its ms include parsing an in-memory FITS file"
        )
    else:
        notes.append(original.MISSING)
    worst = max((max(means(errors)) for errors in spreads.values()), default=np.nan)
    return Section(
        "Table 1: known shifts of real frames",
        f"Two windows of the same real frame, the second offset by a whole number of pixels "
        f"(exact, no interpolation: the paper used IRAF imshift), {count} random shifts within "
        "+-40 px (less for small frames); each window is the frame less the reach at every "
        "edge, so a 40 px shift of the 200 px Kepler FFI leaves only 2/3 of its 120 px window "
        "in common (the paper's frames were 1-2k px); mean |residual| per axis and the time "
        "per measurement.",
        header,
        rows,
        figure(out / "table1.png", draw),
        notes,
        {"mean residual < 0.2 px (paper's claim)": worst < 0.2},
    )

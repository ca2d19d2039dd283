"""Table 4: the reference in good seeing, comparisons blurred by +20 % ... +125 % FWHM."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter

from donutguide.paper import original
from donutguide.paper.frames import crop_pair, load, means
from donutguide.paper.plots import figure
from donutguide.paper.report import Section
from donutguide.reference import Reference

__all__ = ["GROWTHS", "PAPER", "run"]

GROWTHS = (0, 20, 35, 50, 65, 80, 95, 110, 125)  # % increase in FWHM, the paper's Table 4
# The paper's Table 4 (NGTS-1): FWHM (px), mean |residual| x, y, at each growth above.
PAPER = (
    (1.32, 0.18, 0.11),
    (1.58, 0.18, 0.10),
    (1.78, 0.18, 0.10),
    (1.98, 0.19, 0.10),
    (2.18, 0.20, 0.09),
    (2.37, 0.20, 0.09),
    (2.58, 0.21, 0.09),
    (2.78, 0.22, 0.09),
    (2.98, 0.23, 0.09),
)


def _residuals(image, blur, shifts, engines, theirs) -> tuple[list, list[int], np.ndarray]:
    """|measured - applied| of each donutguide engine's trusted answers and its refusals,
    and of the original's answers (``theirs``, or None)."""
    ours, peers, rejected = [[] for _ in engines], [], [0] * len(engines)
    blurred = gaussian_filter(image, blur) if blur > 0 else image  # the sky, then the window
    for dx, dy in shifts:
        _, frame = crop_pair(blurred, int(dx), int(dy), 20)
        for index, engine in enumerate(engines):
            shift = engine.measure(frame)
            if shift.ok:
                ours[index].append((shift.x - dx, shift.y - dy))
            else:
                rejected[index] += 1
        if theirs is not None:
            x, y = theirs.measure(frame)
            peers.append((x - dx, y - dy))
    trusted = [np.abs(np.array(values).reshape(-1, 2)) for values in ours]
    return trusted, rejected, np.abs(np.array(peers).reshape(-1, 2))


def run(out: Path, quick: bool, real: Path) -> Section:
    image = load(real, "kepler-ffi/kplr-ffi_ch01_test.fits")
    if image is None:
        return Section("Table 4: changes in seeing", "Kepler FFI frame not found.", ("-",))
    image = np.where(np.isfinite(image), image, np.nanmedian(image))  # blur cannot take NaN
    count = 20 if quick else 200
    peer = original.available()
    reference, _ = crop_pair(image, 0, 0, 20)  # the same window for every shift and seeing
    settings = original.settings_for(reference.shape)
    # with the original's border, and with none
    engines = [Reference(reference, max_shift=25, border=b) for b in (settings.border, 0)]
    theirs_engine = original.Original(reference) if peer else None
    fwhm = 1.6  # the Kepler FFI's stars (MANIFEST)
    rng = np.random.default_rng(21)
    header = (
        "FWHM (px)",
        "increase %",
        "mean abs res x",
        "mean abs res y",
        "refused",
        "no border: res x",
        "no border: res y",
        "no border: refused",
    )
    if peer:
        header += tuple(f"{original.LABEL} {name}" for name in ("res x", "res y", "> 1 px"))
    header += ("paper FWHM", "paper res x", "paper res y")
    shifts = rng.integers(-20, 21, (count, 2))  # the same shifts at every seeing, as the paper
    rows, residuals = [], []
    for growth, paper in zip(GROWTHS, PAPER, strict=True):
        wider = fwhm * (1 + growth / 100)
        blur = np.sqrt(max(wider**2 - fwhm**2, 0.0)) / 2.3548
        ours, rejected, theirs = _residuals(image, blur, shifts, engines, theirs_engine)
        residuals.append((*means(ours[0]), *(means(theirs) if peer else ())))
        row = (f"{wider:.2f}", growth, *means(ours[0]), rejected[0], *means(ours[1]), rejected[1])
        if peer:
            row += (*means(theirs), int(np.sum(theirs.max(axis=1) > 1.0)))
        rows.append((*row, f"{paper[0]:.2f}", paper[1], paper[2]))

    def draw(axes):
        values, paper = np.array(residuals), np.array(PAPER)
        axes.plot(GROWTHS, values[:, 0], "o-", label="donutguide x")
        axes.plot(GROWTHS, values[:, 1], "s-", label="donutguide y")
        if peer:
            axes.plot(GROWTHS, values[:, 2], "o--", label=f"{original.LABEL} x")
            axes.plot(GROWTHS, values[:, 3], "s--", label=f"{original.LABEL} y")
        axes.plot(GROWTHS, paper[:, 1], "k^:", label="paper x (NGTS-1)")
        axes.plot(GROWTHS, paper[:, 2], "kv:", label="paper y (NGTS-1)")
        axes.set(xlabel="FWHM increase (%)", ylabel="mean |residual| (px)", title="Table 4")
        axes.legend(fontsize=8)

    notes = [
        "means over the trusted measurements; 'refused' counts the frames the measurement "
        "itself flagged (a dense under-sampled field shifted by up to 20 px)",
        f"donutguide ignores the same {settings.border} px border as the original (its settings "
        "scaled to the window): shifts of up to 20 px in a 160 px window move an eighth of "
        "it in or out, here a saturated star far brighter than any the reference holds, "
        "which outweighs the rest of the field in the projections; without a border "
        "('no border' columns) donutguide finds the first answer does not line up and "
        "measures the frame again without a band at its edges, trusting the second answer "
        "only if it lines up clearly; the rest are refused",
        "the residuals of both programs grow with the blur: the stars that cross the edges "
        "of the window are blurred across them in the frame, not in the reference (the "
        "frame is the blurred sky cut to the window, as seeing would make it)",
        "the paper's NGTS-1 frames are not public: its numbers are for a different "
        "under-sampled field (FWHM 1.32 px) shifted within +-40 px",
    ]
    if peer:
        notes.append(
            f"{original.LABEL}: the same blurred windows, every shift counted ('> 1 px': its "
            "misses by more than a pixel), "
            f"{settings.describe()}"
        )
    else:
        notes.append(original.MISSING)
    ours_worst = float(np.max(np.array(residuals)[:, :2]))
    within = all(r[0] <= p[1] and r[1] <= p[2] for r, p in zip(residuals, PAPER, strict=True))
    return Section(
        "Table 4: changes in seeing",
        f"Kepler FFI crop (under-sampled, FWHM 1.6 px) as the reference; comparisons are the "
        f"same frame offset by whole pixels and blurred by a Gaussian to +20 % ... +125 % FWHM "
        f"(the paper's eight steps); the same {count} shifts within +-20 px at each step.",
        header,
        rows,
        figure(out / "table4.png", draw),
        notes,
        {
            "residual < 0.2 px at every seeing": ours_worst < 0.2,
            "residual within the paper's at every seeing": within,
        },
    )

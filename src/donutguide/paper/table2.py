"""Table 2: a real series measured against its first frame, corrected, and measured again."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from donutguide.align.run import shift_image
from donutguide.io import read_frame
from donutguide.paper.plots import figure
from donutguide.paper.report import Section
from donutguide.reference import Reference

__all__ = ["run"]

SERIES = (
    ("MicroObservatory", "microobservatory-hatp32", "*.FITS.gz"),
    ("NITES", "nites-donuts", "*.fit"),
)


def run(out: Path, quick: bool, real: Path) -> Section:
    rows, curves = [], {}
    for label, folder, pattern in SERIES:
        paths = sorted((real / folder).glob(pattern))
        if not paths:
            rows.append((label, "-", "-", "-", "series not found"))
            continue
        paths = paths[: 12 if quick else 60]
        first = read_frame(paths[0]).data.astype(np.float64)
        reference = Reference(first)
        measured, residual = [], []
        for path in paths[1:]:
            data = read_frame(path).data.astype(np.float64)
            shift = reference.measure(data)
            if not shift.ok:
                continue
            again = reference.measure(shift_image(data, -shift.x, -shift.y))
            measured.append((shift.x, shift.y))
            residual.append((again.x, again.y))
        measured, residual = np.array(measured), np.abs(np.array(residual))
        curves[label] = residual
        rows.append(
            (
                label,
                len(residual),
                float(np.abs(measured).mean()),
                float(residual[:, 0].mean()),
                float(residual[:, 1].mean()),
            )
        )
    rows += [
        ("paper: NGTS-1 (worst)", 10, 0.2, 0.06, 0.08),
        ("paper: INT WFC", 10, 3.0, 0.01, 0.01),
    ]

    def draw(axes):
        for label, values in curves.items():
            axes.plot(values[:, 0], "o-", ms=3, label=f"{label} x")
            axes.plot(values[:, 1], "s-", ms=3, label=f"{label} y")
        axes.set(xlabel="frame", ylabel="abs residual after correction (px)", title="Table 2")
        axes.legend(fontsize=8)

    worst = max(
        (
            max(r[3], r[4])
            for r in rows
            if isinstance(r[3], float) and not str(r[0]).startswith("paper")
        ),
        default=np.nan,
    )
    return Section(
        "Table 2: a real series, corrected and re-measured",
        "Each frame of a real series is measured against the first, moved back by the measured "
        "shift (a band-limited shift, as `donutguide align --write-aligned` does) and measured "
        "again: the residual is what guiding on that frame would have left.",
        ("series", "frames", "mean abs shift", "mean abs res x", "mean abs res y"),
        rows,
        figure(out / "table2.png", draw),
        [],
        {"residual < 0.05 px": worst < 0.05},
    )

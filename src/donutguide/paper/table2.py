"""Table 2: a real series measured against its first frame, corrected, and measured again."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from donutguide.io import read_frame
from donutguide.measure import shift_image
from donutguide.paper import original
from donutguide.paper.frames import means
from donutguide.paper.plots import figure
from donutguide.paper.report import Section
from donutguide.reference import Reference

__all__ = ["PAPER", "RIGID", "run"]

SERIES = (
    ("MicroObservatory", "microobservatory-hatp32", "*.FITS.gz"),
    ("NITES", "nites-donuts", "*.fit"),
)
RIGID = 0.05  # px at the corners: a field turned less than this is taken as rigid
# The paper's mean residuals over each complete series (section 3 text): frames, x, y.
PAPER = {
    "INT WFC": (167, 0.02, 0.01),
    "NGTS-P": (150, 0.12, 0.08),
    "WHT AG2": ("-", 0.002, 0.006),
    "NGTS-1": (600, 0.09, 0.08),
}


def _read(path: Path) -> np.ndarray:
    return read_frame(path).data.astype(np.float64)


def _shift_back(paths: list[Path], measure: Callable) -> tuple[np.ndarray, np.ndarray]:
    """Shifts of each frame against the first, and what is left after moving it back."""
    measured, residual = [], []
    for path in paths[1:]:
        data = _read(path)
        x, y = measure(data)
        if not (np.isfinite(x) and np.isfinite(y)):
            continue
        again = measure(shift_image(data, -x, -y))
        measured.append((x, y))
        residual.append(again)
    return np.abs(np.array(measured).reshape(-1, 2)), np.abs(np.array(residual).reshape(-1, 2))


def _rotation(first: np.ndarray, last: np.ndarray) -> float:
    """How far the field turned from ``first`` to ``last``: radians, from +x toward +y.

    The turn of one similarity fitted to every star's pixels (the engine's pixel
    refinement, whatever the default): 0 when it is not told apart from none, nan
    when the frame cannot be measured. (The shifts of the frame's halves, compared,
    read a turn from two subsets of the stars; on a field whose stars do not move
    quite as one, NITES's by ~0.1 px between quadrants, that difference reads a turn
    that the stars' own fit does not show.)
    """
    shift = Reference(first, refine="pixels").measure(last)
    return math.radians(shift.rotation) if shift.ok else math.nan


def _corner(angle: float, shape: tuple[int, int]) -> float:
    """Pixels a turn by ``angle`` moves the frame's corners, about its centre."""
    return abs(angle) * 0.5 * float(np.hypot(*shape))


def _ours(reference: Reference) -> Callable:
    def measure(data):
        shift = reference.measure(data)
        return (shift.x, shift.y) if shift.ok else (np.nan, np.nan)

    return measure


def run(out: Path, quick: bool, real: Path) -> Section:
    peer = original.available()
    header = (
        "series",
        "frames",
        "mean abs shift",
        "mean abs res x",
        "mean abs res y",
        "field turned (deg)",
        "at the corners (px)",
    )
    if peer:
        header += (f"{original.LABEL} frames", f"{original.LABEL} res x", f"{original.LABEL} res y")
    blank = ("-",) * (len(header) - 7)
    rows, curves, settings, corners = [], {}, [], {}
    for label, folder, pattern in SERIES:
        paths = sorted((real / folder).glob(pattern))
        if not paths:
            rows.append((label, "-", "-", "-", "series not found", "-", "-", *blank))
            continue
        paths = paths[: 12 if quick else 60]
        first = _read(paths[0])
        measured, residual = _shift_back(paths, _ours(Reference(first)))
        curves[label] = residual
        angle = _rotation(first, _read(paths[-1]))
        corners[label] = _corner(angle, first.shape)
        row = (
            label,
            len(residual),
            float(np.mean(means(measured))),
            *means(residual),
            float(np.degrees(angle)),
            corners[label],
        )
        if peer:
            theirs = original.Original(first)
            _, left = _shift_back(paths, theirs.measure)
            row += (len(left), *means(left))
            settings.append(f"{label}: {theirs.settings.describe()}")
        rows.append(row)
    rows += [(f"paper: {k}", v[0], "-", v[1], v[2], "-", "-", *blank) for k, v in PAPER.items()]

    def draw(axes):
        for label, values in curves.items():
            axes.plot(values[:, 0], "o-", ms=3, label=f"{label} x")
            axes.plot(values[:, 1], "s-", ms=3, label=f"{label} y")
        axes.set(xlabel="frame", ylabel="abs residual after correction (px)", title="Table 2")
        axes.legend(fontsize=8)

    notes = [
        "the paper's rows are its means over each complete series (section 3 text)",
        "where the field turned (the last two columns: the turn of the last frame against "
        "the first, fitted to every star's pixels, and how far it moves the corners) no single "
        "shift fits every star: the projections alone measure the stars both frames share, a set "
        "that changes once the frame is moved back, so there a turning field re-measures further "
        "from zero than a rigid one; the pixel refinement measures the motion at the frame "
        "centre and the turn apart ("
        + "; ".join(
            f"{label}: {max(means(curves[label])):.3f} px, turned {corners[label]:.2f} px at "
            "the corners"
            for label in curves
        )
        + "). No truth is known for either series",
    ]
    if peer:
        notes.append(
            f"{original.LABEL}: the same frames as arrays, each moved back by its own measured "
            "shift (the same band-limited shift) and measured again by it; " + "; ".join(settings)
        )
    else:
        notes.append(original.MISSING)
    rigid = [means(curves[k]) for k, corner in corners.items() if corner < RIGID]
    worst_x, worst_y = (max(v[i] for v in PAPER.values()) for i in (1, 2))
    within = bool(curves) and all(
        means(v)[0] <= worst_x and means(v)[1] <= worst_y for v in curves.values()
    )
    checks = {
        f"residual within the paper's worst series ({worst_x} / {worst_y} px)": within,
        # no rigid series at all (none found, or every turn unmeasured) fails, not vanishes
        f"residual < 0.05 px where the field turned < {RIGID} px at the corners": bool(rigid)
        and max(max(m) for m in rigid) < 0.05,
    }
    return Section(
        "Table 2: a real series, corrected and re-measured",
        "Each frame of a real series is measured against the first, moved back by the measured "
        "shift at the frame centre (a band-limited shift: the guider's correction, which leaves "
        "any turn) and measured again: the residual is what guiding on that frame would have "
        "left.",
        header,
        rows,
        figure(out / "table2.png", draw),
        notes,
        checks,
    )

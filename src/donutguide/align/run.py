"""Measuring every frame of a group against its reference, on several cores."""

from __future__ import annotations

import math
import os
import signal
import warnings
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from donutguide.align.motion import Similarity
from donutguide.align.resample import aligned_pixels
from donutguide.align.series import Group, Member
from donutguide.errors import InputError
from donutguide.io import read_frame
from donutguide.measure.shift import frame_centre
from donutguide.reference import Reference

__all__ = ["Row", "align_group", "motion", "stacked_reference"]

_worker: dict = {}  # per worker process: the group's Reference, built once


@dataclass(frozen=True)
class Row:
    """One line of the output table.

    ``x``, ``y`` are the star motion at the frame's centre ((width − 1)/2, (height − 1)/2),
    ``rotation`` (degrees, from +x toward +y) and ``scale`` the turn and change of scale
    about it, whatever window was measured (see `donutguide.Shift`); `motion` turns a
    row back into the map. Every number is NaN for a file that could not be measured.
    """

    file: str
    group: str
    time: float
    exposure: float
    filter: str
    x: float = math.nan
    y: float = math.nan
    ok: bool = False
    reason: str = ""
    sigma_x: float = math.nan
    sigma_y: float = math.nan
    flux_ratio: float = math.nan
    similarity: float = math.nan
    rotation: float = math.nan
    scale: float = math.nan


def motion(row: Row, shape: tuple[int, int]) -> Similarity:
    """The map a trusted row measured: reference pixels to a frame of ``shape``."""
    return Similarity(row.x, row.y, row.rotation, row.scale, frame_centre(shape))


def stacked_reference(members: list[Member], count: int, options: dict) -> np.ndarray:
    """Median of the first ``count`` frames, each moved onto the first (turn and scale too)."""
    hdu = options.get("hdu")
    first = read_frame(members[0].path, hdu).data.astype(float)
    reference = Reference(first, **options)
    stack = [first]
    for member in members[1:count]:
        data = read_frame(member.path, hdu).data
        shift = reference.measure(data)
        if shift.ok:
            moved = Similarity.from_shift(shift, frame_centre(data.shape))
            stack.append(aligned_pixels(data, moved))
    with warnings.catch_warnings():  # where the first frame itself has no value
        warnings.filterwarnings("ignore", "All-NaN slice", RuntimeWarning)
        return np.nanmedian(np.stack(stack), axis=0)


def _start(image: np.ndarray, options: dict) -> None:
    _worker["reference"] = Reference(image, **options)


def _measure(member: Member, label: str) -> Row:
    base = {
        "file": str(member.path),
        "group": label,
        "time": member.time,
        "exposure": member.exposure,
        "filter": member.filter,
    }
    reference = _worker["reference"]
    try:
        shift = reference.measure(member.path)
    except InputError as error:
        return Row(**base, reason=str(error))
    return Row(
        **base,
        x=shift.x,
        y=shift.y,
        ok=shift.ok,
        reason=shift.reason,
        sigma_x=shift.sigma_x,
        sigma_y=shift.sigma_y,
        flux_ratio=shift.flux_ratio,
        similarity=shift.similarity,
        rotation=shift.rotation,
        scale=shift.scale,
    )


def _start_worker(image: np.ndarray, options: dict) -> None:
    """A pool process: Ctrl-C is the parent's to handle (it stops the run and keeps its rows)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _start(image, options)


def align_group(
    group: Group,
    reference: np.ndarray,
    options: dict,
    *,
    jobs: int | None = None,
    progress: Callable[[Row], None] = lambda row: None,
) -> list[Row]:
    """Measure every member of ``group`` against ``reference``; rows in time order.

    ``progress`` is called with each row as it is measured, so that a caller stopped
    part way (Ctrl-C) still holds the rows measured before.
    """
    jobs = jobs or os.cpu_count() or 1
    rows = []
    if jobs == 1 or len(group.members) < 4:
        _start(reference, options)
        for member in group.members:
            rows.append(_measure(member, group.label))
            progress(rows[-1])
        return rows
    pool = ProcessPoolExecutor(jobs, initializer=_start_worker, initargs=(reference, options))
    try:
        labels = [group.label] * len(group.members)
        for row in pool.map(_measure, group.members, labels, chunksize=4):
            rows.append(row)
            progress(row)
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    return rows

"""The SQLite guide log exported as PHD2's guide log (see `phd2_log`).

One section per guiding period: a run of the guider, cut where it took a new
reference (a new field or pointing, as a PHD2 user stops, slews and starts
again), with the calibration it guided that field with. Trusted frames are
rows with their pulses, refused and unreadable frames are ``DROP`` rows, the
run's events are ``INFO:`` lines.
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

from donutguide.errors import InputError
from donutguide.guide.calibration import Calibration
from donutguide.guide.phd2_log import (
    STAR_ERROR,
    STAR_LOWSNR,
    GuideLogWriter,
    Section,
    StepRow,
    axes_of,
)
from donutguide.guide.store import Store

__all__ = ["DEC_MODES", "export_phd2", "section_of"]

DEC_MODES = {"both": "Auto", "north": "North", "south": "South", "off": "Off"}
_SIMULATED = 1e8  # frame times below this count from the start of a simulated night


def section_of(
    started: float, calibration: Calibration, settings: dict, exposure: float, **given
) -> Section:
    """The header of a guiding period from the run's settings and the calibration in use."""
    optics = {**settings.get("optics", {}), **{k: v for k, v in given.items() if v is not None}}
    if optics.get("plate_scale") is None:
        msg = "the run does not record its plate scale: give it (--plate-scale, arcsec per pixel)"
        raise InputError(msg)
    control = settings.get("control", {})
    longest = float(control.get("max_pulse_ms", 0.0))
    return Section(
        started=started,
        axes=axes_of(calibration),
        plate_scale=float(optics["plate_scale"]),
        focal_length=float(optics.get("focal_length") or 0.0),
        exposure_ms=exposure * 1000.0,
        declination=calibration.declination,
        pier_side=calibration.pier_side,
        binning=calibration.binning,
        mount=str(optics.get("mount") or "donutguide"),
        camera=str(optics.get("camera") or "science camera"),
        min_move_ms=float(control.get("deadband_ms", 0.0)),
        max_ms=(longest, longest),
        dec_mode=DEC_MODES.get(control.get("dec_guiding", "both"), "Auto"),
        search_region=float(settings.get("max_shift") or 0.0),
    )


def _calibration(data: dict) -> Calibration:
    """A logged calibration (logs of old runs say neither declination nor pier side)."""
    return Calibration.from_dict({"declination": 0.0, "pier_side": "unknown", **data})


def _periods(store: Store, run: int, base: Calibration, frames: list) -> list[tuple]:
    """(calibration, frames) for each stretch of the run guided on one reference.

    The guider takes a new reference only for a new field, filter, binning, size
    or pier side: where a PHD2 user stops, slews and starts guiding again.
    """
    changes = [
        (row["t"], _calibration(json.loads(row["calibration"])))
        for row in store.rows("pointings", run)
        if row["t"] is not None
    ]
    periods: list[tuple] = []
    reference = None
    for frame in frames:
        new = frame["reference"] is not None and frame["reference"] != reference
        if new or not periods:
            reference = frame["reference"] or reference
            before = [c for t, c in changes if t <= frame["t_start"]]
            periods.append((before[-1] if before else base, []))
        periods[-1][1].append(frame)
    return periods


def _step(number: int, at: float, frame, pulses: dict, axes) -> StepRow:
    """A trusted frame's row: its distance from the lock in effect (``dx``, ``dy`` as the
    guider measured it; a log older than them: the shift, the lock the reference's)."""
    sent = {axis: (float(p["sent_ms"] or 0.0), p["direction"]) for axis, p in pulses.items()}
    dx, dy = _column(frame, "dx"), _column(frame, "dy")
    if dx is None or dy is None:
        dx, dy = frame["x"], frame["y"]
    return axes.row(number, at, dx, dy, sent)


def _column(frame, name: str):
    """A frame row's ``name``, None where the log is older than the column."""
    return frame[name] if name in frame.keys() else None


def _drop_code(frame) -> int:
    """PHD2's error code of a frame not used: no measurement at all, or one not trusted
    (a refused frame whose shift was not a number has no x either, but was measured)."""
    measured = _column(frame, "used") is not None or frame["x"] is not None
    return STAR_LOWSNR if measured else STAR_ERROR


def _write_period(writer, section, frames, events, pulses, epoch) -> int:
    """One section: its rows in time order, the events among them as INFO lines."""
    writer.begin(section)
    pending = list(events)
    number = 0
    for frame in frames:
        when = frame["t_start"] + epoch
        while pending and pending[0][0] <= when:
            writer.info(pending.pop(0)[1])
        if frame["reason"] == "reference" and frame["x"] is None:
            continue  # the reference frame itself: nothing measured
        number += 1
        at = when - section.started
        if not frame["ok"] or frame["x"] is None:
            code = _drop_code(frame)
            words = "shift not trusted" if code == STAR_LOWSNR else "frame not measured"
            writer.drop(number, at, frame["reason"] or words, code)
        else:
            writer.step(_step(number, at, frame, pulses.get(frame["id"], {}), section.axes))
    for _, text in pending:
        writer.info(text)
    last = frames[-1]
    writer.end(last["t_start"] + epoch + (last["exposure"] or 0.0))
    return number


def export_phd2(
    store: Store,
    path: str | Path,
    *,
    plate_scale: float | None = None,
    focal_length: float | None = None,
) -> int:
    """Write every run of ``store`` as a PHD2 guide log; return the frame rows written.

    ``plate_scale`` (arcsec/px) and ``focal_length`` (mm) replace what the run
    recorded; the plate scale is needed when the run did not record it.
    """
    pulses: dict = {}
    for row in store.rows("corrections"):
        pulses.setdefault(row["frame"], {})[row["axis"]] = row
    runs = store.rows("runs")
    written, closed = 0, time.time()
    with open(path, "w", encoding="utf-8") as stream:
        writer = GuideLogWriter(stream)
        writer.open(runs[0]["started"] if runs else closed)
        for run in runs:
            frames = [f for f in store.rows("frames", run["id"]) if f["t_start"] is not None]
            if not frames:
                continue
            settings = json.loads(run["settings"])
            base = _calibration(settings["calibration"])
            epoch = run["started"] if frames[0]["t_start"] < _SIMULATED else 0.0
            events = [
                (e["t"] + (epoch if e["t"] < _SIMULATED else 0.0), e["message"])
                for e in store.rows("events", run["id"])
                if e["t"] is not None
            ]
            periods = _periods(store, run["id"], base, frames)
            starts = [stretch[0]["t_start"] + epoch for _, stretch in periods]
            for k, (calibration, stretch) in enumerate(periods):
                following = starts[k + 1] if k + 1 < len(starts) else float("inf")
                exposures = [f["exposure"] for f in stretch if f["exposure"]]
                section = section_of(
                    starts[k],
                    calibration,
                    settings,
                    statistics.median(exposures) if exposures else 0.0,
                    plate_scale=plate_scale,
                    focal_length=focal_length,
                )
                mine = [e for e in events if (k == 0 or starts[k] <= e[0]) and e[0] < following]
                written += _write_period(writer, section, stretch, mine, pulses, epoch)
                closed = stretch[-1]["t_start"] + epoch + (stretch[-1]["exposure"] or 0.0)
        writer.close(closed)
    return written

"""Export of the guide log in PHD2's guide-log text format, for its log viewers."""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path

import numpy as np

from donutguide.guide.store import Store

__all__ = ["export_phd2"]

_COLUMNS = (
    "Frame,Time,mount,dx,dy,RARawDistance,DECRawDistance,RAGuideDistance,DECGuideDistance,"
    "RADuration,RADirection,DECDuration,DECDirection,XStep,YStep,StarMass,SNR,ErrorCode"
)


def _stamp(seconds: float) -> str:
    return dt.datetime.fromtimestamp(seconds, tz=dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S")


def export_phd2(store: Store, path: str | Path, plate_scale: float = 1.0) -> int:
    """Write every run of ``store`` as a PHD2 guide log; return the frames written."""
    lines = [
        f"PHD2 version 2.6.13 (donutguide export), Log version 2.5. Log enabled at "
        f"{_stamp(dt.datetime.now(tz=dt.timezone.utc).timestamp())}",
        "",
    ]
    written = 0
    corrections = {}
    for row in store.rows("corrections"):
        corrections.setdefault(row["frame"], {})[row["axis"]] = row
    for run in store.rows("runs"):
        settings = json.loads(run["settings"])
        lines += [
            f"Guiding Begins at {_stamp(run['started'])}",
            f"Pixel scale = {plate_scale:.2f} arc-sec/px, Binning = 1",
            f"Mount = donutguide, calibration = {settings.get('calibration', {}).get('matrix')}",
            _COLUMNS,
        ]
        matrix = np.array(settings.get("calibration", {}).get("matrix", np.eye(2)), dtype=float)
        lengths = np.linalg.norm(matrix, axis=0)  # px per ms along RA and Dec
        first = None
        for number, frame in enumerate(store.rows("frames", run["id"]), start=1):
            if frame["x"] is None:
                continue
            first = frame["t_start"] if first is None else first
            pulses = corrections.get(frame["id"], {})
            raw = np.linalg.solve(matrix, [frame["x"], frame["y"]]) * lengths
            fields = [
                str(number),
                f"{frame['t_start'] - first:.3f}",
                '"Mount"',
                f"{frame['x']:.3f}",
                f"{frame['y']:.3f}",
                f"{raw[0]:.3f}",
                f"{raw[1]:.3f}",
            ]
            for k, axis in enumerate(("ra", "dec")):
                pulse = pulses.get(axis)
                guide = pulse["requested_ms"] * lengths[k] if pulse else 0.0
                fields.append(f"{guide:.3f}")
            for axis in ("ra", "dec"):
                pulse = pulses.get(axis)
                fields += [
                    f"{pulse['applied_ms']:.0f}" if pulse else "0",
                    pulse["direction"] if pulse else "",
                ]
            error = "0" if frame["ok"] else f'1,"{frame["reason"]}"'
            fields += ["", "", "0", "0", error]
            lines.append(",".join(fields))
            written += 1
        lines += [f"Guiding Ends at {_stamp(run['started'])}", ""]
    Path(path).write_text("\n".join(lines) + "\n")
    return written

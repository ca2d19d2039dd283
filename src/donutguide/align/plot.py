"""The plot of a series' shifts: x and y against time with their σ bars, and the turn and
change of scale of the field in a panel of its own when the field turned."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_figure", "time_axis", "write_plot"]

_UNITS = ((120.0, 1.0, "seconds"), (2 * 3600.0, 60.0, "minutes"), (np.inf, 3600.0, "hours"))


def time_axis(days: np.ndarray) -> tuple[np.ndarray, str]:
    """Times (days, as the table keeps them) since the first frame, in the unit that
    suits their span (seconds up to 2 min, minutes up to 2 h, then hours), and its
    label; frame numbers where no time is known."""
    if not np.isfinite(days).any():
        return np.arange(len(days), dtype=float), "frame number"
    seconds = (days - np.nanmin(days)) * 86400.0
    span = float(np.nanmax(seconds))
    per, unit = next((per, unit) for most, per, unit in _UNITS if span <= most)
    return seconds / per, f"{unit} since the first frame"


def _turned(rows) -> bool:
    turn = np.array([r.rotation for r in rows if r.ok], dtype=float)
    scale = np.array([r.scale for r in rows if r.ok], dtype=float)
    return bool(np.any(np.nan_to_num(turn) != 0) or np.any(np.nan_to_num(scale, nan=1.0) != 1))


def _shifts(axis, rows, t, label) -> None:
    good = np.array([r.ok for r in rows])
    for name, colour in (("x", "tab:blue"), ("y", "tab:orange")):
        values = np.array([getattr(r, name) for r in rows], dtype=float)
        sigma = np.array([getattr(r, f"sigma_{name}") for r in rows], dtype=float)
        axis.errorbar(t[good], values[good], yerr=np.nan_to_num(sigma[good]), fmt=".",
                      color=colour, ecolor=colour, elinewidth=0.8, capsize=2,
                      label=f"{name} (bars: ±1σ)")  # fmt: skip
        if (~good).any():
            axis.plot(t[~good], values[~good], "x", color="tab:red", ms=5)
    if (~good).any():
        axis.plot([], [], "x", color="tab:red", label="not trusted")
    axis.set(xlabel=label, ylabel="star motion (px)")
    axis.grid(alpha=0.3)
    axis.legend(loc="best")


def _turn(axis, rows, t, label) -> None:
    good = np.array([r.ok for r in rows])
    rotation = np.array([r.rotation for r in rows], dtype=float)
    ppm = (np.array([r.scale for r in rows], dtype=float) - 1.0) * 1e6
    # a turn near ±180° (after a meridian flip) is drawn as one run, not a zigzag of ±360°
    drawn = np.degrees(np.unwrap(np.radians(rotation[good])))
    axis.plot(t[good], drawn, ".-", color="tab:green", label="rotation (°)")
    axis.set(xlabel=label, ylabel="rotation (° from +x toward +y)")
    axis.grid(alpha=0.3)
    twin = axis.twinx()
    twin.plot(t[good], ppm[good], ".-", color="tab:purple", label="scale − 1 (ppm)")
    twin.set_ylabel("scale − 1 (ppm)")
    lines = axis.get_lines() + twin.get_lines()
    axis.legend(lines, [line.get_label() for line in lines], loc="best")


def write_plot(rows, path: Path) -> None:
    """Write `figure` of ``rows`` as a PNG at ``path``."""
    import matplotlib.pyplot as plt

    figure = plot_figure(rows)
    figure.savefig(path, dpi=100)
    plt.close(figure)


def plot_figure(rows):
    """x and y against time with σ bars, one panel per group (rejected frames marked),
    and beneath a group whose field turned, its rotation and scale (a matplotlib Figure)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = sorted({r.group for r in rows})
    panels = [(g, kind) for g in groups for kind in ("shift", "turn")
              if kind == "shift" or _turned([r for r in rows if r.group == g])]  # fmt: skip
    figure, axes = plt.subplots(
        len(panels), 1, figsize=(9, 3.2 * len(panels)), squeeze=False, constrained_layout=True
    )
    for axis, (group, kind) in zip(axes[:, 0], panels, strict=True):
        mine = [r for r in rows if r.group == group]
        t, label = time_axis(np.array([r.time for r in mine], dtype=float))
        if kind == "shift":
            _shifts(axis, mine, t, label)
            axis.set_title(group)
        else:
            _turn(axis, mine, t, label)
            axis.set_title(f"{group}: the field turned")
    return figure

"""align --plot: σ bars, a rotation and scale panel where the field turned, a time unit
that suits the series."""

from __future__ import annotations

import math
from dataclasses import replace

import matplotlib.pyplot as plt
import numpy as np
import pytest

from donutguide.align.plot import plot_figure, time_axis
from donutguide.align.run import Row

DAY = 86400.0


@pytest.mark.parametrize(
    ("span_s", "unit", "last"),
    [(23.0, "seconds", 23.0), (1800.0, "minutes", 30.0), (5 * 3600.0, "hours", 5.0)],
)
def test_the_time_unit_suits_the_span(span_s, unit, last):
    days = 60000.25 + np.linspace(0.0, span_s, 12) / DAY
    t, label = time_axis(days)
    assert label == f"{unit} since the first frame"
    assert t[0] == 0.0 and t[-1] == pytest.approx(last, rel=1e-6)


def test_no_times_gives_frame_numbers():
    t, label = time_axis(np.full(4, np.nan))
    assert label == "frame number" and list(t) == [0, 1, 2, 3]


def _rows(turn: float, count: int = 8) -> list[Row]:
    return [
        Row(f"f{k}.fits", "M13 V", 60000.0 + 2.0 * k / DAY, 2.0, "V", x=0.1 * k, y=-0.05 * k,
            ok=k != 3, sigma_x=0.02 + 0.01 * k, sigma_y=0.03, rotation=turn * k,
            scale=1 + 1e-6 * turn * k, reason="" if k != 3 else "cloud")
        for k in range(count)
    ]  # fmt: skip


def test_sigma_bars_as_long_as_the_uncertainties():
    rows = _rows(0.0)
    figure = plot_figure(rows)
    try:
        (axis,) = figure.axes  # no turn: no second panel
        assert axis.get_xlabel() == "seconds since the first frame"
        bars = [c for c in axis.containers if hasattr(c, "has_yerr") and c.has_yerr]
        assert len(bars) == 2  # x and y
        segments = bars[0].lines[2][0].get_segments()
        lengths = sorted(float(seg[1][1] - seg[0][1]) for seg in segments)
        expected = sorted(2 * r.sigma_x for r in rows if r.ok)
        assert lengths == pytest.approx(expected)
        assert "not trusted" in [t.get_text() for t in axis.get_legend().get_texts()]
    finally:
        plt.close(figure)


def test_a_field_that_turned_gets_its_rotation_and_scale_panel():
    rows = _rows(0.02)
    figure = plot_figure(rows)
    try:
        shift, turn, scale = figure.axes  # the scale on the turn panel's twin axis
        assert turn.get_title() == "M13 V: the field turned"
        assert scale.get_ylabel() == "scale − 1 (ppm)"
        rotation = turn.get_lines()[0].get_ydata()
        assert list(rotation) == pytest.approx([r.rotation for r in rows if r.ok])
        ppm = scale.get_lines()[0].get_ydata()
        assert ppm[-1] == pytest.approx(0.02 * 7, rel=1e-6)
        assert not math.isnan(shift.get_xlim()[1])
    finally:
        plt.close(figure)


def test_turns_near_a_half_turn_are_drawn_as_one_run():
    turns = [0.0, 0.1, -179.8, 179.85, -179.7, 179.9]  # the last four after a meridian flip
    rows = [replace(row, rotation=turn) for row, turn in zip(_rows(0.0, 6), turns, strict=True)]
    rows[3] = replace(rows[3], ok=True)
    figure = plot_figure(rows)
    try:
        drawn = figure.axes[1].get_lines()[0].get_ydata()
        assert np.all(np.abs(np.diff(drawn[2:])) < 1.0), drawn  # no jump of 360 degrees
        assert np.allclose((drawn - turns + 180.0) % 360.0 - 180.0, 0.0, atol=1e-9)
    finally:
        plt.close(figure)

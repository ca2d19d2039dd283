"""The drop-in `Donuts` class, with the original's constructor arguments."""

from __future__ import annotations

from astropy import units as u

from donutguide.compat import Donuts


def test_compat_class_reproduces_the_published_nites_corrections(data):
    donuts = Donuts(
        refimage=str(data / "J17490840-001.fit.gz"),
        image_ext=0,
        exposure="EXPTIME",
        normalise=True,
        subtract_bkg=True,
        prescan_width=0,
        overscan_width=0,
        border=64,
        ntiles=28,
    )
    for name, (x, y) in {"002": (-0.73, 2.29), "003": (-2.25, 2.62)}.items():
        shift = donuts.measure_shift(str(data / f"J17490840-{name}.fit.gz"))
        assert shift.x.unit == u.pixel and shift.y.unit == u.pixel
        assert abs(shift.x.value - x) < 0.1 and abs(shift.y.value - y) < 0.1
        assert shift.ok


def test_calculation_area_and_scan_direction(data):
    area = Donuts(
        str(data / "J17490840-001.fit.gz"), calculation_area_override=(100, 900, 100, 900)
    )
    assert area.reference.window.shape == (800, 800)  # the area overrides the border
    rows = Donuts(
        str(data / "J17490840-001.fit.gz"),
        prescan_width=10,
        overscan_width=20,
        scan_direction="y",
        border=0,
    )
    assert rows.reference.window.y0 == 10 and rows.reference.window.y1 == 1027 - 20

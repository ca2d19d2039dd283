"""The drop-in `Donuts` class, with the original's constructor arguments."""

from __future__ import annotations

import pytest
from astropy import units as u

from donutguide import InputError, MissingFileError
from donutguide.compat import Donuts, Image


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


def test_a_missing_file_is_both_our_input_error_and_a_file_not_found_error(tmp_path):
    missing = tmp_path / "nowhere.fits"
    with pytest.raises(FileNotFoundError) as caught:
        Donuts(str(missing))
    assert isinstance(caught.value, InputError) and isinstance(caught.value, MissingFileError)
    assert str(missing) in str(caught.value) and caught.value.filename == str(missing)


def test_print_summary_names_the_border_and_the_tiles(data, capsys):
    for subtract in (True, False):
        Donuts(str(data / "J17490840-001.fit.gz"), border=64, subtract_bkg=subtract).print_summary()
        out = capsys.readouterr().out
        assert "Data Summary" in out and "Excluding a border of 64 pixels" in out
        assert "rows 64:963 and columns 64:992 of a 1056 x 1027 frame" in out
        assert ("Using 32 x 32 grid of tiles" in out) is subtract
        assert ("Background Subtraction Summary" in out) is subtract


def test_image_class_is_built_for_every_file_and_its_hooks_run_in_order(data):
    calls = []

    class Recording(Image):
        def preconstruct_hook(self):
            calls.append(("pre", self.raw_image.shape, self.header["EXPTIME"]))

        def postconstruct_hook(self):
            calls.append(("post", self.raw_image.shape, self.header["EXPTIME"]))

    donuts = Donuts(str(data / "J17490840-001.fit.gz"), image_class=Recording)
    assert donuts.image_class is Recording
    shift = donuts.measure_shift(str(data / "J17490840-002.fit.gz"))
    assert calls == [("pre", (1027, 1056), 20.0), ("post", (1027, 1056), 20.0)] * 2
    assert abs(shift.x.value + 0.73) < 0.1 and abs(shift.y.value - 2.29) < 0.1


def test_a_hook_that_edits_the_pixels_is_followed(data):
    class Flipped(Image):
        def preconstruct_hook(self):
            self.raw_image = self.raw_image[:, ::-1].copy()

    plain = Donuts(str(data / "J17490840-001.fit.gz"))
    flipped = Donuts(str(data / "J17490840-001.fit.gz"), image_class=Flipped)
    a = plain.measure_shift(str(data / "J17490840-003.fit.gz"))
    b = flipped.measure_shift(str(data / "J17490840-003.fit.gz"))
    assert abs(b.x.value + a.x.value) < 0.1 and abs(b.y.value - a.y.value) < 0.1


@pytest.mark.parametrize("hook", ["preconstruct_hook", "postconstruct_hook"])
def test_an_error_in_a_hook_stops_the_construction(data, hook):
    def bad(self):
        raise TypeError("bad")

    custom = type("Custom", (Image,), {hook: bad})
    with pytest.raises(TypeError, match="bad"):
        Donuts(str(data / "J17490840-001.fit.gz"), image_class=custom)

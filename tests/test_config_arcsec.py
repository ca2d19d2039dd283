"""Dither and settle distances given in arcseconds where the plate scale is known."""

from __future__ import annotations

import sys
from dataclasses import replace

import pytest

from donutguide.config import Config, ConfigError
from donutguide.guide import events as ev
from donutguide.settings import ControlSettings

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

MOUNT = '[mount]\naddress = "127.0.0.1:7624"\n'


def _control(text: str, plate_scale: float = 0.5) -> ControlSettings:
    toml = f"{MOUNT}[camera]\nplate_scale = {plate_scale}\n[control]\n{text}"
    return Config.from_dict(tomllib.loads(toml), source="observatory.toml").control


@pytest.mark.parametrize(
    ("written", "pixels"),
    [("5", 5.0), ('"5 px"', 5.0), ('"2.5 arcsec"', 5.0), ("'2.5\"'", 5.0), ('"1e1 pixels"', 10.0)],
)
def test_dither_amount_in_pixels_or_arcsec(written, pixels):
    assert _control(f"dither_amount = {written}").dither_amount == pytest.approx(pixels)


def test_settle_distance_in_arcsec_with_another_plate_scale():
    control = _control('settle_pixels = "3 arcsec"\ndither_amount = "6 arcsec"', plate_scale=2.0)
    assert control.settle_pixels == pytest.approx(1.5)
    assert control.dither_amount == pytest.approx(3.0)


@pytest.mark.parametrize(
    ("written", "said"),
    [
        ('"five pixels"', 'control.dither_amount = "five pixels" is not a distance'),
        ('"-2 arcsec"', 'control.dither_amount = "-2 arcsec" is out of range'),
        ('"2 degrees"', 'write 5, "5 px" or "2.5 arcsec"'),
        ("true", "control.dither_amount = true is a boolean"),
    ],
)
def test_a_distance_that_is_not_one_is_refused(written, said):
    with pytest.raises(ConfigError, match=r"observatory\.toml: ") as caught:
        _control(f"dither_amount = {written}")
    assert said in str(caught.value)


def test_the_guiders_own_dithers_settle_to_the_configured_distance(tmp_path):
    from tests.guide.test_remote import Rig

    settings = replace(ControlSettings(), dither_every=4, dither_amount=2.0, settle_pixels=0.8)
    rig = Rig(tmp_path, settings)
    rig.frames(20)
    begun = rig.of(ev.SettleBegin)
    assert begun and all(b.pixels == pytest.approx(0.8) for b in begun)

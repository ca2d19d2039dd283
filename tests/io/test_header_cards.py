"""The header check's plain-card pattern: it passes only cards astropy reads."""

from __future__ import annotations

import gzip
import warnings

import pytest
from astropy.io import fits

from donutguide import InputError
from donutguide.io.limits import _PLAIN_CARD, check_cards

VALUES = [
    "1", "1.", ".5", "-1.5E3", "1.0D-5", "+3", "T", "F", "'a'", "'it''s'", "''", "(1, 2)",
    "(1.5,-2E3)", "", "1.2.3", "'abc", "TRUE", "1e", "1.0e5", "12 12", "(1,", "- 1", "0x10",
    "nan", "'a' 'b'", "1/x", "T / c",
]  # fmt: skip


def _astropy_reads(image: str) -> bool:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            card = fits.Card.fromstring(image)
            card.value  # noqa: B018 - parsed when first read
            card.verify("exception")
        except Exception:
            return False
    return True


@pytest.mark.parametrize("value", VALUES)
def test_a_card_the_pattern_passes_is_one_astropy_reads(value):
    for keyword in ("EXPTIME", "DATE-OBS", "X"):
        image = f"{keyword:8s}= {value:>20s} / a comment".ljust(80)
        if _PLAIN_CARD.fullmatch(image):
            assert _astropy_reads(image), image


def test_the_pattern_passes_the_usual_cards_and_leaves_the_rest_to_astropy():
    plain = [
        "SIMPLE  =                    T",
        "EXPTIME =                 30.0 / s",
        "OBJECT  = 'M13 it''s'",
        "COMMENT a note",
        "DATE-OBS= '2026-12-25T01:02:03'",
    ]
    other = ["HIERARCH ESO DET GAIN = 1", "EXPTIME =                1.2.3", "FOO     = TRUE"]
    assert all(_PLAIN_CARD.fullmatch(card.ljust(80)) for card in plain)
    assert not any(_PLAIN_CARD.fullmatch(card.ljust(80)) for card in other)


def test_a_bad_card_among_plain_ones_is_still_named():
    cards = [f"KEY{k:<5d}= {k:20d}" for k in range(50)] + ["EXPTIME =                1.2.3"]
    header = fits.Header.fromstring("".join(c.ljust(80) for c in cards) + "END".ljust(80))
    with pytest.raises(InputError, match=r"x\.fits has a header card .*EXPTIME = +1\.2\.3"):
        check_cards(header, "x.fits")


@pytest.mark.realdata
def test_every_real_header_card_the_pattern_passes_astropy_reads(real):
    passed = 0
    for path in sorted(real.glob("*/*.fit*")):
        opened = gzip.open if path.suffix == ".gz" else open
        with opened(path, "rb") as handle, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the NTT frame's ESO-LOG cards
            header = fits.Header.fromfile(handle)
        for card in header.cards:
            image = card._image
            if image and _PLAIN_CARD.fullmatch(image):
                passed += 1
                assert _astropy_reads(image), (path.name, image)
    assert passed > 500

"""The one judge: no wrong answer trusted, every refusal with its code and words.

A frame of another field, a flipped or transposed frame, a strip of another field:
each is measured against a reference it cannot match, and none may come back
trusted. Every trial frame holds at least three clearly visible stars in common
sky: with a single star, another field *is* the same star moved, and no judge can
tell them apart.
"""

from __future__ import annotations

import numpy as np
import pytest

from donutguide import Reason, Reference
from donutguide.measure.coarse.correlate import AxisMatch
from donutguide.measure.judge.verdict import Evidence, judge
from donutguide.measure.options import MeasureOptions
from donutguide.sim import Detector, Gaussian, Stars, random_stars, render

SKY = 1000.0
TRIALS = 40


def _field(shape, rng, bright=3) -> Stars:
    """A crowded field (1500 stars per 1024² px) with ``bright`` clear stars inside."""
    height, width = shape
    n = int(1500 * (height + 39) * (width + 39) / 1024**2)
    inside = [(min(4, side // 2), max(min(4, side // 2), side - 5)) for side in (width, height)]
    x = np.concatenate((rng.uniform(-20, width + 19, n), rng.uniform(*inside[0], bright)))
    y = np.concatenate((rng.uniform(-20, height + 19, n), rng.uniform(*inside[1], bright)))
    flux = np.exp(rng.uniform(np.log(3e3), np.log(3e5), n))
    flux = np.concatenate((flux, np.exp(rng.uniform(np.log(3e4), np.log(3e5), bright))))
    return Stars(x, y, flux)


def _frame(shape, rng, stars=None) -> np.ndarray:
    detector = Detector(shape, read_noise=10.0, seed=int(rng.integers(1 << 30)))
    stars = _field(shape, rng) if stars is None else stars
    return render(detector, stars, Gaussian(3.0), rng, sky=SKY)


def _unlike(kind: str, reference: np.ndarray, rng) -> np.ndarray:
    if kind == "another field":
        return _frame(reference.shape, rng)
    if kind == "flipped":
        return np.ascontiguousarray(reference[::-1] if rng.random() < 0.5 else reference[:, ::-1])
    return np.ascontiguousarray(reference.T)


@pytest.mark.parametrize("size", [40, 64, 96, 128])
@pytest.mark.parametrize("kind", ["another field", "flipped", "transposed"])
def test_a_small_frame_that_cannot_match_is_never_trusted(size, kind):
    rng = np.random.default_rng(size)
    trusted = []
    for _ in range(TRIALS):
        reference = _frame((size, size), rng)
        shift = Reference(reference).measure(_unlike(kind, reference, rng))
        if shift.ok:
            trusted.append((round(shift.x, 2), round(shift.y, 2)))
        else:
            assert shift.code is not Reason.TRUSTED and shift.reason
    assert trusted == []


@pytest.mark.parametrize("size", [40, 64, 128])
def test_a_small_frame_of_the_same_field_is_trusted_and_right(size):
    """The judge does not buy its safety by refusing the good frames."""
    rng = np.random.default_rng(7 + size)
    errors, refused = [], []
    for _ in range(TRIALS // 2):
        stars = _field((size, size), rng)
        shift = rng.uniform(-3, 3, 2)
        reference = _frame((size, size), rng, stars)
        measured = Reference(reference).measure(_frame((size, size), rng, stars.moved(*shift)))
        if measured.ok:
            errors.append(max(abs(measured.x - shift[0]), abs(measured.y - shift[1])))
        else:
            refused.append(measured.code)
    assert len(refused) <= TRIALS // 20, refused  # at most one in twenty
    assert max(errors) < 0.1


def _sparse(shape, count, rng, stars=None) -> np.ndarray:
    """A small frame of a guide camera: ``count`` stars of 2e4-6e5 e- (some off the edges)."""
    detector = Detector(shape, seed=int(rng.integers(1 << 30)))
    stars = random_stars(shape, count, rng, flux=(2e4, 6e5)) if stars is None else stars
    return render(detector, stars, Gaussian(3.0), rng)


@pytest.mark.parametrize("size", [32, 48, 64, 96, 128])
def test_a_small_sparse_frame_of_another_field_is_never_trusted(size):
    """Two or five stars: one of each frame lines up with one of the other somewhere."""
    rng = np.random.default_rng(100 + size)
    trusted = []
    for count in (2, 5) * (TRIALS // 2):
        shift = Reference(_sparse((size, size), count, rng)).measure(
            _sparse((size, size), count, rng)
        )
        if shift.ok:
            trusted.append((count, round(shift.x, 2), round(shift.y, 2)))
    assert trusted == []


@pytest.mark.parametrize("size", [64, 128])
def test_a_small_sparse_frame_of_the_same_field_is_still_guided_on(size):
    """Five stars moved by up to 3 px: trusted where the stars stay in view, and right."""
    rng = np.random.default_rng(200 + size)
    errors, refused = [], 0
    for _ in range(TRIALS // 2):
        stars = random_stars((size, size), 5, rng, flux=(2e4, 6e5), margin=12.0)
        shift = rng.uniform(-3, 3, 2)
        reference = Reference(_sparse((size, size), 5, rng, stars))
        measured = reference.measure(_sparse((size, size), 5, rng, stars.moved(*shift)))
        if measured.ok:
            errors.append(max(abs(measured.x - shift[0]), abs(measured.y - shift[1])))
        else:
            refused += 1
    assert refused <= TRIALS // 20
    assert max(errors) < 0.1


def test_a_long_strip_of_another_field_is_never_trusted():
    rng = np.random.default_rng(3)
    trusted = []
    for shape in [(5, 5000), (5000, 5)] * (TRIALS // 2):
        shift = Reference(_frame(shape, rng)).measure(_frame(shape, rng))
        if shift.ok:
            trusted.append((shape, round(shift.x, 1), round(shift.y, 1)))
    assert trusted == []


@pytest.mark.realdata
def test_a_real_frame_never_matches_its_own_transpose_or_flip(real):
    """A mirror is never trusted; a half turn only as what it is."""
    from donutguide.io import read_frame

    paths = [
        real / "panoptes-dslr" / "solved.fits.fz",
        *sorted((real / "microobservatory-hatp32").glob("*.FITS.gz"))[:2],
        *sorted((real / "nites-donuts").glob("*.fit"))[:2],
        *sorted((real / "m13-banding").glob("*.fit*"))[:1],
    ]
    trusted, turned = [], []
    for path in paths:
        data = read_frame(path).data.astype(np.float32)
        reference = Reference(data)
        mirrors = [data[::-1], data[:, ::-1]]
        if data.shape[0] == data.shape[1]:
            mirrors.append(data.T)
        for other in mirrors:
            shift = reference.measure(np.ascontiguousarray(other))
            if shift.ok:
                trusted.append((path.name, round(shift.x, 1), round(shift.y, 1)))
        # both flips at once are a half turn about the centre (a meridian flip): when
        # trusted, it is measured as that
        shift = reference.measure(np.ascontiguousarray(data[::-1, ::-1]))
        if shift.ok:
            turned.append((path.name, shift.x, shift.y, shift.rotation))
    assert trusted == []
    for name, x, y, rotation in turned:
        assert abs(x) < 0.1 and abs(y) < 0.1, (name, x, y)
        assert abs(abs(rotation) - 180.0) < 0.05, (name, rotation)  # real, uneven stars


def _turned_pair(rng, degrees: float, scale: float, size: int = 512):
    """A field and the same field turned about the centre and scaled, rendered both."""
    stars = _field((size, size), rng, bright=30)
    c = 0.5 * (size - 1)
    angle = np.radians(degrees)
    u, v = stars.x - c, stars.y - c
    moved = Stars(
        c + 2.0 + scale * (np.cos(angle) * u - np.sin(angle) * v),
        c - 1.0 + scale * (np.sin(angle) * u + np.cos(angle) * v),
        stars.flux,
    )
    return _frame((size, size), rng, stars), _frame((size, size), rng, moved)


@pytest.mark.parametrize("refine", ["projections", "pixels"])
@pytest.mark.parametrize(("degrees", "scale"), [(1.0, 1.0), (3.0, 1.0), (0.0, 1.02), (-2.0, 0.97)])
def test_a_turned_or_scaled_field_is_measured_or_refused_never_trusted_wrong(
    refine, degrees, scale
):
    """Trusted means right at every corner of the frame, not only at its centre."""
    rng = np.random.default_rng(int(degrees * 10 + scale * 100))
    reference, frame = _turned_pair(rng, degrees, scale)
    shift = Reference(reference, refine=refine).measure(frame)
    if not shift.ok:
        assert shift.code.another_field or shift.code is Reason.UNCERTAIN
        return
    c = 0.5 * (reference.shape[0] - 1)
    corners = np.array([[-c, -c], [c, -c], [-c, c], [c, c]]).T
    truth = scale * np.array(
        [
            [np.cos(np.radians(degrees)), -np.sin(np.radians(degrees))],
            [np.sin(np.radians(degrees)), np.cos(np.radians(degrees))],
        ]
    )
    turn = np.radians(shift.rotation)
    measured = shift.scale * np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    off = (measured @ corners + [[shift.x], [shift.y]]) - (truth @ corners + [[2.0], [-1.0]])
    assert np.abs(off).max() < 0.5, (shift, off)


def test_an_empty_frame_is_said_to_be_empty():
    rng = np.random.default_rng(1)
    reference = Reference(_frame((128, 128), rng))
    for value in (0, 1000):
        shift = reference.measure(np.full((128, 128), value, dtype=np.uint16))
        assert shift.code is Reason.EMPTY and "the frame is empty" in shift.reason
        constant = Reference(np.full((128, 128), value, dtype=np.uint16))
        shift = constant.measure(_frame((128, 128), rng))
        assert shift.code is Reason.EMPTY and "the reference is empty" in shift.reason


def _axis(**given) -> AxisMatch:
    numbers = {"shift": 0.3, "sigma": 0.01, "significance": 50.0, "amplitude": 1.0}
    return AxisMatch(**{**numbers, **given})


@pytest.mark.parametrize(
    ("evidence", "code"),
    [
        (Evidence(_axis(), _axis(), 0.9), Reason.TRUSTED),
        (Evidence(_axis(), _axis(), 0.9, empty=True), Reason.EMPTY),
        (Evidence(_axis(at_edge=True, reach=12), _axis(), 0.9), Reason.BEYOND_SEARCH),
        (Evidence(_axis(significance=3.0), _axis(), 0.9), Reason.NO_PEAK),
        (Evidence(_axis(), _axis(amplitude=-0.2), 0.9), Reason.UNLIKE),
        (Evidence(_axis(), _axis(sigma=0.6), 0.9), Reason.UNCERTAIN),
        (Evidence(_axis(amplitude=3.0), _axis(amplitude=3.0), 0.6), Reason.WRONG_MATCH),
        (Evidence(_axis(), _axis(), 0.6, fallback=True), Reason.NOT_ALIGNED),
        (Evidence(_axis(), _axis(), 0.3), Reason.NOT_ALIGNED),
        (Evidence(_axis(), _axis(), 0.3, turned=True), Reason.TRUSTED),
        (Evidence(_axis(shift=float("nan")), _axis(), 0.9), Reason.BEYOND_SEARCH),
    ],
)
def test_each_refusal_has_its_code_and_words_from_the_named_thresholds(evidence, code):
    verdict, words = judge(evidence, MeasureOptions())
    assert verdict is code
    assert bool(words) == (code is not Reason.TRUSTED)


def test_an_unsettled_fit_is_refused_for_what_it_is_not_for_faint_stars():
    evidence = Evidence(_axis(sigma=1.8), _axis(), 0.9, unsettled=True)
    code, words = judge(evidence, MeasureOptions())
    assert code is Reason.UNCERTAIN
    assert "changed shape" in words and "starlight" not in words
    code, words = judge(Evidence(_axis(sigma=1.8), _axis(), 0.9), MeasureOptions())
    assert code is Reason.UNCERTAIN and "starlight" in words


def test_the_thresholds_are_the_options_not_constants():
    evidence = Evidence(_axis(), _axis(sigma=0.2), 0.55)
    assert judge(evidence, MeasureOptions())[0] is Reason.TRUSTED
    assert judge(evidence, MeasureOptions(max_sigma=0.15))[0] is Reason.UNCERTAIN
    assert judge(evidence, MeasureOptions(min_similarity=0.6))[0] is (Reason.NOT_ALIGNED)


def test_one_tile_of_a_small_frame_does_not_vouch_for_itself():
    """On 64x64 frames of one field the pixels' fit may rest on one tile: a star that
    came in at its edge then pulled it 0.46 px with sigma 0.03 claimed. The
    projections must confirm such an answer; every trusted one is near the truth."""
    from benchmarks.bench_trust import _pairs

    rng = np.random.default_rng(2026)  # the benchmark's pairs, in its order
    for size in (40, 64):
        for kind in ("another field", "flipped", "transposed", "same field"):
            for reference, frame, truth in _pairs(kind, (size, size), 40, rng):
                if (size, kind) != (64, "same field"):
                    continue
                shift = Reference(reference).measure(frame)
                if shift.ok:
                    assert max(abs(shift.x - truth[0]), abs(shift.y - truth[1])) < 0.1, shift

"""Every table and key of ``observatory.toml``: its check, its comment and its default.

The ``[control]`` keys and most ``[measure]`` keys are derived from the fields of
`ControlSettings` and `MeasureOptions`, so a new field is a new key with its default.
"""

from __future__ import annotations

import dataclasses
import functools
import types
import typing

from donutguide.config.checks import (
    ANY,
    NONNEGATIVE,
    OMIT,
    POSITIVE,
    Bound,
    Key,
    address,
    boolean,
    camera_source,
    choice,
    device,
    host,
    integer,
    keyword,
    number,
    optional,
    pair,
    path,
    pixel,
    section,
    text,
)
from donutguide.config.distance import distance
from donutguide.config.tables import BACKENDS, INDI_ADDRESS, INDI_DEVICE, KeywordConfig
from donutguide.measure.options import ESTIMATORS, REFINEMENTS, MeasureOptions
from donutguide.settings import DEC_GUIDING, STAR_LOST, ControlSettings

__all__ = ["schema"]

_PORT = Bound("0 to 65535", lambda v: 0 <= v <= 65535)
_BACKEND_NAMES = '"indi", "alpaca" or "none" (dry run: measure and log, send nothing)'
_CONTROL_BOUNDS = {
    "max_pulse_ms": POSITIVE,
    "outlier_factor": POSITIVE,
    "pe_period": POSITIVE,
    **dict.fromkeys(("proportional", "integral", "derivative"), NONNEGATIVE),
    **dict.fromkeys(
        (
            "deadband_ms",
            "noise_deadband",
            "pull_in_frames",
            "outlier_floor_ms",
            "dither_every",
            "seeing_min_move",
            "dec_reversal",
            "dec_backlash_ms",
        ),
        NONNEGATIVE,
    ),
    "dither_amount": POSITIVE,
    "settle_pixels": POSITIVE,
    "max_rotation": NONNEGATIVE,
    "max_dither": POSITIVE,
}
_CONTROL_WHAT = {
    "proportional": "PID proportional gains (ra, dec)",
    "integral": "PID integral gains (ra, dec)",
    "derivative": "PID derivative gains (ra, dec)",
    "deadband_ms": (
        "ms; corrections shorter than this are not sent (a predicted one half as long "
        "and growing goes out this long)"
    ),
    "noise_deadband": (
        "sigmas; an error within this many of its measurement's uncertainty is not "
        "corrected (0 = never held for noise)"
    ),
    "max_pulse_ms": (
        "ms; the longest pulse sent (a longer correction is clamped and logged so; a dither "
        "or calibration move is split into pulses this long)"
    ),
    "pull_in_frames": "frames after a new reference corrected at full gain",
    "outlier_factor": "a shift this many times the recent scatter off is held back once",
    "outlier_floor_ms": "ms; deviations smaller than this are never outliers",
    "predictive": "learn and predict the mount's error (drift, periodic error)",
    "pe_period": "s; known periodic-error period (left out: found from the data)",
    "seeing_min_move": "fraction of the seeing measured; predicted corrections below it wait",
    "dec_reversal": (
        "seeings; a predicted Dec reversal this large goes at once, a smaller one when a "
        "second frame agrees"
    ),
    "dec_backlash_ms": "ms; Dec backlash, added to a Dec pulse that reverses (0 = none)",
    "dec_guiding": 'Dec pulses: "both", "north" or "south" only, or "off"',
    "dither_every": "frames between dithers when no imaging program asks (0 = never)",
    "dither_amount": 'px (or "N arcsec"); the largest dither offset along each mount axis',
    "settle_pixels": (
        'px (or "N arcsec"); after the guider\'s own dithers (dither_every) a frame this close '
        "to the lock counts as settled (an imaging program gives its own)"
    ),
    "max_dither": "px; the largest dither amount an imaging program may ask for (more is refused)",
    "star_lost": (
        'stars of tonight\'s reference gone for 3 frames: "reacquire" (the frame becomes the '
        'reference, with a warning) or "wait" (for them to come back)'
    ),
    "max_rotation": (
        "deg the field may turn since the reference before it is said (polar misalignment, "
        'a rotator, a flip; measured with measure.refine = "pixels", the default; 0 = never)'
    ),
}
_MEASURE_BOUNDS = dict.fromkeys(
    (
        "min_significance",
        "max_sigma",
        "defect_threshold",
        "defect_sharpness",
        "lowpass",
        "max_brighter",
        "min_stars",
    ),
    POSITIVE,
)
_MEASURE_WHAT = {
    "min_significance": "smallest correlation-peak significance that is trusted",
    "max_sigma": "px; largest one-sigma uncertainty that is trusted",
    "min_similarity": "smallest 2-D agreement with the reference, once shifted, that is trusted",
    "clear_similarity": "the 2-D agreement a doubtful match (fallback lags, much brighter) needs",
    "max_brighter": "frame starlight over the reference's beyond which it must line up clearly",
    "min_found": "share of each frame's brightest stars the other must show in place (0-1)",
    "min_stars": "stars found in place a match needs, where a frame has them (1: one star)",
    "min_distinct": "how many times the next a 2-D correlation peak must be (faint frames)",
    "repair_defects": "remove cosmic rays and hot pixels from the projections",
    "defect_threshold": "noise sigmas above the sky that make a defect candidate",
    "defect_sharpness": "how much sharper than its neighbours a defect is (stars stay < 6.5)",
    "fixed_pattern": "remove column/row patterns and the smooth sky before correlating",
    "estimator": "sub-pixel peak estimator",
    "lowpass": "cycles per px; low-pass cut-off of the correlation",
    "refine": (
        '"pixels" (the default): refine on the stars\' pixels (most precise; measures rotation '
        'and scale), "projections": the X and Y projections only (the paper\'s, fastest)'
    ),
    "guide_point": (
        "the pixel whose motion is guided, e.g. the science target's (left out: the frame "
        "centre); held there while the field turns"
    ),
}
_EXAMPLES = {"pe_period": "480.0", "guide_point": "[1023.5, 1023.5]"}
_CHOICES = {
    "estimator": ESTIMATORS,
    "dec_guiding": DEC_GUIDING,
    "refine": REFINEMENTS,
    "star_lost": STAR_LOST,
}


def _for_type(hint, bound: Bound, name: str) -> Key:
    """The check for a dataclass field of type ``hint``."""
    args = typing.get_args(hint)
    if name == "guide_point":
        return pixel()
    if name in ("dither_amount", "settle_pixels"):
        return distance(bound)
    if typing.get_origin(hint) in (typing.Union, types.UnionType) and type(None) in args:
        return optional(bound)
    if typing.get_origin(hint) is tuple and args == (float, float):
        return pair(bound)
    if name in _CHOICES:
        return choice(_CHOICES[name])
    kinds = {bool: boolean, int: lambda: integer(bound), float: lambda: number(bound)}
    if hint in kinds:
        return kinds[hint]()
    if hint is str:
        return text()
    msg = f"no configuration check for {name}: {hint}"
    raise TypeError(msg)


def _derived(cls, bounds: dict, what: dict, skip: tuple = ()) -> dict[str, Key]:
    """Keys for the fields of a dataclass, with its defaults."""
    hints, defaults = typing.get_type_hints(cls), cls()
    keys = {}
    for f in dataclasses.fields(cls):
        if f.name not in skip:
            default = getattr(defaults, f.name)
            key = _for_type(hints[f.name], bounds.get(f.name, ANY), f.name)
            keys[f.name] = key.about(
                what.get(f.name, f"see {cls.__name__}.{f.name}"),
                OMIT if default is None else default,
                _EXAMPLES.get(f.name, "<number>"),
            )
    return keys


def _keywords() -> dict[str, Key]:
    what = {
        "exposure": "exposure time (s)",
        "filter": "filter name",
        "field": "target or field name",
        "binning": "binning",
        "pier_side": "pier side (EAST/WEST)",
        "date": "exposure start (UTC)",
        "image_type": "image type (light, flat...)",
        "declination": "pointing's declination, used when the mount cannot say (DEC tried too)",
    }
    defaults = KeywordConfig()
    return {
        name: keyword().about(f"keyword of the {words}", getattr(defaults, name))
        for name, words in what.items()
    }


def _mount() -> dict[str, Key]:
    return {
        "backend": choice(BACKENDS, _BACKEND_NAMES).about("how the mount is driven", "indi"),
        "address": address().about(
            "where the mount listens; required for indi and alpaca", INDI_ADDRESS
        ),
        "device": device().about(
            "INDI device name, or alpaca device number (default 0)", INDI_DEVICE
        ),
        "timeout": number(POSITIVE).about("s allowed for each mount command", 10.0),
        "guide_rates": pair(Bound("in (0, 2]", lambda v: 0 < v <= 2), empty=True).about(
            "guide rates in x sidereal ([] = ask the mount)", []
        ),
        "settle": number(NONNEGATIVE).about("s after a pulse ends before a frame counts", 1.0),
    }


def _camera() -> dict[str, Key]:
    return {
        "plate_scale": number(POSITIVE).about(
            "arcsec per unbinned pixel (needed unless calibration is given)", 1.0
        ),
        "angle": number(Bound("from -360 to 360", lambda v: -360 <= v <= 360)).about(
            "deg, the camera angle on the sky", 0.0
        ),
        "parity": choice((1, -1), "1 or -1").about("image parity (-1: mirrored)", 1),
        "pier_side": choice(("west", "east"), '"west" or "east"').about(
            "side of the pier at which the angle holds (the camera turns 180 deg at a flip)",
            "west",
        ),
        "calibration": path().about(
            "file saved by `donutguide calibrate`, used instead of the four above", ""
        ),
        "source": camera_source().about(
            'the guide camera the guider exposes itself ("" = guide on the frames '
            "saved into run.watch; --camera overrides)",
            "",
        ),
        "exposure": number(POSITIVE).about("s, each guide-camera exposure", 1.0),
        "binning": integer(Bound(">= 1", lambda v: v >= 1)).about("guide-camera binning", 1),
        "gain": optional(NONNEGATIVE).about(
            "guide-camera gain (left out: the camera's own)", example="100"
        ),
        "subframe": integer(NONNEGATIVE).about(
            "px (unbinned); after a full frame, expose only a box this wide about the guide "
            "point or the centre (0 = always the full frame)",
            0,
        ),
        "save_frames": boolean().about(
            "save each guide-camera frame as FITS into RUN_FOLDER/camera", False
        ),
        "keep_mb": number(POSITIVE).about(
            "MB of saved frames kept (the oldest are deleted beyond it)", 1000.0
        ),
        "exposure_timeout": number(POSITIVE).about(
            "s an exposure may take beyond its length before it is given up", 20.0
        ),
    }


def _measure() -> dict[str, Key]:
    return {
        "mask": path().about("FITS or .npy file of pixels to exclude (non-zero = excluded)", ""),
        "region": section().about("sub-region to measure (1-based, inclusive)", ""),
        "border": integer(NONNEGATIVE).about("px ignored at every edge of the frame", 0),
        "max_shift": number(POSITIVE).about("px, largest star motion searched for", 50.0),
        **_derived(MeasureOptions, _MEASURE_BOUNDS, _MEASURE_WHAT, skip=("max_shift",)),
    }


def _run() -> dict[str, Key]:
    return {
        "folder": path(empty=False).about(
            "where the log (guide.sqlite) and the reference library go", "runs/observatory"
        ),
        "watch": path().about("the folder the camera software writes into (--watch overrides)", ""),
        "cadence": number(NONNEGATIVE).about(
            "s between exposure starts: asked of a guide camera (0 = back to back), or "
            "for watched frames when they do not say (0 = learn from frames)",
            0.0,
        ),
        "give_up": number(POSITIVE).about(
            "s an unreadable file may stay unchanged before it is logged as corrupt", 10.0
        ),
        "file_settle": number(NONNEGATIVE).about(
            "s a new file's size and time must stand still before it is read", 0.5
        ),
        "quiet": number(NONNEGATIVE).about(
            "s without a new file before the log says so (0 = five cadences, >= 60 s)", 0.0
        ),
        "phd2_port": integer(_PORT).about(
            "TCP port of the PHD2-compatible server for imaging programs (0 = none)", 4400
        ),
        "phd2_host": host().about(
            "address it listens on (127.0.0.1 = this computer only: it has no password)",
            "127.0.0.1",
        ),
        "monitor_port": integer(_PORT).about(
            "TCP port of the web monitor served while guiding (0 = none)", 8400
        ),
        "monitor_host": host().about("the address the web monitor listens on", "127.0.0.1"),
        "phd2_log": boolean().about(
            "also write PHD2's guide log (PHD2_GuideLog_*.txt) in the run folder", True
        ),
    }


@functools.cache
def schema() -> dict[str, dict[str, Key]]:
    """Every table, in the template's order, and its keys: ``schema()["mount"]["address"]``."""
    return {
        "mount": _mount(),
        "camera": _camera(),
        "keywords": _keywords(),
        "control": _derived(ControlSettings, _CONTROL_BOUNDS, _CONTROL_WHAT),
        "measure": _measure(),
        "run": _run(),
    }

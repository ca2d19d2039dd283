"""The observatory configuration file, ``observatory.toml``: loading, checking, a template.

One file says how the mount is driven, how the camera sits on the sky, which FITS
header keywords the camera software writes, how the control loop and the measurement
are tuned, and where a run keeps its log. `load_config` reads and checks every key and
raises one `ConfigError` listing every problem; `template` returns a commented file with
every key at its default. The ``[control]`` and ``[measure]`` keys are the fields of
`ControlSettings` and `MeasureOptions`, with their defaults.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import json
import math
import sys
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from donutguide.errors import DonutguideError, InputError
from donutguide.guide.calibration import Calibration
from donutguide.guide.control import ControlSettings
from donutguide.io.sections import parse_section
from donutguide.measure.options import ESTIMATORS, MeasureOptions

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "BACKENDS",
    "CameraConfig",
    "Config",
    "ConfigError",
    "KeywordConfig",
    "MeasureConfig",
    "MountConfig",
    "RunConfig",
    "load_config",
    "template",
]

BACKENDS = ("indi", "alpaca", "simulated")
_ADDRESS = "127.0.0.1:7624"
_INDI_DEVICE = "Telescope Simulator"


class ConfigError(DonutguideError):
    """The configuration file cannot be used; one line per problem, each naming the file."""

    def __init__(self, source: str, problems: list[str]):
        self.source = source
        self.problems = list(problems)
        super().__init__("\n".join(f"{source}: {problem}" for problem in self.problems))


@dataclass(frozen=True)
class MountConfig:
    """``[mount]``: the backend, where it listens, and how pulses are timed."""

    backend: str = "indi"
    address: str | None = _ADDRESS
    device: str | int = _INDI_DEVICE
    timeout: float = 10.0
    guide_rates: tuple[float, float] | None = None
    settle: float = 1.0

    def host_port(self) -> tuple[str, int]:
        """The address split into host and port (``[::1]:7624`` gives ``('::1', 7624)``)."""
        host, _, port = (self.address or _ADDRESS).rpartition(":")
        return host.strip("[]"), int(port)


@dataclass(frozen=True)
class CameraConfig:
    """``[camera]``: the optics, or a calibration file that replaces them."""

    plate_scale: float | None = 1.0
    angle: float = 0.0
    parity: int = 1
    calibration: Path | None = None


@dataclass(frozen=True)
class KeywordConfig:
    """``[keywords]``: the FITS header keywords the camera software writes."""

    exposure: str = "EXPTIME"
    filter: str = "FILTER"
    field: str = "OBJECT"
    binning: str = "XBINNING"
    pier_side: str = "PIERSIDE"
    date: str = "DATE-OBS"
    image_type: str = "IMAGETYP"


@dataclass(frozen=True)
class MeasureConfig:
    """``[measure]``: which pixels to use, and the `MeasureOptions` (``options``)."""

    mask: Path | None = None
    region: str | None = None
    border: int = 0
    max_shift: float = 50.0
    options: MeasureOptions = field(default_factory=lambda: MeasureOptions(max_shift=50.0))

    def option_kwargs(self) -> dict[str, Any]:
        """The `MeasureOptions` other than ``max_shift``, e.g. for ``Guider(measure_options=)``."""
        fields = dataclasses.fields(MeasureOptions)
        return {f.name: getattr(self.options, f.name) for f in fields if f.name != "max_shift"}

    def reference_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of `donutguide.Reference`: the pixels to use and every option."""
        pixels = {"region": self.region, "mask": self.mask, "border": self.border}
        return {**pixels, **self.option_kwargs(), "max_shift": self.max_shift}


@dataclass(frozen=True)
class RunConfig:
    """``[run]``: where the log goes, where frames arrive, and their cadence."""

    folder: Path = Path("runs/observatory")
    watch: Path | None = None
    cadence: float = 0.0


@dataclass(frozen=True)
class Config:
    """The whole observatory configuration; ``source`` is the file it came from."""

    mount: MountConfig = field(default_factory=MountConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    keywords: KeywordConfig = field(default_factory=KeywordConfig)
    control: ControlSettings = field(default_factory=ControlSettings)
    measure: MeasureConfig = field(default_factory=MeasureConfig)
    run: RunConfig = field(default_factory=RunConfig)
    source: str = ""

    @classmethod
    def from_dict(
        cls, data: dict, source: str = "observatory.toml", folder: str | Path | None = None
    ) -> Config:
        """Check the tables read from a TOML file; relative paths are taken from ``folder``.

        Raises
        ------
        ConfigError
            Listing every problem found, one per line.
        """
        folder = Path.cwd() if folder is None else Path(folder).absolute()
        problems: list[str] = []
        given, failed = _read_tables(data, problems)
        mount = _mount(given["mount"], failed, problems)
        camera = _camera(given["camera"], failed, problems, folder)
        measure = _measure(given["measure"], problems, folder)
        if problems:
            raise ConfigError(source, problems)
        run = dict(given["run"])
        for name in ("folder", "watch"):
            if run.get(name) is not None:
                run[name] = folder / run[name]
        run.setdefault("folder", folder / RunConfig.folder)
        keywords = KeywordConfig(**given["keywords"])
        control = ControlSettings(**given["control"])
        return cls(mount, camera, keywords, control, measure, RunConfig(**run), source)

    def read_calibration(self) -> Calibration | None:
        """The calibration saved in ``camera.calibration``, or None when none is named."""
        path = self.camera.calibration
        if path is None:
            return None
        where = f"camera.calibration = {_show(str(path))}"
        expected = "expected a calibration file saved by `donutguide calibrate` (JSON)"
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            if isinstance(data, dict) and isinstance(data.get("calibration"), dict):
                data = data["calibration"]
            calibration = Calibration.from_dict(data)
            if calibration.matrix.shape != (2, 2):
                raise ValueError("not 2 x 2")
        except FileNotFoundError as error:
            raise ConfigError(self.source, [f"{where}: no such file; {expected}"]) from error
        except (OSError, ValueError, KeyError, TypeError, IndexError) as error:
            problem = f"{where} cannot be read ({error}); {expected}"
            raise ConfigError(self.source, [problem]) from error
        return calibration

    def check_files(self) -> None:
        """Check the files the configuration names: the calibration parses, the mask exists.

        Raises
        ------
        ConfigError
            Listing every file that is missing or unreadable.
        """
        problems = []
        try:
            self.read_calibration()
        except ConfigError as error:
            problems += error.problems
        mask = self.measure.mask
        if mask is not None and not mask.is_file():
            problems.append(f"measure.mask = {_show(str(mask))}: no such file")
        if problems:
            raise ConfigError(self.source, problems)

    def guide_calibration(
        self,
        *,
        guide_rates: tuple[float, float],
        declination: float,
        pier_side: str = "west",
        binning: int = 1,
    ) -> Calibration:
        """The calibration to guide with: the saved file moved to this pointing, or the optics.

        ``guide_rates`` (x sidereal, as the mount reports them) are used with the optics
        unless ``mount.guide_rates`` gives them.
        """
        saved = self.read_calibration()
        if saved is not None:
            return saved.for_pointing(declination, pier_side, binning)
        camera = self.camera
        if camera.plate_scale is None:
            raise ConfigError(self.source, ["camera.plate_scale is missing"])
        return Calibration.from_optics(
            plate_scale=camera.plate_scale,
            angle=camera.angle,
            guide_rates=self.mount.guide_rates or guide_rates,
            declination=declination,
            parity=camera.parity,
            pier_side=pier_side,
            binning=binning,
        )


def load_config(path: str | Path) -> Config:
    """Read and check an observatory configuration file.

    Raises
    ------
    ConfigError
        When the file is missing, is not TOML, or any key is unknown or not allowed;
        the message names the file, each ``table.key``, its value and what is allowed.
    """
    path = Path(path)
    source = str(path)
    try:
        with path.open("rb") as stream:
            data = tomllib.load(stream)
    except FileNotFoundError as error:
        raise ConfigError(source, ["no such file; `donutguide config init` writes one"]) from error
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(source, [f"not valid TOML: {error}"]) from error
    except UnicodeDecodeError as error:
        raise ConfigError(source, [f"not valid TOML: not UTF-8 text ({error.reason})"]) from error
    except OSError as error:
        raise ConfigError(source, [f"cannot be read: {error.strerror or error}"]) from error
    return Config.from_dict(data, source, path.parent)


# -- checking one value ---------------------------------------------------------------------


class _Bad(Exception):
    """A value its key does not allow; the text says how (``is a string``)."""


_OMIT = object()  # a key the template leaves out (shown commented, with an example)


@dataclass(frozen=True)
class _Key:
    check: Callable[[Any], Any]  # value as read -> value as kept; raises _Bad
    expected: str
    what: str = ""
    default: Any = _OMIT  # as the template writes it
    example: str = ""

    def about(self, what: str, default: Any = _OMIT, example: str = "") -> _Key:
        return dataclasses.replace(self, what=what, default=default, example=example)


@dataclass(frozen=True)
class _Bound:
    text: str
    test: Callable[[float], bool]


_ANY = _Bound("", lambda v: True)
_POSITIVE = _Bound("> 0", lambda v: v > 0)
_NONNEGATIVE = _Bound(">= 0", lambda v: v >= 0)


def _kind(value) -> str:
    if isinstance(value, bool):
        return "a boolean"
    for kinds, name in ((int | float, "a number"), (str, "a string"), (list, "a list")):
        if isinstance(value, kinds):
            return name
    return "a table" if isinstance(value, dict) else "a date or time"


def _show(value) -> str:
    """A value as TOML writes it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_show(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_show(v)}" for k, v in value.items()) + "}"
    return str(value)


def _real(value, bound: _Bound) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _Bad(f"is {_kind(value)}")
    if not math.isfinite(value) or not bound.test(value):
        raise _Bad("is out of range")
    return float(value)


def _number(bound: _Bound = _ANY) -> _Key:
    return _Key(lambda v: _real(v, bound), f"a number {bound.text}".strip())


def _whole(value, bound: _Bound) -> int:
    if isinstance(value, float) and not isinstance(value, bool):
        raise _Bad("is not a whole number")
    return int(_real(value, bound))


def _integer(bound: _Bound = _ANY) -> _Key:
    return _Key(lambda v: _whole(v, bound), f"a whole number {bound.text}".strip())


def _optional(bound: _Bound = _ANY) -> _Key:
    expected = f"a number {bound.text}".strip() + ", or false for none"
    return _Key(lambda v: None if v is False else _real(v, bound), expected)


def _pairs(value, bound: _Bound, empty: bool) -> tuple[float, float] | None:
    if not isinstance(value, list):
        raise _Bad(f"is {_kind(value)}")
    if empty and not value:
        return None
    if len(value) != 2:
        raise _Bad(f"has {len(value)} value" + ("" if len(value) == 1 else "s"))
    ra, dec = (_real(v, bound) for v in value)
    return ra, dec


def _pair(bound: _Bound = _ANY, *, empty: bool = False) -> _Key:
    expected = f"a pair [ra, dec] of numbers {bound.text}".strip()
    return _Key(lambda v: _pairs(v, bound, empty), "[] or " + expected if empty else expected)


def _boolean() -> _Key:
    def check(value):
        if not isinstance(value, bool):
            raise _Bad(f"is {_kind(value)}")
        return value

    return _Key(check, "true or false")


def _text(value) -> str:
    if not isinstance(value, str):
        raise _Bad(f"is {_kind(value)}")
    return value


def _choice(options: tuple, names: str = "") -> _Key:
    def check(value):
        if not any(value == o and type(value) is type(o) for o in options):
            close = difflib.get_close_matches(str(value), [str(o) for o in options], 1)
            raise _Bad("is not allowed" + (f" (did you mean {_show(close[0])}?)" if close else ""))
        return value

    shown = [_show(o) for o in options]
    return _Key(check, names or f"one of {', '.join(shown[:-1])} or {shown[-1]}")


def _path(*, empty: bool = True) -> _Key:
    def check(value):
        if _text(value).strip() == "":
            if empty:
                return None
            raise _Bad("is empty")
        return Path(value).expanduser()

    return _Key(check, 'a path, or "" for none' if empty else "a path")


def _keyword_name(value) -> str:
    name = _text(value).strip().upper()
    if not 1 <= len(name) <= 8:
        raise _Bad("is not 1 to 8 characters long")
    if not all(c.isascii() and (c.isalnum() or c in "-_") for c in name):
        raise _Bad("has characters other than A-Z 0-9 - _")
    return name


def _section(value) -> str | None:
    if _text(value).strip() == "":
        return None
    try:
        parse_section(value)
    except InputError as error:
        raise _Bad("is not a FITS section of pixels counted from 1") from error
    return value.strip()


def _address(value) -> str | None:
    text = _text(value).strip()
    if text == "":
        return None
    host, colon, port = text.rpartition(":")
    if not colon or not host.strip("[]") or any(c.isspace() or c in "/@" for c in host):
        raise _Bad("is not host:port")
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise _Bad(f"has port {_show(port)}")
    return text


def _device(value) -> str | int:
    if isinstance(value, int) and not isinstance(value, bool):
        return _whole(value, _NONNEGATIVE)
    return _text(value)


# -- the schema -------------------------------------------------------------------------------

_CONTROL_BOUNDS = {
    "max_pulse_ms": _POSITIVE,
    "outlier_factor": _POSITIVE,
    "pe_period": _POSITIVE,
    **dict.fromkeys(("proportional", "integral", "derivative"), _NONNEGATIVE),
    **dict.fromkeys(("deadband_ms", "pull_in_frames", "outlier_floor_ms"), _NONNEGATIVE),
}
_CONTROL_WHAT = {
    "proportional": "PID proportional gains (ra, dec)",
    "integral": "PID integral gains (ra, dec)",
    "derivative": "PID derivative gains (ra, dec)",
    "deadband_ms": "ms; corrections shorter than this are not sent",
    "max_pulse_ms": "ms; the longest pulse sent (longer requests are clamped)",
    "pull_in_frames": "frames after a new reference corrected at full gain",
    "outlier_factor": "a shift this many times the recent scatter off is held back once",
    "outlier_floor_ms": "ms; deviations smaller than this are never outliers",
    "predictive": "learn and predict the mount's error (drift, periodic error)",
    "pe_period": "s; known periodic-error period (left out: found from the data)",
}
_MEASURE_BOUNDS = dict.fromkeys(
    ("min_significance", "max_sigma", "defect_threshold", "defect_sharpness", "lowpass"),
    _POSITIVE,
)
_MEASURE_WHAT = {
    "min_significance": "smallest correlation-peak significance that is trusted",
    "max_sigma": "px; largest one-sigma uncertainty that is trusted",
    "min_similarity": "smallest 2-D agreement with the reference, once shifted, that is trusted",
    "repair_defects": "remove cosmic rays and hot pixels from the projections",
    "defect_threshold": "noise sigmas above the sky that make a defect candidate",
    "defect_sharpness": "how much sharper than its neighbours a defect is (stars stay < 6.5)",
    "fixed_pattern": "remove column/row patterns and the smooth sky before correlating",
    "estimator": "sub-pixel peak estimator",
    "lowpass": "cycles per px; low-pass cut-off of the correlation",
}
_EXAMPLES = {"pe_period": "480.0"}


def _for_type(hint, bound: _Bound, name: str) -> _Key:
    """The check for a dataclass field of type ``hint``."""
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType) and type(None) in args:
        return _optional(bound)
    if typing.get_origin(hint) is tuple and args == (float, float):
        return _pair(bound)
    if name == "estimator":
        return _choice(ESTIMATORS)
    kinds = {bool: _boolean, int: lambda: _integer(bound), float: lambda: _number(bound)}
    if hint in kinds:
        return kinds[hint]()
    if hint is str:
        return _Key(_text, "a string")
    msg = f"no configuration check for {name}: {hint}"
    raise TypeError(msg)


def _derived(cls, bounds: dict, what: dict, skip: tuple = ()) -> dict[str, _Key]:
    """Keys for the fields of a dataclass, with its defaults."""
    hints, defaults = typing.get_type_hints(cls), cls()
    keys = {}
    for f in dataclasses.fields(cls):
        if f.name not in skip:
            default = getattr(defaults, f.name)
            key = _for_type(hints[f.name], bounds.get(f.name, _ANY), f.name)
            keys[f.name] = key.about(
                what.get(f.name, f"see {cls.__name__}.{f.name}"),
                _OMIT if default is None else default,
                _EXAMPLES.get(f.name, "<number>"),
            )
    return keys


def _keywords() -> dict[str, _Key]:
    key = _Key(_keyword_name, "a FITS keyword (1 to 8 of A-Z 0-9 - _)")
    what = {
        "exposure": "exposure time (s)",
        "filter": "filter name",
        "field": "target or field name",
        "binning": "binning",
        "pier_side": "pier side (EAST/WEST)",
        "date": "exposure start (UTC)",
        "image_type": "image type (light, flat...)",
    }
    defaults = KeywordConfig()
    return {
        name: key.about(f"keyword of the {text}", getattr(defaults, name))
        for name, text in what.items()
    }


@functools.cache
def _schema() -> dict[str, dict[str, _Key]]:
    whole = _integer(_NONNEGATIVE)
    return {
        "mount": {
            "backend": _choice(BACKENDS).about("how the mount is driven", "indi"),
            "address": _Key(_address, "host:port with a port from 1 to 65535").about(
                "where the mount listens; required for indi and alpaca",
                _ADDRESS,
            ),
            "device": _Key(_device, "a name, or a whole number >= 0 for alpaca").about(
                "INDI device name, or alpaca device number (default 0)", _INDI_DEVICE
            ),
            "timeout": _number(_POSITIVE).about("s allowed for each mount command", 10.0),
            "guide_rates": _pair(_Bound("in (0, 2]", lambda v: 0 < v <= 2), empty=True).about(
                "guide rates in x sidereal ([] = ask the mount)", []
            ),
            "settle": _number(_NONNEGATIVE).about(
                "s after a pulse ends before a frame counts", 1.0
            ),
        },
        "camera": {
            "plate_scale": _number(_POSITIVE).about(
                "arcsec per unbinned pixel (needed unless calibration is given)", 1.0
            ),
            "angle": _number(_Bound("from -360 to 360", lambda v: -360 <= v <= 360)).about(
                "deg, the camera angle on the sky", 0.0
            ),
            "parity": _choice((1, -1), "1 or -1").about("image parity (-1: mirrored)", 1),
            "calibration": _path().about(
                "file saved by `donutguide calibrate`, used instead of the three above", ""
            ),
        },
        "keywords": _keywords(),
        "control": _derived(ControlSettings, _CONTROL_BOUNDS, _CONTROL_WHAT),
        "measure": {
            "mask": _path().about(
                "FITS or .npy file of pixels to exclude (non-zero = excluded)", ""
            ),
            "region": _Key(_section, 'a FITS section "[x1:x2,y1:y2]", or ""').about(
                "sub-region to measure (1-based, inclusive)", ""
            ),
            "border": whole.about("px ignored at every edge of the frame", 0),
            "max_shift": _number(_POSITIVE).about("px, largest star motion searched for", 50.0),
            **_derived(MeasureOptions, _MEASURE_BOUNDS, _MEASURE_WHAT, skip=("max_shift",)),
        },
        "run": {
            "folder": _path(empty=False).about(
                "where the log (guide.sqlite) and the reference library go", "runs/observatory"
            ),
            "watch": _path().about(
                "the folder the camera software writes into (--watch overrides)", ""
            ),
            "cadence": _number(_NONNEGATIVE).about(
                "s between exposure starts when frames do not say (0 = learn from frames)", 0.0
            ),
        },
    }


# -- reading the tables -----------------------------------------------------------------------


def _unknown(name: str, table: str | None, schema: dict) -> str:
    """The problem for a key or table that is not in the schema, with a suggestion."""
    if table is not None:
        known = [f"{table}.{key}" for key in schema[table]]
        close = difflib.get_close_matches(f"{table}.{name}", known, 1)
        hint = f"did you mean {close[0]}?" if close else f"{table} has {', '.join(schema[table])}"
        return f"unknown key {table}.{name} ({hint})"
    tables = [f"[{t}]" for t in schema]
    close = difflib.get_close_matches(f"[{name}]", tables, 1)
    hint = f"did you mean {close[0]}?" if close else f"the tables are {', '.join(tables)}"
    return f"unknown table [{name}] ({hint})"


def _read_tables(data: dict, problems: list[str]) -> tuple[dict[str, dict], set[str]]:
    """Check every key given; return the values kept per table and the keys that failed."""
    schema = _schema()
    given: dict[str, dict] = {table: {} for table in schema}
    failed: set[str] = set()
    for table, content in data.items():
        if table not in schema and isinstance(content, dict):
            problems.append(_unknown(table, None, schema))
        elif table not in schema:
            everywhere = [f"{t}.{key}" for t in schema for key in schema[t]]
            close = difflib.get_close_matches(table, everywhere, 1, cutoff=0.0)
            where = next((name for name in everywhere if name.endswith(f".{table}")), close[0])
            problems.append(f"{table} = {_show(content)} is outside any table (is it {where}?)")
        elif not isinstance(content, dict):
            failed.add(table)
            problems.append(
                f"{table} = {_show(content)} is {_kind(content)}; expected a table [{table}]"
            )
        else:
            for name, value in content.items():
                key = schema[table].get(name)
                if key is None:
                    problems.append(_unknown(name, table, schema))
                    continue
                try:
                    given[table][name] = key.check(value)
                except _Bad as bad:
                    failed.add(f"{table}.{name}")
                    problems.append(
                        f"{table}.{name} = {_show(value)} {bad}; expected {key.expected}"
                    )
    return given, failed


def _mount(given: dict, failed: set[str], problems: list[str]) -> MountConfig:
    backend = given.get("backend", "indi")
    values = {"address": None, **given}
    if failed & {"mount", "mount.backend"}:
        return MountConfig(**values)
    if backend != "simulated" and given.get("address") is None and "mount.address" not in failed:
        told = "is missing" if "address" not in given else '= "" is empty'
        example = _ADDRESS if backend == "indi" else "127.0.0.1:11111"
        problems.append(
            f"mount.address {told}; the {backend} backend needs host:port, e.g. {_show(example)}"
        )
    device = given.get("device", 0 if backend == "alpaca" else _INDI_DEVICE)
    if backend == "alpaca" and not isinstance(device, int):
        problems.append(
            f"mount.device = {_show(device)} is {_kind(device)}; "
            "the alpaca backend needs the device number, a whole number >= 0"
        )
    elif backend == "indi" and not isinstance(device, str):
        problems.append(
            f"mount.device = {_show(device)} is {_kind(device)}; "
            f"the indi backend needs the device name, e.g. {_show(_INDI_DEVICE)}"
        )
    return MountConfig(**{**values, "device": device})


def _camera(given: dict, failed: set[str], problems: list[str], folder: Path) -> CameraConfig:
    values = {"plate_scale": None, **given}
    if values.get("calibration") is not None:
        values["calibration"] = folder / values["calibration"]
    elif "plate_scale" not in given and not failed & {
        "camera",
        "camera.plate_scale",
        "camera.calibration",
    }:
        problems.append(
            "camera.plate_scale is missing; expected arcsec per unbinned pixel (a number > 0), "
            "or camera.calibration naming a calibration file"
        )
    return CameraConfig(**values)


def _measure(given: dict, problems: list[str], folder: Path) -> MeasureConfig | None:
    pixels = {name: given.pop(name) for name in ("mask", "region", "border") if name in given}
    if pixels.get("mask") is not None:
        pixels["mask"] = folder / pixels["mask"]
    max_shift = given.pop("max_shift", MeasureConfig.max_shift)
    try:
        options = MeasureOptions(**given, max_shift=max_shift)
    except InputError as error:  # MeasureOptions knows a rule the checks above do not
        problems.append(f"measure: {error}")
        return None
    return MeasureConfig(**pixels, max_shift=max_shift, options=options)


# -- the template -----------------------------------------------------------------------------

_HEADER = """\
# observatory.toml: how donutguide drives this observatory's mount and reads its camera.
# Every key may be left out (it then takes the value shown here), except mount.address for
# the indi and alpaca backends and camera.plate_scale unless camera.calibration is given.
# Relative paths are relative to this file's folder. Check it with: donutguide config check
"""


def template() -> str:
    """A commented ``observatory.toml`` with every key at its default."""
    lines = [_HEADER.rstrip("\n")]
    for table, keys in _schema().items():
        lines += ["", f"[{table}]"]
        for name, key in keys.items():
            lines.append(f"# {key.what}: {key.expected}")
            if key.default is _OMIT:
                lines.append(f"# {name} = {key.example}")
            else:
                lines.append(f"{name} = {_show(key.default)}")
    return "\n".join(lines) + "\n"

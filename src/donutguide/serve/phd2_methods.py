"""PHD2's JSON-RPC methods, answered through a `Control`.

Each method names its parameters in PHD2's order; a request may give them by
position or by name. A parameter of the wrong type is refused with −32602 and
a message naming what was received and what was expected; a method PHD2 has
and this guider does not, or no method at all, with −32601.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from donutguide.errors import InputError
from donutguide.guide.settle import Settle
from donutguide.serve.control import DEC_GUIDE_MODES, Control

__all__ = ["INVALID_PARAMS", "METHODS", "METHOD_NOT_FOUND", "RpcError", "call"]

METHOD_NOT_FOUND = -32601
INVALID_PARAMS = -32602
_PROFILE_ID = 1
_AXES = {"ra": "ra", "x": "ra", "dec": "dec", "y": "dec"}


class RpcError(Exception):
    """A JSON-RPC error: ``code`` and a message for the client."""

    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class Param:
    """One parameter: its name, the kind of value, and its default (``...``: required)."""

    name: str
    kind: str
    default: Any = ...


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


_KINDS: dict[str, tuple[Callable[[Any], bool], str]] = {
    "bool": (lambda v: isinstance(v, bool), "true or false"),
    "number": (_number, "a finite number"),
    "int": (lambda v: isinstance(v, int) and not isinstance(v, bool), "an integer"),
    "str": (lambda v: isinstance(v, str), "a string"),
    "settle": (lambda v: isinstance(v, dict), 'an object {"pixels", "time", "timeout"}'),
    "roi": (
        lambda v: isinstance(v, list) and len(v) == 4 and all(map(_number, v)),
        "an array [x, y, width, height]",
    ),
}


def _bind(method: str, params, spec: tuple[Param, ...]) -> dict[str, Any]:
    """The parameters by name, checked against ``spec``."""
    if params is None:
        params = []
    if isinstance(params, list):
        if len(params) > len(spec):
            msg = f"{method} takes at most {len(spec)} parameter(s), got {len(params)}"
            raise RpcError(INVALID_PARAMS, msg)
        given = {p.name: v for p, v in zip(spec, params, strict=False)}
    elif isinstance(params, dict):
        known = {p.name.lower(): p.name for p in spec}
        unknown = [k for k in params if k.lower() not in known]
        if unknown:
            names = ", ".join(p.name for p in spec) or "none"
            msg = f"{method} has no parameter {unknown[0]!r} (its parameters: {names})"
            raise RpcError(INVALID_PARAMS, msg)
        given = {known[k.lower()]: v for k, v in params.items()}
    else:
        msg = f"params must be an array or an object, got {json_type(params)}"
        raise RpcError(INVALID_PARAMS, msg)
    bound = {}
    for p in spec:
        if p.name not in given or given[p.name] is None:
            if p.default is ...:
                raise RpcError(INVALID_PARAMS, f"{method} needs the parameter {p.name!r}")
            bound[p.name] = p.default
            continue
        check, expected = _KINDS[p.kind]
        value = given[p.name]
        if not check(value):
            msg = f"{method}: {p.name} must be {expected}, got {json_type(value)} {value!r}"
            raise RpcError(INVALID_PARAMS, msg)
        bound[p.name] = value
    return bound


def json_type(value) -> str:
    """The JSON name of a value's type, for messages."""
    names = {bool: "boolean", int: "number", float: "number", str: "string", list: "array"}
    return "null" if value is None else names.get(type(value), "object")


def _settle(method: str, value: dict | None) -> Settle:
    if value is None:
        return Settle()
    try:
        known = {k: value[k] for k in ("pixels", "time", "timeout") if k in value}
        return Settle(**known)
    except InputError as error:
        raise RpcError(INVALID_PARAMS, f"{method}: {error}") from None


def _axis(method: str, value: str) -> str:
    if value.lower() not in _AXES:
        msg = f'{method}: axis must be "ra", "dec", "x" or "y", got {value!r}'
        raise RpcError(INVALID_PARAMS, msg)
    return _AXES[value.lower()]


def _algo_param(c: Control, axis: str, name: str) -> float:
    params = c.algo_params(_axis("get_algo_param", axis))
    if name not in params:
        msg = f"get_algo_param: no parameter {name!r} for {axis} (it has: {', '.join(params)})"
        raise RpcError(INVALID_PARAMS, msg)
    return params[name]


def _dec_mode(c: Control, mode: str) -> int:
    chosen = {m.lower(): m for m in DEC_GUIDE_MODES}.get(mode.lower())
    if chosen is None:
        msg = f"set_dec_guide_mode: mode must be one of {', '.join(DEC_GUIDE_MODES)}, got {mode!r}"
        raise RpcError(INVALID_PARAMS, msg)
    c.set_dec_guide_mode(chosen)
    return 0


def _set_profile(c: Control, profile_id: int) -> int:
    if profile_id != _PROFILE_ID:
        msg = f"set_profile: there is one profile, id {_PROFILE_ID}; got id {profile_id}"
        raise RpcError(INVALID_PARAMS, msg)
    return 0


def _equipment(c: Control) -> dict:
    names = c.equipment()
    return {
        part: {"name": names.get(part, ""), "connected": c.connected()}
        for part in ("camera", "mount")
    }


def _done(action: Callable[..., None]) -> Callable[..., int]:
    """An action that answers PHD2's 0 for done."""

    def answer(*args) -> int:
        action(*args)
        return 0

    return answer


def _pair(size) -> list[int] | None:
    return None if size is None else [int(size[0]), int(size[1])]


def _xy(point) -> list[float] | None:
    return None if point is None else [round(float(point[0]), 3), round(float(point[1]), 3)]


P = Param
_SETTLE = P("settle", "settle", None)
METHODS: dict[str, tuple[tuple[Param, ...], Callable[..., Any]]] = {
    "get_app_state": ((), lambda c: c.state()),
    "get_connected": ((), lambda c: c.connected()),
    "set_connected": ((P("connected", "bool"),), lambda c, v: _done(c.set_connected)(v)),
    "guide": (
        (_SETTLE, P("recalibrate", "bool", False), P("roi", "roi", None)),
        lambda c, s, r, roi: _done(c.guide)(_settle("guide", s), r),
    ),
    "dither": (
        (P("amount", "number"), P("raOnly", "bool", False), _SETTLE),
        lambda c, a, ra, s: _done(c.dither)(a, ra, _settle("dither", s)),
    ),
    "loop": ((), lambda c: _done(c.loop)()),
    "stop_capture": ((), lambda c: _done(c.stop)()),
    "get_paused": ((), lambda c: c.paused()),
    "set_paused": (
        (P("paused", "bool"), P("type", "str", "")),
        lambda c, p, _kind: _done(c.set_paused)(p),
    ),
    "get_settling": ((), lambda c: c.settling()),
    "get_calibrated": ((), lambda c: c.calibrated()),
    "clear_calibration": ((P("which", "str", "both"),), lambda c, _w: _done(c.clear_calibration)()),
    "flip_calibration": ((), lambda c: _done(c.flip_calibration)()),
    "get_lock_position": ((), lambda c: _xy(c.lock_position())),
    "set_lock_position": (
        (P("x", "number"), P("y", "number"), P("exact", "bool", True)),
        lambda c, x, y, e: _done(c.set_lock_position)(x, y, e),
    ),
    "find_star": ((P("roi", "roi", None),), lambda c, _roi: _xy(c.star_position())),
    "get_star_image": ((), None),
    "get_pixel_scale": ((), lambda c: c.pixel_scale()),
    "get_exposure": ((), lambda c: c.exposure_ms()),
    "set_exposure": ((P("exposure", "int"),), lambda c, ms: _done(c.set_exposure)(ms)),
    "get_exposure_durations": ((), lambda c: [c.exposure_ms()]),
    "get_camera_binning": ((), lambda c: c.camera_binning()),
    "get_camera_frame_size": ((), lambda c: _pair(c.frame_size())),
    "get_search_region": ((), lambda c: c.search_region()),
    "get_profiles": ((), lambda c: [{"id": _PROFILE_ID, "name": c.profile_name()}]),
    "get_profile": ((), lambda c: {"id": _PROFILE_ID, "name": c.profile_name()}),
    "set_profile": ((P("id", "int"),), _set_profile),
    "get_current_equipment": ((), _equipment),
    "get_dec_guide_mode": ((), lambda c: c.dec_guide_mode()),
    "set_dec_guide_mode": ((P("mode", "str"),), _dec_mode),
    "get_guide_output_enabled": ((), lambda c: c.output_enabled()),
    "set_guide_output_enabled": (
        (P("enabled", "bool"),),
        lambda c, e: _done(c.set_output_enabled)(e),
    ),
    "get_lock_shift_enabled": ((), lambda c: False),
    "get_lock_shift_params": (
        (),
        lambda c: {"enabled": False, "rate": [0.0, 0.0], "units": "arcsec/hr", "axes": "RA/Dec"},
    ),
    "get_algo_param_names": (
        (P("axis", "str"),),
        lambda c, axis: list(c.algo_params(_axis("get_algo_param_names", axis))),
    ),
    "get_algo_param": ((P("axis", "str"), P("name", "str")), _algo_param),
    "set_algo_param": (
        (P("axis", "str"), P("name", "str"), P("value", "number")),
        lambda c, axis, n, v: _done(c.set_algo_param)(_axis("set_algo_param", axis), n, v),
    ),
}
"""Every method answered: its parameters, and how (None: known to PHD2, not offered)."""


def call(control: Control, method, params) -> Any:
    """The result of ``method`` with ``params``; raises `RpcError` for a bad request."""
    if not isinstance(method, str):
        msg = f'"method" must be a string naming a PHD2 method, got {json_type(method)}'
        raise RpcError(METHOD_NOT_FOUND, msg)
    spec, answer = METHODS.get(method, ((), None))
    if answer is None:
        what = "is not offered by this science-frame guider" if method in METHODS else "is unknown"
        raise RpcError(METHOD_NOT_FOUND, f"method {method!r} {what}")
    bound = _bind(method, params, spec)
    return answer(control, *bound.values())

"""The observatory configuration file, ``observatory.toml``: loading, checking, a template.

One file says how the mount is driven, how the camera sits on the sky, which FITS
header keywords the camera software writes, how the control loop and the measurement
are tuned, and where a run keeps its log. `load_config` reads and checks every key and
raises one `ConfigError` listing every problem; `template` returns a commented file with
every key at its default. The ``[control]`` and ``[measure]`` keys are the fields of
`ControlSettings` and `MeasureOptions`, with their defaults.

The modules, from the bottom up: ``checks`` (one value), ``tables`` (one table's
dataclass), ``schema`` (every key), ``read`` (every key given), ``rules`` (keys that
depend on each other), ``model`` (`Config`), ``load`` (the file), ``template_file``.
"""

from donutguide.config.error import ConfigError
from donutguide.config.load import load_config
from donutguide.config.model import Config
from donutguide.config.tables import (
    BACKENDS,
    CameraConfig,
    KeywordConfig,
    MeasureConfig,
    MountConfig,
    RunConfig,
)
from donutguide.config.template_file import template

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

"""The tables of ``observatory.toml`` other than ``[control]``, as frozen dataclasses.

``[control]`` is `donutguide.settings.ControlSettings` itself and ``[keywords]`` is
`donutguide.sources.headers.HeaderKeywords` (named `KeywordConfig` here); `Config` (in
`donutguide.config.model`) holds all six tables.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from donutguide.measure.options import MeasureOptions
from donutguide.settings import DEFAULT_MAX_SHIFT
from donutguide.sources.headers import HeaderKeywords

KeywordConfig = HeaderKeywords  # ``[keywords]``

__all__ = [
    "BACKENDS",
    "INDI_ADDRESS",
    "INDI_DEVICE",
    "CameraConfig",
    "KeywordConfig",
    "MeasureConfig",
    "MountConfig",
    "RunConfig",
]

BACKENDS = ("indi", "alpaca", "none")  # "none": a dry run, corrections are logged, not sent
INDI_ADDRESS = "127.0.0.1:7624"
INDI_DEVICE = "Telescope Simulator"


@dataclass(frozen=True)
class MountConfig:
    """``[mount]``: the backend, where it listens, and how pulses are timed.

    The backend ``"none"`` is a dry run: frames are measured and the corrections that
    would be sent are logged, but no mount is driven and no address is needed.
    """

    backend: str = "indi"
    address: str | None = INDI_ADDRESS
    device: str | int = INDI_DEVICE
    timeout: float = 10.0
    guide_rates: tuple[float, float] | None = None
    settle: float = 1.0


@dataclass(frozen=True)
class CameraConfig:
    """``[camera]``: the optics, or a calibration file that replaces them; and the guide
    camera the guider exposes itself (``source``, "" for none) with its exposures."""

    plate_scale: float | None = 1.0
    angle: float = 0.0
    parity: int = 1
    pier_side: str = "west"
    calibration: Path | None = None
    source: str = ""
    exposure: float = 1.0
    binning: int = 1
    gain: float | None = None
    subframe: int = 0
    save_frames: bool = False
    keep_mb: float = 1000.0
    exposure_timeout: float = 20.0


@dataclass(frozen=True)
class MeasureConfig:
    """``[measure]``: which pixels to use, and the `MeasureOptions` (``options``)."""

    mask: Path | None = None
    region: str | None = None
    border: int = 0
    max_shift: float = DEFAULT_MAX_SHIFT
    options: MeasureOptions = field(
        default_factory=lambda: MeasureOptions(max_shift=DEFAULT_MAX_SHIFT)
    )

    def option_kwargs(self) -> dict[str, Any]:
        """The `MeasureOptions` other than ``max_shift``, e.g. for ``Guider(measure_options=)``."""
        fields = dataclasses.fields(MeasureOptions)
        return {f.name: getattr(self.options, f.name) for f in fields if f.name != "max_shift"}

    def reference_kwargs(self, *, max_shift: bool = True) -> dict[str, Any]:
        """Keyword arguments of `donutguide.Reference`: the pixels to use and every option
        (``max_shift`` among them unless ``max_shift`` is False)."""
        pixels = {"region": self.region, "mask": self.mask, "border": self.border}
        options = {**pixels, **self.option_kwargs()}
        return {**options, "max_shift": self.max_shift} if max_shift else options


@dataclass(frozen=True)
class RunConfig:
    """``[run]``: where the log goes, where frames arrive, their cadence, and the monitor."""

    folder: Path = Path("runs/observatory")
    watch: Path | None = None
    cadence: float = 0.0
    give_up: float = 10.0
    file_settle: float = 0.5
    quiet: float = 0.0
    phd2_port: int = 4400
    phd2_host: str = "127.0.0.1"
    monitor_port: int = 8400
    monitor_host: str = "127.0.0.1"
    phd2_log: bool = True

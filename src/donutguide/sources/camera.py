"""The `Camera` protocol: a guide camera the guider exposes itself, as PHD2 does.

A camera is told how to read out (`Readout`: binning, sub-frame, gain), started on
one exposure, and waited for; what comes back is an `Exposure`: the pixels and the
facts of that exposure. Backends: `donutguide.sources.indi_camera.IndiCamera` and
`donutguide.sources.alpaca_camera.AlpacaCamera`; `donutguide.sources.camera_loop`
runs the exposure loop over any of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from donutguide.errors import DonutguideError

__all__ = [
    "Camera",
    "CameraError",
    "CameraTimeout",
    "Exposure",
    "ExposureFailed",
    "Readout",
    "Subframe",
    "check_duration",
    "under_way",
]


class CameraError(DonutguideError):
    """The camera (or its server) failed or is unreachable; the message says why."""


class CameraTimeout(CameraError):
    """An exposure did not complete in the time allowed."""


class ExposureFailed(CameraError):
    """The camera is there but refused or failed the exposure (its driver said why)."""


@dataclass(frozen=True)
class Subframe:
    """A region of the sensor, in unbinned pixels: first column ``x``, first row ``y``."""

    x: int
    y: int
    width: int
    height: int


@dataclass(frozen=True)
class Readout:
    """How the next exposures are read out.

    Attributes
    ----------
    binning : int
        The same in x and y, >= 1.
    subframe : Subframe or None
        None: the whole sensor.
    gain : float or None
        None: leave the camera's gain as it is.
    """

    binning: int = 1
    subframe: Subframe | None = None
    gain: float | None = None

    def shape(self, sensor: tuple[int, int]) -> tuple[int, int]:
        """The (rows, columns) of a frame read this way from a (width, height) sensor."""
        width, height = (
            sensor
            if self.subframe is None
            else (
                self.subframe.width,
                self.subframe.height,
            )
        )
        return height // self.binning, width // self.binning


@dataclass(frozen=True)
class Exposure:
    """One exposure as read from the camera.

    Attributes
    ----------
    data : numpy.ndarray
        The pixels, 2-D (rows, columns).
    start : float
        Unix seconds (UTC) the exposure was started.
    duration : float
        Seconds of exposure asked for.
    readout : Readout
        How it was read out (the binning, sub-frame and gain asked for).
    header : dict
        What the camera said about it (the FITS header of an INDI BLOB), may be empty.
    """

    data: np.ndarray
    start: float
    duration: float
    readout: Readout
    header: dict = field(default_factory=dict)


@runtime_checkable
class Camera(Protocol):
    """A guide camera: connect, set the readout, start an exposure, wait for it."""

    name: str

    def connect(self) -> None:
        """Reach the camera (again); raise `CameraError` when it cannot be reached."""

    def close(self) -> None:
        """Let go of the camera (never raises)."""

    def sensor(self) -> tuple[int, int]:
        """The sensor's (width, height) in unbinned pixels."""

    def start(self, duration: float, readout: Readout) -> float:
        """Start one exposure of ``duration`` s read out as ``readout``; return its start
        (unix s). Anything the camera still holds from before is discarded."""

    def wait(self, timeout: float) -> Exposure:
        """The exposure started last, once read; `CameraTimeout` after ``timeout`` s
        (the exposure may still complete: `wait` may be called again)."""

    def forget_readout(self) -> None:
        """Send the whole readout again with the next exposure."""


def check_duration(duration: float) -> None:
    """`CameraError` unless ``duration`` is a finite number of seconds > 0."""
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        msg = f"an exposure must last > 0 s, not {duration!r}"
        raise CameraError(msg)


def under_way(exposure: tuple[float, float, Readout] | None, name: str):
    """The (start, duration, readout) of the exposure under way; `CameraError` if none."""
    if exposure is None:
        msg = f"{name}: no exposure was started"
        raise CameraError(msg)
    return exposure

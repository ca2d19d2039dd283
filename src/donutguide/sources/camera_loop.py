"""The exposure loop of a guide camera: frames at a steady cadence, as `Arrival` s.

`CameraSource` exposes a `Camera` again and again (``exposure`` s every ``cadence``
s, or back to back), a full frame first and then, when asked, a sub-frame around
the guide point; it yields each image as the folder watcher yields a file, so the
guide loop and the calibration take either. A camera that goes away is said once
and reached again every few seconds; an exposure that never completes is said once
and started again; a frame whose size is not the one asked for is never measured.
Each frame may be saved as FITS with its header, the oldest deleted beyond a budget.
"""

from __future__ import annotations

import math
import shutil
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from donutguide.frames import Frame
from donutguide.sources.camera import (
    Camera,
    CameraError,
    CameraTimeout,
    ExposureFailed,
    Readout,
    Subframe,
)
from donutguide.sources.facts import FrameFacts
from donutguide.sources.folder import Arrival
from donutguide.sources.folder_camera import save_frame

__all__ = ["CameraSource", "subframe_around"]

_RETRY = 3.0  # s between attempts to reach a camera that went away
_SLICE = 0.25  # s of waiting between calls of ``idle``
_READOUT_MARGIN = 20.0  # s a camera may take beyond the exposure to deliver the image
_FREE_LEAST = 200 * 2**20  # bytes of the disk never filled by saved frames


def subframe_around(
    point: tuple[float, float], size: int, sensor: tuple[int, int], binning: int
) -> Subframe:
    """A ``size`` x ``size`` box (unbinned px, a multiple of the binning) centred on
    ``point`` (x, y, unbinned px), moved inside the ``sensor`` (width, height)."""
    step = 2 * binning
    side = [max(step, min(size, n) // step * step) for n in sensor]
    corner = [
        int(min(max(round(p - s / 2) // binning * binning, 0), n - s))
        for p, s, n in zip(point, side, sensor, strict=True)
    ]
    return Subframe(corner[0], corner[1], side[0], side[1])


class CameraSource:
    """Frames from ``camera``, one `Arrival` each, for `guide_folder` and calibration.

    Parameters
    ----------
    camera : Camera
    exposure : float
        Seconds of each exposure.
    cadence : float
        Seconds from one exposure start to the next (0: back to back).
    binning : int
    gain : float or None
        None: the camera's own.
    subframe : int
        After the first full frame, expose only a box this many unbinned pixels wide
        around ``guide_point`` (0: always the full frame).
    guide_point : (float, float) or None
        Unbinned pixel (x, y) of the sensor the sub-frame is centred on; None: the centre.
    folder : path-like
        Where frames are saved (when ``save``); the frames are named after it too.
    save : bool
        Save each frame as FITS.
    keep_mb : float
        Megabytes of saved frames kept; the oldest are deleted beyond it.
    timeout : float or None
        Seconds an exposure may take beyond its length (default 20).
    tell : callable
        Told, once each, when the camera goes away or comes back, an exposure never
        completes, a frame has the wrong size.
    field : str
        The field's name, written as ``OBJECT``.
    """

    def __init__(
        self,
        camera: Camera,
        *,
        exposure: float,
        cadence: float = 0.0,
        binning: int = 1,
        gain: float | None = None,
        subframe: int = 0,
        guide_point: tuple[float, float] | None = None,
        folder: str | Path = "frames",
        save: bool = False,
        keep_mb: float = 1000.0,
        timeout: float | None = None,
        tell: Callable[[str], None] | None = None,
        field: str = "",
    ):
        self.camera = camera
        self.exposure, self.cadence = float(exposure), float(cadence)
        self.binning, self.gain = int(binning), gain
        self.subframe_size, self.guide_point = int(subframe), guide_point
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.save, self.keep_bytes = save, keep_mb * 2**20
        self.margin = _READOUT_MARGIN if timeout is None else float(timeout)
        self.tell = tell or (lambda message: None)
        self.field = field
        self.prefix = time.strftime("guide-%Y%m%d-%H%M%S", time.gmtime())
        self.count = 0
        self.starts: deque[float] = deque(maxlen=200)
        self.discarded = 0
        self.shape: tuple[int, int] | None = None  # (rows, columns) of the last frame
        self._saved: deque[tuple[Path, int]] = deque()
        self._not_before = 0.0
        self._connected = False
        self._told: set[str] = set()
        self._full_done = False

    # -- what the guider may change or read --------------------------------------------

    def not_before(self, t: float) -> None:
        """Start no exposure before unix time ``t`` (the mount moves until then)."""
        self._not_before = max(self._not_before, t)

    def cadence_achieved(self) -> float:
        """The median time from one exposure start to the next so far, s (NaN: < 2)."""
        starts = list(self.starts)
        return float(np.median(np.diff(starts))) if len(starts) > 1 else math.nan

    def readout(self) -> Readout:
        """How the next exposure is read out."""
        box = None
        if self.subframe_size and self._full_done:
            sensor = self.camera.sensor()
            point = self.guide_point or ((sensor[0] - 1) / 2, (sensor[1] - 1) / 2)
            box = subframe_around(point, self.subframe_size, sensor, self.binning)
        return Readout(self.binning, box, self.gain)

    # -- the loop ----------------------------------------------------------------------

    def arrivals(
        self,
        stop: threading.Event | None = None,
        *,
        existing: bool = True,
        idle: Callable[[], None] | None = None,
    ) -> Iterator[Arrival]:
        """Expose until ``stop`` is set, yielding each frame (``existing`` is ignored:
        a camera has no earlier frames)."""
        del existing
        stop = stop or threading.Event()
        idle = idle or (lambda: None)
        next_start = 0.0
        while not stop.is_set():
            if not self._reach(stop, idle):
                continue
            self._pause_until(max(next_start, self._not_before), stop, idle)
            if stop.is_set():
                return
            arrival = self._one(stop, idle)
            if arrival is None:
                continue
            next_start = arrival.t_start + self.cadence
            yield arrival

    def _reach(self, stop: threading.Event, idle: Callable[[], None]) -> bool:
        """Connect when not connected; False (after a pause) when the camera is away."""
        if self._connected:
            return True
        try:
            self.camera.connect()
        except CameraError as error:
            self._say("away", f"the camera is unreachable: {error}; trying again")
            self._pause_until(time.time() + _RETRY, stop, idle)
            return False
        if "away" in self._told:
            self._told.discard("away")
            self.tell(f"the camera ({self.camera.name}) is back")
        self._connected = True
        return True

    def _one(self, stop: threading.Event, idle: Callable[[], None]) -> Arrival | None:
        """One exposure, as an Arrival; None when it failed (said) or ``stop`` was set."""
        try:
            readout = self.readout()
            expected = readout.shape(self.camera.sensor())
            start = self.camera.start(self.exposure, readout)
            exposure = self._wait(stop, idle)
        except CameraTimeout as error:
            self._say("timeout", f"{error}; starting another")
            return None
        except ExposureFailed as error:
            self._say("failed", f"{error}; trying again")
            self._pause_until(time.time() + _RETRY, stop, idle)
            return None
        except CameraError as error:
            self._connected = False
            self._say("away", f"lost the camera: {error}; trying again")
            return None
        if exposure is None:
            return None
        self._told.difference_update(("timeout", "failed"))
        if exposure.data.shape != expected:
            self.discarded += 1
            self.camera.forget_readout()
            got = "x".join(str(n) for n in exposure.data.shape[::-1])
            self._say(
                "size",
                f"the camera sent a {got} frame where {expected[1]}x{expected[0]} was asked "
                "for (the binning or sub-frame changed?): not measured",
            )
            return None
        self._told.discard("size")
        self.starts.append(start)
        self.shape = expected
        return self._arrival(exposure.data, start, readout, exposure.header)

    def _wait(self, stop: threading.Event, idle: Callable[[], None]):
        deadline = time.monotonic() + self.exposure + self.margin
        while not stop.is_set():
            left = deadline - time.monotonic()
            try:
                return self.camera.wait(min(_SLICE, max(left, 0.01)))
            except CameraTimeout:
                if left <= 0:
                    what = f"{self.camera.name}: the {self.exposure:g} s exposure"
                    msg = f"{what} did not complete within {self.exposure + self.margin:g} s"
                    raise CameraTimeout(msg) from None
            idle()
        return None

    def _arrival(self, data: np.ndarray, start: float, readout: Readout, told: dict) -> Arrival:
        self.count += 1
        self._full_done = True
        box = readout.subframe
        origin = (0, 0) if box is None else (box.x // readout.binning, box.y // readout.binning)
        header = {
            "EXPTIME": self.exposure,
            "XBINNING": readout.binning,
            "YBINNING": readout.binning,
            "XORGSUBF": origin[0],
            "YORGSUBF": origin[1],
            "IMAGETYP": "LIGHT",
            "OBJECT": self.field,
            "INSTRUME": self.camera.name[:68],
            "DATE-OBS": start,
        }
        if readout.gain is not None:
            header["GAIN"] = readout.gain
        for key in ("PIERSIDE", "FOCALLEN", "SCALE", "CCD-TEMP"):
            if key in told:
                header[key] = told[key]
        path = self.folder / f"{self.prefix}-{self.count:05d}.fits"
        facts = FrameFacts(
            start=start,
            exposure=self.exposure,
            field=self.field,
            binning=readout.binning,
            image_type="light",
            origin=origin,
        )
        frame = Frame(data=data, header=header, path=str(path), facts=facts)
        if self.save:
            self._keep(frame, path, start)
        return Arrival(path, frame, start, self.exposure, "frame", facts=facts)

    def close(self) -> None:
        """Let go of the camera (never raises)."""
        self.camera.close()

    def _keep(self, frame: Frame, path: Path, start: float) -> None:
        """Save the frame; delete the oldest saved beyond the budget; never fill the disk."""
        size = frame.data.nbytes + 8640
        try:
            if shutil.disk_usage(self.folder).free < _FREE_LEAST + size:
                self._say("disk", f"the disk of {self.folder} is nearly full: frames not saved")
                return
            save_frame(frame, path, start)
        except OSError as error:
            self._say("disk", f"cannot save frames into {self.folder}: {error}")
            return
        self._told.discard("disk")
        self._saved.append((path, size))
        total = sum(n for _, n in self._saved)
        while self._saved and total > self.keep_bytes:
            old, n = self._saved.popleft()
            old.unlink(missing_ok=True)
            total -= n

    def _pause_until(self, t: float, stop: threading.Event, idle: Callable[[], None]) -> None:
        while not stop.is_set() and time.time() < t:
            idle()
            stop.wait(min(_SLICE, max(t - time.time(), 0.0)))

    def _say(self, kind: str, message: str) -> None:
        if kind not in self._told:
            self._told.add(kind)
            self.tell(message)

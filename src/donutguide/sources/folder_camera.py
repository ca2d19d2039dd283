"""A simulated camera that saves a FITS frame into a folder at a steady cadence, in
real time, as a camera program does; and the simulated mount on the wall clock.

With both, ``donutguide guide --simulate`` runs the real folder-guiding path end
to end with no hardware: the guider watches the folder, measures each frame and
pulses the mount, whose pointing error the next frames show.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import os
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from astropy.io import fits

from donutguide.frames import Frame
from donutguide.mounts.base import Direction, MountBase, Pulse
from donutguide.mounts.simulated import SimulatedMount
from donutguide.sources.simulated import SimulatedCamera

__all__ = ["ClockedMount", "FolderCamera", "save_frame"]


class ClockedMount(MountBase):
    """A `SimulatedMount` whose time is the wall clock (s since ``start``), safe to
    share between the guider and the camera."""

    def __init__(self, mount: SimulatedMount, start: float | None = None):
        self.mount = mount
        self.start = time.time() if start is None else start
        self.lock = threading.RLock()

    def clock(self) -> float:
        """Now, on the mount's clock."""
        return time.time() - self.start

    def pulse_guide(self, direction: Direction, duration_ms: float) -> Pulse:
        with self.lock:
            self.mount.now = self.clock()
            return self.mount.pulse_guide(direction, duration_ms)

    def is_pulse_guiding(self) -> bool:
        with self.lock:
            self.mount.now = self.clock()
            return self.mount.is_pulse_guiding()

    def wait_pulses(self, timeout: float) -> bool:
        """Wait until no pulse runs (at most ``timeout`` s); True when none does."""
        deadline = time.monotonic() + timeout
        while self.is_pulse_guiding():
            if time.monotonic() > deadline:
                return False
            time.sleep(0.01)
        return True

    def guide_rates(self) -> tuple[float, float]:
        return self.mount.guide_rates()

    def declination(self) -> float:
        return self.mount.declination()

    def pier_side(self) -> str:
        return self.mount.pier_side()


class FolderCamera:
    """Exposes and saves ``sim-DATE-TIME-NNNNN.fits`` into ``folder`` every ``cadence`` s.

    Parameters
    ----------
    camera : SimulatedCamera
        Renders the frames; its mount must be the one ``clocked`` wraps.
    clocked : ClockedMount
    folder : Path
    cadence : float
        Seconds from one exposure start to the next; the exposure is most of it.
    on_problem : callable or None
        Told (one line) when a frame cannot be saved (a full disk, no file descriptor
        left) and when saving works again; None: standard error. The camera goes on:
        a frame it cannot save is lost, as a real camera program's would be.
    """

    def __init__(
        self,
        camera: SimulatedCamera,
        clocked: ClockedMount,
        folder: Path,
        cadence: float,
        on_problem: Callable[[str], None] | None = None,
    ):
        if not cadence > 0:
            msg = f"the cadence must be a positive number of seconds, got {cadence!r}"
            raise ValueError(msg)
        self.camera, self.clocked, self.folder = camera, clocked, Path(folder)
        self.cadence = cadence
        self.camera.exposure = 0.8 * cadence
        self.camera.readout = 0.2 * cadence
        self.folder.mkdir(parents=True, exist_ok=True)
        self.written = 0
        self.lost = 0  # frames that could not be saved
        self._say = on_problem or (lambda message: print(message, file=sys.stderr, flush=True))
        self._failing = False
        self.prefix = time.strftime("sim-%Y%m%d-%H%M%S", time.gmtime())
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="folder-camera", daemon=True)

    def start(self) -> FolderCamera:
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop after the exposure under way (not saved)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=10.0)

    def _run(self) -> None:
        start = time.time()
        while not self._stop.is_set():
            if self._stop.wait(max(0.0, start + self.camera.exposure - time.time())):
                return
            self._save_or_say(start)
            start += self.cadence
            self._stop.wait(max(0.0, start - time.time()))

    def _save_or_say(self, start: float) -> None:
        """Save one exposure; a failure is said once (until saving works again)."""
        try:
            self.save(start)
        except OSError as error:
            self.lost += 1
            if not self._failing:
                self._failing = True
                self._say(f"simulated camera: cannot save a frame: {error}; trying every frame")
            return
        if self._failing:
            self._failing = False
            self._say(f"simulated camera: saving again ({self.lost} frame(s) lost)")

    def save(self, start: float) -> Path:
        """Render the exposure that started at ``start`` (unix s) and save it."""
        with self.clocked.lock:
            self.camera.mount.now = start - self.clocked.start
            frame, _ = self.camera.expose()
        self.written += 1
        path = self.folder / f"{self.prefix}-{self.written:05d}.fits"
        return save_frame(frame, path, start, OBJCTDEC=self.camera.mount.declination())


def save_frame(frame: Frame, path: Path, start: float, **extra) -> Path:
    """Save ``frame`` as a FITS file at ``path`` as camera programs do: whole at once
    (written under a hidden name, then renamed), ``DATE-OBS`` the exposure's ``start``
    (unix s, as UTC), ``extra`` keywords added."""
    header = fits.Header()
    for key, value in {**frame.header, **extra}.items():
        if key != "DATE-OBS":
            header[key] = value
    stamp = dt.datetime.fromtimestamp(start, tz=dt.timezone.utc)
    header["DATE-OBS"] = stamp.strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3]
    partial = path.with_name(f".{path.name}")
    try:
        fits.PrimaryHDU(np.asarray(frame.data), header).writeto(partial, overwrite=True)
        os.replace(partial, path)
    except OSError:
        with contextlib.suppress(OSError):  # no half-written file left behind
            partial.unlink()
        raise
    return path

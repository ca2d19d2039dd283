"""A camera for the real-server tests: frames rendered from the pointing a mount reports.

The star positions follow the mount's reported RA/Dec (relative to where it
pointed at the start) plus an injected offset and drift, through the simulated
camera's optics; each frame is written as a FITS file (atomically, as camera
software does) into the watched folder, with DATE-OBS and EXPTIME.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from donutguide.mounts.base import MountError
from donutguide.sources.folder_camera import save_frame
from donutguide.sources.simulated import SimulatedCamera, Sky

__all__ = ["PointingCamera"]


class PointingCamera:
    """Renders what a camera on ``mount`` would see; ``offset`` and ``drift`` are injected.

    Parameters
    ----------
    mount : object with ``pointing() -> (ra_deg, dec_deg)``
    folder : Path
        Where frames are written.
    plate_scale : float
        Arcsec per pixel.
    drift : (float, float)
        Injected drift, arcsec per second on the sky (West, North).
    """

    def __init__(self, mount, folder: Path, *, plate_scale: float, drift=(0.0, 0.0), seed=1):
        self.mount, self.folder = mount, Path(folder)
        self.plate_scale = plate_scale
        self.ra0, self.dec0 = mount.pointing()
        self.offset = np.zeros(2)  # arcsec (West, North), injected
        self.drift = np.asarray(drift, dtype=float)
        self.t0 = time.time()
        self.last = (self.ra0, self.dec0)
        side = mount.pier_side()
        self.side = side if side in ("east", "west") else "west"  # a camera on the west side
        self.count = 0
        self.now = 0.0
        self.camera = SimulatedCamera(
            mount=self,
            shape=(160, 160),
            plate_scale=plate_scale,
            exposure=0.1,
            readout=0.0,
            substeps=1,
            sky=Sky(fwhm=3.0),
            n_stars=25,
            seed=seed,
        )

    # what SimulatedCamera asks of its mount: the side the real mount reports
    def pier_side(self) -> str:
        return self.side

    def error(self, t):
        """Pointing offset (West, North) in arcsec on the sky: reported motion + injected."""
        ra, dec = self.last
        west = -(ra - self.ra0) * 3600.0 * math.cos(math.radians(self.dec0))
        north = (dec - self.dec0) * 3600.0
        injected = self.offset + self.drift * (time.time() - self.t0)
        return np.atleast_1d(west + injected[0]), np.atleast_1d(north + injected[1])

    def position(self) -> np.ndarray:
        """Where the stars are now, in pixels from where they started."""
        return self.camera.star_offset(0.0)[:, 0]

    def shift_by(self, dx: float, dy: float) -> None:
        """Inject a jump of the stars by (dx, dy) px."""
        jacobian = self.camera.jacobian()
        self.offset += np.linalg.solve(jacobian, [dx, dy])

    def expose(self, name: str | None = None) -> tuple[Path, np.ndarray]:
        """Write one frame from the pointing now; return its path and the true star offset."""
        try:
            self.last = self.mount.pointing()
            side = self.mount.pier_side()
            self.side = side if side in ("east", "west") else "west"
        except MountError:
            pass  # the mount is away: the stars stay where they were
        started = time.time()
        frame, truth = self.camera.expose()
        self.count += 1
        path = self.folder / (name or f"science-{self.count:04d}.fits")
        save_frame(frame, path, started)
        return path, np.array([truth["x"], truth["y"]])

"""Where frames come from: a folder the camera software writes into, a guide camera the
guider exposes itself (INDI or Alpaca, `CameraSource`), or a simulated camera."""

from donutguide.sources.camera import Camera, CameraError, Readout, Subframe
from donutguide.sources.camera_loop import CameraSource
from donutguide.sources.folder import Arrival, FolderSource
from donutguide.sources.simulated import SimulatedCamera, Sky

__all__ = [
    "Arrival",
    "Camera",
    "CameraError",
    "CameraSource",
    "FolderSource",
    "Readout",
    "SimulatedCamera",
    "Sky",
    "Subframe",
]

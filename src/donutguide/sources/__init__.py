"""Where frames come from: a folder the camera software writes into, or a simulated camera."""

from donutguide.sources.folder import Arrival, FolderSource
from donutguide.sources.simulated import SimulatedCamera, Sky

__all__ = ["Arrival", "FolderSource", "SimulatedCamera", "Sky"]

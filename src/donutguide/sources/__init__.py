"""Where frames come from: a simulated camera (and, later, a folder watcher)."""

from donutguide.sources.simulated import SimulatedCamera, Sky

__all__ = ["SimulatedCamera", "Sky"]

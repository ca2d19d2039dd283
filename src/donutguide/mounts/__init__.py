"""Layer 3, actuation: one small class per mount backend behind the `Mount` protocol."""

from donutguide.mounts.base import Direction, Mount, MountError, Pulse
from donutguide.mounts.simulated import MountModel, SimulatedMount

__all__ = ["Direction", "Mount", "MountError", "MountModel", "Pulse", "SimulatedMount"]

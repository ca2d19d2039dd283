"""Layer 3, actuation: one small class per mount backend behind the `Mount` protocol."""

from donutguide.mounts.alpaca import AlpacaMount
from donutguide.mounts.base import Direction, Mount, MountBase, MountError, MountNotice, Pulse
from donutguide.mounts.dry_run import DryRunMount
from donutguide.mounts.indi import IndiMount
from donutguide.mounts.reconnecting import ReconnectingMount
from donutguide.mounts.simulated import MountModel, SimulatedMount

__all__ = [
    "AlpacaMount",
    "Direction",
    "DryRunMount",
    "IndiMount",
    "Mount",
    "MountBase",
    "MountError",
    "MountModel",
    "MountNotice",
    "Pulse",
    "ReconnectingMount",
    "SimulatedMount",
]

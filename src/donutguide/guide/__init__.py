"""Layer 2, decisions: calibration, control, the reference library, the log, the loop."""

from donutguide.guide.calibration import Calibration, calibrate
from donutguide.guide.control import AxisControl, Controller, ControlSettings
from donutguide.guide.loop import Guider, GuiderState
from donutguide.guide.store import Store

__all__ = [
    "AxisControl",
    "Calibration",
    "ControlSettings",
    "Controller",
    "Guider",
    "GuiderState",
    "Store",
    "calibrate",
]

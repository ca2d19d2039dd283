"""``donutguide guide --simulate``: the simulated mount and camera in real time.

The simulated camera saves a frame into ``OUT/frames`` every cadence; the
guider watches that folder as it would a camera program's, and pulses the
simulated mount (drift and periodic error, the ``demo``'s default night).
"""

from __future__ import annotations

import dataclasses
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from donutguide.commands.observatory import say
from donutguide.config import Config
from donutguide.guide.calibration import Calibration
from donutguide.night import NIGHTS, rig
from donutguide.sources.folder_camera import ClockedMount, FolderCamera

__all__ = ["Simulation", "simulation"]

_FILE_SETTLE = 0.1  # s: the simulated camera renames each file into place when complete


@dataclass(frozen=True)
class Simulation:
    """The configuration to guide with, and the simulated mount and camera."""

    config: Config
    mount: ClockedMount
    camera: FolderCamera
    calibration: Calibration


def simulation(config: Config, out: Path, cadence: float) -> Simulation:
    """The simulated night's parts; frames go to ``out/frames``, the log to ``out``.

    The references of an earlier simulation are removed (each starts afresh).
    """
    night = NIGHTS["default"]
    frames = out / "frames"
    shutil.rmtree(out / "references", ignore_errors=True)
    shutil.rmtree(frames, ignore_errors=True)
    mount, camera, calibration = rig(night)
    camera.field_name = f"SIMULATED-{time.strftime('%H%M%S')}"
    clocked = ClockedMount(mount)
    settings = dataclasses.replace(
        config,
        run=dataclasses.replace(
            config.run, folder=out, watch=frames, cadence=cadence, file_settle=_FILE_SETTLE
        ),
        mount=dataclasses.replace(config.mount, backend="simulated", settle=0.0),
        camera=dataclasses.replace(config.camera, plate_scale=night.plate_scale),
    )
    return Simulation(
        settings,
        clocked,
        FolderCamera(camera, clocked, frames, cadence, on_problem=say),
        calibration,
    )

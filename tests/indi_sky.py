"""The real INDI telescope and CCD simulators on one server, with a synthetic sky.

The CCD simulator draws the stars the ``gsc`` program lists (`tests.gsc_standin`,
put first on the server's PATH) where the telescope simulator points; guide pulses
to the telescope move them, and its ``SIMULATOR_SETTINGS`` add periodic error.
"""

from __future__ import annotations

import contextlib
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from donutguide.mounts.indi import IndiMount
from donutguide.sources.indi_camera import IndiCamera
from tests.gsc_standin import install
from tests.indi_server import IndiServer, point_west_of_meridian, running_indi

__all__ = ["CCD", "DEC", "RA", "TELESCOPE", "Sky", "indi_sky", "simulate"]

RA, DEC = 150.0, 60.0
TELESCOPE, CCD = "Telescope Simulator", "CCD Simulator"


@dataclass
class Sky:
    """The server, the mount on it and the camera on it (both connected)."""

    server: IndiServer
    mount: IndiMount
    camera: IndiCamera

    def reconnect(self) -> None:
        """After the server restarted: the mount connected and pointed again."""
        self.mount.close()
        self.mount = IndiMount(self.server.address, TELESCOPE).connect()
        point_west_of_meridian(self.mount, RA, DEC)


def simulate(camera: IndiCamera, **settings: float) -> None:
    """Set some of the CCD simulator's ``SIMULATOR_SETTINGS`` (``SIM_PEMAX=30`` ...)."""
    client = camera.client
    client.send("Number", CCD, "SIMULATOR_SETTINGS", settings)

    def taken():
        vector = client.vector(CCD, "SIMULATOR_SETTINGS")
        return vector is not None and all(
            abs(vector.values.get(name, float("nan")) - value) < 1e-6
            for name, value in settings.items()
        )

    client.wait(taken, f"setting the CCD simulator's {sorted(settings)}")


@contextlib.contextmanager
def indi_sky(**settings: float) -> Iterator[Sky]:
    """Both simulators on a private server, the telescope tracking at (RA, DEC) west of
    the meridian, the camera connected; ``settings`` as for `simulate`."""
    with tempfile.TemporaryDirectory(prefix="donutguide-sky-") as folder:
        tools = Path(folder) / "bin"
        install(tools)
        with running_indi(("indi_simulator_telescope", "indi_simulator_ccd"), tools) as server:
            mount = IndiMount(server.address, TELESCOPE).connect()
            camera = IndiCamera(server.address, CCD)
            sky = Sky(server, mount, camera)
            try:
                point_west_of_meridian(mount, RA, DEC)
                camera.connect()
                if settings:
                    simulate(camera, **settings)
                yield sky
            finally:
                sky.camera.close()
                sky.mount.close()

"""The PHD2-compatible server of ``donutguide guide``: imaging programs drive the guider."""

from __future__ import annotations

import ipaddress
import time

from donutguide.commands.common import fail
from donutguide.config import Config
from donutguide.guide.loop import Guider
from donutguide.guide.remote import GuiderControl
from donutguide.serve.phd2_server import Phd2Server

__all__ = ["serve_phd2"]


def _local(host: str) -> bool:
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"


def serve_phd2(
    settings: Config,
    guider: Guider,
    port: int,
    host: str,
    say,
    mount_name: str,
    asked: bool,
    camera=None,
) -> Phd2Server | None:
    """The guider's server for imaging programs on ``host:port`` (None for port 0).

    A port that cannot be opened ends the command when ``asked`` (given on the
    command line), and is warned of otherwise (the configuration's or the default).

    Its remote control (which also dithers every ``control.dither_every`` frames)
    follows the guider either way; ``camera`` is the guide camera's exposure loop, when
    the guider exposes one.
    """
    name = f"FITS files in {settings.run.watch}" if camera is None else camera.camera.name
    control = GuiderControl(
        guider,
        pixel_scale=settings.camera.plate_scale,
        profile=settings.source or "observatory.toml",
        equipment={"camera": name, "mount": mount_name},
        camera=camera,
    )
    if port == 0:
        return None
    try:
        server = Phd2Server(control, control.bus, host=host, port=port, mount=mount_name, say=say)
    except OSError as error:
        message = (
            f"cannot serve the PHD2 protocol on {host}:{port}: {error} (is PHD2 or another "
            "guider running? choose another --phd2-port, or 0 for none)"
        )
        if asked:  # the command line asked for it: it cannot be done
            raise fail(message) from None
        # the night is not lost for it; the console prints the guider's warnings
        guider.note(time.time(), f"{message}; guiding on without it", "warning")
        return None
    if not _local(host):
        say(
            f"warning: the PHD2-compatible server listens on {host}:{server.port}, reachable "
            "from other computers; the protocol has no authentication: anyone who can reach "
            "it can move the mount"
        )
    say(f"PHD2-compatible server on {host}:{server.port} (imaging programs: guider 'PHD2')")
    return server.start()

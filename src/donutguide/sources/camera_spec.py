"""Which guide camera: ``indi:DEVICE@HOST:PORT`` or ``alpaca:HOST:PORT/N``, read once.

The same words on the command line (``guide --camera``) and in ``observatory.toml``
(``camera.source``); ``indi:CCD Simulator@unix:/path/to/socket`` names a server on a
socket file.
"""

from __future__ import annotations

from dataclasses import dataclass

from donutguide.errors import InputError
from donutguide.mounts.base import MountError
from donutguide.mounts.indi_client import parse_address
from donutguide.sources.camera import Camera

__all__ = ["CAMERA_FORMS", "CameraSpec", "open_camera", "parse_camera"]

CAMERA_FORMS = (
    '"indi:DEVICE@HOST:PORT" (e.g. indi:CCD Simulator@127.0.0.1:7624) or "alpaca:HOST:PORT/N"'
)


@dataclass(frozen=True)
class CameraSpec:
    """A camera named by its backend, its server's address and its device."""

    backend: str
    address: str
    device: str | int


def parse_camera(spec: str) -> CameraSpec:
    """The `CameraSpec` of ``spec``; `InputError` saying the forms expected otherwise."""
    backend, _, rest = str(spec).partition(":")
    problem = ""
    if backend == "indi":
        device, at, address = rest.rpartition("@")
        if not at:
            problem = "names no server (DEVICE@HOST:PORT)"
        elif not device.strip():
            problem = "names no device before '@'"
        else:
            try:
                parse_address(address)
            except MountError:
                problem = f"has {address!r} where host:port or unix:/path is expected"
            else:
                return CameraSpec("indi", address, device.strip())
    elif backend == "alpaca":
        address, slash, number = rest.rpartition("/")
        host, colon, port = address.rpartition(":")
        if not (slash and number.isdigit() and colon and host and port.isdigit()):
            problem = "is not alpaca:HOST:PORT/N (N: the camera's device number)"
        else:
            return CameraSpec("alpaca", address, int(number))
    else:
        problem = "names no backend"
    msg = f"camera {spec!r} {problem}; expected {CAMERA_FORMS}"
    raise InputError(msg)


def open_camera(spec: CameraSpec, timeout: float = 10.0) -> Camera:
    """The camera `spec` names (not yet connected)."""
    if spec.backend == "indi":
        from donutguide.sources.indi_camera import IndiCamera

        return IndiCamera(spec.address, str(spec.device), timeout=timeout)
    from donutguide.sources.alpaca_camera import AlpacaCamera

    return AlpacaCamera(spec.address, int(spec.device), timeout=timeout)

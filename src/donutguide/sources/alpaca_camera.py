"""A guide camera driven over ASCOM Alpaca (HTTP), with ``alpyca`` for its properties.

Binning (``BinX``/``BinY``) and the sub-frame (``StartX``/``StartY``/``NumX``/``NumY``,
binned pixels) are sent only when they change, the gain only when it differs;
``StartExposure`` starts a light frame, ``ImageReady`` is polled, and the image is
read from ``imagearray`` asking for ``application/imagebytes`` (ImageBytes version 1:
a 44-byte header of little-endian int32, then the pixels, x varying slowest), with
the JSON form as the fallback. Every request carries ``ClientID`` and
``ClientTransactionID`` (alpyca's, shared with its own requests).
"""

from __future__ import annotations

import struct
import time
from typing import Any

import numpy as np
import requests
from alpaca.camera import Camera as AlpacaDevice
from alpaca.device import Device

from donutguide.mounts.alpaca import _TimeoutSession
from donutguide.sources.camera import (
    CameraError,
    CameraTimeout,
    Exposure,
    Readout,
    check_duration,
    under_way,
)

__all__ = ["AlpacaCamera", "image_from_bytes"]

_POLL = 0.1  # s between ImageReady questions
_HEADER = struct.Struct("<11i")
_TYPES = {1: "<i2", 2: "<i4", 3: "<f8", 4: "<f4", 5: "<u8", 6: "u1", 7: "<i8", 8: "<u2", 9: "<u4"}


def image_from_bytes(body: bytes) -> np.ndarray:
    """The (rows, columns) image of an ImageBytes answer; `CameraError` for an error."""
    if len(body) < _HEADER.size:
        msg = f"an ImageBytes answer of {len(body)} bytes is shorter than its 44-byte header"
        raise CameraError(msg)
    version, error, _, _, start, _, kind, rank, width, height, _ = _HEADER.unpack_from(body)
    if version != 1:
        msg = f"ImageBytes metadata version {version}; expected 1"
        raise CameraError(msg)
    if error:
        text = body[start:].decode("utf-8", errors="replace")
        msg = f"the camera answered error {error}: {text}"
        raise CameraError(msg)
    if rank != 2 or kind not in _TYPES:
        msg = f"an ImageBytes image of rank {rank}, element type {kind}; expected a 2-D image"
        raise CameraError(msg)
    pixels = np.frombuffer(body, dtype=_TYPES[kind], count=width * height, offset=start)
    return pixels.reshape(width, height).T


class AlpacaCamera:
    """Alpaca camera ``number`` at ``address`` (``host:port``).

    Parameters
    ----------
    address : str
    number : int
        The device number on the server.
    timeout : float
        Seconds allowed for each request.
    """

    def __init__(self, address: str, number: int = 0, *, timeout: float = 10.0):
        self.address, self.number, self.timeout = address, int(number), float(timeout)
        self.name = f"Alpaca camera {number} at {address}"
        self.device = AlpacaDevice(address, self.number)
        self.session = _TimeoutSession(self.timeout)
        self.device.rqs = self.session
        self._sent: Readout | None = None
        self._gain: float | None = None
        self._size = (0, 0)
        self._started: tuple[float, float, Readout] | None = None
        self.image_bytes = True  # False once the server answered imagearray in JSON

    def _call(self, what: str, action, *args) -> Any:
        try:
            return action(*args)
        except Exception as error:  # alpyca raises its own, requests' and ValueError
            msg = f"{self.name}: {what} failed: {type(error).__name__}: {error}"
            raise CameraError(msg) from None

    def connect(self) -> None:
        self._call("connecting", setattr, self.device, "Connected", True)
        self._size = (
            int(self._call("reading CameraXSize", getattr, self.device, "CameraXSize")),
            int(self._call("reading CameraYSize", getattr, self.device, "CameraYSize")),
        )
        self._sent, self._started, self._gain = None, None, None

    def close(self) -> None:
        self.session.close()

    def sensor(self) -> tuple[int, int]:
        return self._size

    def forget_readout(self) -> None:
        self._sent, self._gain = None, None

    def start(self, duration: float, readout: Readout) -> float:
        check_duration(duration)
        self._set_readout(readout)
        started = time.time()
        self._call(f"starting a {duration:g} s exposure", self.device.StartExposure, duration, True)
        self._started = (started, duration, readout)
        return started

    def wait(self, timeout: float) -> Exposure:
        under_way(self._started, self.name)
        deadline = time.monotonic() + timeout
        while not self._call("asking ImageReady", getattr, self.device, "ImageReady"):
            if time.monotonic() >= deadline:
                started, duration, _ = self._started
                msg = f"{self.name}: the {duration:g} s exposure is not ready yet"
                raise CameraTimeout(msg)
            time.sleep(min(_POLL, max(deadline - time.monotonic(), 0.0)))
        started, duration, readout = self._started
        self._started = None
        return Exposure(self._image(), started, duration, readout, {})

    # -- inside --------------------------------------------------------------------

    def _set_readout(self, readout: Readout) -> None:
        sent, binning = self._sent, readout.binning
        if sent is None or sent.binning != binning:
            for name in ("BinX", "BinY"):
                self._call(f"setting {name} to {binning}", setattr, self.device, name, binning)
        if sent is None or sent.binning != binning or sent.subframe != readout.subframe:
            box = readout.subframe
            x, y, width, height = (
                (0, 0, *self._size)
                if box is None
                else (
                    box.x,
                    box.y,
                    box.width,
                    box.height,
                )
            )
            for name, value in (
                ("StartX", x // binning),
                ("StartY", y // binning),
                ("NumX", width // binning),
                ("NumY", height // binning),
            ):
                self._call(f"setting {name} to {value}", setattr, self.device, name, value)
        if readout.gain is not None and readout.gain != self._gain:
            self._call(
                f"setting Gain to {readout.gain:g}",
                setattr,
                self.device,
                "Gain",
                round(readout.gain),
            )
            self._gain = readout.gain
        self._sent = readout

    def _image(self) -> np.ndarray:
        """The last image, as ImageBytes when the server offers it, else JSON."""
        url = f"{self.device.base_url}/imagearray"
        with Device._ctid_lock:
            params = {
                "ClientID": str(Device._client_id),
                "ClientTransactionID": str(Device._client_trans_id),
            }
            Device._client_trans_id += 1
        try:
            response = self.session.get(
                url, params=params, headers={"Accept": "application/imagebytes"}
            )
        except requests.RequestException as error:
            msg = f"{self.name}: reading the image failed: {error}"
            raise CameraError(msg) from None
        if response.status_code != 200:
            msg = f"{self.name}: imagearray answered HTTP {response.status_code}: {response.text}"
            raise CameraError(msg)
        if "application/imagebytes" in response.headers.get("Content-Type", ""):
            return image_from_bytes(response.content)
        self.image_bytes = False
        answer = response.json()
        if answer.get("ErrorNumber"):
            msg = f"{self.name}: imagearray: {answer.get('ErrorMessage', '')}"
            raise CameraError(msg)
        return np.asarray(answer["Value"]).T

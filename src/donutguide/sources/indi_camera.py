"""A guide camera driven through an INDI server (any INDI CCD driver).

The sequence is the one INDI guiders use: connect the device; ask for its BLOBs
(the ``CCD1`` image property) on this connection, as FITS, uploaded to the client;
a light frame; then, for each exposure, ``CCD_BINNING`` and ``CCD_FRAME`` (the
sub-frame, unbinned pixels) only when they change, ``CCD_GAIN`` where the driver has
one, and ``CCD_EXPOSURE``. The image is the first ``CCD1`` BLOB that arrives after the
exposure was asked for: one that came before (a stale image) is never taken.
"""

from __future__ import annotations

import io
import time

import numpy as np
from astropy.io import fits

from donutguide.mounts.base import MountError
from donutguide.mounts.indi_client import IndiClient
from donutguide.sources.camera import (
    CameraError,
    CameraTimeout,
    Exposure,
    ExposureFailed,
    Readout,
    check_duration,
    under_way,
)

__all__ = ["IndiCamera"]

_BLOB = "CCD1"


class IndiCamera:
    """The INDI CCD ``device`` at ``address`` (``host:port`` or ``unix:/path``).

    Parameters
    ----------
    address : str
    device : str
        The INDI device name, e.g. ``"CCD Simulator"``.
    timeout : float
        Seconds allowed for the server to answer a command.
    """

    def __init__(self, address: str, device: str, *, timeout: float = 10.0):
        self.address, self.device = address, device
        self.name = f"INDI {device} at {address}"
        self.client = IndiClient(address, timeout=timeout)
        self._sent: Readout | None = None
        self._asked_at = 0  # the client's serial when the exposure was asked for
        self._started: tuple[float, float, Readout] | None = None

    # -- connection ----------------------------------------------------------------

    def connect(self) -> None:
        """Connect to the server and the device; set up BLOBs as FITS, a light frame."""
        try:
            self.client.connect()
            self.client.wait(
                lambda: self.client.vector(self.device, "CONNECTION"),
                f"waiting for INDI device {self.device!r}",
            )
            self._switch("CONNECTION", "CONNECT", others=("DISCONNECT",))
            self.client.wait(
                lambda: self.client.vector(self.device, "CCD_EXPOSURE"),
                f"waiting for the exposure control of {self.device!r}",
            )
            self.client.enable_blobs(self.device, _BLOB)
            for name, on, others in (
                ("UPLOAD_MODE", "UPLOAD_CLIENT", ("UPLOAD_LOCAL", "UPLOAD_BOTH")),
                ("CCD_TRANSFER_FORMAT", "FORMAT_FITS", ("FORMAT_NATIVE", "FORMAT_XISF")),
                (
                    "CCD_FRAME_TYPE",
                    "FRAME_LIGHT",
                    ("FRAME_BIAS", "FRAME_DARK", "FRAME_FLAT"),
                ),
            ):
                if self.client.vector(self.device, name) is not None:
                    self._switch(name, on, others=others)
            self.client.sync(self.device, "CCD_EXPOSURE", "setting up the camera")
        except MountError as error:
            raise CameraError(str(error).replace("INDI server", "camera's INDI server")) from None
        self._sent, self._started = None, None

    def close(self) -> None:
        self.client.close()

    def sensor(self) -> tuple[int, int]:
        values = self._vector("CCD_INFO").values
        return int(values["CCD_MAX_X"]), int(values["CCD_MAX_Y"])

    # -- exposures -----------------------------------------------------------------

    def start(self, duration: float, readout: Readout) -> float:
        """Set the readout where it changed, then start one exposure of ``duration`` s."""
        check_duration(duration)
        try:
            self._set_readout(readout)
            self._asked_at = self.client.serial()  # a BLOB received before this is stale
            started = time.time()
            self.client.send(
                "Number", self.device, "CCD_EXPOSURE", {"CCD_EXPOSURE_VALUE": duration}
            )
        except MountError as error:
            self._sent = None
            raise CameraError(str(error)) from None
        self._started = (started, duration, readout)
        return started

    def wait(self, timeout: float) -> Exposure:
        """The image of the exposure started last (a new ``CCD1`` BLOB), as an `Exposure`."""
        started, duration, readout = under_way(self._started, self.name)

        def image():
            blob = self.client.vector(self.device, _BLOB)
            if blob is not None and blob.serial > self._asked_at:
                return blob
            exposure = self.client.vector(self.device, "CCD_EXPOSURE")
            if exposure is not None and exposure.serial > self._asked_at:
                if exposure.state == "Alert":
                    return exposure
            return None

        what = f"waiting for a {duration:g} s exposure"
        try:
            vector = self.client.wait(image, what, timeout=timeout)
        except MountError as error:
            if self.client.lost:
                self._started = None
                self._sent = None
                raise CameraError(str(error)) from None
            raise CameraTimeout(
                f"{self.name}: the {duration:g} s exposure did not complete within {timeout:g} s"
            ) from None
        self._started = None
        if vector.name != _BLOB:
            said = self.client.messages_for(self.device, since=self._asked_at)[-2:]
            why = "; ".join(said) or vector.message or "the driver marked it as failed"
            msg = f"{self.name}: the exposure failed: {why}"
            raise ExposureFailed(msg)
        data, header = _decode(vector, self.name)
        return Exposure(data, started, duration, readout, header)

    def forget_readout(self) -> None:
        """Send binning and sub-frame again before the next exposure (the driver may
        have been changed behind this client's back)."""
        self._sent = None

    # -- inside --------------------------------------------------------------------

    def _set_readout(self, readout: Readout) -> None:
        sent = self._sent
        if sent is None or sent.binning != readout.binning:
            self.client.send(
                "Number",
                self.device,
                "CCD_BINNING",
                {"HOR_BIN": readout.binning, "VER_BIN": readout.binning},
            )
        if sent is None or sent.subframe != readout.subframe or sent.binning != readout.binning:
            width, height = self.sensor()
            box = readout.subframe
            values = (
                {"X": 0, "Y": 0, "WIDTH": width, "HEIGHT": height}
                if box is None
                else {"X": box.x, "Y": box.y, "WIDTH": box.width, "HEIGHT": box.height}
            )
            self.client.send("Number", self.device, "CCD_FRAME", values)
        gain = self.client.vector(self.device, "CCD_GAIN")
        if (
            readout.gain is not None
            and gain is not None
            and gain.values.get("GAIN") != readout.gain
        ):
            self.client.send("Number", self.device, "CCD_GAIN", {"GAIN": readout.gain})
        self._sent = readout

    def _switch(self, name: str, on: str, *, others: tuple[str, ...]) -> None:
        vector = self._vector(name)
        values = {element: element == on for element in vector.values if element in (on, *others)}
        if not vector.values.get(on):
            self.client.send("Switch", self.device, name, values)
            self.client.wait(
                lambda: (
                    (v := self.client.vector(self.device, name)) is not None
                    and v.values.get(on)
                    and v.state != "Busy"
                ),
                f"setting {name} of {self.device!r} to {on}",
            )

    def _vector(self, name: str):
        vector = self.client.vector(self.device, name)
        if vector is None:
            msg = f"{self.name} has no {name} property (is {self.device!r} a CCD driver?)"
            raise CameraError(msg)
        return vector


def _decode(vector, name: str) -> tuple[np.ndarray, dict]:
    """The pixels and header of a FITS BLOB."""
    blob = vector.values.get(_BLOB)
    form = vector.formats.get(_BLOB, "")
    if not isinstance(blob, bytes) or not blob:
        msg = f"{name} sent an empty image"
        raise CameraError(msg)
    if "fits" not in form.lower():
        msg = f"{name} sent an image as {form!r}; expected FITS (.fits)"
        raise CameraError(msg)
    try:
        with fits.open(io.BytesIO(blob)) as hdus:
            for hdu in hdus:
                if hdu.data is not None and hdu.data.ndim == 2:
                    return np.array(hdu.data), dict(hdu.header)
    except (OSError, ValueError) as error:
        msg = f"{name} sent an image that does not read as FITS: {error}"
        raise CameraError(msg) from None
    msg = f"{name} sent a FITS file with no 2-D image"
    raise CameraError(msg)

"""The exposure loop on the real INDI CCD simulator when things go wrong.

The server killed mid-exposure (frames resume once it is back, none yielded twice),
the server frozen so that exposures never complete (said once, then frames again),
and the binning changed behind the guider's back (the wrong-sized frame is not
measured, the binning is sent again).
"""

from __future__ import annotations

import hashlib
import threading
import time

import pytest

from donutguide.mounts.indi_client import IndiClient
from donutguide.sources.camera_loop import CameraSource
from tests.indi_sky import CCD, indi_sky

pytestmark = pytest.mark.indi


class _Looping:
    """The exposure loop in a thread; what it yielded and what it said."""

    def __init__(self, camera, folder, **options):
        self.told: list[str] = []
        self.frames: list[tuple[str, str, tuple]] = []  # (name, pixels' digest, shape)
        self.source = CameraSource(
            camera, binning=2, folder=folder, tell=self.told.append, **options
        )
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        for arrival in self.source.arrivals(self.stop):
            data = arrival.frame.data
            digest = hashlib.sha1(data.tobytes()).hexdigest()
            self.frames.append((arrival.path.name, digest, data.shape))

    def wait_for(self, count: int, timeout: float = 90.0) -> None:
        deadline = time.monotonic() + timeout
        while len(self.frames) < count:
            assert self.thread.is_alive() and time.monotonic() < deadline, self.told
            time.sleep(0.1)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=30)

    def said(self, words: str) -> int:
        return sum(words in line for line in self.told)


def _exposing(client: IndiClient) -> bool:
    vector = client.vector(CCD, "CCD_EXPOSURE")
    return vector is not None and vector.state == "Busy"


def test_frames_resume_after_the_server_is_killed_mid_exposure(tmp_path):
    with indi_sky() as sky:
        loop = _Looping(sky.camera, tmp_path, exposure=2.0, timeout=5.0)
        try:
            loop.wait_for(2)
            sky.camera.client.wait(lambda: _exposing(sky.camera.client), "an exposure")
            before = len(loop.frames)
            sky.server.stop()  # SIGKILL, during the exposure
            time.sleep(4.0)
            sky.server.start()
            sky.reconnect()
            loop.wait_for(before + 3)
        finally:
            loop.close()
    names = [name for name, _, _ in loop.frames]
    digests = [digest for _, digest, _ in loop.frames]
    assert len(set(names)) == len(names) and len(set(digests)) == len(digests)
    assert {shape for _, _, shape in loop.frames} == {(512, 640)}
    assert loop.said("lost the camera") == 1, loop.told
    assert loop.said("is back") == 1, loop.told


def test_an_exposure_that_never_completes_is_said_once(tmp_path):
    with indi_sky() as sky:
        loop = _Looping(sky.camera, tmp_path, exposure=0.5, timeout=3.0)
        try:
            loop.wait_for(2)
            sky.server.pause()  # SIGSTOP: the connection stays, nothing answers
            time.sleep(12.0)  # several exposures and their timeouts
            sky.server.resume()
            frozen = len(loop.frames)
            loop.wait_for(frozen + 3)
        finally:
            loop.close()
    assert loop.said("did not complete within 3.5 s") == 1, loop.told
    digests = [digest for _, digest, _ in loop.frames]
    assert len(set(digests)) == len(digests)


def test_a_frame_of_the_wrong_size_after_a_binning_change_is_not_measured(tmp_path):
    with indi_sky() as sky:
        loop = _Looping(sky.camera, tmp_path, exposure=0.5)
        other = IndiClient(sky.server.address)  # another program on the same server
        try:
            loop.wait_for(2)
            other.connect()
            other.wait(lambda: other.vector(CCD, "CCD_BINNING"), "the binning")
            other.send("Number", CCD, "CCD_BINNING", {"HOR_BIN": 1, "VER_BIN": 1})
            loop.wait_for(len(loop.frames) + 4)
        finally:
            other.close()
            loop.close()
    assert loop.source.discarded >= 1
    assert loop.said("1280x1024 frame where 640x512 was asked") == 1, loop.told
    assert {shape for _, _, shape in loop.frames} == {(512, 640)}

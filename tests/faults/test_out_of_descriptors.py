"""`guide --simulate` run out of file descriptors by its clients: the PHD2 server and the
simulated camera say so once each, keep going, and resume when descriptors are free."""

from __future__ import annotations

import socket
import time

from tests.guide.simulated import SimulatedGuiding, free_port
from tests.serve.phd2_wire import call_once, welcomed

LIMIT = 64  # the guider's file descriptors (it uses about 16 with its servers)


def _frames_after(guiding: SimulatedGuiding, count: int, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout
    first = len(guiding.rows("SELECT id FROM frames"))
    while len(guiding.rows("SELECT id FROM frames")) < first + count:
        assert guiding.process.poll() is None, guiding.output()
        assert time.monotonic() < deadline, guiding.output()
        time.sleep(0.3)


def test_out_of_descriptors_the_server_and_the_camera_say_so_once_and_resume(tmp_path):
    port = free_port()
    args = ("--phd2-port", str(port), "--monitor-port", "0")
    with SimulatedGuiding(tmp_path, 0.5, *args, files=LIMIT) as guiding:
        guiding.wait_ready()
        guiding.wait_for(3)
        kept: list[socket.socket] = []
        try:
            while welcomed(port, kept):
                assert len(kept) < LIMIT, "the descriptor limit was never reached"
            deadline = time.monotonic() + 30
            while "cannot save a frame" not in guiding.output():
                assert time.monotonic() < deadline, guiding.output()
                time.sleep(0.2)
            time.sleep(2.0)  # frames lost meanwhile; the process lives on
            assert guiding.process.poll() is None, guiding.output()
        finally:
            for sock in kept:
                sock.close()
        _frames_after(guiding, 3)  # the camera saves and the guider guides again
        assert call_once(port, "get_app_state")["result"] in ("Guiding", "Looping")
        code = guiding.stop()
    output = guiding.output()
    assert code == 0, output
    assert output.count("cannot accept a connection") == 1, output
    assert output.count("simulated camera: cannot save a frame") == 1, output
    assert "accepting connections again" in output and "saving again" in output
    assert "Traceback" not in output

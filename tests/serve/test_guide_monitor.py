"""`donutguide guide` serving its monitor, run as a user runs it: a dry run on rendered frames."""

from __future__ import annotations

import json
import socket
import subprocess
import urllib.request

import numpy as np
from astropy.io import fits

from tests.browser import chromium, text_becomes
from tests.guide.test_real_servers import Guiding
from tests.helpers import rendered_pair

DRY_RUN = """
[mount]
backend = "none"

[camera]
plate_scale = 0.8

[run]
folder = "run"
watch = "frames"
monitor_port = {port}
"""


SHIFTS = [(0.4, -0.2), (0.1, 0.3), (-0.2, 0.1)]  # px, each frame's star motion


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _write(path, image) -> None:
    header = fits.Header({"OBJECT": "M67", "EXPTIME": 5.0})
    fits.PrimaryHDU(image.astype(np.float32), header).writeto(path)


def _status(port: int) -> dict:
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/status", timeout=10) as answer:
        return json.load(answer)


def test_a_guide_run_serves_its_night_on_127_0_0_1_to_a_browser(tmp_path):
    port = _free_port()
    config = tmp_path / "observatory.toml"
    config.write_text(DRY_RUN.format(port=port), encoding="utf-8")
    frames = tmp_path / "frames"
    frames.mkdir()
    reference, _, _ = rendered_pair(shape=(128, 128), seed=5)
    _write(frames / "f-000.fits", reference)
    guiding = Guiding(config)
    try:
        guiding.wait_ready()
        assert f"monitor: http://127.0.0.1:{port}/" in guiding.output()
        listening = subprocess.run(
            ["ss", "-ltnH", f"sport = :{port}"], capture_output=True, text=True, check=True
        ).stdout.split()
        assert [f"127.0.0.1:{port}"] == [w for w in listening if w.endswith(f":{port}")]
        with chromium() as driver:
            driver.get(f"http://127.0.0.1:{port}/")
            for k, shift in enumerate(SHIFTS, start=1):
                _, frame, _ = rendered_pair(shift, shape=(128, 128), seed=5)
                _write(frames / f"f-{k:03d}.fits", frame)
                text_becomes(driver, "frames", str(k), timeout=60)  # pushed as it comes
            assert driver.find_element("id", "state").text in ("PullIn", "Guiding")
            assert int(driver.find_element("id", "graph").get_attribute("data-points")) == 6
            assert driver.find_element("id", "rms-all-ra").text != "–"
        status = _status(port)
        assert status["frames"] == 3 and status["plate_scale"] == 0.8
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/frames", timeout=10) as answer:
            served = json.load(answer)["frames"]
        measured = [(f["x"], f["y"]) for f in served]
        np.testing.assert_allclose(measured, SHIFTS, atol=0.05)  # the rendered motion
    finally:
        assert guiding.stop() == 0, guiding.output()
    with socket.socket() as probe:  # the port is let go with the guider
        assert probe.connect_ex(("127.0.0.1", port)) != 0

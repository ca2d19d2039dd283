"""The monitor of `donutguide guide --simulate` in headless Chromium, paused by a PHD2 client."""

from __future__ import annotations

import io
import subprocess
import time

import numpy as np
import pytest
from PIL import Image

from tests.browser import chromium, text_becomes
from tests.guide.simulated import SimulatedGuiding, free_port

Guider = pytest.importorskip(
    "phd2client.guider", reason="phd2client: pip install --ignore-requires-python phd2client"
).Guider


def _until(condition, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.2)


def _frames(driver) -> int:
    return int(driver.find_element("id", "frames").text)


def test_the_page_of_a_simulated_night_grows_and_shows_a_pause(tmp_path):
    phd2, web = free_port(), free_port()
    args = ("--phd2-port", str(phd2), "--monitor-port", str(web))
    with SimulatedGuiding(tmp_path, 1.0, *args) as guiding:
        guiding.wait_ready()
        _until(lambda: f"monitor: http://127.0.0.1:{web}/" in guiding.output())
        listening = subprocess.run(
            ["ss", "-ltnH", f"sport = :{web}"], capture_output=True, text=True, check=True
        ).stdout.split()
        assert [f"127.0.0.1:{web}"] == [w for w in listening if w.endswith(f":{web}")]
        client = Guider("127.0.0.1", instance=phd2 - 4399)
        client.Connect()
        try:
            with chromium() as driver:
                driver.get(f"http://127.0.0.1:{web}/")
                client.Guide(1.5, 3, 60)
                text_becomes(driver, "state", "Guiding", timeout=90)
                first = _frames(driver)
                _until(lambda: _frames(driver) >= first + 3)  # pushed as frames come
                client.Pause()
                text_becomes(driver, "state", "Paused", timeout=60)
                graph = driver.find_element("id", "graph")
                assert int(graph.get_attribute("data-points")) >= 2 * (first + 3)
                shot = driver.get_screenshot_as_png()
                errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
                assert errors == []
        finally:
            client.Disconnect()
        assert guiding.stop() == 0, guiding.output()
    pixels = np.asarray(Image.open(io.BytesIO(shot)).convert("RGB"))
    assert pixels.std() > 10 and len(np.unique(pixels.reshape(-1, 3), axis=0)) > 100

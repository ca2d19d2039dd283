"""The monitor page in a real browser (headless Chromium), fed a guider's events as they come."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from donutguide.guide.events import PREVIEW_SIZE, EventBus, StateChanged
from donutguide.serve.monitor import Monitor
from tests.browser import chromium, text_becomes
from tests.guide.test_loop import _rig, _run
from tests.serve.night import frame_events, reference_event, refused_event, shifts


@pytest.fixture(scope="module")
def night():
    reference, changed = reference_event()
    return changed, frame_events(reference, shifts(10))


_INKED = """
const canvas = document.getElementById(arguments[0]);
const pixels = canvas.getContext("2d").getImageData(0, 0, canvas.width, canvas.height).data;
let inked = 0;
for (let k = 0; k < pixels.length; k += 4) if (pixels[k + 2] > 200 && pixels[k] < 120) inked++;
return inked;
"""


def _hover_the_refused_frame(driver):
    """The mouse over the refused frame's mark shows its reason."""
    from selenium.webdriver.common.action_chains import ActionChains

    graph = driver.find_element("id", "graph")
    x = driver.execute_script("return view.drawn.find((d) => d.f.refused).x")
    ActionChains(driver).move_to_element_with_offset(
        graph, int(x - graph.size["width"] / 2), 0
    ).perform()
    tip = driver.find_element("id", "tip")
    assert tip.is_displayed()
    assert "refused: no clear correlation peak: thick cloud" in tip.text
    assert "frame-0009.fits" in tip.text


def _choose_views(driver, rms):
    """Arcseconds, then x / y: the RMS table follows what is chosen."""
    from selenium.webdriver.support.ui import Select

    assert driver.find_element("id", "rms-all-ra").text == f"{rms['ra']:.3f}"
    Select(driver.find_element("id", "units")).select_by_value("arcsec")
    text_becomes(driver, "rms-all-ra", f"{0.5 * rms['ra']:.2f}")  # 0.5 arcsec/px
    Select(driver.find_element("id", "axes")).select_by_value("xy")
    text_becomes(driver, "rms-all-ra", f"{0.5 * rms['x']:.2f}")
    label = driver.find_element("css selector", "#rms tbody tr:first-child th").text
    assert label == "x"
    Select(driver.find_element("id", "window")).select_by_value("5")  # the last 5 minutes
    assert int(driver.find_element("id", "graph").get_attribute("data-points")) > 0


def test_the_page_follows_the_guider_frame_by_frame(night, tmp_path):
    changed, frames = night
    bus = EventBus()
    with Monitor(bus, port=0, plate_scale=0.5) as monitor, chromium() as driver:
        for event in (changed, *frames[:3]):
            bus.publish(event)
        driver.get(monitor.url)
        text_becomes(driver, "frames", "3")
        text_becomes(driver, "state", "Guiding")
        for event in (*frames[3:8], refused_event(9, 90.0)):
            bus.publish(event)
        text_becomes(driver, "frames", "8")  # pushed: the page does not reload
        assert driver.find_element("id", "refused").text == "(1 refused)"
        bus.publish(StateChanged("paused", "guiding", "paused by the observer"))
        text_becomes(driver, "state", "Paused")

        graph = driver.find_element("id", "graph")
        assert graph.tag_name == "canvas"
        assert int(graph.get_attribute("data-points")) == 2 * 8  # RA and Dec of 8 frames
        assert driver.execute_script(_INKED, "graph") > 50  # the RA line really drawn
        assert driver.find_element("id", "rms-all-ra").text != "–"
        image = driver.find_element("id", "frame")
        width = driver.execute_script("return arguments[0].naturalWidth", image)
        assert width == frames[7].preview.shape[1]  # the latest frame's thumbnail
        circles = driver.find_elements("css selector", "#overlay circle")
        assert len(circles) == len(changed.stars) + 1  # its bright stars and the guide star

        _hover_the_refused_frame(driver)
        _choose_views(driver, monitor.state.status()["rms"]["all"])

        shot = tmp_path / "monitor.png"
        assert driver.save_screenshot(str(shot))
        errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
        assert errors == []
    pixels = np.asarray(Image.open(io.BytesIO(shot.read_bytes())).convert("RGB"))
    assert pixels.shape[0] > 500 and pixels.shape[1] > 1000
    assert pixels.std() > 10  # not blank
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 100


def test_the_page_follows_a_real_guider_through_a_pause(tmp_path):
    """A Guider on a simulated mount and camera, its events served as they come."""
    _, camera, guider = _rig(tmp_path)
    with Monitor(guider.events, port=0, plate_scale=1.0) as monitor, chromium() as driver:
        _run(camera, guider, 4)  # the reference, the pull-in, guiding
        driver.get(monitor.url)
        text_becomes(driver, "state", "Guiding")
        text_becomes(driver, "frames", "3")
        _run(camera, guider, 3)
        text_becomes(driver, "frames", "6")
        guider.request(lambda g: g.pause())
        _run(camera, guider, 1)  # the loop carries out the request at its next frame
        text_becomes(driver, "state", "Paused")
        text_becomes(driver, "frames", "7")
        graph = driver.find_element("id", "graph")
        assert int(graph.get_attribute("data-points")) == 2 * 7
        assert driver.execute_script(_INKED, "graph") > 50
        width = driver.execute_script(
            "return arguments[0].naturalWidth", driver.find_element("id", "frame")
        )
        assert width == min(camera.shape[1], PREVIEW_SIZE)
        circles = driver.find_elements("css selector", "#overlay circle")
        assert len(circles) >= 2  # the reference's bright stars, and the guide star
        shot = np.asarray(Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB"))
        assert [e for e in driver.get_log("browser") if e["level"] == "SEVERE"] == []
    assert shot.std() > 10 and len(np.unique(shot.reshape(-1, 3), axis=0)) > 100

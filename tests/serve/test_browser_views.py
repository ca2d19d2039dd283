"""The monitor read at a glance, in a real browser: the y scale, labels true to the axes,
the SNR and star-mass trace, the thumbnail's caption, and a replay with the live marks."""

from __future__ import annotations

import json

import numpy as np
import pytest
from astropy.io import fits

from donutguide.guide import events as ev
from donutguide.guide.journal import Journal
from donutguide.guide.store import Store
from donutguide.serve.monitor import Monitor, MonitorServer, replay
from tests.browser import chromium, text_becomes
from tests.helpers import rendered_pair
from tests.serve.night import SHAPE, frame_events, reference_event, shifts

PLATE_SCALE = 0.5


@pytest.fixture(scope="module")
def night():
    """A reference, 12 frames (0.3 px scatter), a dither with its settling after the 6th."""
    reference, changed = reference_event()
    frames = frame_events(reference, shifts(12, seed=5))
    marks = [
        ev.Dithered(1.0, -0.5, t=frames[5].t_start + 1.0),
        ev.SettleBegin(1.5, 10.0, 60.0, t=frames[5].t_start + 2.0),
        ev.SettleDone(0, t=frames[8].t_start + 1.0),
    ]
    timeline = [changed, *frames[:6], marks[0], marks[1], *frames[6:9], marks[2], *frames[9:]]
    return frames, timeline


def _select(driver, element_id, value):
    from selenium.webdriver.support.ui import Select

    Select(driver.find_element("id", element_id)).select_by_value(value)


def _graph(driver, name):
    return driver.find_element("id", "graph").get_attribute(f"data-{name}")


def _wait(driver, script, message):
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(driver, 20).until(lambda d: d.execute_script(script), message=message)


def test_y_scale_labels_snr_and_caption_live(night):
    frames, timeline = night
    bus = ev.EventBus()
    largest = max(max(abs(f.shift.x), abs(f.shift.y)) for f in frames)
    with Monitor(bus, port=0, plate_scale=PLATE_SCALE) as monitor, chromium() as driver:
        for event in timeline:
            bus.publish(event)
        driver.get(monitor.url)
        text_becomes(driver, "frames", "12")
        _select(driver, "axes", "xy")
        _wait(driver, "return document.getElementById('name1').textContent === 'x'", "x/y key")
        assert driver.find_element("id", "name2").text == "y"
        assert _graph(driver, "label") == "x / y (px)"
        auto = float(_graph(driver, "reach"))
        assert auto == pytest.approx(max(0.5, largest) * 1.1, rel=1e-6)  # fits every point
        assert _graph(driver, "beyond") == "0"
        _select(driver, "yscale", "0.5")  # fixed ±0.5 px: the larger excursions at its edge
        _wait(driver, "return document.getElementById('graph').dataset.reach === '0.5'", "±0.5")
        outside = sum(abs(f.shift.x) > 0.5 for f in frames) + sum(
            abs(f.shift.y) > 0.5 for f in frames
        )
        assert outside > 0 and int(_graph(driver, "beyond")) == outside
        _select(driver, "units", "arcsec")
        _wait(driver, "return document.getElementById('graph').dataset.label === 'x / y (arcsec)'",
              "arcsec label")  # fmt: skip
        assert driver.find_element("id", "yscale-unit").text == "arcsec"
        _select(driver, "axes", "radec")
        _wait(driver, "return document.getElementById('name1').textContent === 'RA'", "RA key")
        assert _graph(driver, "label") == "RA / Dec (arcsec)"

        quality = driver.find_element("id", "quality")
        assert int(quality.get_attribute("data-points")) == 2 * len(frames)  # SNR and mass
        records = driver.execute_script("return view.frames")
        for record, frame in zip(records, frames, strict=True):
            shift = frame.shift
            assert record["snr"] == pytest.approx(min(shift.significance_x, shift.significance_y))
            assert record["mass"] == pytest.approx(shift.flux_ratio)
        assert sum(r["dither"] for r in records) == 1 and records[6]["dither"]
        assert [r["settling"] for r in records].count(True) == 3
        note = driver.find_element("id", "frame-note").text
        assert note.startswith("the latest frame: #12 frame-0012.fits")
        assert "green, the bright stars of the reference ref.fits" in note
        assert driver.find_element("id", "thumb-title").text == "Latest frame (#12)"
        assert [e for e in driver.get_log("browser") if e["level"] == "SEVERE"] == []


def test_the_replay_shows_the_marks_the_thumbnail_and_arcsec(night, tmp_path):
    frames, timeline = night
    store = Store(tmp_path / "guide.sqlite")
    store.start_run({"optics": {"plate_scale": PLATE_SCALE}, "control": {}})
    journal = Journal(store, lambda: "guiding")
    for event in timeline:
        journal(event)
    store.close()
    _, last, _ = rendered_pair((0.1, 0.2), shape=SHAPE, n_stars=25, seed=3)
    fits.writeto(tmp_path / frames[-1].file, last.astype(np.float32))  # still on disk

    state = replay(tmp_path)
    status = state.status()
    assert status["plate_scale"] == PLATE_SCALE  # the run's own, not asked for
    assert status["preview"] == len(frames)
    with MonitorServer(state, host="127.0.0.1", port=0) as server, chromium() as driver:
        driver.get(server.url)
        text_becomes(driver, "frames", "12")
        records = driver.execute_script("return view.frames")
        assert [r["dither"] for r in records].index(True) == 6  # as live
        assert [r["settling"] for r in records].count(True) == 3
        assert all(r["snr"] is not None and r["mass"] is not None for r in records)
        arcsec = driver.find_element("css selector", "#units option[value=arcsec]")
        assert arcsec.is_enabled()
        width = driver.execute_script(
            "return arguments[0].naturalWidth", driver.find_element("id", "frame")
        )
        assert width > 0
        assert "frame-0012.fits" in driver.find_element("id", "frame-note").text
        messages = driver.find_element("id", "messages").text
        assert "dithered to (+1.00, -0.50) px" in messages and "settled" in messages
    rows = json.loads(json.dumps(state.frames_since(0)))
    assert rows[6]["dither"] and not rows[5]["dither"]

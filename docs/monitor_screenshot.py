"""Make docs/monitor.png: the monitor page in headless Chromium over a short simulated night.

Frames are rendered with the stars at known positions (a slow drift, a periodic
error, the guider's corrections), measured against the first, and published as
the guider's events; a dither with its settling and a frame lost to cloud are
in it. Run: ``python docs/monitor_screenshot.py`` (needs chromium, chromedriver, selenium).
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np
from selenium import webdriver
from selenium.webdriver.chrome.options import Options
from selenium.webdriver.chrome.service import Service

from donutguide import Reference
from donutguide.guide.events import (
    Correction,
    Dithered,
    EventBus,
    FrameMeasured,
    FrameRefused,
    ReferenceChanged,
    SettleBegin,
    SettleDone,
    StateChanged,
)
from donutguide.serve.monitor import Monitor
from donutguide.sim import Detector, Gaussian, random_stars, render

SHAPE = (256, 256)
CADENCE = 10.0
PLATE_SCALE = 0.6  # arcsec/px
OUT = Path(__file__).with_name("monitor.png")


def _frames(count: int):
    """(reference image, stars, [(t, true motion, image)]) of a guided night."""
    rng = np.random.default_rng(4)
    detector = Detector(SHAPE)
    stars = random_stars(SHAPE, 60, rng, flux=(3e3, 2e5), margin=10.0)
    reference = render(detector, stars, Gaussian(3.0), rng, sky=200.0)
    night = []
    for k in range(1, count + 1):
        t = k * CADENCE
        dither = (2.0, -1.5) if 50 <= k < 54 else (0.0, 0.0)
        decay = 0.5 ** (k - 50) if k >= 50 else 0.0
        x = 0.12 * math.sin(2 * math.pi * t / 240.0) + rng.normal(0, 0.05) + dither[0] * decay
        y = 0.05 * math.cos(2 * math.pi * t / 400.0) + rng.normal(0, 0.05) + dither[1] * decay
        sky = render(detector, stars.moved(x, y), Gaussian(3.0), rng, sky=200.0)
        night.append((t, (x, y), sky))
    return reference, stars, night


def _measured(reference: Reference, k: int, t: float, image: np.ndarray, settling: bool):
    shift = reference.measure(image)
    ra_ms, dec_ms = -700.0 * shift.x, -900.0 * shift.y
    pulses = tuple(
        Correction(axis, "predictive", ms, abs(ms), abs(ms) if abs(ms) > 10 else 0.0, direction)
        for axis, ms, direction in (
            ("ra", ra_ms, "W" if ra_ms > 0 else "E"),
            ("dec", dec_ms, "N" if dec_ms > 0 else "S"),
        )
    )
    small = image[::2, ::2]
    lo, hi = np.percentile(small, [0.1, 99.99])
    preview = np.round(255 * np.clip((small - lo) / (hi - lo), 0, 1)).astype(np.uint8)
    return FrameMeasured(
        number=k,
        row=k + 1,
        file=f"M67-{k:04d}.fits",
        t_start=1_797_300_000.0 + t,
        exposure=8.0,
        state="settling" if settling else "guiding",
        shift=shift,
        ra_px=shift.x,
        dec_px=shift.y,
        corrections=pulses,
        preview=preview,
    )


def _publish(bus: EventBus) -> None:
    image, stars, night = _frames(90)
    reference = Reference(image, max_shift=10)
    bright = np.argsort(stars.flux)[::-1][:8]
    bus.publish(StateChanged("guiding", "waiting", "pull-in done: guiding"))
    bus.publish(
        ReferenceChanged(
            file="M67-0000.fits",
            source="this frame",
            field="M67",
            shape=SHAPE,
            stars=tuple((float(stars.x[k]), float(stars.y[k])) for k in bright),
            lock=(127.5, 127.5),
        )
    )
    for k, (t, _, frame) in enumerate(night, start=1):
        if k == 50:
            bus.publish(Dithered(dx=2.0, dy=-1.5))
            bus.publish(SettleBegin(pixels=1.5, time=10.0, timeout=60.0))
        if k == 55:
            bus.publish(SettleDone(status=0, total_frames=5))
        if k in (71, 72):
            bus.publish(
                FrameRefused(
                    number=k,
                    row=k + 1,
                    file=f"M67-{k:04d}.fits",
                    t_start=1_797_300_000.0 + t,
                    state="guiding",
                    reason="no clear correlation peak (significance 3.1, need 5): thick cloud",
                )
            )
            continue
        bus.publish(_measured(reference, k, t, frame, 50 <= k < 55))


def main(out: Path = OUT) -> None:
    bus = EventBus()
    with Monitor(bus, port=0, title="M67, V, 8 s", plate_scale=PLATE_SCALE) as monitor:
        _publish(bus)
        time.sleep(0.5)
        options = Options()
        options.binary_location = "/usr/bin/chromium"
        with tempfile.TemporaryDirectory() as profile:
            for flag in (
                "--headless=new",
                "--no-sandbox",
                "--disable-dev-shm-usage",
                "--disable-gpu",
                "--no-first-run",
                "--window-size=1400,1100",
                "--hide-scrollbars",
                f"--user-data-dir={profile}",
            ):
                options.add_argument(flag)
            driver = webdriver.Chrome(options=options, service=Service("/usr/bin/chromedriver"))
            try:
                driver.get(monitor.url)
                time.sleep(2.0)
                driver.save_screenshot(str(out))
            finally:
                driver.quit()
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

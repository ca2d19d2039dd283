"""A closed loop on the real INDI drivers: the guider exposes the CCD simulator itself.

Two private servers, each with the telescope and CCD simulators and the same synthetic
sky, the same periodic error (the CCD simulator's ``SIM_PEMAX`` / ``SIM_PEPERIOD``) and
polar error: one is guided (calibration measured through the drivers, then guiding,
a dither and a pause), the other is only exposed, for the same five minutes. The
guided stars must stay within a fifth of the unguided scatter (PHD2's RMS), the
calibration must find the simulator's optics, and the dither must settle.
"""

from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from donutguide import measure_shift
from donutguide.guide import events as ev
from donutguide.guide.live_calibration import calibrate_from_folder, suggested_pulse_ms
from donutguide.guide.loop import Guider
from donutguide.guide.references import ReferenceLibrary
from donutguide.guide.remote import GuiderControl
from donutguide.guide.settle import Settle
from donutguide.guide.store import Store
from donutguide.guide.watch import guide_folder
from donutguide.settings import ControlSettings, GuideSettings
from donutguide.sources.camera_loop import CameraSource
from tests.indi_sky import CCD, indi_sky, simulate

pytestmark = pytest.mark.indi

EXPOSURE, CADENCE, BINNING, SUBFRAME = 0.5, 1.0, 2, 640
PLATE_SCALE = 2 * 1.191956  # arcsec per binned px: 5.2 um pixels at 900 mm, binned 2
PERIODIC = {"SIM_PEMAX": 30.0, "SIM_PEPERIOD": 60.0}  # 30" of RA: 6.3 px at Dec 60; 60 s its most
POLAR = {"SIM_POLAR": 5.0, "SIM_POLARDRIFT": 1.0}
GUIDED_S, DITHER_AT, PAUSE_AT, PAUSE_S = 300.0, 120.0, 200.0, 15.0
SETTLE = Settle(pixels=1.0, time=6.0, timeout=60.0)


def _source(sky, folder: Path, told: list[str], subframe: int) -> CameraSource:
    return CameraSource(
        sky.camera,
        exposure=EXPOSURE,
        cadence=CADENCE,
        binning=BINNING,
        subframe=subframe,
        folder=folder,
        tell=told.append,
    )


def _unguided(source: CameraSource, stop: threading.Event, shifts: list) -> None:
    """The twin: exposed only; every frame measured against its first sub-frame."""
    reference = None
    for arrival in source.arrivals(stop):
        if arrival.facts.origin == (0, 0):
            continue  # the full frame
        data = arrival.frame.data.astype(float)
        if reference is None:
            reference = data
            continue
        shift = measure_shift(reference, data)
        if shift.ok:
            shifts.append((arrival.t_start, shift.x, shift.y))


def _rms(x: np.ndarray, y: np.ndarray) -> float:
    """PHD2's total RMS: the standard deviations of both axes, added in quadrature."""
    return float(math.hypot(np.std(x), np.std(y)))


class _Night:
    """What the guided run's events told (heard on the loop's thread)."""

    def __init__(self) -> None:
        self.frames: list[tuple[float, float, float, float, float]] = []
        self.lock = (0.0, 0.0)
        self.settled: list[ev.SettleDone] = []
        self.settled_at = math.nan

    def __call__(self, event) -> None:
        if isinstance(event, ev.Dithered):
            self.lock = (event.dx, event.dy)
        elif isinstance(event, ev.SettleDone):
            self.settled.append(event)
            self.settled_at = time.time()
        elif isinstance(event, ev.FrameMeasured) and event.shift.ok:
            shift = event.shift
            self.frames.append((event.t_start, shift.x, shift.y, *self.lock))


def _guided(sky, calibration, source, folder: Path, night, stop, ready: dict, told) -> None:
    """The guided run, on its own thread (the guider and its log live there)."""
    store = Store(folder / "guide.sqlite")
    try:
        control = ControlSettings(pe_period=PERIODIC["SIM_PEPERIOD"])  # the worm's, known
        settings = GuideSettings(control=control, cadence=CADENCE, max_shift=30.0)
        guider = Guider(sky.mount, calibration, store, ReferenceLibrary(folder / "refs"), settings)
        guider.events.subscribe(night)
        ready["control"] = GuiderControl(guider, seed=3)
        guide_folder(guider, source, settle=0.3, stop=stop, tell=told.append)
    finally:
        store.close()


def _prompt(camera) -> None:
    """The CCD simulator checks its exposures once a second by default (a 0.5 s one
    would wait up to 1 s more for its image): every 0.1 s, as a real camera delivers."""
    camera.client.send("Number", CCD, "POLLING_PERIOD", {"PERIOD_MS": 100.0})
    camera.client.wait(
        lambda: camera.client.vector(CCD, "POLLING_PERIOD").values["PERIOD_MS"] == 100.0,
        "setting the CCD simulator's polling period",
    )


def _calibrate(sky, folder: Path, told: list[str]):
    """The calibration measured through the drivers, the periodic error off meanwhile."""
    pulse = suggested_pulse_ms(PLATE_SCALE, (0.5, 0.5), 4)
    return calibrate_from_folder(
        sky.mount,
        _source(sky, folder, told, subframe=0),
        duration_ms=pulse,
        steps=4,
        backlash_steps=1,
        settle=1.0,
        frame_timeout=30.0,
        guide_rates=(0.5, 0.5),
    )


def test_guides_out_the_periodic_error_through_the_real_drivers(tmp_path):
    told: list[str] = []
    with indi_sky(**POLAR) as sky, indi_sky(**POLAR) as twin:
        calibration = _calibrate(sky, tmp_path / "calibration", told)
        for each in (sky, twin):
            simulate(each.camera, **PERIODIC)
            _prompt(each.camera)
        night = _Night()
        guided = _source(sky, tmp_path / "guided", told, SUBFRAME)
        unguided: list = []
        stop = threading.Event()
        ready: dict = {}
        threads = [
            threading.Thread(
                target=_guided,
                args=(sky, calibration, guided, tmp_path, night, stop, ready, told),
                daemon=True,
            ),
            threading.Thread(
                target=_unguided,
                args=(_source(twin, tmp_path / "unguided", told, SUBFRAME), stop, unguided),
                daemon=True,
            ),
        ]
        start = time.time()
        for thread in threads:
            thread.start()
        try:
            while "control" not in ready:
                assert threads[0].is_alive()
                time.sleep(0.1)
            control = ready["control"]
            _wait_until(start + DITHER_AT)
            control.dither(3.0, False, SETTLE)
            _wait_until(start + PAUSE_AT)
            control.set_paused(True)
            _wait_until(start + PAUSE_AT + PAUSE_S)
            control.set_paused(False)
            _wait_until(start + GUIDED_S)
        finally:
            stop.set()
            for thread in threads:
                thread.join(timeout=30)

    frames = np.array(night.frames)
    t = frames[:, 0] - start
    steady = (
        ((t > 20) & (t < DITHER_AT))
        | ((frames[:, 0] > night.settled_at) & (t < PAUSE_AT))
        | (t > PAUSE_AT + PAUSE_S + 20)
    )
    error_x, error_y = frames[:, 1] - frames[:, 3], frames[:, 2] - frames[:, 4]
    guided_rms = _rms(error_x[steady], error_y[steady])
    twin = np.array(unguided)
    unguided_rms = _rms(twin[:, 1], twin[:, 2])
    expected = calibration.from_optics(
        plate_scale=PLATE_SCALE, angle=0.0, guide_rates=(0.5, 0.5), declination=60.0
    )
    speeds = np.linalg.norm(calibration.matrix, axis=0)
    numbers = {
        "calibration_px_per_ms": speeds.tolist(),
        "expected_px_per_ms": np.linalg.norm(expected.matrix, axis=0).tolist(),
        "axes_angle_deg": calibration.angle_between_axes(),
        "guided_rms_px": guided_rms,
        "guided_frames": int(steady.sum()),
        "unguided_rms_px": unguided_rms,
        "unguided_frames": len(twin),
        "settle": [(s.status, s.error, s.total_frames) for s in night.settled],
        "settle_s": night.settled_at - start - DITHER_AT,
        "cadence_asked_s": CADENCE,
        "cadence_achieved_s": guided.cadence_achieved(),
        "frames_guided": guided.count,
        "told": told,
    }
    print(json.dumps(numbers, indent=1))
    assert twin[-1, 0] - twin[0, 0] >= GUIDED_S - 30  # five minutes of the drivers' time
    for found, optics in zip(speeds, np.linalg.norm(expected.matrix, axis=0), strict=True):
        assert found == pytest.approx(optics, rel=0.15)
    assert abs(calibration.angle_between_axes() - 90.0) < 10.0
    assert [s.status for s in night.settled] == [0]
    assert unguided_rms > 2.0  # the periodic error is there
    assert guided_rms <= unguided_rms / 5.0
    assert not [line for line in told if "unreachable" in line or "did not complete" in line]


def _wait_until(t: float) -> None:
    time.sleep(max(0.0, t - time.time()))

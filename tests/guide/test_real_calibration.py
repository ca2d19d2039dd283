"""`donutguide calibrate` against the real INDI simulator, from frames in the watched folder;
each of its pulses is a correction row of the run folder's SQLite log."""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest

from donutguide.guide.calibration import Calibration
from donutguide.guide.store import Store
from tests.guide.test_real_servers import DEC, indi_observatory
from tests.helpers import run_cli

pytestmark = pytest.mark.indi


def test_calibrate_measures_the_optics_through_the_real_mount(tmp_path):
    with indi_observatory(tmp_path) as (_, config, camera):
        done = threading.Event()

        def expose() -> None:  # the camera software, saving a frame every second
            while not done.wait(1.0):
                camera.expose()

        thread = threading.Thread(target=expose, daemon=True)
        thread.start()
        try:
            result = run_cli(
                "calibrate",
                "--config",
                config,
                "--pulse-ms",
                2000,
                "--steps",
                3,
                "--output",
                tmp_path / "calibration.json",
            )
        finally:
            done.set()
            thread.join(timeout=10)
    assert result.returncode == 0, result.stdout + result.stderr
    saved = Calibration.from_dict(json.loads((tmp_path / "calibration.json").read_text()))
    assert saved.pier_side == camera.side  # as the mount reports it
    expected = Calibration.from_optics(
        plate_scale=10.0, angle=0.0, guide_rates=(0.5, 0.5), declination=DEC
    ).for_pointing(DEC, camera.side)  # the test's camera sits as the optics say on the west
    for axis in (0, 1):
        error = np.linalg.norm(saved.matrix[:, axis] - expected.matrix[:, axis])
        assert error <= 0.1 * np.linalg.norm(expected.matrix[:, axis]), saved.matrix
    assert saved.declination == pytest.approx(DEC, abs=0.01)
    assert "saved" in result.stdout and "camera.calibration" in result.stdout
    # every pulse is a correction row of the run folder's log, naming its source
    told = [line for line in result.stdout.splitlines() if "calibration pulse" in line]
    log = Store(tmp_path / "run" / "guide.sqlite")
    try:
        (run,) = log.rows("runs")
        rows = [r for r in log.rows("corrections") if r["run"] == run["id"]]
    finally:
        log.close()
    assert len(told) >= 12 and len(rows) == len(told)
    assert {r["source"] for r in rows} == {"calibration"} and all(r["frame"] == 0 for r in rows)
    assert {r["direction"] for r in rows} == {"N", "S", "E", "W"}
    assert sum(r["applied_ms"] for r in rows) == pytest.approx(
        sum(float(line.split()[-2]) for line in told)
    )

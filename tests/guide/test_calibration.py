"""Calibration: measured on the simulated mount and camera, against the truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from donutguide import Reference
from donutguide.guide.calibration import Calibration, CalibrationError, calibrate
from donutguide.mounts import MountModel, SimulatedMount
from donutguide.sources import SimulatedCamera


def _stepper(camera: SimulatedCamera, mount: SimulatedMount):
    """Pulse, wait for the pulse, take a frame, measure it against the first."""
    reference = Reference(camera.expose()[0].data, max_shift=80)

    def step(direction, duration_ms):
        mount.pulse_guide(direction, duration_ms)
        mount.now += duration_ms / 1000.0 + 1.0
        shift = reference.measure(camera.expose()[0].data)
        assert shift.ok, shift.reason
        return shift.x, shift.y

    return step


@pytest.mark.parametrize(("angle", "parity"), [(25.0, 1), (-130.0, -1)])
def test_measured_calibration_recovers_rotation_parity_and_rate(angle, parity):
    model = MountModel(declination=40.0, backlash_ms=300.0, rate_error=0.0)
    mount = SimulatedMount(model)
    camera = SimulatedCamera(
        mount,
        plate_scale=1.5,
        angle=angle,
        parity=parity,
        exposure=2.0,
        readout=0.5,
        substeps=1,
        seed=3,
    )
    measured = calibrate(
        _stepper(camera, mount),
        duration_ms=800.0,
        steps=6,
        expected_rates=mount.guide_rates(),
        declination=40.0,
    )
    truth = Calibration.from_optics(
        plate_scale=1.5,
        angle=angle,
        guide_rates=mount.guide_rates(),
        declination=40.0,
        parity=parity,
    )
    assert abs(((measured.camera_angle() - truth.camera_angle()) + 180) % 360 - 180) < 1.0
    assert measured.parity() == parity == truth.parity()
    for k in (0, 1):
        ratio = np.linalg.norm(measured.matrix[:, k]) / np.linalg.norm(truth.matrix[:, k])
        assert abs(ratio - 1.0) < 0.02
    assert abs(measured.angle_between_axes() - 90.0) < 1.0


def test_a_mount_that_does_not_move_fails_calibration_clearly():
    mount = SimulatedMount(MountModel(min_pulse_ms=5000.0))
    camera = SimulatedCamera(mount, exposure=2.0, readout=0.5, substeps=1)
    with pytest.raises(CalibrationError, match="west pulses moved the stars by only"):
        calibrate(_stepper(camera, mount), duration_ms=500.0, steps=4)


def test_a_pier_flip_turns_the_matrix_and_dec_scales_ra():
    base = Calibration.from_optics(
        plate_scale=1.0, angle=10.0, guide_rates=(0.5, 0.5), declination=0.0
    )
    flipped = base.for_pointing(0.0, "east")
    assert np.allclose(flipped.matrix, -base.matrix)
    high = base.for_pointing(60.0, "west")
    assert np.allclose(high.matrix[:, 0], 0.5 * base.matrix[:, 0])
    assert np.allclose(high.matrix[:, 1], base.matrix[:, 1])
    binned = base.for_pointing(0.0, "west", binning=2)
    assert np.allclose(binned.matrix, 0.5 * base.matrix)
    untold = base.for_pointing(0.0, "unknown")  # a side not reported keeps the known one
    assert untold.pier_side == "west"
    assert np.allclose(untold.for_pointing(0.0, "east").matrix, -base.matrix)


def test_pulses_undo_the_shift_they_are_computed_for():
    calibration = Calibration.from_optics(
        plate_scale=0.8, angle=33.0, guide_rates=(0.5, 0.3), declination=20.0, parity=-1
    )
    shift = np.array([1.7, -0.4])
    pulses = -calibration.to_mount(shift)
    assert np.allclose(calibration.matrix @ pulses, -shift)
    assert math.isclose(calibration.camera_angle(), 33.0, abs_tol=1e-9)
    assert calibration.parity() == -1

"""The guiding assistant: what it measures against known truth, and its command line."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from donutguide.cli import app
from donutguide.config import ConfigError, load_config, template
from donutguide.config.edit import set_keys, set_keys_in_file
from donutguide.guide.assist import assess
from donutguide.guide.backlash_test import BacklashError, measure_backlash
from donutguide.mounts.simulated import MountModel, SimulatedMount
from donutguide.night import NIGHTS
from donutguide.night_assist import assist_simulated
from donutguide.sim.gear import Gear

LOGS = Path(__file__).resolve().parent.parent / "data" / "guiding"
runner = CliRunner()


def test_assess_finds_drift_polar_error_periodic_error_and_the_seeing():
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 1800.0, 3.0)
    sigma, scale, dec_deg = 0.2, 1.9, 25.0
    ra = 2.0 * np.sin(2 * math.pi * t / 400.0 + 0.3) + 0.01 * t / 60 + rng.normal(0, sigma, t.size)
    dec = 0.5 * t / 60.0 + rng.normal(0, sigma, t.size)
    a = assess(t, ra, dec, plate_scale=scale, declination=dec_deg, exposure=3.0)
    truth = 3.8197 * 0.5 * scale / math.cos(math.radians(dec_deg))
    assert a.polar_error_arcmin == pytest.approx(truth, rel=0.02)
    assert a.periodic.period == pytest.approx(400.0, rel=0.02)
    assert a.periodic.amplitude == pytest.approx(2.0, rel=0.05)
    assert a.min_move_dec == pytest.approx(math.ceil(1.65 * sigma / 0.05) * 0.05, abs=0.051)
    assert a.min_move_ra == pytest.approx(max(0.1, 0.65 * a.min_move_dec))
    assert a.backlash_ms is None and a.backlash_compensation_ms == 0.0


def test_no_periodic_error_is_reported_from_drift_and_noise_alone():
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 1800.0, 2.0)
    ra = 0.3 * t / 60 + 2e-6 * t**2 + rng.normal(0, 0.3, t.size)
    a = assess(t, ra, rng.normal(0, 0.3, t.size), plate_scale=2.0, declination=0, exposure=2)
    assert a.periodic is None


def _mount_step(mount: SimulatedMount, rng: np.random.Generator, rate: float):
    def step(direction, ms):
        mount.pulse_guide(direction, ms)
        mount.now += ms / 1000.0 + 2.0
        return mount.now, float(mount.error(mount.now)[1]) / rate + rng.normal(0.0, 30.0)

    return step


@pytest.mark.parametrize("play", [0.0, 800.0, 1500.0, 2500.0])
def test_north_then_south_pulses_measure_the_gear_play(play):
    mount = SimulatedMount(MountModel(gear=Gear(play_ms=play), drift_dec=30.0))
    rate = 0.5 * 15.041 / 1000.0  # arcsec per ms
    step = _mount_step(mount, np.random.default_rng(int(play)), rate)
    result = measure_backlash(step, pulse_ms=500.0, steps=12, drift_per_s=30.0 / 3600 / rate)
    assert result.backlash_ms == pytest.approx(play, abs=max(0.1 * play, 60.0))
    assert result.north_rate == pytest.approx(1.0, rel=0.05)


def test_a_play_longer_than_the_south_pulses_is_said_so():
    mount = SimulatedMount(MountModel(gear=Gear(play_ms=5000.0)))
    step = _mount_step(mount, np.random.default_rng(1), 0.5 * 15.041 / 1000.0)
    with pytest.raises(BacklashError, match="hardly moved"):
        measure_backlash(step, pulse_ms=500.0, steps=8)


def test_the_assistant_finds_the_simulated_polar_error_periodic_error_and_backlash():
    night = NIGHTS["small"]
    night = dataclasses.replace(night, exposure=4.0, readout=1.0)
    run = assist_simulated(night, 30.0)
    a, truth = run.assessment, run.truth
    assert run.backlash_problem == ""
    assert a.polar_error_arcmin == pytest.approx(truth["polar_error_arcmin"], rel=0.1)
    assert a.periodic.period == pytest.approx(truth["pe_period_s"], rel=0.1)
    assert a.periodic.amplitude == pytest.approx(truth["pe_amplitude_px"], rel=0.1)
    assert a.backlash_ms == pytest.approx(truth["backlash_ms"], rel=0.1)
    assert a.backlash_compensation_ms == math.floor(a.backlash_ms / 10) * 10


def test_set_keys_keeps_comments_replaces_and_adds():
    text = "# top\n[control]\n# the deadband\ndeadband_ms = 10.0  # ms\n\n[run]\ncadence = 5.0\n"
    new = set_keys(text, {"control": {"deadband_ms": 42.5, "dec_guiding": "south"}})
    assert "# top" in new and "# the deadband" in new
    assert "deadband_ms = 42.5  # ms" in new
    assert new.index('dec_guiding = "south"') < new.index("[run]")
    added = set_keys("[run]\ncadence = 5.0\n", {"control": {"deadband_ms": 3.0}})
    assert added.endswith("[control]\ndeadband_ms = 3.0\n")


def test_assist_on_a_real_log_applies_its_settings_to_the_configuration(tmp_path):
    config = tmp_path / "observatory.toml"
    config.write_text(template(), "utf-8")
    log = LOGS / "phd2-performance-dataset04.txt.gz"
    result = runner.invoke(app, ["assist", str(log), "--json", "--apply", "--config", str(config)])
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    a = out["assessment"]
    assert 0 < a["rms_ra"] < 1 and 0 < a["rms_dec"] < 1
    assert a["min_move_dec"] >= 0.05
    deadband = out["settings"]["control"]["deadband_ms"]
    assert load_config(config).control.deadband_ms == pytest.approx(deadband)
    assert config.read_text("utf-8").count("#") == template().count("#")


@pytest.mark.parametrize(
    ("arguments", "words"),
    [
        (["assist", "no-such-log.txt"], "cannot be read"),
        (["assist", "WRONG"], "no guiding section"),
        (["assist"], "give a PHD2 guide log or --simulate"),
        (["assist", "--simulate", "--night", "nowhere"], "no night"),
        (["assist", "--simulate", "--minutes", "0.5"], "--minutes"),
    ],
)
def test_bad_input_is_one_sentence_and_exit_2(tmp_path, arguments, words):
    wrong = tmp_path / "wrong.txt"
    wrong.write_text("SIMPLE  =                    T / not a guide log\n", "utf-8")
    arguments = [str(wrong) if a == "WRONG" else a for a in arguments]
    result = runner.invoke(app, arguments)
    assert result.exit_code == 2
    assert words in result.output
    assert "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) == 1


def test_a_setting_the_configuration_refuses_leaves_the_file_as_it_was(tmp_path):
    config = tmp_path / "observatory.toml"
    config.write_text(template(), "utf-8")
    with pytest.raises(ConfigError, match="dec_guiding"):
        set_keys_in_file(config, {"control": {"dec_guiding": "sideways"}})
    assert config.read_text("utf-8") == template()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["observatory.toml"]

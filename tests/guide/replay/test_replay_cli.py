"""``donutguide replay``, run as a user runs it, on the start of a real night."""

from __future__ import annotations

import gzip
import json
import os
import subprocess
import sys

import pytest

from tests.guide.replay.nights import NIGHTS, night


def _run(*args: str) -> subprocess.CompletedProcess:
    environment = {**os.environ, "COLUMNS": "250"}
    command = [sys.executable, "-m", "donutguide.cli", "replay", *args]
    return subprocess.run(command, capture_output=True, text=True, check=False, env=environment)


@pytest.fixture(scope="module")
def short_night(tmp_path_factory):
    """The first 250 frames (12 minutes) of a real 3 s night."""
    lines = gzip.decompress(night(NIGHTS[2]).read_bytes()).decode().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("Frame,Time"))
    path = tmp_path_factory.mktemp("replay") / "PHD2_GuideLog_short.txt"
    path.write_text("\n".join(lines[: start + 251]) + "\n")
    return path


def test_json_holds_every_controller_for_the_night_and_each_section(short_night):
    result = _run(str(short_night), "--json")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    controllers = data["night"]["controllers"]
    assert set(controllers) == {"donutguide", "pid", "phd2_default", "logged", "unguided"}
    for entry in controllers.values():
        assert entry["rms_px"] ** 2 == pytest.approx(
            entry["rms_ra_px"] ** 2 + entry["rms_dec_px"] ** 2
        )
        assert entry["rms_arcsec"] == pytest.approx(entry["rms_px"] * 3.82)
        assert entry["first_10_min"]["frames"] + entry["rest"]["frames"] == entry["frames"]
    assert controllers["unguided"]["pulses"] == 0 and controllers["phd2_default"]["pulses"] > 0
    assert controllers["unguided"]["rms_px"] > 3 * controllers["phd2_default"]["rms_px"]
    assert len(data["sections"]) == 1 and data["sections"][0]["frames"] == 250


def test_the_table_names_each_controller_and_the_night(short_night):
    result = _run(str(short_night), "--backlash-dec", "200")
    assert result.returncode == 0, result.stderr
    for words in ("section 1", "night:", "donutguide default", "PHD2 defaults", "no guiding"):
        assert words in result.stdout


@pytest.mark.parametrize(
    ("args", "words"),
    [(("--backlash-dec", "-5"), "--backlash-dec -5.0"), ((), "no such file")],
)
def test_bad_input_is_one_sentence_and_exit_2(short_night, tmp_path, args, words):
    target = str(short_night) if args else str(tmp_path / "missing.txt")
    result = _run(target, *args)
    assert result.returncode == 2
    assert words in result.stderr and "Traceback" not in result.stderr

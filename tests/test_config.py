"""The observatory configuration file: template, checks, paths, and the command line."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
import sys

import numpy as np
import pytest

from donutguide.commands.files import check_files, guide_calibration, read_calibration
from donutguide.config import (
    CameraConfig,
    Config,
    ConfigError,
    KeywordConfig,
    MeasureConfig,
    MountConfig,
    RunConfig,
    load_config,
    template,
)
from donutguide.errors import DonutguideError
from donutguide.guide.calibration import Calibration
from donutguide.guide.control import ControlSettings
from donutguide.measure.options import MeasureOptions
from donutguide.reference import Reference
from donutguide.settings import DEFAULT_CADENCE, GuideSettings
from tests.helpers import rendered_pair, run_cli

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


# the two things a usable file must say, each added where a test's TOML leaves its table out
BASE = {"mount": {"address": "127.0.0.1:7624"}, "camera": {"plate_scale": 1.0}}


def _load(text: str, folder=None) -> Config:
    data = tomllib.loads(text)
    for table, content in BASE.items():
        data.setdefault(table, dict(content))
    return Config.from_dict(data, source="observatory.toml", folder=folder)


def _problems(text: str) -> str:
    """The message of the ConfigError that ``text`` (TOML, with BASE) raises."""
    with pytest.raises(ConfigError) as caught:
        _load(text)
    return str(caught.value)


INDI = '[mount]\naddress = "127.0.0.1:7624"\n[camera]\nplate_scale = 1.0\n'


# -- the template -----------------------------------------------------------------------------


def test_the_template_loads_to_the_defaults(tmp_path):
    path = tmp_path / "observatory.toml"
    path.write_text(template())
    config = load_config(path)
    assert config.mount == MountConfig()
    assert config.mount.address == "127.0.0.1:7624"
    assert config.camera == CameraConfig()
    assert config.keywords == KeywordConfig()
    assert config.control == ControlSettings()
    assert config.measure == MeasureConfig()
    assert config.measure.options == dataclasses.replace(MeasureOptions(), max_shift=50.0)
    assert config.run.folder == tmp_path / "runs" / "observatory"
    assert config.run.watch is None and config.run.cadence == 0.0
    assert (config.run.monitor_port, config.run.monitor_host) == (8400, "127.0.0.1")
    assert config.source == str(path)


def test_the_template_names_every_key_with_a_comment():
    lines = template().splitlines()
    key = re.compile(r"^(# )?([a-z][a-z0-9_]*) = ")
    written = [match[2] for match in map(key.match, lines) if match]
    names = {f.name for cls in (ControlSettings, MeasureOptions) for f in dataclasses.fields(cls)}
    tables = {"backend", "address", "calibration", "mask", "watch", "cadence", "give_up"}
    assert names | tables <= set(written)
    run = len(dataclasses.fields(RunConfig))
    camera = len(dataclasses.fields(CameraConfig))
    keywords = len(dataclasses.fields(KeywordConfig))
    control = len(dataclasses.fields(ControlSettings))
    measure = len(dataclasses.fields(MeasureOptions))
    assert len(written) == 6 + camera + keywords + control + 3 + measure + run
    for number, line in enumerate(lines):
        if key.match(line):
            assert lines[number - 1].startswith("# ") and not key.match(lines[number - 1]), line
    dry_run = '"indi", "alpaca" or "none" (dry run: measure and log, send nothing)'
    assert f"# how the mount is driven: {dry_run}" in lines


def test_the_measure_table_gives_reference_arguments(tmp_path):
    config = _load("[measure]\nborder = 8\nmax_sigma = 0.3\nregion = '[1:200,1:200]'\n")
    kwargs = config.measure.reference_kwargs()
    assert kwargs["border"] == 8 and kwargs["max_sigma"] == 0.3 and kwargs["max_shift"] == 50.0
    assert "max_shift" not in config.measure.option_kwargs()
    reference, frame, _ = rendered_pair((2.0, -1.0))
    shift = Reference(reference, **kwargs).measure(frame)
    assert shift.ok and abs(shift.x - 2.0) < 0.2 and abs(shift.y + 1.0) < 0.2


# -- values that are accepted -----------------------------------------------------------------


def test_ints_for_floats_lowercase_keywords_and_none_values():
    config = _load(
        "[control]\nmax_pulse_ms = 2000\nproportional = [1, 0.5]\npe_period = 480\n"
        "[keywords]\nexposure = 'exposure'\n[measure]\nlowpass = false\n"
    )
    assert config.control.max_pulse_ms == 2000.0 and isinstance(config.control.max_pulse_ms, float)
    assert config.control.proportional == (1.0, 0.5) and config.control.pe_period == 480.0
    assert config.keywords.exposure == "EXPOSURE"
    assert config.measure.options.lowpass is None


def test_dec_guiding_is_one_of_four():
    assert _load("[control]\ndec_guiding = 'north'\n").control.dec_guiding == "north"
    with pytest.raises(ConfigError, match=r'control\.dec_guiding = "sideways".*"both"'):
        _load("[control]\ndec_guiding = 'sideways'\n")


def test_the_refinement_the_guide_point_and_the_turn_limit():
    config = _load(
        "[control]\nmax_rotation = 1.5\n[measure]\nrefine = 'pixels'\nguide_point = [812.5, 300]\n"
    )
    assert config.control.max_rotation == 1.5
    assert config.measure.options.refine == "pixels"
    assert config.measure.options.guide_point == (812.5, 300.0)
    assert _load("[measure]\nguide_point = []\n").measure.options.guide_point is None
    assert _load("[control]\nmax_rotation = 0\n").control.max_rotation == 0.0  # never said
    assert ControlSettings().max_rotation == 0.5


def test_backends_and_their_addresses():
    assert _load("[mount]\nbackend = 'none'\n").mount.address is None  # a dry run
    alpaca = _load("[mount]\nbackend = 'alpaca'\naddress = 'dome.local:11111'\n").mount
    assert alpaca.device == 0 and alpaca.address == "dome.local:11111"
    indi = _load("[mount]\naddress = '[::1]:7624'\nguide_rates = [0.5, 0.5]\n").mount
    assert indi.address == "[::1]:7624" and indi.guide_rates == (0.5, 0.5)
    local = _load("[mount]\naddress = 'unix:/run/indi.sock'\n").mount  # a local socket file
    assert local.address == "unix:/run/indi.sock"
    with pytest.raises(ConfigError, match="alpaca backend needs host:port"):
        _load("[mount]\nbackend = 'alpaca'\naddress = 'unix:/run/a.sock'\n")


# -- one problem at a time --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "problem", "expected"),
    [
        (
            '[control]\nmax_pulse_ms = "fast"',
            'control.max_pulse_ms = "fast" is a string',
            "expected a number > 0",
        ),
        (
            "[mount]\naddress = 'h:1'\nadress = 'h:2'",
            "unknown key mount.adress (did you mean mount.address?)",
            "",
        ),
        (
            "[mount]\nbackend = 'indi'",
            "mount.address is missing",
            'the indi backend needs host:port, e.g. "127.0.0.1:7624"',
        ),
        (
            "[mount]\nbackend = 'alpaca'",
            "mount.address is missing",
            "the alpaca backend needs host:port",
        ),
        (
            "[mount]\naddress = ''",
            'mount.address = "" is empty',
            "the indi backend needs host:port",
        ),
        (
            "[mount]\naddress = 'localhost'",
            'mount.address = "localhost" is not host:port',
            "expected host:port",
        ),
        (
            "[mount]\naddress = 'localhost:70000'",
            'mount.address = "localhost:70000" has port "70000"',
            "expected host:port with a port from 1 to 65535",
        ),
        (
            "[mount]\nbackend = 'indy'",
            'mount.backend = "indy" is not allowed (did you mean "indi"?)',
            'expected "indi", "alpaca" or "none" (dry run: measure and log, send nothing)',
        ),
        (
            "[mount]\nbackend = 'simulated'",
            'mount.backend = "simulated" is not allowed',
            '"none" (dry run: measure and log, send nothing)',
        ),
        (
            "[mount]\nbackend = 'alpaca'\naddress = 'h:1'\ndevice = 'x'",
            'mount.device = "x" is a string',
            "the alpaca backend needs the device number",
        ),
        (
            "[mount]\naddress = 'h:1'\nguide_rates = [0.5, 3]",
            "mount.guide_rates = [0.5, 3] is out of range",
            "expected [] or a pair [ra, dec] of numbers in (0, 2]",
        ),
        (
            "[mount]\naddress = 'h:1'\nguide_rates = [0.5]",
            "mount.guide_rates = [0.5] has 1 value",
            "expected [] or a pair",
        ),
        (
            "[mount]\naddress = 'h:1'\ntimeout = 0",
            "mount.timeout = 0 is out of range",
            "expected a number > 0",
        ),
        ("[mnt]\naddress = 'h:1'", "unknown table [mnt] (did you mean [mount]?)", ""),
        (
            "[sky]\nx = 1",
            "unknown table [sky]",
            "(the tables are [mount], [camera], [keywords], [control], [measure], [run])",
        ),
        (
            "[mount]\naddress = 'h:1'\nzzz = 1",
            "unknown key mount.zzz",
            "(mount has backend, address, device, timeout, guide_rates, settle)",
        ),
        ("backend = 'indi'", 'backend = "indi" is outside any table (is it mount.backend?)', ""),
        (
            "[camera]\nangle = 0.0",
            "camera.plate_scale is missing",
            "expected arcsec per unbinned pixel (a number > 0)",
        ),
        (
            "[camera]\nplate_scale = 1\nparity = 2",
            "camera.parity = 2 is not allowed",
            "expected 1 or -1",
        ),
        (
            "[camera]\nplate_scale = 1\nangle = 400",
            "camera.angle = 400 is out of range",
            "expected a number from -360 to 360",
        ),
        (
            "[keywords]\nexposure = 'EXPOSURETIME'",
            'keywords.exposure = "EXPOSURETIME" is not 1 to 8 characters long',
            "expected a FITS keyword",
        ),
        (
            "[keywords]\nfilter = 'FILT ER'",
            'keywords.filter = "FILT ER" has characters other than A-Z 0-9 - _',
            "expected a FITS keyword (1 to 8 of A-Z 0-9 - _)",
        ),
        (
            "[control]\ndeadband_ms = true",
            "control.deadband_ms = true is a boolean",
            "expected a number >= 0",
        ),
        (
            "[control]\npull_in_frames = 1.5",
            "control.pull_in_frames = 1.5 is not a whole number",
            "expected a whole number >= 0",
        ),
        (
            "[control]\nproportional = [0.7, -1]",
            "control.proportional = [0.7, -1] is out of range",
            "expected a pair [ra, dec] of numbers >= 0",
        ),
        (
            "[control]\nproportional = 0.7",
            "control.proportional = 0.7 is a number",
            "expected a pair [ra, dec]",
        ),
        (
            "[control]\npe_period = 0",
            "control.pe_period = 0 is out of range",
            "expected a number > 0, or false for none",
        ),
        (
            "[control]\npredictive = 'yes'",
            'control.predictive = "yes" is a string',
            "expected true or false",
        ),
        (
            "[control]\npull_in = 2",
            "unknown key control.pull_in (did you mean control.pull_in_frames?)",
            "",
        ),
        (
            "[measure]\nestimator = 'fourrier'",
            'measure.estimator = "fourrier" is not allowed (did you mean "fourier"?)',
            'expected one of "fourier", "parabola" or "gaussian"',
        ),
        (
            "[measure]\nrefine = 'pixel'",
            'measure.refine = "pixel" is not allowed (did you mean "pixels"?)',
            'expected one of "pixels" or "projections"',
        ),
        (
            "[measure]\nguide_point = 812.5",
            "measure.guide_point = 812.5 is a number",
            "expected [] or a pixel [x, y] of the frame (0-based)",
        ),
        (
            "[measure]\nguide_point = [812.5]",
            "measure.guide_point = [812.5] has 1 value",
            "",
        ),
        (
            "[control]\nmax_rotation = -1",
            "control.max_rotation = -1 is out of range",
            "expected a number >= 0",
        ),
        (
            "[measure]\nregion = '[1:10]'",
            'measure.region = "[1:10]" is not a FITS section of pixels counted from 1',
            'expected a FITS section "[x1:x2,y1:y2]", or ""',
        ),
        (
            "[measure]\nmax_shift = -5",
            "measure.max_shift = -5 is out of range",
            "expected a number > 0",
        ),
        (
            "[measure]\nmin_significance = nan",
            "measure.min_significance = nan is out of range",
            "expected a number > 0",
        ),
        ("[run]\nfolder = ''", 'run.folder = "" is empty', "expected a path"),
        ("[run]\nwatch = 3", "run.watch = 3 is a number", "expected a path"),
        ("[run]\nmonitor_port = 70000", "run.monitor_port = 70000 is out of range", "0 to 65535"),
        ("[run]\nmonitor_port = 'web'", 'run.monitor_port = "web" is a string', "a whole number"),
        (
            "[run]\nmonitor_host = ''",
            'run.monitor_host = "" is empty',
            "127.0.0.1 (this machine only)",
        ),
        ("[run]\nmonitor_host = 'my host'", 'run.monitor_host = "my host" is not an address', ""),
        ("mount = 3", "mount = 3 is a number", "expected a table [mount]"),
    ],
)
def test_each_problem_names_the_key_the_value_and_what_is_allowed(text, problem, expected):
    found = _problems(text)
    assert problem in found
    assert expected in found.partition(problem)[2]
    assert found.startswith("observatory.toml: ")
    assert len(found.splitlines()) == 1, found


def test_a_config_error_is_a_donutguide_error():
    assert issubclass(ConfigError, DonutguideError)


def test_a_missing_file_and_a_toml_syntax_error(tmp_path):
    with pytest.raises(ConfigError, match=r"nowhere\.toml: no such file"):
        load_config(tmp_path / "nowhere.toml")
    path = tmp_path / "observatory.toml"
    path.write_text('[mount]\naddress = "127.0.0.1:7624"\ntimeout = \n')
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    assert str(caught.value).startswith(f"{path}: not valid TOML: ")
    assert "line 3" in str(caught.value)


# -- several problems at once -----------------------------------------------------------------


def test_several_problems_are_reported_together_one_per_line():
    message = _problems(
        "[mount]\nadress = '127.0.0.1:7624'\ntimeout = -1\n"
        "[control]\nmax_pulse_ms = 'fast'\n[weather]\nwind = 3\n"
    )
    lines = message.splitlines()
    assert len(lines) == 5, message  # adress, timeout, the missing address, max_pulse_ms, [weather]
    assert all(line.startswith("observatory.toml: ") for line in lines)
    for part in ("mount.adress", "mount.timeout = -1", "mount.address is missing"):
        assert part in message
    assert "control.max_pulse_ms" in message and "[weather]" in message


# -- paths ------------------------------------------------------------------------------------


def test_relative_paths_are_taken_from_the_files_folder(tmp_path):
    folder = tmp_path / "site"
    folder.mkdir()
    path = folder / "observatory.toml"
    path.write_text(
        "[mount]\naddress = 'h:1'\n[camera]\ncalibration = 'cal.json'\n"
        "[measure]\nmask = 'masks/bad.npy'\n"
        f"[run]\nfolder = 'runs'\nwatch = '{tmp_path / 'incoming'}'\n"
    )
    config = load_config(path)
    assert config.camera.calibration == folder / "cal.json"
    assert config.camera.plate_scale is None  # the calibration replaces the optics
    assert config.measure.mask == folder / "masks" / "bad.npy"
    assert config.run.folder == folder / "runs"
    assert config.run.watch == tmp_path / "incoming"


def test_the_calibration_file_is_read_or_the_optics_used(tmp_path):
    saved = Calibration.from_optics(
        plate_scale=0.5, angle=30.0, guide_rates=(0.5, 0.5), declination=20.0
    )
    (tmp_path / "cal.json").write_text(json.dumps(saved.as_dict()))
    config = _load("[camera]\ncalibration = 'cal.json'\n", folder=tmp_path)
    check_files(config)
    np.testing.assert_allclose(read_calibration(config).matrix, saved.matrix)
    np.testing.assert_allclose(guide_calibration(config).matrix, saved.matrix)
    optics = guide_calibration(
        _load("[camera]\nplate_scale = 0.5\nangle = 30\n"), guide_rates=(0.5, 0.5)
    )
    np.testing.assert_allclose(optics.for_pointing(20.0, "west").matrix, saved.matrix)
    east = guide_calibration(
        _load("[camera]\nplate_scale = 1\npier_side = 'east'\n"), guide_rates=(0.5, 0.5)
    )
    assert east.pier_side == "east"
    with pytest.raises(ConfigError, match=r"mount\.guide_rates"):
        guide_calibration(_load("[camera]\nplate_scale = 0.5\n"))
    missing = _load("[camera]\ncalibration = 'gone.json'\n", folder=tmp_path)
    with pytest.raises(ConfigError, match=r'camera\.calibration = ".*gone\.json": no such file'):
        check_files(missing)


# -- the command line -------------------------------------------------------------------------


def test_config_init_then_check(tmp_path):
    path = tmp_path / "observatory.toml"
    result = run_cli("config", "init", path)
    assert result.returncode == 0, result.stderr
    assert path.read_text() == template()
    result = run_cli("config", "check", path)
    assert result.returncode == 0, result.stderr
    assert "indi at 127.0.0.1:7624" in result.stdout
    assert "calibration: from the optics" in result.stdout
    assert "watch: not set" in result.stdout


def test_config_check_of_a_dry_run_says_nothing_is_sent(tmp_path):
    path = tmp_path / "observatory.toml"
    path.write_text("[mount]\nbackend = 'none'\n[camera]\nplate_scale = 1.0\n")
    result = run_cli("config", "check", path)
    assert result.returncode == 0, result.stderr
    assert "mount: none (dry run: corrections are measured and logged, not sent)" in result.stdout


def test_config_init_refuses_to_overwrite(tmp_path):
    path = tmp_path / "observatory.toml"
    path.write_text("# mine\n")
    result = run_cli("config", "init", path)
    assert result.returncode == 2
    assert "already exists" in result.stderr and "--force" in result.stderr
    assert path.read_text() == "# mine\n"
    assert run_cli("config", "init", path, "--force").returncode == 0
    assert path.read_text() == template()


def test_config_check_on_a_bad_file_is_one_clear_message(tmp_path):
    path = tmp_path / "observatory.toml"
    path.write_text(INDI + '[control]\nmax_pulse_ms = "fast"\n')
    result = run_cli("config", "check", path)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr + result.stdout
    lines = result.stderr.strip().splitlines()
    assert lines == [
        f'error: {path}: control.max_pulse_ms = "fast" is a string; expected a number > 0'
    ]
    for text in ("[mount\n", ""):
        path.write_text(text)
        result = run_cli("config", "check", path)
        assert result.returncode == 2 and "Traceback" not in result.stderr
    missing = run_cli("config", "check", tmp_path / "missing.toml")
    assert missing.returncode == 2 and "no such file" in missing.stderr


@pytest.mark.parametrize(
    ("imported", "absent"),
    [("donutguide.config", "donutguide.guide"), ("donutguide.guide", "donutguide.config")],
)
def test_the_configuration_and_the_guider_do_not_import_each_other(imported, absent):
    check = f"import {imported}, sys; assert {absent!r} not in sys.modules, {absent!r}"
    result = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_the_guide_settings_are_made_once_from_the_configuration():
    config = _load("[control]\ndeadband_ms = 20\n[measure]\nmax_shift = 30\nborder = 4\n")
    settings = config.guide_settings()
    assert settings.control == config.control and settings.control.deadband_ms == 20
    assert settings.max_shift == 30.0 and "max_shift" not in settings.measure
    assert settings.reference_options()["max_shift"] == 30.0
    assert settings.measure["border"] == 4
    assert settings.cadence == DEFAULT_CADENCE  # not given: until the frames tell
    assert _load("[run]\ncadence = 40\n").guide_settings().cadence == 40.0
    with pytest.raises(ValueError, match="max_shift"):
        GuideSettings(measure={"max_shift": 3.0})

"""Configuration files that are too large, too deep, or not files at all: a ConfigError each."""

from __future__ import annotations

import pytest

from donutguide.commands.files import read_calibration
from donutguide.config import ConfigError, load_config

GOOD = '[mount]\naddress = "127.0.0.1:7624"\n[camera]\nplate_scale = 1.0\n'


def _message(path) -> str:
    with pytest.raises(ConfigError) as caught:
        load_config(path)
    return str(caught.value)


def test_a_calibration_file_that_is_a_device_is_not_read(tmp_path):
    path = tmp_path / "observatory.toml"
    path.write_text(GOOD + 'calibration = "/dev/zero"\n')
    config = load_config(path)
    with pytest.raises(ConfigError, match=r'"/dev/zero" cannot be read \(is a device or a pipe'):
        read_calibration(config)


def test_a_huge_calibration_file_is_refused_without_reading_it_all(tmp_path):
    (tmp_path / "calibration.json").write_bytes(b" " * (2 << 20))
    path = tmp_path / "observatory.toml"
    path.write_text(GOOD + 'calibration = "calibration.json"\n')
    with pytest.raises(ConfigError, match=r"is larger than 1024 kB"):
        read_calibration(load_config(path))


def test_a_configuration_that_is_a_folder_or_too_large_is_said(tmp_path):
    assert "is a folder, not a file" in _message(tmp_path)
    path = tmp_path / "observatory.toml"
    path.write_text(GOOD + "# padding\n" * 200_000)
    assert "is larger than 1024 kB" in _message(path)


def test_toml_nested_a_thousand_deep_is_a_config_error(tmp_path):
    path = tmp_path / "observatory.toml"
    path.write_text(GOOD + "deep = " + "[" * 1000 + "]" * 1000 + "\n")
    assert "nested too deep" in _message(path)


def test_a_huge_host_name_is_refused_and_shown_short(tmp_path):
    path = tmp_path / "observatory.toml"
    path.write_text(GOOD.replace("127.0.0.1", "a" * 70_000))
    message = _message(path)
    assert "host name of 70000 characters (at most 253)" in message
    assert '…" (70005 characters)' in message
    assert len(message) < 400


def test_a_host_label_over_63_characters_is_refused(tmp_path):
    path = tmp_path / "observatory.toml"
    path.write_text(GOOD.replace("127.0.0.1", "b" * 64 + ".example.org"))
    assert "a part of 64 characters between dots" in _message(path)


def test_config_check_refuses_a_watch_folder_that_guide_would_refuse(tmp_path):
    from tests.helpers import run_cli

    path = tmp_path / "observatory.toml"
    path.write_text(GOOD + f"[run]\nwatch = '{tmp_path / 'incoming'}'\n")
    result = run_cli("config", "check", path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "incoming' is not a folder; `donutguide guide` needs it" in result.stderr
    (tmp_path / "incoming").mkdir()
    assert run_cli("config", "check", path).returncode == 0

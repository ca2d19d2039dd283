"""The files a configuration names: the saved calibration and the mask.

The configuration only says where they are; reading them belongs to the commands,
which know the layers the files are for.
"""

from __future__ import annotations

import json

from donutguide.config import Config, ConfigError
from donutguide.config.checks import show
from donutguide.config.files import read_small_file
from donutguide.guide.calibration import Calibration

__all__ = ["check_files", "guide_calibration", "read_calibration"]


def read_calibration(config: Config) -> Calibration | None:
    """The calibration saved in ``camera.calibration``, or None when none is named.

    Raises
    ------
    ConfigError
        When the file is missing or is not a calibration saved by ``donutguide calibrate``.
    """
    path = config.camera.calibration
    if path is None:
        return None
    where = f"camera.calibration = {show(str(path))}"
    expected = "expected a calibration file saved by `donutguide calibrate` (JSON)"
    try:
        data = json.loads(read_small_file(path).decode("utf-8"))
        if isinstance(data, dict) and isinstance(data.get("calibration"), dict):
            data = data["calibration"]
        calibration = Calibration.from_dict(data)
        if calibration.matrix.shape != (2, 2):
            raise ValueError("not 2 x 2")
    except FileNotFoundError as error:
        raise ConfigError(config.source, [f"{where}: no such file; {expected}"]) from error
    except (OSError, ValueError, KeyError, TypeError, IndexError, RecursionError) as error:
        problem = f"{where} cannot be read ({error}); {expected}"
        raise ConfigError(config.source, [problem]) from error
    return calibration


def check_files(config: Config) -> None:
    """Check the files the configuration names: the calibration parses, the mask exists.

    Raises
    ------
    ConfigError
        Listing every file that is missing or unreadable.
    """
    problems = []
    try:
        read_calibration(config)
    except ConfigError as error:
        problems += error.problems
    mask = config.measure.mask
    if mask is not None and not mask.is_file():
        problems.append(f"measure.mask = {show(str(mask))}: no such file")
    if problems:
        raise ConfigError(config.source, problems)


def guide_calibration(
    config: Config, *, guide_rates: tuple[float, float] | None = None
) -> Calibration:
    """The calibration as made: the saved file, or the optics (at Dec 0, on
    ``camera.pier_side``); the guider moves it to each field's pointing.

    ``guide_rates`` (x sidereal, as the mount reports them) are used with the optics
    unless ``mount.guide_rates`` gives them.

    Raises
    ------
    ConfigError
        When the optics are to be used but the guide rates are not known.
    """
    saved = read_calibration(config)
    if saved is not None:
        return saved
    camera = config.camera
    if camera.plate_scale is None:
        raise ConfigError(config.source, ["camera.plate_scale is missing"])
    rates = config.mount.guide_rates or guide_rates
    if rates is None:
        problem = (
            "the guide rates are not known (the mount did not say): "
            "set mount.guide_rates, e.g. [0.5, 0.5]"
        )
        raise ConfigError(config.source, [problem])
    return Calibration.from_optics(
        plate_scale=camera.plate_scale,
        angle=camera.angle,
        guide_rates=rates,
        declination=0.0,
        parity=camera.parity,
        pier_side=camera.pier_side,
    )

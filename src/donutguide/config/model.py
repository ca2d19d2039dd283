"""`Config`: the whole observatory configuration, built from the tables of a TOML file.

`Config.from_dict` checks every table (`read_tables`) and the rules between keys
(`donutguide.config.rules`); the other methods read the files the configuration names and
give the calibration to guide with.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from donutguide.config.checks import show
from donutguide.config.error import ConfigError
from donutguide.config.files import read_small_file
from donutguide.config.read import read_tables
from donutguide.config.rules import camera_table, measure_table, mount_table
from donutguide.config.tables import (
    CameraConfig,
    KeywordConfig,
    MeasureConfig,
    MountConfig,
    RunConfig,
)
from donutguide.guide.calibration import Calibration
from donutguide.guide.control import ControlSettings

__all__ = ["Config"]


@dataclass(frozen=True)
class Config:
    """The whole observatory configuration; ``source`` is the file it came from."""

    mount: MountConfig = field(default_factory=MountConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    keywords: KeywordConfig = field(default_factory=KeywordConfig)
    control: ControlSettings = field(default_factory=ControlSettings)
    measure: MeasureConfig = field(default_factory=MeasureConfig)
    run: RunConfig = field(default_factory=RunConfig)
    source: str = ""

    @classmethod
    def from_dict(
        cls, data: dict, source: str = "observatory.toml", folder: str | Path | None = None
    ) -> Config:
        """Check the tables read from a TOML file; relative paths are taken from ``folder``.

        Raises
        ------
        ConfigError
            Listing every problem found, one per line.
        """
        folder = Path.cwd() if folder is None else Path(folder).absolute()
        problems: list[str] = []
        given, failed = read_tables(data, problems)
        mount = mount_table(given["mount"], failed, problems)
        camera = camera_table(given["camera"], failed, problems, folder)
        measure = measure_table(given["measure"], problems, folder)
        if problems:
            raise ConfigError(source, problems)
        run = dict(given["run"])
        for name in ("folder", "watch"):
            if run.get(name) is not None:
                run[name] = folder / run[name]
        run.setdefault("folder", folder / RunConfig.folder)
        keywords = KeywordConfig(**given["keywords"])
        control = ControlSettings(**given["control"])
        return cls(mount, camera, keywords, control, measure, RunConfig(**run), source)

    def read_calibration(self) -> Calibration | None:
        """The calibration saved in ``camera.calibration``, or None when none is named."""
        path = self.camera.calibration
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
            raise ConfigError(self.source, [f"{where}: no such file; {expected}"]) from error
        except (OSError, ValueError, KeyError, TypeError, IndexError, RecursionError) as error:
            problem = f"{where} cannot be read ({error}); {expected}"
            raise ConfigError(self.source, [problem]) from error
        return calibration

    def check_files(self) -> None:
        """Check the files the configuration names: the calibration parses, the mask exists.

        Raises
        ------
        ConfigError
            Listing every file that is missing or unreadable.
        """
        problems = []
        try:
            self.read_calibration()
        except ConfigError as error:
            problems += error.problems
        mask = self.measure.mask
        if mask is not None and not mask.is_file():
            problems.append(f"measure.mask = {show(str(mask))}: no such file")
        if problems:
            raise ConfigError(self.source, problems)

    def guide_calibration(self, *, guide_rates: tuple[float, float] | None = None) -> Calibration:
        """The calibration as made: the saved file, or the optics (at Dec 0, on
        ``camera.pier_side``); the guider moves it to each field's pointing.

        ``guide_rates`` (x sidereal, as the mount reports them) are used with the optics
        unless ``mount.guide_rates`` gives them.

        Raises
        ------
        ConfigError
            When the optics are to be used but the guide rates are not known.
        """
        saved = self.read_calibration()
        if saved is not None:
            return saved
        camera = self.camera
        if camera.plate_scale is None:
            raise ConfigError(self.source, ["camera.plate_scale is missing"])
        rates = self.mount.guide_rates or guide_rates
        if rates is None:
            problem = (
                "the guide rates are not known (the mount did not say): "
                "set mount.guide_rates, e.g. [0.5, 0.5]"
            )
            raise ConfigError(self.source, [problem])
        return Calibration.from_optics(
            plate_scale=camera.plate_scale,
            angle=camera.angle,
            guide_rates=rates,
            declination=0.0,
            parity=camera.parity,
            pier_side=camera.pier_side,
        )

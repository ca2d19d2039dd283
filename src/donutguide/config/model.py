"""`Config`: the whole observatory configuration, built from the tables of a TOML file.

`Config.from_dict` checks every table (`read_tables`) and the rules between keys
(`donutguide.config.rules`). The files it names are read by the commands
(`donutguide.commands.files`), so that the configuration stays below the layers it
configures.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from donutguide.config.distance import to_pixels
from donutguide.config.error import ConfigError
from donutguide.config.read import read_tables
from donutguide.config.rules import camera_table, measure_table, mount_table
from donutguide.config.tables import (
    CameraConfig,
    KeywordConfig,
    MeasureConfig,
    MountConfig,
    RunConfig,
)
from donutguide.settings import DEFAULT_CADENCE, ControlSettings, GuideSettings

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
        control = given["control"]
        for name in ("dither_amount", "settle_pixels"):
            control = to_pixels(control, name, camera.plate_scale, problems)
        if problems:
            raise ConfigError(source, problems)
        run = dict(given["run"])
        for name in ("folder", "watch"):
            if run.get(name) is not None:
                run[name] = folder / run[name]
        run.setdefault("folder", folder / RunConfig.folder)
        keywords = KeywordConfig(**given["keywords"])
        control = ControlSettings(**control)
        return cls(mount, camera, keywords, control, measure, RunConfig(**run), source)

    def guide_settings(self) -> GuideSettings:
        """The guide loop's settings: ``[control]``, the cadence (``run.cadence``, else
        the default until the frames tell) and what ``[measure]`` says."""
        return GuideSettings(
            control=self.control,
            cadence=self.run.cadence or DEFAULT_CADENCE,
            max_shift=self.measure.max_shift,
            measure=self.measure.reference_kwargs(max_shift=False),
            optics={"plate_scale": self.camera.plate_scale, "mount": self.mount.backend},
        )

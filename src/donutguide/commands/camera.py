"""The guide camera of ``donutguide guide``: ``--camera`` or ``camera.source``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated

import typer

from donutguide.commands.common import fail
from donutguide.config import Config
from donutguide.errors import InputError
from donutguide.sources.camera_loop import CameraSource
from donutguide.sources.camera_spec import CAMERA_FORMS, open_camera, parse_camera

__all__ = ["CameraOption", "camera_source"]

CameraOption = Annotated[
    str | None,
    typer.Option(
        "--camera",
        help="Expose this guide camera instead of watching a folder: "
        f"{CAMERA_FORMS} (default: camera.source).",
    ),
]


def camera_source(
    config: Config, given: str | None, tell: Callable[[str], None]
) -> CameraSource | None:
    """The exposure loop of the camera named on the command line or in the configuration
    (with ``[camera]``'s exposure, binning, gain, sub-frame; ``run.cadence``), or None."""
    text = config.camera.source if given is None else given
    if not text:
        return None
    try:
        spec = parse_camera(text)
    except InputError as error:
        raise fail(str(error)) from None
    options = config.camera
    return CameraSource(
        open_camera(spec, timeout=config.mount.timeout),
        exposure=options.exposure,
        cadence=config.run.cadence,
        binning=options.binning,
        gain=options.gain,
        subframe=options.subframe,
        folder=config.run.folder / "camera",
        save=options.save_frames,
        keep_mb=options.keep_mb,
        timeout=options.exposure_timeout,
        tell=tell,
        field="guide camera",
    )

"""``donutguide config init`` and ``config check``: the observatory configuration file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from donutguide.commands.common import fail
from donutguide.commands.files import check_files
from donutguide.config import Config, ConfigError, load_config, template

__all__ = ["config_app"]

config_app = typer.Typer(
    help="Write and check the observatory configuration file.",
    no_args_is_help=True,
    rich_markup_mode=None,
)


@config_app.command("init")
def init(
    path: Annotated[Path, typer.Argument(help="Where to write it.")] = Path("observatory.toml"),
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing file.")] = False,
) -> None:
    """Write a commented configuration file with every key at its default."""
    if path.exists() and not force:
        raise fail(f"{path} already exists; give --force to overwrite it")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(template(), encoding="utf-8")
    except OSError as error:
        raise fail(f"cannot write {path}: {error.strerror or error}") from error
    typer.echo(f"wrote {path}; edit it, then check it with: donutguide config check {path}")


def _summary(config: Config) -> list[str]:
    mount, camera = config.mount, config.camera
    if mount.backend == "none":
        driven = "none (dry run: corrections are measured and logged, not sent)"
    else:
        driven = f"{mount.backend} at {mount.address}, device {json.dumps(mount.device)}"
    if camera.calibration is not None:
        calibration = f"from {camera.calibration}"
    else:
        calibration = (
            f"from the optics: {camera.plate_scale:g} arcsec/px, angle {camera.angle:g} deg, "
            f"parity {camera.parity:+d}"
        )
    watch = config.run.watch
    if watch is None:
        watched = "not set (give --watch)"
    else:
        watched = f"{watch}"
    return [
        f"{config.source}: ok",
        f"mount: {driven}",
        f"calibration: {calibration}",
        f"watch: {watched}",
        f"run folder: {config.run.folder}",
    ]


@config_app.command("check")
def check(path: Annotated[Path, typer.Argument(help="The configuration file.")]) -> None:
    """Load a configuration file and print what it says, or what is wrong with it."""
    try:
        config = load_config(path)
        check_files(config)
    except ConfigError as error:
        raise fail(str(error)) from error
    watch = config.run.watch
    if watch is not None and not watch.is_dir():
        raise fail(
            f"{config.source}: run.watch = {str(watch)!r} is not a folder; `donutguide guide` "
            "needs it when it starts (make it, or mount the share, or give --watch DIR)"
        )
    typer.echo("\n".join(_summary(config)))

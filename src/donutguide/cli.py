"""The ``donutguide`` command line (typer)."""

from __future__ import annotations

from typing import Annotated

import typer

from donutguide import __version__
from donutguide.commands.align import align
from donutguide.commands.assist import assist
from donutguide.commands.calibrate import calibrate
from donutguide.commands.common import usage_in_capitals
from donutguide.commands.config import config_app
from donutguide.commands.demo import demo
from donutguide.commands.guide import guide
from donutguide.commands.log import log_app
from donutguide.commands.measure import measure
from donutguide.commands.monitor import monitor
from donutguide.commands.paper import limit_mag, paper
from donutguide.commands.replay import replay

__all__ = ["app"]

app = typer.Typer(
    name="donutguide",
    help="Science-frame autoguiding and image alignment with the DONUTS algorithm.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
app.command()(measure)
app.command()(demo)
app.command()(guide)
app.command()(calibrate)
app.command()(assist)
app.command()(align)
app.command()(paper)
app.command("limit-mag")(limit_mag)
app.command()(monitor)
app.command()(replay)
app.add_typer(log_app, name="log")
app.add_typer(config_app, name="config")
usage_in_capitals(app)  # after every command is added


def _show_version(asked: bool) -> None:
    if asked:
        typer.echo(f"donutguide {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_show_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """Science-frame autoguiding and image alignment with the DONUTS algorithm."""


if __name__ == "__main__":  # pragma: no cover
    app()

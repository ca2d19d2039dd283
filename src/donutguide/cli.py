"""The ``donutguide`` command line (typer)."""

from __future__ import annotations

import typer

from donutguide.commands.align import align
from donutguide.commands.calibrate import calibrate
from donutguide.commands.config import config_app
from donutguide.commands.demo import demo
from donutguide.commands.guide import guide
from donutguide.commands.log import log_app
from donutguide.commands.measure import measure
from donutguide.commands.monitor import monitor
from donutguide.commands.paper import limit_mag, paper

__all__ = ["app"]

app = typer.Typer(
    name="donutguide",
    help="Science-frame autoguiding and image alignment with the DONUTS algorithm.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.command()(measure)
app.command()(demo)
app.command()(guide)
app.command()(calibrate)
app.command()(align)
app.command()(paper)
app.command("limit-mag")(limit_mag)
app.command()(monitor)
app.add_typer(log_app, name="log")
app.add_typer(config_app, name="config")


@app.callback()
def main() -> None:
    """Science-frame autoguiding and image alignment with the DONUTS algorithm."""


if __name__ == "__main__":  # pragma: no cover
    app()

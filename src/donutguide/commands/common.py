"""Options shared by several commands, and turning them into Reference arguments."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
import typer.core

from donutguide.commands.examples import epilog
from donutguide.measure.options import REFINEMENTS

__all__ = [
    "Border",
    "Hdu",
    "Mask",
    "Refine",
    "Region",
    "Trim",
    "fail",
    "geometry",
    "refine_problem",
    "usage_in_capitals",
]

Border = Annotated[int, typer.Option(help="Pixels to ignore at every edge of the frame.")]
Region = Annotated[
    str | None,
    typer.Option(help="Sub-region to use, as a FITS section '[x1:x2,y1:y2]' (1-based, inclusive)."),
]
Mask = Annotated[
    Path | None,
    typer.Option(help="FITS file of excluded pixels (non-zero = excluded), full-frame size."),
]
Hdu = Annotated[
    str | None, typer.Option(help="HDU to read (index or name); default: first 2-D image.")
]
Refine = Annotated[
    str | None,
    typer.Option(
        help='"pixels" (turn and scale measured too) or "projections" (the paper\'s, '
        "fastest); default: the engine's."
    ),
]
Trim = Annotated[bool, typer.Option(help="Use only the header's DATASEC/TRIMSEC when present.")]


def geometry(border: int, region: str | None, mask: Path | None, hdu: str | None, trim: bool):
    """Keyword arguments of `donutguide.Reference` for the shared options."""
    chosen_hdu: int | str | None = hdu
    if hdu is not None and hdu.lstrip("-").isdigit():
        chosen_hdu = int(hdu)
    return {"border": border, "region": region, "mask": mask, "hdu": chosen_hdu, "trim": trim}


def refine_problem(refine: str | None) -> str:
    """What is wrong with ``--refine`` ('' when nothing)."""
    if refine is None or refine in REFINEMENTS:
        return ""
    return f"--refine {refine}: expected one of {', '.join(REFINEMENTS)}"


def fail(message: str) -> typer.Exit:
    """Print each line of ``message`` as ``error: ...``; return the exit (status 2) to raise."""
    for line in message.splitlines():
        typer.echo(f"error: {line}", err=True)
    return typer.Exit(2)


class _Command(typer.core.TyperCommand):
    """A command whose usage line names its arguments in capitals: ``REFERENCE FRAMES...``."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        for param in self.params:
            if isinstance(param, typer.core.TyperArgument) and param.metavar is None:
                param.metavar = (param.name or "").upper()

    def collect_usage_pieces(self, ctx) -> list[str]:
        pieces = [self.options_metavar] if self.options_metavar else []
        for param in self.get_params(ctx):
            if not isinstance(param, typer.core.TyperArgument):
                continue
            name = param.metavar or (param.name or "").upper()
            name = name if param.required else f"[{name}]"
            pieces.append(name + ("..." if param.nargs != 1 else ""))
        return pieces


def usage_in_capitals(app: typer.Typer, path: str = "") -> None:
    """Give every command of ``app`` (and of its groups) a usage line in capitals, its
    arguments' names in capitals in the help, as the descriptions write them, and its
    examples (`donutguide.commands.examples`) at the end of its help."""
    app.info.epilog = app.info.epilog or epilog(path)
    for info in app.registered_commands:
        if info.cls in (None, typer.core.TyperCommand):
            info.cls = _Command
        name = info.name or info.callback.__name__.replace("_", "-")
        info.epilog = info.epilog or epilog(f"{path} {name}".strip())
    for group in app.registered_groups:
        usage_in_capitals(group.typer_instance, f"{path} {group.name}".strip())

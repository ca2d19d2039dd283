"""Tables on the command line that never cut a number.

On a terminal a table is drawn to the terminal's width: numbers are never shortened;
text (file names, reasons) wraps; when even so the table is too wide, the columns least
needed are left out and the caption says which (``--json`` has them all). In a pipe or
a file the rows are plain text, one line each, columns separated by two spaces, every
column kept whole, so that ``awk``, ``sort`` and spreadsheets read them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from rich.console import Console
from rich.table import Table

__all__ = ["Column", "print_table"]

_TEXT_MIN = 12
"""The narrowest a wrapping text column is drawn (characters)."""


@dataclass(frozen=True)
class Column:
    """One column of a table.

    Parameters
    ----------
    name : str
        Its heading.
    text : bool
        Text that may wrap onto more lines (a number never does).
    drop : int
        0: always shown; otherwise left out on a narrow terminal, the highest first.
    right : bool
        Right-aligned (numbers).
    """

    name: str
    text: bool = False
    drop: int = 0
    right: bool = True


def _widths(columns: Sequence[Column], rows: Sequence[Sequence[str]]) -> list[int]:
    return [max([len(c.name), *(len(row[i]) for row in rows)]) for i, c in enumerate(columns)]


def _needed(columns: Sequence[Column], widths: Sequence[int]) -> int:
    """Characters the drawn table needs: each cell padded by one space either side, one
    rule between and around the columns; text columns at their narrowest."""
    inside = sum(min(w, _TEXT_MIN) if c.text else w for c, w in zip(columns, widths, strict=True))
    return inside + 3 * len(columns) + 1


def fitting(columns: Sequence[Column], rows: Sequence[Sequence[str]], width: int) -> list[int]:
    """Indices of the columns kept in a table ``width`` characters wide."""
    kept = list(range(len(columns)))
    widths = _widths(columns, rows)
    by_need = sorted((i for i, c in enumerate(columns) if c.drop), key=lambda i: -columns[i].drop)
    for index in by_need:
        if _needed([columns[i] for i in kept], [widths[i] for i in kept]) <= width:
            break
        kept.remove(index)
    return kept


def plain(columns: Sequence[Column], rows: Sequence[Sequence[str]]) -> str:
    """The rows as plain text: a heading line, then a line per row, nothing cut."""
    widths = _widths(columns, rows)
    lines = []
    for cells in ([c.name for c in columns], *rows):
        padded = [
            cell.rjust(w) if c.right else cell.ljust(w)
            for c, w, cell in zip(columns, widths, cells, strict=True)
        ]
        lines.append("  ".join(padded).rstrip())
    return "\n".join(lines)


def print_table(
    columns: Sequence[Column],
    rows: Sequence[Sequence[str]],
    *,
    title: str = "",
    caption: str = "",
    console: Console | None = None,
) -> None:
    """Print ``rows`` (strings, one per column) as a table that never cuts a number.

    Parameters
    ----------
    columns : sequence of Column
        The columns, in order.
    rows : sequence of sequences of str
        The cells, already formatted.
    title, caption : str
        Said above and below the table on a terminal (and as ``#`` lines in a pipe).
    console : rich.console.Console, optional
        Where to print (default: standard output).
    """
    console = console or Console(markup=False, highlight=False)
    if not console.is_terminal:
        notes = [f"# {line}" for line in (title, caption) if line]
        console.print("\n".join([*notes, plain(columns, rows)]), soft_wrap=True)
        return
    kept = fitting(columns, rows, console.width)
    left_out = [c.name for i, c in enumerate(columns) if i not in kept]
    if left_out:
        note = f"{', '.join(left_out)} left out to fit {console.width} columns (see --json)"
        caption = f"{caption}; {note}" if caption else note
    widths = _widths(columns, rows)
    spare = console.width - _needed([columns[i] for i in kept], [widths[i] for i in kept])
    table = Table(title=title or None, caption=caption or None)
    for i in kept:  # every width given: rich then never shortens a number to fit
        column = columns[i]
        if column.text:  # the first text columns (a file name) kept whole where they fit
            narrowest = min(widths[i], _TEXT_MIN)
            shown = min(widths[i], narrowest + max(spare, 0))
            spare -= shown - narrowest
            table.add_column(column.name, overflow="fold", width=shown)
        else:
            justify = "right" if column.right else "left"
            table.add_column(column.name, justify=justify, no_wrap=True, width=widths[i])
    for row in rows:
        table.add_row(*(row[i] for i in kept))
    console.print(table)

"""Checking every table and key read from the file, collecting one problem per mistake.

A key or table that is not in the schema is named with the closest known one; a value its
key does not allow is quoted with what is allowed. Nothing stops at the first problem.
"""

from __future__ import annotations

import difflib

from donutguide.config.checks import Bad, kind, show
from donutguide.config.schema import schema

__all__ = ["read_tables"]


def _unknown(name: str, table: str | None, known: dict) -> str:
    """The problem for a key or table that is not in the schema, with a suggestion."""
    if table is not None:
        keys = [f"{table}.{key}" for key in known[table]]
        close = difflib.get_close_matches(f"{table}.{name}", keys, 1)
        hint = f"did you mean {close[0]}?" if close else f"{table} has {', '.join(known[table])}"
        return f"unknown key {table}.{name} ({hint})"
    tables = [f"[{t}]" for t in known]
    close = difflib.get_close_matches(f"[{name}]", tables, 1)
    hint = f"did you mean {close[0]}?" if close else f"the tables are {', '.join(tables)}"
    return f"unknown table [{name}] ({hint})"


def read_tables(data: dict, problems: list[str]) -> tuple[dict[str, dict], set[str]]:
    """Check every key given; return the values kept per table and the keys that failed.

    Parameters
    ----------
    data : dict
        The tables as read from TOML.
    problems : list of str
        Where each problem found is appended, one line each.

    Returns
    -------
    given : dict of str to dict
        For every table of the schema, the values kept for the keys given and allowed.
    failed : set of str
        The tables (``"mount"``) and keys (``"mount.address"``) given with a wrong value.
    """
    known = schema()
    given: dict[str, dict] = {table: {} for table in known}
    failed: set[str] = set()
    for table, content in data.items():
        if table not in known and isinstance(content, dict):
            problems.append(_unknown(table, None, known))
        elif table not in known:
            everywhere = [f"{t}.{key}" for t in known for key in known[t]]
            close = difflib.get_close_matches(table, everywhere, 1, cutoff=0.0)
            where = next((name for name in everywhere if name.endswith(f".{table}")), close[0])
            problems.append(f"{table} = {show(content)} is outside any table (is it {where}?)")
        elif not isinstance(content, dict):
            failed.add(table)
            problems.append(
                f"{table} = {show(content)} is {kind(content)}; expected a table [{table}]"
            )
        else:
            for name, value in content.items():
                key = known[table].get(name)
                if key is None:
                    problems.append(_unknown(name, table, known))
                    continue
                try:
                    given[table][name] = key.check(value)
                except Bad as bad:
                    failed.add(f"{table}.{name}")
                    problems.append(
                        f"{table}.{name} = {show(value)} {bad}; expected {key.expected}"
                    )
    return given, failed

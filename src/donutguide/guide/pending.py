"""Writes to the guide log that the disk refused, kept in order and tried again.

A full disk (or a log locked by a reader for too long) must not stop the guider nor
lose a row: each write is one transaction of statements; one that fails stays queued
behind those before it, the observer is told once, and every later write tries the
queue again first, in order, so no row is written twice or out of turn.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Callable, Sequence

__all__ = ["PendingWrites"]

Statement = tuple[str, Sequence]


class PendingWrites:
    """The transactions waiting for the disk, written in order as soon as it takes them.

    Parameters
    ----------
    connection : sqlite3.Connection
    on_problem : callable
        ``on_problem(message)`` is told when writing first fails and when it works again.
    """

    def __init__(self, connection: sqlite3.Connection, on_problem: Callable[[str], None]):
        self.connection = connection
        self.on_problem = on_problem
        self.waiting: list[list[Statement]] = []
        self._told = False

    def write(self, statements: list[Statement]) -> bool:
        """Queue one transaction and write all that wait; True when none is left waiting."""
        self.waiting.append(statements)
        return self.flush()

    def flush(self) -> bool:
        """Write what waits, in order; True when nothing is left waiting."""
        while self.waiting:
            try:
                with self.connection:
                    for sql, parameters in self.waiting[0]:
                        self.connection.execute(sql, tuple(parameters))
            except sqlite3.OperationalError as error:
                if not self._told:
                    self._told = True
                    self.on_problem(
                        f"the guide log cannot be written ({error}): its rows are kept in "
                        "memory and written as soon as the disk takes them; free some space"
                    )
                return False
            self.waiting.pop(0)
        if self._told:
            self._told = False
            self.on_problem("the guide log is written again: no row was lost")
        return True

"""Requests from other threads, run on the guide loop's own thread.

The PHD2-compatible server and the web monitor live on threads of their own; the
mount and the log are touched only from the loop's. They hand the guider an
action; the loop runs it between frames and while it waits for one, and the
action's result (or its error) comes back in a `concurrent.futures.Future`.
"""

from __future__ import annotations

import queue
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

__all__ = ["Requests"]


class Requests:
    """A thread-safe queue of actions on ``target``, run by `run` on the loop's thread."""

    def __init__(self, target: Any):
        self._target = target
        self._waiting: queue.SimpleQueue[tuple[Callable[[Any], Any], Future]] = queue.SimpleQueue()

    def put(self, action: Callable[[Any], Any]) -> Future:
        """Queue ``action(target)`` (from any thread); its `Future` is returned at once."""
        if not callable(action):
            msg = f"a request must be a callable taking the guider, got {action!r}"
            raise TypeError(msg)
        future: Future = Future()
        self._waiting.put((action, future))
        return future

    def run(self) -> int:
        """Run every action queued so far, in order; return how many ran.

        An action's error goes to its future, never to the loop. An action whose
        future was cancelled before its turn does not run.
        """
        done = 0
        while True:
            try:
                action, future = self._waiting.get_nowait()
            except queue.Empty:
                return done
            if not future.set_running_or_notify_cancel():
                continue
            try:
                future.set_result(action(self._target))
            except Exception as error:  # the asker's fault, the asker's news
                future.set_exception(error)
            done += 1

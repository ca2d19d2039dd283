"""Frames from a folder: FITS files written by any camera program, yielded when complete.

NINA, MaxIm, ACP, Ekos and observatory scripts all end an exposure by writing a FITS
file into a folder, some in place (the file grows), some by writing a temporary name and
renaming it. `FolderSource` watches the folder with :func:`watchfiles.watch` and yields
each file once, when its size and modification time have stood still for ``settle``
seconds and it reads as a FITS image (one whose last row is all zeros, as a program that
writes the file at full size and fills the pixels in leaves it, must stand still for a few
seconds more); a file written again under the same name (some
programs keep overwriting one) is yielded again. Calibration frames are reported as skipped,
unreadable files as errors after ``give_up`` seconds; nothing in the folder can stop the
watcher. The folder is also re-listed every few seconds, a safety net for network shares
whose changes send no notification.
"""

from __future__ import annotations

import dataclasses
import math
import os
import stat
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from contextlib import closing
from dataclasses import dataclass, replace
from pathlib import Path

import watchfiles

from donutguide.errors import InputError
from donutguide.frames import Frame
from donutguide.io.fits import read_frame
from donutguide.sources.facts import FrameFacts, frame_facts
from donutguide.sources.headers import HeaderKeywords, is_calibration
from donutguide.sources.pixels import ZERO_TAIL_WAIT, blank, zero_tail

__all__ = ["SKIP_TYPES", "Arrival", "FolderSource", "is_fits_name"]

SKIP_TYPES = (
    "bias",
    "zero",
    "offset",
    "dark",
    "flat",
    "sky flat",
    "dome flat",
    "twilight flat",
    "dark flat",
    "flat dark",
)
"""Image types (``IMAGETYP`` values, compared case-insensitively) that are not guided on."""

_KEYWORDS = tuple(field.name for field in dataclasses.fields(HeaderKeywords))
_FUTURE_TOLERANCE = 60.0  # s a header's start may lie after the file's time (clocks differ)
_SUFFIXES = tuple(
    f"{ext}{pack}" for ext in (".fits", ".fit", ".fts") for pack in ("", ".gz", ".fz")
)
_TEMPORARY = {"tmp", "temp", "part", "partial", "crdownload", "download", "swp"}
_RESCAN = 3.0  # seconds between listings of the folder
_CHUNK = 16  # files read (and held in memory) at a time when many are ready at once
_RECENT = 16  # files yielded last, which a rescan looks at again (for rewrites)
_SAMPLE = (29, 31)  # rows and columns apart of the pixels that tell two exposures apart


def is_fits_name(name: str) -> bool:
    """Whether a file name is one a camera program writes a finished FITS image under.

    ``.fits``, ``.fit``, ``.fts`` and their ``.gz`` / ``.fz`` forms, in any case; not
    hidden (``.name``), not ``~name``, and not a temporary name such as ``x.tmp.fits``.
    """
    lower = os.path.basename(name).lower()
    if lower.startswith((".", "~")) or not lower.endswith(_SUFFIXES):
        return False
    return not _TEMPORARY.intersection(lower.split(".")[1:])


@dataclass(frozen=True)
class Arrival:
    """One file of the folder, as the watcher judged it.

    Attributes
    ----------
    path : Path
        The file.
    frame : Frame or None
        The image when ``status`` is ``"frame"``, else None.
    t_start : float or None
        Start of the exposure, unix seconds (UTC), from the date keyword.
    exposure : float or None
        Exposure, seconds.
    status : str
        ``"frame"`` (guide on it), ``"skipped"`` (a calibration frame) or ``"error"``
        (unreadable or unusable: log it and go on).
    reason : str
        Why, in words, for ``"skipped"`` and ``"error"``; empty for a frame.
    late : bool
        True for a frame that started before a frame already yielded (it arrived out
        of order): the mount has moved since, so no correction may come from it.
    facts : FrameFacts or None
        What the header says (``t_start`` and ``exposure`` are its ``start`` and
        ``exposure``); None when the file did not read.
    """

    path: Path
    frame: Frame | None
    t_start: float | None
    exposure: float | None
    status: str
    reason: str = ""
    late: bool = False
    facts: FrameFacts | None = None


@dataclass(frozen=True)
class _Pending:
    """A file seen but not yet yielded: what it looked like, and since when."""

    size: int
    mtime_ns: int
    changed_at: float  # monotonic time size or mtime were last seen to change
    retry_at: float = 0.0  # monotonic time to try reading again after a failure


class FolderSource:
    """Watch a folder for FITS files and yield each one once, when complete.

    Parameters
    ----------
    folder : str or path-like
        The folder the camera program writes into.
    keywords : HeaderKeywords or dict, optional
        The header keywords the camera program writes (a dict names some of the roles
        of `HeaderKeywords`, e.g. ``{"date": "DATE-OBS"}``); each file's `FrameFacts`
        are read with them.
    skip_types : iterable of str
        Image types reported as ``"skipped"`` (case, spaces and words such as 'frame'
        or 'master' do not matter: ``'Dark Frame'`` matches ``'dark'``).
    settle : float
        Seconds a file's size and modification time must stand still before it is read.
    give_up : float
        Seconds a file may stay unchanged and unreadable before it is yielded as an error.
    done : callable, optional
        ``done(path_str)`` is True for a file handled in an earlier run (the guide log
        knows); such files are never yielded.
    recursive : bool
        Watch sub-folders too (hidden ones are ignored).

    Raises
    ------
    InputError
        When the folder does not exist, or an option is out of range.
    """

    def __init__(
        self,
        folder: str | os.PathLike,
        *,
        keywords: HeaderKeywords | dict[str, str] | None = None,
        skip_types: Iterable[str] = SKIP_TYPES,
        settle: float = 0.5,
        give_up: float = 60.0,
        done: Callable[[str], bool] | None = None,
        recursive: bool = False,
    ) -> None:
        if isinstance(keywords, HeaderKeywords):
            keywords = dataclasses.asdict(keywords)
        unknown = sorted(set(keywords or {}) - set(_KEYWORDS))
        if unknown:
            msg = f"unknown keyword roles {unknown}; expected some of {sorted(_KEYWORDS)}"
            raise InputError(msg)
        for name, value in (("settle", settle), ("give_up", give_up)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                msg = f"{name} must be a number of seconds >= 0, got {value!r}"
                raise InputError(msg)
        self.folder = Path(os.path.abspath(os.fspath(folder)))
        self.keywords = HeaderKeywords(**(keywords or {}))
        self.skip_types = tuple(skip_types)
        self.settle = float(settle)
        self.give_up = float(give_up)
        self.done = done
        self.recursive = recursive
        self._handled: dict[Path, tuple[int, int] | None] = {}  # path: (size, mtime_ns)
        self._recent: deque[Path] = deque(maxlen=_RECENT)
        self._prints: dict[Path, tuple] = {}  # path: what its last yielded exposure was
        self._latest: float | None = None
        self._check_folder()

    def _check_folder(self) -> None:
        if not self.folder.is_dir():
            msg = f"no such folder: {str(self.folder)!r} (expected the folder FITS files arrive in)"
            raise InputError(msg)

    def arrivals(
        self,
        stop: threading.Event | None = None,
        *,
        existing: bool = True,
        idle: Callable[[], None] | None = None,
    ) -> Iterator[Arrival]:
        """Yield the folder's files, one `Arrival` each, until ``stop`` is set.

        Parameters
        ----------
        stop : threading.Event, optional
            Set it (from any thread) to end the iterator within a fraction of a second.
        existing : bool
            Yield the files already in the folder first (oldest first), except those
            ``done`` knows; False: only files that appear (or are written again) after
            this call.
        idle : callable, optional
            Called, in the iterating thread, each time the watcher wakes (a few times
            a second) with nothing to yield: a place to notice that files stopped coming.

        Yields
        ------
        Arrival
            Files that became complete together come in order of ``t_start`` (else
            modification time, then name).

        Raises
        ------
        InputError
            When the folder no longer exists (raised by this call, not by iterating).
        """
        self._check_folder()  # here, not at the first next(): arrivals() itself raises
        if not existing:  # as if yielded: skipped until written again
            self._handled.update((path, _looks(path)) for path in self._scan())
        return self._watch(stop, idle or (lambda: None))

    def _watch(self, stop: threading.Event | None, idle: Callable[[], None]) -> Iterator[Arrival]:
        pending: dict[Path, _Pending | None] = {}
        tick = min(max(self.settle / 2.0, 0.05), 0.5)
        changes = watchfiles.watch(
            self.folder,
            watch_filter=lambda _change, raw: is_fits_name(raw),
            debounce=500,
            step=50,
            stop_event=stop,
            rust_timeout=round(tick * 1000),
            yield_on_timeout=True,
            recursive=self.recursive,
        )
        next_scan = 0.0  # list the folder at the first wake: the watcher is running by then
        with closing(changes):
            for batch in changes:
                now = time.monotonic()
                changed = {Path(raw) for _change, raw in batch}
                listed: set[Path] = set()
                if now >= next_scan:
                    listed = set(self._scan()) - changed
                    next_scan = now + _RESCAN
                self._observe(changed, listed, pending, now)
                quiet = True
                for arrival in self._ready(pending, now):
                    if stop is not None and stop.is_set():
                        return
                    quiet = False
                    yield arrival
                if quiet:
                    idle()

    def _scan(self) -> Iterator[Path]:
        """The FITS files now in the folder (and its sub-folders when recursive)."""
        for root, folders, names in os.walk(self.folder):
            folders[:] = [name for name in folders if self.recursive and name[:1] != "."]
            for name in names:
                if is_fits_name(name):
                    yield Path(root, name)

    def _observe(self, changed: set[Path], listed: set[Path], pending: dict, now: float) -> None:
        """Add new candidates to ``pending`` and note which pending files changed.

        ``changed`` are the files the watcher reported, ``listed`` the others a listing
        found. A file already yielded is a candidate again when it was written again;
        of the listed ones only the last few yielded are looked at, so that a listing
        of a night's files costs no call per file.
        """
        for path in changed | listed:
            if path in pending or not is_fits_name(path.name):
                continue
            if path in self._handled:
                if path in listed and path not in self._recent:
                    continue
                if self._handled[path] == _looks(path):
                    continue  # the version already yielded; a new one (overwritten) is read
            elif self.done is not None and self.done(str(path)):
                self._handled[path] = _looks(path)
                continue
            pending[path] = None
        for path, state in list(pending.items()):
            try:
                info = path.stat()
            except FileNotFoundError:  # renamed away or deleted before it was complete
                del pending[path]
                continue
            except OSError:
                continue
            if not stat.S_ISREG(info.st_mode):
                del pending[path]
                continue
            looks = (info.st_size, info.st_mtime_ns)
            if state is None or looks != (state.size, state.mtime_ns):
                pending[path] = _Pending(*looks, changed_at=now)

    def _ready(self, pending: dict, now: float) -> Iterator[Arrival]:
        """Read the files that have settled; yield those complete, in time order."""
        settled = [
            path
            for path, state in pending.items()
            if state is not None and now - state.changed_at >= self.settle
            if now >= state.retry_at
        ]
        settled.sort(key=lambda path: (pending[path].mtime_ns, path.name))
        for start in range(0, len(settled), _CHUNK):
            complete = []
            for path in settled[start : start + _CHUNK]:
                arrival = self._read(path, pending, now)
                if arrival is not None:
                    complete.append((arrival, pending.pop(path)))
            complete.sort(
                key=lambda item: (
                    _first(item[0].t_start, item[1].mtime_ns / 1e9),
                    item[0].path.name,
                )
            )
            for arrival, state in complete:
                self._handled[arrival.path] = (state.size, state.mtime_ns)
                if arrival.path not in self._recent:
                    self._recent.append(arrival.path)
                yield self._mark_late(self._unless_again(arrival))

    def _unless_again(self, arrival: Arrival) -> Arrival:
        """Skip a frame that is the exposure last yielded under its name, written again.

        Plate solvers and some camera programs rewrite a file to add to its header:
        the same exposure must not be measured (and corrected from) twice.
        """
        if arrival.status != "frame":
            return arrival
        data = arrival.frame.data
        sample = data[:: _SAMPLE[0], :: _SAMPLE[1]]
        seen = (arrival.t_start, data.shape, data.dtype.str, hash(sample.tobytes()))
        before = self._prints.get(arrival.path)
        self._prints[arrival.path] = seen
        if before != seen:
            return arrival
        reason = (
            "the same exposure written again (same start and pixels; its header changed?): "
            "not measured twice"
        )
        return replace(arrival, frame=None, status="skipped", reason=reason)

    def _read(self, path: Path, pending: dict, now: float) -> Arrival | None:
        """The arrival of a settled file, or None (left pending) while it does not read."""
        state = pending[path]
        try:
            frame = read_frame(path)
        except (OSError, ValueError) as error:  # InputError; also a locked or vanishing file
            if now - state.changed_at < self.give_up:
                pending[path] = replace(state, retry_at=now + self.settle)
                return None
            reason = f"{error} (unchanged and unreadable for {self.give_up:g} s)"
            return Arrival(path, None, None, None, "error", reason)
        if zero_tail(frame) and now - state.changed_at < min(ZERO_TAIL_WAIT, self.give_up):
            pending[path] = replace(state, retry_at=now + self.settle)
            return None  # perhaps pre-allocated and still being filled in
        header = frame.header
        facts = frame_facts(header, self.keywords)
        t_start, exposure = facts.start, facts.exposure
        if is_calibration(facts.image_type, self.skip_types):
            keyword = self.keywords.image_type
            reason = f"calibration frame ({keyword} = {header.get(keyword)!r}): not guided on"
            return Arrival(path, None, t_start, exposure, "skipped", reason, facts=facts)
        problem = blank(frame)
        if problem:
            return Arrival(path, None, t_start, exposure, "error", problem, facts=facts)
        frame = replace(frame, facts=facts)
        return Arrival(path, frame, t_start, exposure, "frame", facts=facts)

    def _mark_late(self, arrival: Arrival) -> Arrival:
        """Flag a frame that started before one already yielded; remember the latest.

        A header time later than the file was written (a camera clock ahead, a typing
        error) orders nothing: remembered, it would flag every later frame as late.
        """
        if arrival.status != "frame" or arrival.t_start is None:
            return arrival
        looks = _looks(arrival.path)
        if looks is not None and arrival.t_start > looks[1] / 1e9 + _FUTURE_TOLERANCE:
            return arrival
        if self._latest is not None and arrival.t_start < self._latest:
            return replace(arrival, late=True)
        self._latest = arrival.t_start
        return arrival


def _looks(path: Path) -> tuple[int, int] | None:
    """A file's (size, mtime_ns), or None when it cannot be looked at."""
    try:
        info = path.stat()
    except OSError:
        return None
    return info.st_size, info.st_mtime_ns


def _first(value: float | None, fallback: float) -> float:
    return fallback if value is None else value

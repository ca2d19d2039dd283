"""PHD2's guide log written live, as a subscriber of the guider's event stream.

`LivePHD2Log` opens ``PHD2_GuideLog_YYYY-MM-DD_HHMMSS.txt`` in the run folder and
feeds each event to `phd2_record.PHD2Record`, the code the export of the SQLite log
(`phd2.export_phd2`) goes through too: the two files of one run are the same.

It runs on the loop's thread (`EventBus.subscribe`): each record is one short
write. A failing disk (full, gone) is said with one warning and never stops the
guider (the SQLite log stays the record of the night); the log is opened again at
each later record and, once that works, goes on after an ``INFO:`` line saying how
many records were lost (a line the export, which lost nothing, does not have).
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path

from donutguide.errors import DonutguideWarning, InputError
from donutguide.guide import events as ev
from donutguide.guide.phd2_log import GuideLogWriter, file_name
from donutguide.guide.phd2_record import PHD2Record

__all__ = ["LivePHD2Log"]


class LivePHD2Log:
    """A PHD2 guide log in ``folder``, fed by the guider's events.

    Parameters
    ----------
    folder : path
        The run folder; the file is named as PHD2 names its logs.
    settings : dict
        The run's settings as logged (``control``, ``optics``, ``max_shift``).
    opened : float, optional
        When the log is opened (unix s; default now): the run's start, as its export says.

    Raises
    ------
    InputError
        When the settings do not give the plate scale (PHD2's header needs it).
    """

    def __init__(self, folder: str | Path, settings: dict, opened: float | None = None):
        if settings.get("optics", {}).get("plate_scale") is None:
            msg = (
                "a PHD2 guide log needs the plate scale (camera.plate_scale, arcsec per "
                f"pixel); the run's optics are {settings.get('optics', {})}"
            )
            raise InputError(msg)
        opened = time.time() if opened is None else opened
        self.path = Path(folder) / file_name(opened)
        self.settings = settings
        self._stream = open(self.path, "a", encoding="utf-8")
        self.writer = GuideLogWriter(self._stream)
        self.writer.open(opened)
        self.record = PHD2Record(self.writer, settings, opened)
        self._lost = 0  # records not written since the log failed (0: it works)

    def __call__(self, event: ev.Event) -> None:
        """Write what ``event`` means in the log (never raises for a failing disk)."""
        try:
            if self._lost:
                self._reopen()
            self.record(event)
        except Exception as error:  # this log must never disturb the guiding
            if not self._lost:
                message = (
                    f"the PHD2 guide log {self.path} cannot be written: "
                    f"{type(error).__name__}: {error}; it goes on once it can"
                )
                warnings.warn(message, DonutguideWarning, stacklevel=2)
            self._lost += 1

    def _reopen(self) -> None:
        """Open the file again after a failure and say what was lost (raises while it
        still cannot be written)."""
        try:
            self._stream.close()
        except (OSError, ValueError):
            pass
        self._stream = open(self.path, "a", encoding="utf-8")
        self.writer.stream = self._stream
        lost, self._lost = self._lost, 0
        self.writer.info(f"the log could not be written: {lost} record(s) lost")

    def close(self, when: float | None = None) -> None:
        """End the open section, write ``Log closed at`` (``when``, unix s; default now:
        the run's end, as its export says) and close the file.

        A log that never began a section (a start that failed, a night with no frame)
        holds only its version line: it is removed rather than left for a viewer to open.
        """
        try:
            if self._lost:
                self._reopen()
            self.record.close(time.time() if when is None else when)
        except (OSError, ValueError):
            pass
        try:
            self._stream.close()
        except (OSError, ValueError):
            pass
        if not self.record.guided and not self._lost:
            self.path.unlink(missing_ok=True)

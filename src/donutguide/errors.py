"""Exceptions and warnings raised by donutguide."""

import errno

__all__ = ["DonutguideError", "DonutguideWarning", "InputError", "MissingFileError"]


class DonutguideError(Exception):
    """Base class of every error donutguide raises on purpose."""


class InputError(DonutguideError, ValueError):
    """An image, file or option is not what donutguide can use.

    The message always says what was received and what was expected.
    """


class MissingFileError(InputError, FileNotFoundError):
    """A file that was asked for does not exist.

    Both an `InputError` and a `FileNotFoundError` (an ``OSError``), so that code
    catching either, as scripts written for the original ``donuts`` do, sees it.
    """

    def __init__(self, message: str, filename: str | None = None):
        super().__init__(message)
        self.errno, self.strerror, self.filename = errno.ENOENT, message, filename

    def __str__(self) -> str:
        return self.strerror


class DonutguideWarning(UserWarning):
    """Something worth knowing that did not stop the measurement."""

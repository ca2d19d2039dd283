"""Exceptions and warnings raised by donutguide."""

__all__ = ["DonutguideError", "DonutguideWarning", "InputError"]


class DonutguideError(Exception):
    """Base class of every error donutguide raises on purpose."""


class InputError(DonutguideError, ValueError):
    """An image, file or option is not what donutguide can use.

    The message always says what was received and what was expected.
    """


class DonutguideWarning(UserWarning):
    """Something worth knowing that did not stop the measurement."""

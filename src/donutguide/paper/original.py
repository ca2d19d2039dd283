"""The original ``donuts`` (PyPI 0.4.0, the ``bench`` extra) on the paper tests' own arrays.

The paper's tests hand the original the very arrays they hand donutguide: each is
written to an in-memory FITS file (``EXPTIME = 1``, so its exposure normalisation is
a no-op) and read back by ``donuts.Donuts``. Its defaults (``border=64``,
``ntiles=32``) are meant for a 2k frame; for smaller frames the border and the tile
count shrink with the frame, by one rule (`settings_for`). The original reports the
guide *correction*; `Original.measure` returns its negative, the star motion, which is
what donutguide reports.
"""

from __future__ import annotations

import io
import warnings
from dataclasses import dataclass

import numpy as np
from astropy.io import fits

__all__ = ["LABEL", "MISSING", "Original", "Settings", "available", "settings_for"]

LABEL = "donuts 0.4.0"
MISSING = (
    "the original donuts 0.4.0 (the `bench` extra: pip install 'donutguide[bench]') is not "
    "installed here, so its column is left out"
)


def available() -> bool:
    """True when the original ``donuts`` can be imported."""
    try:
        import donuts  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass(frozen=True)
class Settings:
    """The original's geometry options for one frame size."""

    border: int
    ntiles: int

    def describe(self) -> str:
        return f"border {self.border}, ntiles {self.ntiles}"


def settings_for(shape: tuple[int, ...]) -> Settings:
    """Its defaults (border 64, 32 x 32 sky tiles) where the frame allows, else scaled down.

    The border is at most an eighth of the shorter side; the tiles are at least 16 px.
    """
    short = min(shape)
    border = min(64, short // 8)
    ntiles = max(1, min(32, (short - 2 * border) // 16))
    return Settings(border, ntiles)


def _fits(image: np.ndarray) -> io.BytesIO:
    """A one-HDU FITS file in memory (written by hand: astropy's writer to a BytesIO is slow)."""
    data = np.ascontiguousarray(image, dtype=">f8")
    hdu = fits.PrimaryHDU(data)
    hdu.header["EXPTIME"] = 1.0
    body = data.tobytes()
    padding = b"\0" * (-len(body) % 2880)
    return io.BytesIO(hdu.header.tostring().encode("ascii") + body + padding)


class Original:
    """``donuts.Donuts`` built on a reference array; `measure` gives the star motion (x, y).

    Parameters
    ----------
    reference : ndarray
        The reference frame, exactly as donutguide receives it.
    """

    def __init__(self, reference: np.ndarray):
        from donuts import Donuts

        self.settings = settings_for(reference.shape)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # its "Removing x=... pixels" trims
            self._donuts = Donuts(
                _fits(reference),
                exposure="EXPTIME",
                border=self.settings.border,
                ntiles=self.settings.ntiles,
            )

    @staticmethod
    def prepare(frame: np.ndarray) -> io.BytesIO:
        """The in-memory FITS file of ``frame`` (made before any timing)."""
        return _fits(frame)

    def measure(self, frame: np.ndarray | io.BytesIO) -> tuple[float, float]:
        """Star motion (x, y) in px of ``frame`` against the reference: minus its correction."""
        buffer = frame if isinstance(frame, io.BytesIO) else _fits(frame)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            shift = self._donuts.measure_shift(buffer)
        return -float(shift.x.value), -float(shift.y.value)

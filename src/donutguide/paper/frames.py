"""Real frames for the paper's off-sky tests, and exact known shifts of them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from donutguide.io import read_frame

__all__ = ["SOURCES", "crop_pair", "load", "means"]

# (label, PSF in the paper's terms, file below the real-data folder)
SOURCES = (
    (
        "MicroObservatory",
        "under-sampled, FWHM 2.4 px",
        "microobservatory-hatp32/HATP-32171220013343.FITS.gz",
    ),
    ("Kepler FFI", "under-sampled, FWHM 1.6 px", "kepler-ffi/kplr-ffi_ch01_test.fits"),
    ("NITES", "defocused, FWHM ~9 px", "nites-donuts/J17490840-001.fit"),
    ("AuxTel", "donut ~100 px", "auxtel-donuts/1579925613-16Pup_intra-0-1.fits"),
)


def load(folder: Path, name: str) -> np.ndarray | None:
    path = folder / name
    return read_frame(path).data.astype(np.float64) if path.exists() else None


def crop_pair(image: np.ndarray, dx: int, dy: int, margin: int) -> tuple[np.ndarray, np.ndarray]:
    """Two windows of one frame: in the second the stars sit (dx, dy) px further on.

    Exact, with no interpolation: the noise is the frame's own.
    """
    height, width = image.shape
    rows, cols = slice(margin, height - margin), slice(margin, width - margin)
    moved = image[margin - dy : height - margin - dy, margin - dx : width - margin - dx]
    return image[rows, cols], moved


def means(errors: np.ndarray) -> tuple[float, float]:
    """Mean |residual| in x and y of an (n, 2) array; nan where nothing was measured."""
    return tuple(map(float, errors.mean(axis=0))) if len(errors) else (np.nan, np.nan)

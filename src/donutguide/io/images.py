"""Turning what a user passes (array, path or Frame) into a checked Frame."""

from __future__ import annotations

import os

import numpy as np

from donutguide.errors import InputError
from donutguide.frames import Frame
from donutguide.io.fits import read_frame

__all__ = ["as_frame", "as_mask"]


def as_frame(image, hdu: int | str | None = None, what: str = "image") -> Frame:
    """Return ``image`` as a `Frame` of 2-D real pixels.

    Parameters
    ----------
    image : ndarray, str, path-like or Frame
        Pixels, or a FITS file to read.
    hdu : int, str or None
        HDU to read from a file; None: the first with a 2-D image.
    what : str
        How to call the image in error messages ("the reference", ...).
    """
    if isinstance(image, Frame):
        frame = image
    elif isinstance(image, (str, os.PathLike)):
        frame = read_frame(image, hdu)
    else:
        try:
            data = np.asarray(image)
        except Exception as error:
            msg = f"{what} must be a 2-D array or a FITS path, got {type(image).__name__}"
            raise InputError(msg) from error
        frame = Frame(data=data)
    data = frame.data
    if data.dtype == bool:
        data = data.view(np.uint8)
    if data.dtype.kind not in "uif":
        msg = (
            f"{what} must hold integer or float pixels, got dtype {data.dtype} "
            f"({type(image).__name__})"
        )
        raise InputError(msg)
    if data.ndim != 2:
        msg = f"{what} must be a 2-D image, got {data.ndim}-D data of shape {data.shape}"
        raise InputError(msg)
    if data.size == 0:
        msg = f"{what} is empty (shape {data.shape}): expected a 2-D image with pixels"
        raise InputError(msg)
    if data is not frame.data:
        frame = Frame(data=data, header=frame.header, path=frame.path, hdu=frame.hdu)
    return frame


def as_mask(mask, shape: tuple[int, int]) -> np.ndarray:
    """Return a boolean mask (True = excluded) of ``shape`` from an array or FITS path."""
    if isinstance(mask, (str, os.PathLike)):
        data = read_frame(mask).data
    else:
        data = np.asarray(mask)
    if data.shape != tuple(shape):
        msg = f"the mask has shape {data.shape} but the frames have {tuple(shape)}"
        raise InputError(msg)
    if data.dtype == bool:
        return data
    if data.dtype.kind not in "uif":
        msg = f"the mask must be boolean (True = excluded) or 0/1 numbers, got dtype {data.dtype}"
        raise InputError(msg)
    return data != 0

"""Reading one image from a FITS file, as cheaply as the file allows."""

from __future__ import annotations

import os
import warnings

import numpy as np
from astropy.io import fits
from astropy.utils.exceptions import AstropyWarning

from donutguide.errors import InputError, MissingFileError
from donutguide.frames import Frame
from donutguide.io.limits import check_cards, check_declared_size, check_inflated_size
from donutguide.io.raw import read_plain_primary

__all__ = ["read_frame"]


def _describe(hdus) -> str:
    parts = []
    for index, hdu in enumerate(hdus):
        shape = getattr(hdu, "shape", None) if hdu.is_image else None
        kind = "table" if not hdu.is_image else (f"image {shape}" if shape else "no data")
        parts.append(f"{index} {hdu.name or '?'} ({kind})")
    return ", ".join(parts)


def _choose(hdus, hdu, path: str) -> int:
    """Index of the HDU to read: the one asked for, or the first with an image."""
    if hdu is not None:
        try:
            index = hdus.index_of(hdu)
            chosen = hdus[index]
        except (KeyError, IndexError) as error:
            msg = f"{path} has no HDU {hdu!r}; it has: {_describe(hdus)}"
            raise InputError(msg) from error
        if not chosen.is_image:
            msg = f"HDU {hdu!r} of {path} is a table, not an image; it has: {_describe(hdus)}"
            raise InputError(msg)
        return index
    for index, candidate in enumerate(hdus):
        if candidate.is_image and candidate.header.get("NAXIS", 0) >= 2:
            return index
    msg = f"{path} holds no image: expected a 2-D image HDU, found {_describe(hdus)}"
    raise InputError(msg)


def _pixels(item, path: str, index: int) -> np.ndarray:
    """The data of ``item`` in native byte order, unscaled when scaling is trivial."""
    header = item.header
    scale = header.get("BSCALE", 1.0)
    data = item.data
    if data is None:
        msg = f"HDU {index} of {path} has no data: expected a 2-D image"
        raise InputError(msg)
    if scale != 1.0 and data.dtype.kind in "iu":
        data = data * float(scale)
    if data.dtype.byteorder not in ("=", "|"):
        data = data.astype(data.dtype.newbyteorder("="))
    return np.asarray(data)


def _is_gzip(path: str) -> bool:
    with open(path, "rb") as handle:
        return handle.read(2) == b"\x1f\x8b"


def _unreadable(path: str, error: Exception) -> InputError:
    """The error for a file astropy could not read, without astropy's advice to force it."""
    told = str(error).split(" If this is really a FITS file", 1)[0]
    if isinstance(error, KeyError):
        told = f"a required card is missing: {error.args[0] if error.args else error}"
    msg = f"could not read {path} as a FITS image ({told}); expected a FITS file with an image"
    return InputError(msg)


def _read_plain(path: str):
    """`read_plain_primary`, its failures to read the file (not the header) as `InputError`."""
    try:
        return read_plain_primary(path)
    except InputError:
        raise
    except (OSError, ValueError) as error:  # locked, vanished or shrinking while read
        msg = f"could not read {path} ({type(error).__name__}: {error})"
        raise InputError(msg) from error


def read_frame(path: str | os.PathLike, hdu: int | str | None = None) -> Frame:
    """Read one image HDU of a FITS file (plain, gzip or tile-compressed).

    Integer pixels are returned as stored (BZERO is not added, since an offset
    does not change a shift), in native byte order; other scalings are applied.

    Parameters
    ----------
    path : str or path-like
        The FITS file.
    hdu : int, str or None
        Index or name of the HDU; None: the first HDU with a 2-D image.

    Raises
    ------
    MissingFileError
        When the file is missing (an `InputError` and a `FileNotFoundError`).
    InputError
        When the file is unreadable, truncated, or holds no 2-D image.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        msg = f"no such file: {path!r} (expected a FITS image)"
        raise MissingFileError(msg, path)
    if hdu in (None, 0):
        plain = _read_plain(path)
        if plain is not None:
            return Frame(data=plain[0], header=plain[1], path=path, hdu=0)
    try:
        if _is_gzip(path):
            check_inflated_size(path)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", AstropyWarning)
            with fits.open(path, memmap=False, do_not_scale_image_data=True) as hdus:
                index = _choose(hdus, hdu, path)
                item = hdus[index]
                check_cards(item.header, path)
                check_declared_size(item.header, path)
                data = _pixels(item, path, index)
                header = item.header.copy()
        truncated = [w for w in caught if "truncated" in str(w.message).lower()]
        if truncated:
            raise InputError(f"{path} is truncated: {truncated[0].message}")
    except InputError:
        raise
    except Exception as error:  # astropy raises many kinds for a bad file
        raise _unreadable(path, error) from error
    if data.ndim != 2:
        msg = (
            f"HDU {index} of {path} holds a {data.ndim}-D image of shape {data.shape}; "
            "expected a 2-D image (pick a plane of a cube yourself)"
        )
        raise InputError(msg)
    return Frame(data=data, header=header, path=path, hdu=index)

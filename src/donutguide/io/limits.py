"""What a FITS file may declare before its pixels are read.

A header is checked card by card (a card astropy cannot parse, ``EXPTIME = 1.2.3``,
would otherwise raise later, far from the file, as astropy's ``VerifyError``), and the
size of the image it declares is checked before any pixel is inflated or allocated: a
few megabytes of gzip can declare gigabytes of zeros.
"""

from __future__ import annotations

import re
import zlib
from typing import Any

from donutguide.errors import InputError

__all__ = ["MAX_IMAGE_BYTES", "check_cards", "check_declared_size", "check_inflated_size"]

MAX_IMAGE_BYTES = 1 << 30
"""The largest image (or decompressed file) read, in bytes: 1 GiB, a 16k × 16k 32-bit frame."""

_CHUNK = 1 << 16


_NUMBER = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[ED][+-]?\d+)?"
_VALUE = rf"(?:'(?:[\x20-\x26\x28-\x7e]|'')*'|[TF]|{_NUMBER}|\( *{_NUMBER} *, *{_NUMBER} *\))"
# a card astropy reads without doubt: a standard keyword, a value of the standard's forms
# (or none) and a comment; or a commentary card of printable text
_PLAIN_CARD = re.compile(
    rf"(?:(?=[A-Z0-9_ -]{{8}}= )[A-Z0-9_-]+ *=  *(?:{_VALUE} *)?(?:/[\x20-\x7e]*)?"
    r"|(?:COMMENT |HISTORY |        )[\x20-\x7e]*)"
)


def check_cards(header: Any, path: str) -> None:
    """Raise `InputError` naming ``path`` and the card when a header card cannot be parsed.

    A card of the standard's plain forms is read by a pattern (astropy's parse of a
    value costs ~20 us, a few ms for a camera's header); any other is parsed.
    """
    for card in header.cards:
        image = getattr(card, "_image", None)
        if image and len(image) == 80 and _PLAIN_CARD.fullmatch(image):
            continue
        try:
            card.value  # noqa: B018 - astropy parses a card's value when it is first read
        except Exception as error:  # VerifyError, ValueError: astropy has several
            image = (getattr(card, "_image", None) or card.keyword).strip()
            msg = (
                f"{path} has a header card that cannot be read: {image!r}; expected "
                f"{card.keyword} = a number, a quoted 'text', T or F"
            )
            raise InputError(msg) from error


def _whole(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def declared_bytes(header: Any, path: str) -> int:
    """Bytes of pixels the header declares (the uncompressed image for a tile-compressed HDU).

    Raises
    ------
    InputError
        When BITPIX, NAXIS or one of the axis lengths is missing or not a whole number.
    """
    prefix = "Z" if header.get("ZIMAGE") is True else ""
    bitpix = header.get(f"{prefix}BITPIX")
    if bitpix not in (8, 16, 32, 64, -32, -64) or isinstance(bitpix, bool):
        msg = f"{path} declares {prefix}BITPIX = {bitpix!r}; expected 8, 16, 32, 64, -32 or -64"
        raise InputError(msg)
    size = abs(bitpix) // 8
    names = [f"{prefix}NAXIS"]
    count = header.get(names[0])
    if _whole(count):
        names = [f"{prefix}NAXIS{axis}" for axis in range(1, count + 1)]
    for name in names:
        length = header.get(name)
        if not _whole(length):
            told = f"has no {name} card" if length is None else f"declares {name} = {length!r}"
            msg = f"{path} {told}; expected {name} = a whole number ≥ 0"
            raise InputError(msg)
        size *= length
    return size if count else 0


def check_declared_size(header: Any, path: str, limit: int = MAX_IMAGE_BYTES) -> int:
    """Return the bytes the header declares; raise `InputError` when they exceed ``limit``."""
    size = declared_bytes(header, path)
    if size > limit:
        msg = (
            f"{path} declares an image of {size / 2**20:.0f} MiB; expected at most "
            f"{limit / 2**20:.0f} MiB (a corrupt or hostile header?)"
        )
        raise InputError(msg)
    return size


def check_inflated_size(path: str, limit: int = MAX_IMAGE_BYTES) -> None:
    """Raise `InputError` when gzip file ``path`` inflates to more than ``limit`` bytes.

    The file is inflated in small pieces that are counted and dropped, so memory stays
    small whatever the file holds; a damaged stream is left for astropy to describe.
    """
    inflater = zlib.decompressobj(31)
    total = 0
    with open(path, "rb") as handle:
        pending = b""
        while not inflater.eof:
            if not pending:
                pending = handle.read(_CHUNK)
                if not pending:
                    return
            try:
                total += len(inflater.decompress(pending, _CHUNK))
            except zlib.error:
                return
            pending = inflater.unconsumed_tail
            if total > limit:
                msg = (
                    f"{path} inflates to more than {limit / 2**20:.0f} MiB; expected at most "
                    "that much (a gzip bomb?)"
                )
                raise InputError(msg)

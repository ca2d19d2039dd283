"""Moving a FITS world coordinate system with the pixels of an aligned frame.

An aligned frame is the frame resampled onto the reference's pixel grid: its
pixel ``p`` shows what the frame has at ``f = c + t + scale·R(rotation)·(p − c)``
(the contract of `donutguide.Shift`). A sky position seen at ``f`` in the input
must be seen at ``p`` in the output, so the new WCS is the old one composed with
that similarity: ``CRPIX`` moves, the linear part (``CD`` or ``PC``) turns and
scales, and SIP polynomials are re-expressed in the new pixel offsets (exactly:
a polynomial composed with a linear map is a polynomial of the same degree).
Distortions that act after the linear part (TPV's ``PV``) are unchanged.
"""

from __future__ import annotations

import string

import numpy as np
from astropy.io import fits
from astropy.wcs import WCS

from donutguide.align.motion import Similarity

__all__ = ["move_wcs"]

_SIP = ("A", "B")


def _suffixes(header: fits.Header) -> list[str]:
    """The primary WCS ('') and every alternate one ('A' .. 'Z') with a CRPIX."""
    return [s for s in ("", *string.ascii_uppercase) if f"CRPIX1{s}" in header]


def _move_linear(header: fits.Header, suffix: str, matrix: np.ndarray) -> None:
    """Turn and scale the CD (or PC) matrix of one WCS: new = old · M."""
    wcs = WCS(header, key=suffix or " ", relax=True, naxis=2, fix=False)
    if any(f"CD{i}_{j}{suffix}" in header for i in (1, 2) for j in (1, 2)):
        name, matrix_now = "CD", wcs.wcs.get_pc() * wcs.wcs.get_cdelt()[:, None]
    else:
        name, matrix_now = "PC", wcs.wcs.get_pc()
        header.remove(f"CROTA2{suffix}", ignore_missing=True)
        header.remove(f"CROTA1{suffix}", ignore_missing=True)
    new = matrix_now @ matrix
    for i in (1, 2):
        for j in (1, 2):
            header[f"{name}{i}_{j}{suffix}"] = float(new[i - 1, j - 1])


def _sip_terms(header: fits.Header, first: str) -> tuple[int, dict, dict] | None:
    """The order and the two coefficient maps of SIP pair ``first`` ('' or 'P')."""
    order = header.get(f"A{first}_ORDER")
    if order is None or header.get(f"B{first}_ORDER") is None:
        return None
    maps = []
    for axis in _SIP:
        prefix = f"{axis}{first}_"
        maps.append(
            {
                (i, j): float(header.get(f"{prefix}{i}_{j}", 0.0))
                for i in range(order + 1)
                for j in range(order + 1 - i)
            }
        )
    return int(order), maps[0], maps[1]


def _evaluate(terms: dict, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return sum(c * u**i * v**j for (i, j), c in terms.items() if c != 0.0)


def _move_sip(header: fits.Header, first: str, matrix: np.ndarray, size: float) -> None:
    """Re-express one SIP pair as a function of the new offsets: M⁻¹·S(M·q)."""
    found = _sip_terms(header, first)
    if found is None:
        return
    order, a, b = found
    degrees = [i + j for (i, j), c in {**a, **b}.items() if c != 0.0]
    low = min(degrees, default=order)
    grid = np.linspace(-1.0, 1.0, 2 * order + 3)
    qu, qv = (g.ravel() * size for g in np.meshgrid(grid, grid))
    u, v = matrix @ np.vstack([qu, qv])
    values = np.linalg.solve(matrix, np.vstack([_evaluate(a, u, v), _evaluate(b, u, v)]))
    powers = [(i, d - i) for d in range(low, order + 1) for i in range(d + 1)]
    design = np.stack([(qu / size) ** i * (qv / size) ** j for i, j in powers], axis=1)
    for axis, target in zip(_SIP, values, strict=True):
        coefficients = np.linalg.lstsq(design, target, rcond=None)[0]
        for (i, j), c in zip(powers, coefficients, strict=True):
            header[f"{axis}{first}_{i}_{j}"] = float(c / size ** (i + j))


def move_wcs(header: fits.Header, similarity: Similarity) -> fits.Header:
    """Return a copy of ``header`` whose WCS describes the aligned frame.

    Parameters
    ----------
    header : astropy.io.fits.Header
        The input frame's header; every WCS in it (primary and alternates) moves.
    similarity : Similarity
        Where each output pixel lies in the input frame.
    """
    header = header.copy()
    matrix = similarity.matrix
    back = similarity.inverse()  # where each input pixel lies in the output
    for suffix in _suffixes(header):
        crpix = np.array([float(header[f"CRPIX{i}{suffix}"]) for i in (1, 2)])
        new = back.apply(crpix - 1.0) + 1.0  # CRPIX is 1-based
        for i in (1, 2):
            header[f"CRPIX{i}{suffix}"] = float(new[i - 1])
        if not similarity.is_shift:
            _move_linear(header, suffix, matrix)
    if not similarity.is_shift:
        size = float(max(header.get("NAXIS1", 1000), header.get("NAXIS2", 1000)))
        for first in ("", "P"):
            _move_sip(header, first, matrix, size)
    return header

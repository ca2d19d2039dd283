"""The CCD equation (Howell, *Handbook of CCD Astronomy*, the book the paper cites).

One star of ``signal`` electrons measured in an aperture of ``pixels`` pixels, each of
which adds ``background`` electrons of variance (sky + dark + read noise squared); the
background level itself is estimated from ``background_pixels`` other pixels, whose
noise enters through the factor ``1 + pixels / background_pixels``::

    SNR = S / sqrt(S + n_pix (1 + n_pix / n_B) (N_sky + N_dark + RN^2))

``background_pixels=None`` takes as many as the aperture (``n_B = n_pix``, the usual
annulus of equal area: the background variance counted twice); ``math.inf`` is a
background known exactly. The paper's limiting SNR (section 3.5) and its limiting
magnitudes (Table 3 / Fig. 9) both use this one definition.
"""

from __future__ import annotations

import math

__all__ = ["aperture_fraction", "background_factor", "signal_for", "snr"]


def background_factor(pixels: float, background_pixels: float | None) -> float:
    """``1 + n_pix / n_B``: how much the background's own estimate adds to its variance."""
    known = pixels if background_pixels is None else background_pixels
    return 1.0 + pixels / known


def snr(
    signal: float, pixels: float, background: float, background_pixels: float | None = None
) -> float:
    """SNR of ``signal`` electrons over ``background`` electrons of variance per pixel."""
    variance = signal + pixels * background_factor(pixels, background_pixels) * background
    return signal / math.sqrt(variance)


def signal_for(
    target: float, pixels: float, background: float, background_pixels: float | None = None
) -> float:
    """The star electrons at which `snr` equals ``target`` (the root of a quadratic)."""
    noise = pixels * background_factor(pixels, background_pixels) * background
    return 0.5 * (target**2 + math.sqrt(target**4 + 4.0 * target**2 * noise))


def aperture_fraction(fwhm: float, radius: float) -> float:
    """Fraction of a circular Gaussian star of this FWHM inside a radius-``radius`` circle."""
    sigma = fwhm / (2.0 * math.sqrt(2.0 * math.log(2.0)))
    return 1.0 - math.exp(-(radius**2) / (2.0 * sigma**2))

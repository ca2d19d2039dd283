"""Section 3.5: the limiting SNR, one FWHM 2.5 px star on a 50x50 stamp."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from donutguide.measure import parabola_peak
from donutguide.paper import ccd, original
from donutguide.paper.plots import figure
from donutguide.paper.report import Section
from donutguide.reference import Reference
from donutguide.sim import Detector, Gaussian, Stars, render

__all__ = ["PAPER", "limit", "run"]

PAPER = 9.0  # "surpassed when the SNR ... reached SNR ~ 9"
_MAX_SHIFT = 15  # px searched: the shifts are within +-10
# max_sigma: a stricter limit an observer may set, the paper's 0.3 px criterion, the default
TRUST = (0.15, 0.3, 0.5)


def _flux_for(target: float, sky: float, read_noise: float) -> float:
    """Star electrons giving the CCD equation's SNR ``target`` in a radius-2.5 px aperture."""
    signal = ccd.signal_for(target, np.pi * 2.5**2, sky + read_noise**2)
    return signal / ccd.aperture_fraction(2.5, 2.5)


def _first(levels, passed) -> float:
    """The first of ``levels`` whose entry of ``passed`` is true (nan if none)."""
    return next((float(lv) for lv, ok in zip(levels, passed, strict=True) if ok), float("nan"))


def trusting(levels, fractions, share: float = 0.9) -> float:
    """The first SNR from which at least ``share`` of the answers are trusted (nan if none)."""
    return _first(levels, [f >= share for f in fractions])


def _or_beyond(level: float, highest: float):
    """``level``, or '> highest' when it was not reached (nan)."""
    return level if np.isfinite(level) else f"> {highest:g}"


def limit(levels, rms, mean) -> float:
    """The first SNR at which rms and mean |residual| are both below 0.3 px (nan if none)."""
    return _first(levels, [r < 0.3 and m < 0.3 for r, m in zip(rms, mean, strict=True)])


def _summary(errors: list) -> tuple[float, float]:
    errors = np.abs(np.nan_to_num(np.array(errors), nan=10.0))  # a failure counts as 10 px
    return float(np.sqrt(np.mean(errors**2))), float(np.mean(errors))


_DETECTOR = Detector((50, 50), gain=1.0, bias=100.0, read_noise=10.0)


def _plain(reference: np.ndarray, frame: np.ndarray) -> tuple[float, float]:
    """Star motion by the bare method of the paper's section 2, nothing added.

    Each axis: the sums of the pixels less their median, correlated with the
    reference's, the peak within the search range refined by a parabola.
    """
    motion = []
    for axis in (0, 1):  # summing axis 0 gives the x projection
        ours, theirs = (image.sum(axis=axis) for image in (reference, frame))
        ours, theirs = ours - np.median(ours), theirs - np.median(theirs)
        correlation = np.correlate(theirs, ours, mode="full")
        lags = np.arange(1 - ours.size, ours.size)
        near = np.flatnonzero(np.abs(lags) <= _MAX_SHIFT)
        peak = near[np.argmax(correlation[near])]
        motion.append(lags[peak] + parabola_peak(*correlation[peak - 1 : peak + 2]))
    return motion[0], motion[1]


def _curves(levels, shifts, peer: bool, rng) -> dict[str, list]:
    """Per SNR level: (rms, mean) |residual| of donutguide, of `_plain` and, if asked, of
    the original, and the fraction of its answers it trusts at each ``max_sigma`` of `TRUST` (the
    residuals count every answer, trusted or not)."""
    detector, sky = _DETECTOR, 20.0
    curves = {"ours": [], "peer": [], "plain": [], **{sigma: [] for sigma in TRUST}}
    for level in levels:
        flux = _flux_for(level, sky, detector.read_noise)
        star = Stars(np.array([24.5]), np.array([25.0]), np.array([flux]))
        clean = render(detector, star, Gaussian(2.5), rng, sky=sky, noise=False)
        # no uncertainty limit here: an answer is trusted at max_sigma s when it is
        # trusted without one and both its sigmas are <= s (no other rule uses it)
        reference = Reference(clean, max_shift=_MAX_SHIFT, max_sigma=np.inf)
        theirs = original.Original(clean) if peer else None
        ours, peers, plain, trusted = [], [], [], dict.fromkeys(TRUST, 0)
        for dx, dy in shifts:
            frame = render(detector, star.moved(dx, dy), Gaussian(2.5), rng, sky=sky)
            shift = reference.measure(frame)
            ours.append((shift.x - dx, shift.y - dy))
            for sigma in TRUST:
                trusted[sigma] += shift.ok and max(shift.sigma_x, shift.sigma_y) <= sigma
            x, y = _plain(clean, frame)
            plain.append((x - dx, y - dy))
            if theirs is not None:
                x, y = theirs.measure(frame)
                peers.append((x - dx, y - dy))
        curves["ours"].append(_summary(ours))
        curves["plain"].append(_summary(plain))
        for sigma, count in trusted.items():
            curves[sigma].append(count / len(shifts))
        if peer:
            curves["peer"].append(_summary(peers))
    return curves


def run(out: Path, quick: bool) -> Section:
    shifts_per_level = 20 if quick else 200
    levels = np.arange(0.5, 20.01, 0.5 if not quick else 1.0)
    peer = original.available()
    rng = np.random.default_rng(5)
    shifts = rng.uniform(-10, 10, (shifts_per_level, 2))
    curves = _curves(levels, shifts, peer, rng)
    found = limit(levels, *zip(*curves["ours"], strict=True))
    bare = limit(levels, *zip(*curves["plain"], strict=True))
    header = ("quantity", "paper", "donutguide", "plain projections")
    rows = [("SNR where rms and mean residual drop below 0.3 px", "~9", found, bare)]
    rows += [
        (
            f"SNR from which >= 90 % are trusted, max_sigma {sigma} px",
            "-",
            _or_beyond(trusting(levels, curves[sigma]), levels[-1]),
            "-",
        )
        for sigma in TRUST
    ]
    notes = [
        "the residuals count every answer, trusted or not, as the paper's do; donutguide "
        "trusts an answer only when its own one-sigma uncertainty is below measure.max_sigma "
        "(default 0.5 px; the rows give the SNR from which it trusts at each limit, the "
        "paper's 0.3 px criterion among them)",
        "plain projections: the bare method of the paper's section 2 on the same stamps "
        "(sums less their median, correlated, a parabola through the peak; nothing cleaned "
        "or weighted), to tell what the method costs from what an implementation adds",
    ]
    if peer:
        theirs = limit(levels, *zip(*curves["peer"], strict=True))
        header += (original.LABEL,)
        rows = [rows[0] + (theirs,)] + [(*row, "-") for row in rows[1:]]
        notes.append(
            f"{original.LABEL}: the same stamps and noise-free reference, "
            f"{original.settings_for(_DETECTOR.shape).describe()}; a wild answer counts as it is"
            + (
                f"; with the CCD equation of Table 3 it reaches 0.3 px at SNR {theirs:g} (paper "
                "~9): it weighs every pixel down with its distance from the frame's centre, "
                "where this test's one star always sits, which cuts the noise of the empty "
                f"pixels (the plain projections, unweighted, need SNR {bare:g}, ours "
                f"{found:g}); on a full field the same weighting discounts the stars near "
                "the edges"
                if theirs < found
                else ""
            )
        )
    else:
        notes.append(original.MISSING)

    def draw(axes):
        lines = (
            ("ours", "donutguide", "tab:blue"),
            ("peer", original.LABEL, "k"),
            ("plain", "plain projections", "tab:grey"),
        )
        for key, name, colour in lines:
            if curves[key]:
                values = np.array(curves[key])
                axes.semilogy(levels, values[:, 0], "o-", color=colour, label=f"{name} rms")
                axes.semilogy(levels, values[:, 1], "s--", color=colour, label=f"{name} mean")
        axes.axhline(0.3, color="k", ls=":")
        axes.set(xlabel="SNR (CCD equation, as for Table 3)", ylabel="px", title="Limiting SNR")
        axes.legend(fontsize=8)

    return Section(
        "Section 3.5: limiting SNR",
        "One FWHM 2.5 px star rendered on a 50x50 stamp, read noise 10 e-, sky 20 e-/px, at "
        "SNR 0.5-20 (Howell's CCD equation in an aperture of radius 2.5 px, the same as for "
        "Table 3: S / sqrt(S + 2 n_pix (sky + RN^2))); "
        f"{shifts_per_level} shifts within +-10 px at each SNR; a noise-free reference, as the "
        "paper's simulation implies.",
        header,
        rows,
        figure(out / "snr.png", draw),
        notes,
        {"SNR 15 (the paper's conservative limit) suffices": found <= 15},
    )

"""How often a wrong answer is trusted, and a good frame refused, by donutguide and donuts.

Run by hand: ``python benchmarks/bench_trust.py [--trials N]`` (needs the ``bench``
extra). Frames that cannot match their reference (another field, flipped,
transposed, a long strip of another field) are measured against it: every answer
trusted is wrong. Frames of the same field moved by a known shift are measured
too: every refusal is a good frame lost. The original donuts package has no
notion of trust, so it is counted as trusting every answer; its error on the good
frames is shown beside ours. Crowded fields (1500 stars per 1024² px, FWHM 3 px,
sky 1000 e-, read noise 10 e-), each frame holding at least three clear stars.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import donuts_peer, write_fits
from donutguide import Reference
from donutguide.sim import Detector, Gaussian, Stars, render


def _field(shape, rng, bright: int = 3) -> Stars:
    height, width = shape
    n = int(1500 * (height + 39) * (width + 39) / 1024**2)
    inside = [(min(4, side // 2), max(min(4, side // 2), side - 5)) for side in (width, height)]
    flux = np.exp(rng.uniform(np.log(3e3), np.log(3e5), n))
    return Stars(
        np.concatenate((rng.uniform(-20, width + 19, n), rng.uniform(*inside[0], bright))),
        np.concatenate((rng.uniform(-20, height + 19, n), rng.uniform(*inside[1], bright))),
        np.concatenate((flux, np.exp(rng.uniform(np.log(3e4), np.log(3e5), bright)))),
    )


def _frame(shape, rng, stars: Stars | None = None) -> np.ndarray:
    detector = Detector(shape, read_noise=10.0, seed=int(rng.integers(1 << 30)))
    stars = _field(shape, rng) if stars is None else stars
    return render(detector, stars, Gaussian(3.0), rng, sky=1000.0)


def _pairs(kind: str, shape, trials: int, rng):
    """(reference, frame, true shift or None) for ``trials`` pairs of one kind."""
    for _ in range(trials):
        if kind == "same field":
            stars, shift = _field(shape, rng), rng.uniform(-3, 3, 2)
            yield _frame(shape, rng, stars), _frame(shape, rng, stars.moved(*shift)), shift
            continue
        reference = _frame(shape, rng)
        if kind == "another field":
            yield reference, _frame(shape, rng), None
        elif kind == "flipped":
            yield reference, np.ascontiguousarray(reference[::-1]), None
        else:
            yield reference, np.ascontiguousarray(reference.T), None


def _peer_shift(peer, reference: np.ndarray, frame: np.ndarray, folder: Path):
    """The original's answer, or None where it fails (it raises on frames its border eats)."""
    try:
        ours = peer(write_fits(folder / "reference.fits", reference))
        return ours.measure(write_fits(folder / "frame.fits", frame))
    except Exception:  # any failure of the peer is its answer missing
        return None


def _row(kind: str, shape, trials: int, rng, folder: Path, peer, options: dict) -> str:
    ours_wrong = ours_refused = peer_wrong = 0
    ours_errors, peer_errors = [], []
    for reference, frame, truth in _pairs(kind, shape, trials, rng):
        shift = Reference(reference, **options).measure(frame)
        theirs = None if peer is None else _peer_shift(peer, reference, frame, folder)
        if truth is None:
            ours_wrong += shift.ok
            peer_wrong += theirs is not None
            continue
        if shift.ok:
            ours_errors.append(max(abs(shift.x - truth[0]), abs(shift.y - truth[1])))
        else:
            ours_refused += 1
        if theirs is not None:
            peer_errors.append(max(abs(theirs[0] - truth[0]), abs(theirs[1] - truth[1])))
    size = f"{shape[1]}x{shape[0]}"
    if truth is None:
        theirs = f"{peer_wrong:3d}/{trials} answered (each wrong)" if peer is not None else "-"
        return f"  {kind:14s} {size:>9s}  wrong trusted {ours_wrong:3d}/{trials}   donuts {theirs}"
    worst = max(ours_errors) if ours_errors else float("nan")
    theirs = f"{max(peer_errors):.3f} px" if peer_errors else "no answer"
    return (
        f"  {kind:14s} {size:>9s}  good refused  {ours_refused:3d}/{trials}   worst error "
        f"{worst:.3f} px (donuts {theirs})"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=40, help="pairs per case")
    parser.add_argument("--max-sigma", type=float, help="measure.max_sigma (default: its own)")
    parser.add_argument(
        "--refine", choices=("pixels", "projections"), default="pixels", help="measure.refine"
    )
    args = parser.parse_args()
    options = {"refine": args.refine}
    if args.max_sigma is not None:
        options["max_sigma"] = args.max_sigma
    rng = np.random.default_rng(2026)
    peer = donuts_peer()
    print(
        f"{args.trials} pairs per case; every trusted answer on a pair that cannot match is wrong"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for size in (40, 64, 96, 128):
            for kind in ("another field", "flipped", "transposed", "same field"):
                print(
                    _row(kind, (size, size), args.trials, rng, Path(tmp), peer, options), flush=True
                )
        for shape in ((5, 5000), (5000, 5)):
            print(
                _row("another field", shape, args.trials // 2, rng, Path(tmp), peer, options),
                flush=True,
            )


if __name__ == "__main__":
    main()

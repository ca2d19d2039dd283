"""Accuracy and speed of donutguide against the original donuts and scikit-image.

Run by hand: ``python benchmarks/bench_measure.py [--trials N]`` (needs the
``bench`` extra). For each scenario, frames of a rendered field are measured
against its reference at random known shifts (stars rendered at the shifted
positions); the table gives bias and RMS against truth, the photon-noise
(Cramer-Rao) bound, and the time per frame with its ratio to donuts and to the
one-pass floor (one copy of the frame). A second table times full 2048x2048
frames, in memory and from FITS files.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
from astropy.io import fits

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import Scenario, cramer_rao, donuts_peer, skimage_peer, timed, write_fits
from donutguide import Reference
from donutguide.sim import Detector, Donut, Gaussian, random_stars, render

SCENARIOS = [
    Scenario("under-sampled FWHM 1.5", Gaussian(1.5)),
    Scenario("FWHM 3", Gaussian(3.0)),
    Scenario("FWHM 8", Gaussian(8.0), n_stars=80),
    Scenario("donut 40 px", Donut(40.0, softness=1.5), n_stars=30, flux=(1e5, 3e6)),
    Scenario(
        "hot columns + pixels + banding",
        Gaussian(3.0),
        detector={"hot_columns": 8, "hot_pixels": 500, "banding": 10.0},
    ),
    Scenario("300 cosmic rays", Gaussian(3.0), frame={"cosmic_rays": 300}),
    Scenario("cloud, 3 % transmission", Gaussian(3.0), flux=(3e4, 3e6), transmission=0.03),
]


def _stats(errors) -> str:
    errors = np.asarray(errors, dtype=float)
    if errors.size == 0 or not np.all(np.isfinite(errors)):
        return f"{'failed':>19}"
    bias = errors.mean(axis=0)
    rms = np.sqrt(np.mean(errors**2, axis=0))
    return f"{bias[0]:+.4f} {bias[1]:+.4f} {rms[0]:.4f} {rms[1]:.4f}"


def run_scenario(scenario: Scenario, trials: int, shape, folder: Path, rng) -> list[str]:
    detector = Detector(shape, seed=1, **scenario.detector)
    stars = random_stars(shape, scenario.n_stars, rng, flux=scenario.flux)
    reference = render(detector, stars, scenario.psf, rng, sky=scenario.sky)
    reference_path = write_fits(folder / "reference.fits", reference)
    shifts = rng.uniform(-10, 10, (trials, 2))
    frames = [
        render(
            detector,
            stars.moved(dx, dy).scaled(scenario.transmission),
            scenario.psf,
            rng,
            sky=scenario.sky,
            **scenario.frame,
        )
        for dx, dy in shifts
    ]
    paths = [write_fits(folder / f"frame{k}.fits", f) for k, f in enumerate(frames)]
    ours = Reference(reference)
    results, times = {}, {}
    measured = [ours.measure(f) for f in frames]
    results["donutguide"] = [
        (m.x - dx, m.y - dy) for m, (dx, dy) in zip(measured, shifts, strict=True)
    ]
    rejected = sum(not m.ok for m in measured)
    times["donutguide"] = timed(lambda: ours.measure(frames[0]))[0]
    donuts = donuts_peer()
    if donuts is not None:
        peer = donuts(reference_path)
        results["donuts 0.4.0"] = [
            tuple(np.subtract(peer.measure(p), s)) for p, s in zip(paths, shifts, strict=True)
        ]
        times["donuts 0.4.0"] = timed(lambda: peer.measure(paths[0]), repeat=3)[0]
    skimage = skimage_peer()
    if skimage is not None:
        results["skimage pcc x100"] = [
            tuple(np.subtract(skimage(reference, f), s))
            for f, s in zip(frames, shifts, strict=True)
        ]
        times["skimage pcc x100"] = timed(lambda: skimage(reference, frames[0]), repeat=2)[0]
    floor = timed(lambda: frames[0].copy(), repeat=20)[0]
    bound = cramer_rao(detector, stars.scaled(scenario.transmission), scenario.psf, scenario.sky)
    donuts_time = times.get("donuts 0.4.0")
    lines = [
        f"\n{scenario.name}  (photon-noise bound: {bound[0]:.4f} {bound[1]:.4f} px; "
        f"donutguide rejected {rejected}/{trials})"
    ]
    for name, errors in results.items():
        t = times[name]
        versus = f"{donuts_time / t:8.1f}" if donuts_time else "       -"
        lines.append(f"  {name:18s} {_stats(errors)}  {t * 1e3:8.2f} {versus} {t / floor:8.1f}")
    return lines


def full_frame_speed(folder: Path, rng) -> list[str]:
    """Time 2048x2048 uint16 frames in memory and from uncompressed FITS files."""
    shape = (2048, 2048)
    detector = Detector(shape, hot_pixels=500, seed=2)
    stars = random_stars(shape, 600, rng)
    reference = render(detector, stars, Gaussian(3.0), rng, cosmic_rays=100)
    frame = render(detector, stars.moved(2.3, -1.7), Gaussian(3.0), rng, cosmic_rays=300)
    reference_path = write_fits(folder / "full-reference.fits", reference)
    frame_path = write_fits(folder / "full-frame.fits", frame)
    ours = Reference(reference)
    rows = []
    memory = timed(lambda: ours.measure(frame), repeat=15)[0]
    from_file = timed(lambda: ours.measure(frame_path), repeat=15)[0]
    floor = timed(lambda: frame.copy(), repeat=30)[0]
    column_sum = timed(lambda: frame.sum(axis=0, dtype=np.float64), repeat=30)[0]
    astropy = timed(lambda: fits.getdata(frame_path), repeat=15)[0]
    rows.append(
        f"  donutguide, frame in memory     {memory * 1e3:8.2f} ms  {memory / floor:6.1f} x floor"
    )
    rows.append(f"  donutguide, FITS file to shift  {from_file * 1e3:8.2f} ms")
    rows.append(f"  one copy of the frame (floor)   {floor * 1e3:8.2f} ms")
    rows.append(f"  one sum(axis=0) in float64      {column_sum * 1e3:8.2f} ms")
    rows.append(f"  astropy reading the file        {astropy * 1e3:8.2f} ms")
    donuts = donuts_peer()
    if donuts is not None:
        peer = donuts(reference_path)
        theirs = timed(lambda: peer.measure(frame_path), repeat=3)[0]
        rows.append(
            f"  donuts 0.4.0, file to shift     {theirs * 1e3:8.2f} ms  "
            f"(donutguide {theirs / from_file:.0f}x faster from file, "
            f"{theirs / memory:.0f}x in memory)"
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=12, help="frames per scenario")
    parser.add_argument("--size", type=int, default=1024, help="frame side for accuracy")
    parser.add_argument("--speed-only", action="store_true", help="only the 2048x2048 timing")
    args = parser.parse_args()
    rng = np.random.default_rng(2026)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if args.speed_only:
            print("Full 2048x2048 uint16 frame, 600 stars, 500 hot pixels, 300 cosmic rays")
            print("\n".join(full_frame_speed(folder, rng)))
            return
        print(
            "Accuracy against truth, shifts uniform in +-10 px; "
            f"{args.trials} frames of {args.size}x{args.size} per scenario"
        )
        print(
            f"  {'':18s} {'bias x':>7} {'bias y':>7} {'rms x':>6} {'rms y':>6}"
            f"  {'ms/frame':>8} {'vs donuts':>8} {'vs floor':>8}"
        )
        for scenario in SCENARIOS:
            for line in run_scenario(scenario, args.trials, (args.size, args.size), folder, rng):
                print(line, flush=True)
        print("\nFull 2048x2048 uint16 frame, 600 stars, 500 hot pixels, 300 cosmic rays")
        for line in full_frame_speed(folder, rng):
            print(line, flush=True)


if __name__ == "__main__":
    main()

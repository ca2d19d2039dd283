"""Accuracy and speed of donutguide against donuts, scikit-image, astroalign and a sep fit.

Run by hand: ``python benchmarks/bench_measure.py [--trials N] [--quick]`` (needs the
``bench`` extra; ``--quick``: 4 frames a case, no 2048x2048 timing). For each
scenario, frames of a rendered field are measured against its reference at random
known shifts (stars rendered at the shifted positions); the table gives bias and
RMS against truth, the photon-noise (Cramer-Rao) bound, and the time per frame.
Further tables: fields turned by 1-180 degrees; the first measurement against a
fresh reference over a later one; full 2048x2048 frames, in memory and from uint16
and float32 FITS files; the pixel refinement on crops of 2048 down to 256 px.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from astropy.io import fits

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import Scenario, cramer_rao, donuts_peer, paired, skimage_peer, timed, write_fits
from donutguide import Reference
from donutguide.sim import Detector, Donut, Gaussian, Moffat, Stars, random_stars, render
from peers import astroalign_peer, sep_peer

SKY = 1000.0  # e-/px: the sky-limited cases of the engine's issue


def _donuts(name: str, noise: bool) -> Scenario:
    """40 stars as 40 px donuts on a sky-limited field."""
    return Scenario(
        name, Donut(40.0, softness=1.5), n_stars=40, sky=SKY, log_flux=True, noise=noise
    )


SCENARIOS = [
    Scenario(
        "sparse faint 20, FWHM 3",
        Gaussian(3.0),
        n_stars=20,
        flux=(2.7e3, 8.4e3),  # aperture SNR ~10-30 on this sky
        sky=SKY,
        log_flux=True,
    ),
    Scenario("300 stars, FWHM 3", Gaussian(3.0), n_stars=300, sky=SKY, log_flux=True),
    Scenario("FWHM 1.5, noisy", Gaussian(1.5), sky=SKY, log_flux=True),
    Scenario("Moffat FWHM 3 + gradient", Moffat(3.0), sky=SKY, log_flux=True, gradient=(0.3, -0.2)),
    Scenario("FWHM 8, sky-limited", Gaussian(8.0), n_stars=80, sky=SKY, log_flux=True),
    Scenario("crowded 1500, FWHM 9", Gaussian(9.0), n_stars=1500, sky=SKY, log_flux=True),
    _donuts("40 px donuts, sky-limited", noise=True),
    Scenario("FWHM 1.5, noise-free", Gaussian(1.5), sky=SKY, log_flux=True, noise=False),
    _donuts("40 px donuts, noise-free", noise=False),
    Scenario("300 cosmic rays", Gaussian(3.0), sky=SKY, log_flux=True, frame={"cosmic_rays": 300}),
    Scenario(
        "hot columns + banding",
        Gaussian(3.0),
        sky=SKY,
        log_flux=True,
        detector={"hot_columns": 8, "hot_pixels": 500, "banding": 10.0},
    ),
    Scenario(
        "3 % cloud",
        Gaussian(3.0),
        sky=SKY,
        flux=(3e4, 3e6),
        log_flux=True,
        transmission=0.03,
    ),
]
ENGINES = {"donutguide pixels": "pixels", "donutguide proj.": "projections"}


def _stats(errors, sigmas, bound) -> str:
    """Worst-axis bias, RMS, RMS over the bound and RMS of err/sigma."""
    errors = np.asarray(errors, dtype=float)
    if errors.size == 0 or not np.all(np.isfinite(errors)):
        return f"{'failed':>38}"
    bias = np.abs(errors.mean(axis=0)).max()
    rms = np.sqrt(np.mean(errors**2, axis=0)).max()
    pull = "      -"
    if sigmas is not None:
        pull = f"{np.sqrt(np.mean((errors / np.asarray(sigmas)) ** 2, axis=0)).max():7.2f}"
    versus = f"{rms / bound:8.1f}" if bound > 0 else "       -"
    return f"{bias:8.4f} {rms:8.4f} {versus} {pull}"


def _render_pair(scenario: Scenario, detector, stars, shift, rng):
    moved = stars.moved(*shift).scaled(scenario.transmission)
    extra = {"sky": scenario.sky, "gradient": scenario.gradient, "noise": scenario.noise}
    return render(detector, moved, scenario.psf, rng, **extra, **scenario.frame)


def run_scenario(scenario: Scenario, trials: int, shape, folder: Path, rng) -> list[str]:
    detector = Detector(shape, read_noise=10.0, seed=1, **scenario.detector)
    stars = scenario.stars(shape, rng)
    reference = _render_pair(
        replace(scenario, transmission=1.0, frame={}), detector, stars, (0.0, 0.0), rng
    )
    reference_path = write_fits(folder / "reference.fits", reference)
    shifts = rng.uniform(-25, 25, (trials, 2))
    frames = [_render_pair(scenario, detector, stars, s, rng) for s in shifts]
    paths = [write_fits(folder / f"frame{k}.fits", f) for k, f in enumerate(frames)]
    bound = 0.0
    if scenario.noise:
        bound = max(
            cramer_rao(
                detector,
                stars.scaled(scenario.transmission),
                scenario.psf,
                scenario.sky,
                reference_stars=stars,
            )
        )
    lines = [f"\n{scenario.name}  (2-D photon bound, worst axis: {bound:.4f} px)"]
    for name, refine in ENGINES.items():
        ours = Reference(reference, refine=refine)
        measured = [ours.measure(f) for f in frames]
        errors = [(m.x - dx, m.y - dy) for m, (dx, dy) in zip(measured, shifts, strict=True)]
        sigmas = [(m.sigma_x, m.sigma_y) for m in measured] if scenario.noise else None
        trusted = sum(m.ok for m in measured)
        t = timed(lambda ours=ours: ours.measure(frames[0]), repeat=3)[0]
        lines.append(
            f"  {name:18s} {_stats(errors, sigmas, bound)} {trusted:4d}/{trials:<3d} {t * 1e3:8.1f}"
        )
    lines += _peers(reference, frames, shifts, bound)
    donuts = donuts_peer()
    if donuts is not None:
        peer = donuts(reference_path)
        errors = [
            tuple(np.subtract(peer.measure(p), s)) for p, s in zip(paths, shifts, strict=True)
        ]
        t = timed(lambda: peer.measure(paths[0]), repeat=2)[0]
        lines.append(f"  {'donuts 0.4.0':18s} {_stats(errors, None, bound)}    -    {t * 1e3:8.1f}")
    return lines


def _peers(reference, frames, shifts, bound) -> list[str]:
    """The peers that measure arrays: scikit-image, astroalign, the sep fit."""
    lines = []
    for name, peer in (
        ("scikit-image", _planar(skimage_peer())),
        ("astroalign", astroalign_peer()),
        ("sep similarity", sep_peer()),
    ):
        if peer is None:
            continue
        errors, answered = [], 0
        for frame, (dx, dy) in zip(frames, shifts, strict=True):
            try:
                x, y, _ = peer(reference, frame)
            except Exception:  # a peer finding no answer: counted as not answered
                continue
            answered += 1
            errors.append((x - dx, y - dy))
        t = timed(lambda peer=peer: _answer(peer, reference, frames[0]), repeat=2)[0]
        lines.append(
            f"  {name:18s} {_stats(errors, None, bound)} {answered:4d}/{len(frames):<3d} "
            f"{t * 1e3:8.1f}  (answered)"
        )
    return lines


def _planar(peer):
    return None if peer is None else (lambda reference, frame: (*peer(reference, frame), 0.0))


def _answer(peer, reference, frame):
    try:
        return peer(reference, frame)
    except Exception:  # timed even when it finds no answer
        return None


def turned_fields(trials: int, rng) -> list[str]:
    """A 400-star 1024x1024 field turned by 1, 3, 10 and 180 degrees about its centre."""
    shape = (1024, 1024)
    detector = Detector(shape, read_noise=10.0, seed=4)
    stars = random_stars(shape, 400, rng, flux=(3e3, 3e5))
    reference = render(detector, stars, Gaussian(3.0), rng, sky=SKY)
    ours, aligner = Reference(reference), astroalign_peer()
    lines = [
        "\nTurned fields, 400 stars, FWHM 3, 1024x1024: worst |error| over the frames",
        f"  {'turn':>6} {'engine':18s} {'x, y (px)':>10} {'turn (deg)':>11} {'trusted':>8}",
    ]
    centre = np.array([(shape[1] - 1) / 2, (shape[0] - 1) / 2])
    for degrees in (1.0, 3.0, 10.0, 180.0):
        turn = np.radians(degrees)
        matrix = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
        results = {"donutguide": [], "astroalign": []}
        for _ in range(trials):
            shift = rng.uniform(-10, 10, 2)
            at = (
                matrix @ (np.stack((stars.x, stars.y)) - centre[:, None])
                + (centre + shift)[:, None]
            )
            frame = render(detector, Stars(at[0], at[1], stars.flux), Gaussian(3.0), rng, sky=SKY)
            measured = ours.measure(frame)
            results["donutguide"].append(
                (measured.x, measured.y, measured.rotation, shift, measured.ok)
            )
            if aligner is not None:
                try:
                    results["astroalign"].append((*aligner(reference, frame), shift, True))
                except Exception:  # no answer
                    results["astroalign"].append((np.nan, np.nan, np.nan, shift, False))
        for name, rows in results.items():
            if not rows:
                continue
            moved = max(max(abs(x - s[0]), abs(y - s[1])) for x, y, _, s, _ in rows)
            turned = max(abs(((r - degrees + 180) % 360) - 180) for _, _, r, _, _ in rows)
            trusted = sum(ok for *_, ok in rows)
            lines.append(
                f"  {degrees:6.0f} {name:18s} {moved:10.4f} {turned:11.4f} "
                f"{trusted:4d}/{trials:<3d}"
            )
    return lines


def fresh_reference(rng) -> list[str]:
    """The first measurement against a new Reference over a later one (300 stars, 1024x1024)."""
    shape = (1024, 1024)
    detector = Detector(shape, read_noise=10.0, seed=5)
    stars = random_stars(shape, 300, rng, flux=(3e3, 3e5))
    reference = render(detector, stars, Gaussian(3.0), rng, sky=SKY)
    frames = [render(detector, stars.moved(1.3, -0.7), Gaussian(3.0), rng, sky=SKY) for _ in "ab"]
    lines = ["\nA fresh reference, 300 stars, 1024x1024 (best of 5)"]
    for name, refine in ENGINES.items():
        build, first, later = [], [], []
        for _ in range(5):
            start = time.perf_counter()
            ours = Reference(reference, refine=refine)
            made = time.perf_counter()
            ours.measure(frames[0])
            measured = time.perf_counter()
            build.append(made - start)
            first.append(measured - made)
            later.append(timed(lambda ours=ours: ours.measure(frames[1]), repeat=3)[0])
        lines.append(
            f"  {name:18s} made {min(build) * 1e3:7.1f} ms, first {min(first) * 1e3:7.1f} ms, "
            f"later {min(later) * 1e3:7.1f} ms: first/later {min(first) / min(later):.2f} "
            "(target <= 3)"
        )
    return lines


def full_frame_speed(folder: Path, rng) -> list[str]:
    """Time 2048x2048 frames in memory and from uncompressed uint16 and float32 FITS files.

    Each refinement is timed in memory (against one ``sum(axis=0)`` in float64) and
    from each file (against the original donuts reading the same file), in one run.
    """
    shape = (2048, 2048)
    detector = Detector(shape, hot_pixels=500, seed=2)
    stars = random_stars(shape, 600, rng)
    reference = render(detector, stars, Gaussian(3.0), rng, cosmic_rays=100)
    frame = render(detector, stars.moved(2.3, -1.7), Gaussian(3.0), rng, cosmic_rays=300)
    files = {}
    for kind, dtype in (("uint16", np.uint16), ("float32", np.float32)):
        files[kind] = (
            write_fits(folder / f"full-reference-{kind}.fits", reference.astype(dtype)),
            write_fits(folder / f"full-frame-{kind}.fits", frame.astype(dtype)),
        )
    floor = timed(lambda: frame.copy(), repeat=30)[0]
    column_sum = timed(lambda: frame.sum(axis=0, dtype=np.float64), repeat=30)[0]
    rows = [
        "  (ms and x: the best of 15 runs against the best of 30 sums alone; in turns: the",
        "  median ratio of 15 runs made in turns with a sum, each after a run of its own, or",
        "  with the caches emptied (64 MB read) before each: a sum made among other work",
        "  costs more than one of many made alone)",
        f"  one copy of the frame (floor)      {floor * 1e3:8.2f} ms",
        f"  one sum(axis=0) in float64         {column_sum * 1e3:8.2f} ms",
    ]
    donuts, peers = donuts_peer(), {}
    for kind, (reference_path, frame_path) in files.items():
        astropy = timed(lambda path=frame_path: fits.getdata(path), repeat=15)[0]
        rows.append(f"  astropy reading the {kind:7s} file  {astropy * 1e3:8.2f} ms")
        if donuts is not None:
            peers[kind] = donuts(reference_path)
            theirs = timed(lambda p=peers[kind], f=frame_path: p.measure(f), repeat=3)[0]
            rows.append(f"  donuts 0.4.0, {kind:7s} file        {theirs * 1e3:8.2f} ms")
    for name, refine in ENGINES.items():
        ours = Reference(reference, refine=refine)
        both = (lambda ours=ours: ours.measure(frame), lambda: frame.sum(axis=0, dtype=np.float64))
        memory, _, warm = paired(*both)
        cold, _, emptied = paired(*both, cold=True)
        rows.append(
            f"  {name + ', in memory':33s}  {memory * 1e3:8.2f} ms  "
            f"{memory / column_sum:5.1f} x sum(axis=0) (target <= 6); in turns {warm:.1f} x, "
            f"caches emptied {emptied:.1f} x ({cold * 1e3:.2f} ms)"
        )
        for kind, (reference_path, frame_path) in files.items():
            ours = Reference(reference_path, refine=refine)
            if kind not in peers:
                from_file = timed(lambda o=ours, f=frame_path: o.measure(f), repeat=15)[0]
                rows.append(f"  {f'{name}, {kind} file':33s}  {from_file * 1e3:8.2f} ms")
                continue
            # donuts takes ~20 of our runs: 5 of its runs, each beside 3 of ours
            from_file, theirs, ratio = paired(
                lambda o=ours, f=frame_path: [o.measure(f) for _ in range(3)],
                lambda p=peers[kind], f=frame_path: p.measure(f),
                repeat=5,
            )
            rows.append(
                f"  {f'{name}, {kind} file':33s}  {from_file / 3 * 1e3:8.2f} ms  "
                f"{3 * theirs / from_file:5.1f} x faster than donuts (target >= 20); "
                f"in turns {3 / ratio:.1f} x"
            )
    return rows + _pixels_by_size(reference, frame, (2.3, -1.7))


def _pixels_by_size(reference, frame, shift, sizes=(2048, 1024, 512, 256)) -> list[str]:
    """The pixel refinement on crops of one field, against one sum(axis=0) of each crop."""
    rows = [
        "\nPixel refinement (refine='pixels'), uint16 in memory, crops of the same field",
        "  (ms: the best of 15 runs; ratio: the median of 15 made in turns with a sum)",
        f"  {'frame':>9} {'ms':>8} {'sum(axis=0)':>12} {'ratio':>7} {'error (px)':>12}",
    ]
    made = {}
    for size in sizes:
        crop, moved = reference[:size, :size], frame[:size, :size]
        ours = Reference(crop, refine="pixels")
        made[size] = (ours, moved)
        measured = ours.measure(moved)
        best, column_sum, ratio = paired(
            lambda ours=ours, moved=moved: ours.measure(moved),
            lambda moved=moved: moved.sum(axis=0, dtype=np.float64),
        )
        error = max(abs(measured.x - shift[0]), abs(measured.y - shift[1]))
        trusted = "" if measured.ok else f"  not trusted: {measured.reason}"
        rows.append(
            f"  {f'{size}x{size}':>9} {best * 1e3:8.2f} {column_sum * 1e3:9.3f} ms "
            f"{ratio:7.1f} {error:12.4f}{trusted}"
        )
    small, large = min(sizes), max(sizes)
    (small_ref, small_frame), (large_ref, large_frame) = made[small], made[large]
    _, _, ratio = paired(
        lambda: small_ref.measure(small_frame), lambda: large_ref.measure(large_frame)
    )
    rows.append(f"  {small}x{small} over {large}x{large}: {ratio:.3f} (target <= 0.2)")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=12, help="frames per scenario")
    parser.add_argument("--size", type=int, default=1024, help="frame side for accuracy")
    parser.add_argument("--speed-only", action="store_true", help="only the 2048x2048 timing")
    parser.add_argument("--only", default="", help="run the cases whose name holds this")
    parser.add_argument("--quick", action="store_true", help="4 frames a case, no 2048 timing")
    args = parser.parse_args()
    if args.quick:
        args.trials = min(args.trials, 4)
    rng = np.random.default_rng(2026)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if args.speed_only:
            print("Full 2048x2048 frame, 600 stars, 500 hot pixels, 300 cosmic rays")
            print("\n".join(full_frame_speed(folder, rng)))
            return
        print(
            "Accuracy against truth, shifts uniform in +-25 px; "
            f"{args.trials} frames of {args.size}x{args.size} per scenario; sky 1000 e-, "
            "read noise 10 e-, fluxes log-uniform 3e3-3e5 e-; worst axis"
        )
        print(
            f"  {'':18s} {'bias':>8} {'rms':>8} {'rms/bound':>8} {'err/sig':>7} {'trusted':>8}"
            f" {'ms/frame':>8}"
        )
        for scenario in (s for s in SCENARIOS if args.only.lower() in s.name.lower()):
            for line in run_scenario(scenario, args.trials, (args.size, args.size), folder, rng):
                print(line, flush=True)
        for line in turned_fields(args.trials, rng) + fresh_reference(rng):
            print(line, flush=True)
        if args.quick:
            return
        print("\nFull 2048x2048 frame, 600 stars, 500 hot pixels, 300 cosmic rays")
        for line in full_frame_speed(folder, rng):
            print(line, flush=True)


if __name__ == "__main__":
    main()

"""Benchmark of the image analysis (issue 7: a 512^3 image in <= 60 s and <= 4 GB).

A synthetic scan is made in a child process (so that its memory does not count): a Boolean
model of overlapping spheres (uniform random centres, also outside the image so that pores are
cut by its faces; radii exponential by number on [6, 30] voxels, mean 11) until the pore
fraction is about 75 %, drawn as a grey uint8 image (pore 60, solid 180, Gaussian blur of one
voxel, Gaussian noise of 8 grey values) and saved as ``scan.npy``.  The parent process then
runs what ``optiporous analyze`` runs without the pictures: load the image config, read the
memory-mapped image and binarise it (Otsu), fit the spheres (distance transform, maxima,
greedy coverage), and the statistics (PSD, fits, overlap, open-cell fraction), and prints
the size, the time of every stage and the peak memory (max RSS of the parent).

    python benchmarks/analysis.py [--size 512] [--porosity 0.75] [--keep DIR]
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def make_image(path: Path, n: int, porosity: float, seed: int = 1) -> dict:
    """Write the synthetic grey scan ``[z, y, x]`` (uint8) to ``path``; return its truth."""
    from scipy import ndimage

    from optiporous.analysis._spheres import paint_balls
    from optiporous.packing.psd import ExponentialPSD

    rng = np.random.default_rng(seed)
    psd = ExponentialPSD(11.0, 6.0, 30.0)  # radii in voxels, by number
    er3 = psd.number_moment(3)
    margin = 30.0
    span = n + 2 * margin
    # Boolean model: P = 1 - exp(-lambda E[v]) with the intensity over the padded box
    count = int(round(-np.log(1.0 - porosity) * span**3 / (4.0 / 3.0 * np.pi * er3)))
    centres = rng.uniform(-margin, n + margin, (count, 3))
    radii = psd.sample(count, rng)
    pore = paint_balls(np.array([n, n, n]), centres - 0.5, radii)  # voxel centres at i + 1/2
    grey = np.where(pore, np.float32(60.0), np.float32(180.0))
    del pore
    grey = ndimage.gaussian_filter(grey, 1.0, output=np.float32)
    grey += rng.normal(0.0, 8.0, grey.shape).astype(np.float32)
    img = np.clip(grey, 0, 255).astype(np.uint8)
    del grey
    np.save(path, img.transpose(2, 1, 0))  # file order [z, y, x]
    return {"spheres": count, "porosity": float((img < 120).mean())}


def analyse(config: Path) -> None:
    from optiporous.analysis.config import load_image_config
    from optiporous.analysis.image import read_image
    from optiporous.analysis.spheres import fit_spheres
    from optiporous.analysis.stats import sphere_statistics

    t0 = time.perf_counter()
    cfg = load_image_config(config)
    img = read_image(cfg)
    t1 = time.perf_counter()
    sp = cfg.spheres
    fit = fit_spheres(
        img.pore,
        img.voxel_size,
        coverage=sp.coverage,
        min_gain=sp.min_gain,
        min_radius=cfg.min_radius,
        max_spheres=sp.max_spheres,
    )
    t2 = time.perf_counter()
    st = sphere_statistics(
        fit.centres,
        fit.radii,
        img.porosity,
        bins=cfg.statistics.bins,
        window=fit.box,
        border=cfg.statistics.border,
    )
    t3 = time.perf_counter()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    nx, ny, nz = img.shape
    m = st["moments"]
    print(f"image: {nx} x {ny} x {nz} = {img.pore.size:,} voxels, {img.dtype}, pore = {img.rule}")
    print(
        f"porosity {img.porosity:.4f}; {fit.n:,} spheres ({st['n_interior']:,} inside the "
        f"image), coverage {fit.coverage:.3f} ({fit.stop}), {fit.n_candidates:,} candidates, "
        f"{fit.n_evaluated:,} counted"
    )
    print(
        f"number mean diameter {m['number_mean_diameter_m'] / img.voxel_size:.2f} voxels, "
        f"D43 {m['volume_mean_diameter_m'] / img.voxel_size:.2f} voxels, mean overlap "
        f"{st['mean_overlap']:.4f}, open-cell fraction {st['open_cell_fraction']:.3f}, "
        f"best fit {st['fits']['best']}"
    )
    print("| stage | s |")
    print("|---|---|")
    print(f"| read + binarise (Otsu) | {t1 - t0:.1f} |")
    print(f"| distance transform | {fit.timings['edt_s']:.1f} |")
    print(f"| maxima + refinement | {fit.timings['maxima_s']:.1f} |")
    print(f"| greedy coverage | {fit.timings['cover_s']:.1f} |")
    print(f"| statistics (PSD, fits, overlap) | {t3 - t2:.1f} |")
    print(f"| **total** | **{t3 - t0:.1f}** |")
    print(f"peak memory (max RSS): {rss:,.0f} MB")
    print(
        f"targets: <= 60 s: {'met' if t3 - t0 <= 60 else 'NOT met'}; <= 4 GB: "
        f"{'met' if rss <= 4096 else 'NOT met'}"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--porosity", type=float, default=0.75)
    ap.add_argument("--keep", help="folder to keep scan.npy and scan.yaml in")
    ap.add_argument("--make", help=argparse.SUPPRESS)
    ap.add_argument("--analyse", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.make:
        t = time.perf_counter()
        truth = make_image(Path(a.make), a.size, a.porosity)
        print(
            f"synthetic scan: {truth['spheres']:,} spheres (Boolean model), grey pore "
            f"fraction {truth['porosity']:.4f}, made in {time.perf_counter() - t:.1f} s"
        )
        return 0
    if a.analyse:
        analyse(Path(a.analyse))
        return 0
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    )
    tmp = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="optiporous-bench-"))
    tmp.mkdir(parents=True, exist_ok=True)
    scan = tmp / "scan.npy"
    me = [sys.executable, __file__, "--size", str(a.size), "--porosity", str(a.porosity)]
    subprocess.run(me + ["--make", str(scan)], check=True)
    config = tmp / "scan.yaml"
    config.write_text(
        "image:\n  path: scan.npy\n  voxel_size: 1 um\n  pore: dark\n  threshold: otsu\n"
    )
    subprocess.run(me + ["--analyse", str(config)], check=True)  # fresh process: its own RSS
    if not a.keep:
        scan.unlink()
        config.unlink()
        tmp.rmdir()
    return 0


if __name__ == "__main__":
    sys.exit(main())

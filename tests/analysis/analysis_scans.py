"""Synthetic scans for the image-analysis tests: known spheres, blurred, noisy, grey levels.

Imported by the tests of this folder (``from analysis_scans import ...``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import ndimage

from optiporous.analysis._spheres import paint_balls

PORE_GREY, SOLID_GREY = 60.0, 180.0


def paint(shape, centres, radii) -> np.ndarray:
    """Boolean (nx, ny, nz) union of balls; centres and radii in voxel units, voxel i spans
    [i, i + 1) (its centre at i + 1/2)."""
    return paint_balls(
        np.asarray(shape, np.int64),
        np.asarray(centres, np.float64).reshape(-1, 3),
        np.asarray(radii, np.float64).reshape(-1),
    )


def grey_scan(
    pore_xyz: np.ndarray, seed: int = 0, blur: float = 1.0, noise: float = 8.0
) -> np.ndarray:
    """uint8 grey image in file order [z, y, x]: pore dark (60), solid bright (180), Gaussian
    blur of ``blur`` voxels and Gaussian noise of ``noise`` grey values."""
    g = np.where(pore_xyz, PORE_GREY, SOLID_GREY)
    if blur:
        g = ndimage.gaussian_filter(g, blur)
    g = g + np.random.default_rng(seed).normal(0.0, noise, g.shape)
    return np.clip(np.rint(g), 0, 255).astype(np.uint8).transpose(2, 1, 0).copy()


def write_config(folder: Path, text: str, name: str = "scan.yaml") -> Path:
    p = folder / name
    p.write_text(text)
    return p


def run_cli(argv) -> int:
    """The command line itself (``optiporous.cli.main``: OptiporousError -> exit 2)."""
    from optiporous.cli import main

    return main(argv)


def separated_spheres(n_vox: int, count: int, r_lo: float, r_hi: float, gap: float, seed: int):
    """Well-separated spheres inside a cube of n_vox voxels (centres, radii in voxel units)."""
    rng = np.random.default_rng(seed)
    cs, rs = [], []
    tries = 0
    while len(cs) < count and tries < 100000:
        tries += 1
        r = rng.uniform(r_lo, r_hi)
        c = rng.uniform(r + 2, n_vox - r - 2, 3)
        if all(np.linalg.norm(c - c2) > r + r2 + gap for c2, r2 in zip(cs, rs)):
            cs.append(c)
            rs.append(r)
    return np.array(cs), np.array(rs)

"""Particle lattice of a sample: shape, phases and the accuracy of phases by particle centre.

Particles sit at the cell centres ``((i + 1/2) dx, (j + 1/2) dx, (k + 1/2) dx)`` of a cubic
lattice filling the sample box; array axes are x, y, z.  A particle's phase is that of its
centre (the implicit pore test of :mod:`optiporous.geometry.implicit`, or a voxel).
Volume-matched phases at the particle centres are the geometry's
(:func:`optiporous.geometry.sample.matched_phase_grid`).
"""

from __future__ import annotations

import numpy as np

from optiporous import fixedmath as fm
from optiporous.config.lattice import lattice_rule
from optiporous.errors import OptiporousError
from optiporous.machine import USABLE_SHARE, available_memory, check_fits


def lattice_shape(box, resolution: float) -> tuple[int, int, int]:
    """Particles per axis of a cubic lattice of spacing ``resolution`` filling ``box``.

    Raises
    ------
    OptiporousError
        The lattice rule is broken (:func:`optiporous.config.lattice.lattice_rule`): the
        resolution is not smaller than every box edge, or an edge is not a whole number of
        spacings (the lattice must be cubic so that the SPH operator is isotropic).
    """
    box = np.asarray(box, dtype=np.float64).reshape(3)
    res = float(resolution)
    problem = lattice_rule(box.tolist(), res)
    if problem is not None:
        raise OptiporousError(f"solver.resolution = {res:.6g} m {problem} (box {box.tolist()} m)")
    n = np.rint(box / res).astype(np.int64)
    return int(n[0]), int(n[1]), int(n[2])


#: Memory of a solve per lattice particle (bytes): the conduction solve holds ~240 B per
#: particle at 10^7 particles (benchmarks/README.md, "Convergence"); the phases, the coarse
#: extrapolation levels and the temperature field add to it.
BYTES_PER_PARTICLE = 300


def check_memory(shape, resolution: float) -> None:
    """Refuse a lattice that cannot fit this machine's available memory, before any work
    (:func:`optiporous.machine.check_fits`, ``BYTES_PER_PARTICLE`` per particle)."""
    n = int(np.prod(np.asarray(shape, dtype=np.int64)))
    memory = available_memory() or 0
    finest = resolution * fm.cbrt_scalar(n * BYTES_PER_PARTICLE / max(USABLE_SHARE * memory, 1.0))
    check_fits(
        f"solver.resolution {resolution:.4g} m",
        n,
        "particles",
        BYTES_PER_PARTICLE,
        f"choose a solver.resolution of at least {finest:.3g} m that divides the box, or a "
        "smaller box",
    )


def check_conductivities(k_solid: float, k_gas: float) -> None:
    """Both finite, ``k_solid > 0`` and ``k_gas >= 0`` (W/m/K)."""
    if not (np.isfinite(k_solid) and k_solid > 0):
        raise OptiporousError(f"solver.k_solid > 0 must hold, but got {k_solid!r} W/m/K")
    if not (np.isfinite(k_gas) and k_gas >= 0):
        raise OptiporousError(f"solver.k_gas >= 0 must hold, but got {k_gas!r} W/m/K")


def coarsen_solid(solid: np.ndarray, n: int) -> np.ndarray:
    """Volume-matched coarsening of a solid image by ``n x n x n`` blocks.

    Each coarse particle (the centre of its block) gets the score ``s`` = solid fraction of its
    block widened by a one-voxel halo (``(n + 2)^3`` voxels, clamped at the image faces), and
    the ``round(phi_s N)`` coarse particles of highest score are solid (``phi_s`` the solid
    fraction of the cropped fine image, ``N`` the coarse count; ties by C order).  So the
    coarse lattice keeps the fine solid fraction — as the solver's own lattice of analytic pores
    does (:func:`optiporous.geometry.sample.matched_phase_grid`) — where a plain majority with
    ties counted as solid adds solid (at 5 particles per pore diameter it raised a Richardson-
    extrapolated conductivity by 5-12 %).  The halo breaks most of the ties of the plain block
    count.

    Parameters
    ----------
    solid : ndarray of bool, shape (nx, ny, nz)
    n : int
        Block edge in voxels (1: unchanged); trailing voxels that do not fill a block are cropped.

    Returns
    -------
    ndarray of bool, shape (nx // n, ny // n, nz // n)
    """
    from scipy import ndimage

    if n <= 1:
        return solid
    sx, sy, sz = (d // n for d in solid.shape)
    if min(sx, sy, sz) < 1:
        raise OptiporousError(
            f"the image ({solid.shape}) is smaller than one {n}^3 block of "
            "the solver resolution; choose a finer solver.resolution"
        )
    s = np.ascontiguousarray(solid[: sx * n, : sy * n, : sz * n], dtype=np.float32)
    # output i averages input [i - 1, i + n]: origin 1 - (n + 2) // 2 (scipy's convention)
    m = ndimage.uniform_filter(s, size=n + 2, mode="nearest", origin=1 - (n + 2) // 2)
    score = m[::n, ::n, ::n][:sx, :sy, :sz].ravel()
    k = int(round(float(s.mean()) * score.size))
    out = np.zeros(score.size, dtype=np.bool_)
    out[np.argsort(-score, kind="stable")[:k]] = True
    return out.reshape(sx, sy, sz)


def block_fraction(solid: np.ndarray, n: int) -> np.ndarray:
    """Solid fraction of each ``n x n x n`` block of a solid image (trailing voxels that do not
    fill a block are cropped): the composite particles of an image coarsened ``n`` times, its
    voxels being the sub-grid (:mod:`optiporous.solver.composite`).

    Returns
    -------
    ndarray of float64, shape (nx // n, ny // n, nz // n)
    """
    sx, sy, sz = (d // n for d in solid.shape)
    if min(sx, sy, sz) < 1:
        raise OptiporousError(
            f"the image ({solid.shape}) is smaller than one {n}^3 block of "
            "the solver resolution; choose a finer solver.resolution"
        )
    s = np.asarray(solid[: sx * n, : sy * n, : sz * n], dtype=np.float64)
    return s.reshape(sx, n, sy, n, sz, n).mean(axis=(1, 3, 5))

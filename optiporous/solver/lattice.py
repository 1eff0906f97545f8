"""Particle lattice of a sample: shape, phases and the accuracy of phases by particle centre.

Particles sit at the cell centres ``((i + 1/2) dx, (j + 1/2) dx, (k + 1/2) dx)`` of a cubic
lattice filling the sample box; array axes are x, y, z.  A particle's phase is that of its
centre (the implicit pore test of :mod:`optiporous.geometry.implicit`, or a voxel).

Accuracy
--------
Phases by particle centre and the harmonic mean put every interface half-way between two
particles: an O(dx) error, not monotonic in ``dx`` because the digitised pore volume jumps with
the resolution (a simple-cubic array of gas pores: -1 to -4 % at 24-48 particles per cell edge).
The job solver therefore offers Richardson extrapolation ``k = 2 k(dx) - k(2 dx)``
(:mod:`optiporous.solver.job`).  (Series pair conductivities from the fraction of each pair's
segment in each phase were tried as well: better for conducting inclusions, no better for
insulating pores, and several seconds per million particles.)
"""
from __future__ import annotations

import numpy as np

from optiporous.errors import OptiporousError

#: Relative tolerance for the box being a whole number of lattice spacings.
COMMENSURATE_RTOL = 1e-6


def lattice_shape(box, resolution: float) -> tuple[int, int, int]:
    """Particles per axis of a cubic lattice of spacing ``resolution`` filling ``box``.

    Raises
    ------
    OptiporousError
        The resolution is not smaller than every box edge, or an edge is not a whole number of
        spacings (the lattice must be cubic so that the SPH operator is isotropic).
    """
    box = np.asarray(box, dtype=np.float64).reshape(3)
    res = float(resolution)
    if not res < box.min():
        raise OptiporousError(
            f"solver.resolution < min(geometry.box) must hold, but got resolution={res:.6g} m "
            f"and box={box.tolist()} m; choose a resolution of at most min(box)/10")
    n = np.rint(box / res).astype(np.int64)
    bad = np.abs(n * res - box) > COMMENSURATE_RTOL * box
    if bad.any():
        a = int(np.argmax(bad))
        raise OptiporousError(
            f"every box edge must be a whole number of solver.resolution steps (a cubic "
            f"lattice), but box[{'xyz'[a]}]={box[a]:.6g} m / resolution {res:.6g} m = "
            f"{box[a] / res:.6g}; use e.g. resolution={box[a] / max(n[a], 1):.6g} m")
    return int(n[0]), int(n[1]), int(n[2])


def centres(shape, dx: float, i0: int = 0, i1: int | None = None) -> np.ndarray:
    """Particle centres (P, 3) of x-slabs ``i0 <= i < i1`` of a lattice (m)."""
    n0, n1, n2 = shape
    i1 = n0 if i1 is None else i1
    g = np.meshgrid((np.arange(i0, i1) + 0.5) * dx, (np.arange(n1) + 0.5) * dx,
                    (np.arange(n2) + 0.5) * dx, indexing="ij")
    return np.stack([a.ravel() for a in g], axis=1)


def phase_grid(inside, shape, dx: float, slab_points: int = 1 << 21) -> np.ndarray:
    """Boolean (n0, n1, n2) grid: ``inside(points)`` at the particle centres, slab by slab."""
    n0, n1, n2 = shape
    out = np.empty(shape, dtype=bool)
    step = max(1, slab_points // max(n1 * n2, 1))
    for a in range(0, n0, step):
        b = min(n0, a + step)
        out[a:b] = np.asarray(inside(centres(shape, dx, a, b))).reshape(b - a, n1, n2)
    return out


def check_conductivities(k_solid: float, k_gas: float) -> None:
    """Both finite, ``k_solid > 0`` and ``k_gas >= 0`` (W/m/K)."""
    if not (np.isfinite(k_solid) and k_solid > 0):
        raise OptiporousError(f"solver.k_solid > 0 must hold, but got {k_solid!r} W/m/K")
    if not (np.isfinite(k_gas) and k_gas >= 0):
        raise OptiporousError(f"solver.k_gas >= 0 must hold, but got {k_gas!r} W/m/K")

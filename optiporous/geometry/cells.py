"""Pore fraction and surface normal of every cell of a cubic lattice over a PoreSet's sample.

What the solver's *composite particles* are made of: a particle stands for the cube of edge
``dx`` around its centre, and where a pore surface cuts that cube the particle carries the
pore (union) fraction of the cube and the normal of the surface in it, from the exact implicit
pore test (:mod:`optiporous.geometry.implicit`) — so walls and struts thinner than the spacing
still count, through their fraction, instead of vanishing where they miss every particle
centre.  See :mod:`optiporous.geometry._cells` for the algorithm: cubes certainly inside one
pore or outside all are found from the centre alone (a Lipschitz bound of the ellipsoidal
radius), and only cut cubes are sub-sampled (``sub^3`` points tested against the few pores
that can reach them).

The fraction's error is the sub-grid's: a plane through a cube is resolved to about
``1/sub`` of the cube's fraction per cell, and these errors average out over the many cut
cells of a sample (the lattice's mean fraction reproduces the union porosity to a few 1e-4 at
``sub = 6``, see the tests).
"""

from __future__ import annotations

import numpy as np

from optiporous.errors import OptiporousError
from optiporous.geometry import _cells, _implicit
from optiporous.geometry.implicit import PoreIndex

__all__ = ["SUB", "cell_fractions", "max_spacing"]

#: Sub-grid points per axis in a cut cell (``SUB^3`` point tests each).
SUB = 6


def max_spacing(pores) -> float:
    """Largest cell edge (m) :func:`cell_fractions` accepts for ``pores``: every bounding
    sphere inflated by the cell's half-diagonal stays below half the periodic cell, so the
    nearest image of a pore is the only one that can reach a cell."""
    rb = np.asarray(pores.bounding_radii, dtype=np.float64)
    room = 0.5 * float(np.min(pores.cell)) - (float(rb.max()) if rb.size else 0.0)
    return 2.0 * room / np.sqrt(3.0) * (1.0 - 1e-9)


def cell_fractions(pores, shape, dx: float, sub: int = SUB, normals: bool = True):
    """Pore fraction and unit surface normal of each cell of a lattice.

    Parameters
    ----------
    pores : PoreSet
    shape : tuple of 3 int
        Cells per axis (x, y, z); cell ``(i, j, m)`` spans ``[i dx, (i + 1) dx) x ...``.
    dx : float
        Cell edge, m.
    sub : int
        Sub-grid points per axis in a cut cell (>= 1).
    normals : bool
        Compute the normals (the fractions alone are ~1.5x faster).

    Returns
    -------
    fraction : (n0, n1, n2) float64
        Fraction of each cell inside the union of the pores (0 or 1 where uncut).
    normal : (n0, n1, n2, 3) float32
        Unit normal of the pore surface in each cut cell (sign arbitrary), zero elsewhere;
        (1, 1, 1, 3) zeros without ``normals``.
    n_cut : int
        Number of cut cells (sub-sampled).
    """
    shape = tuple(int(n) for n in shape)
    if len(shape) != 3 or min(shape) < 1:
        raise OptiporousError(f"shape must be 3 positive integers, but got {shape}")
    if not (np.isfinite(dx) and dx > 0):
        raise OptiporousError(f"dx > 0 must hold, but got dx={dx!r}")
    if isinstance(sub, bool) or int(sub) != sub or sub < 1:
        raise OptiporousError(f"sub must be an integer >= 1, but got {sub!r}")
    if not dx <= max_spacing(pores):
        raise OptiporousError(
            f"the lattice spacing must be at most {max_spacing(pores):.6g} m for these pores "
            f"(the largest pore plus a cell's half-diagonal must stay below half the periodic "
            f"cell), but got {dx:.6g} m; choose a finer solver.resolution or a larger box"
        )
    index = PoreIndex(pores)
    # the hash with bounding spheres inflated by the cube's half-diagonal: the hash cell of a
    # cube's centre lists every pore that can reach the cube
    reach = index.inflated_radii + 0.5 * np.sqrt(3.0) * float(dx)
    offsets, items = _implicit.build_hash(index.centres, reach, index.hash_cell, index.ngrid)
    cell, h, ngrid, _, _, centres, semi, rot, _, amp, shifts, k, ph = index.kernel_args()
    amin = np.ascontiguousarray(semi.min(axis=1)) if semi.size else np.ones(0)
    frac = np.empty(shape, dtype=np.float64)
    normal = np.zeros(shape + (3,) if normals else (1, 1, 1, 3), dtype=np.float32)
    n_cut = _cells.cell_fractions(
        np.asarray(shape, np.int64),
        float(dx),
        int(sub),
        cell,
        h,
        ngrid,
        offsets,
        items,
        centres,
        semi,
        rot,
        np.ascontiguousarray(reach * reach),
        amin,
        amp,
        shifts,
        k,
        ph,
        frac,
        normal,
        bool(normals),
    )
    return frac, normal, int(n_cut)

"""Radiative exchange in the pores as conductances between lattice particles.

Every pore-surface triangle ``i`` (area ``A_i``, emissivity ``eps``) emits ``eps sigma A_i
T_i^4`` with Lambert's cosine law; :func:`optiporous.solver.rays.exchange_factors` traces
``rays_per_element`` rays per triangle and returns the fraction ``F_ij`` absorbed by triangle
``j`` (``model: paper``: at the first hit; ``model: gray``: with probability ``eps`` per hit,
diffusely reflected otherwise — then ``F_ij`` is Gebhart's absorption factor ``B_ij``) and the
fractions absorbed by the black plates.  By reciprocity (``A_i F_ij = A_j F_ji``, gray:
``eps A_i B_ij = eps A_j B_ji``) the net exchange between ``i`` and ``j`` is

.. math::

    Q_{ij} = \\varepsilon \\sigma A_i F_{ij} (T_i^4 - T_j^4)
           \\approx G_{ij} (T_i - T_j), \\qquad G_{ij} = 4 \\sigma \\bar T^3 \\varepsilon A_i F_{ij},

Surface elements
----------------
An element is the pore surface inside one block of ``ELEMENT_CELLS^3`` lattice cells (2^3:
about ``(2 dx)^2`` of surface); it emits ``rays_per_element`` rays, spread over its triangles
in proportion to their areas (systematic sampling, so each element emits exactly that many),
each ray carrying ``A_element / rays_per_element`` of area.  The exchange keeps the resolution
of the lattice — every ray is attributed to the particles under its start and end points —
while the number of rays follows the surface in lattice units, not the triangle count of the
mesh (which can be several times larger: the boolean engine's cuts make small triangles).

Linearisation
-------------
The exchange is linearised at the mean plate temperature ``T̄ = (T_hot + T_cold)/2`` (the exact secant
``sigma (T_i^2 + T_j^2)(T_i + T_j)`` differs by ``(Delta T / 2 T̄)^2``, 3e-4 for the paper's
10 K).  The Monte-Carlo estimate is symmetrised, ``G = (G_ij + G_ji)/2``.  Each triangle
exchanges through the solid particle under it: the lattice particle containing the point half
a spacing behind its centroid (or, if that particle is gas, the nearest solid particle of the
27 around it).  Two parallel faces then exchange ``4 eps sigma T̄^3`` (paper) or ``4 sigma T̄^3
/ (2/eps - 1)`` (gray) per unit area — the validation tests.

References: Modest, *Radiative Heat Transfer* (3rd ed., 2013), ch. 8 (Monte Carlo);
Gebhart, *Heat Transfer* (1961).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from optiporous import fixedmath as fm
from optiporous.solver.conduction import Links
from optiporous.solver.rays import Exchange, PendingExchange, start_exchange_factors

#: Stefan-Boltzmann constant, W/m^2/K^4 (CODATA 2018, exact).
SIGMA = 5.670374419e-8
#: Edge of a surface element's block, in lattice cells.
ELEMENT_CELLS = 2


def element_rays(vertices, faces, dx: float, rays_per_element: int, seed: int):
    """Rays per triangle and the area each triangle's rays represent (m^2).

    Triangles are grouped by the block of ``ELEMENT_CELLS^3`` lattice cells holding their
    centroid; element ``b`` (area ``A_b``) gets exactly ``rays_per_element`` rays, triangle
    ``i`` about ``R A_i / A_b`` of them (systematic sampling along the cumulative area with one
    random offset per element), each worth ``A_b / R``.

    Returns
    -------
    counts : (F,) int64
    area : (F,) float64
        ``counts * A_b / R``; sums to the total area (exactly per element).
    """
    f = np.asarray(faces)
    v = np.asarray(vertices, dtype=np.float64)
    a = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    key = np.floor(v[f].mean(axis=1) / (ELEMENT_CELLS * dx)).astype(np.int64)
    key -= key.min(axis=0) if len(key) else 0
    ext = key.max(axis=0) + 1 if len(key) else np.ones(3, np.int64)
    flat = (key[:, 0] * ext[1] + key[:, 1]) * ext[2] + key[:, 2]  # element id, same order
    order = np.argsort(flat, kind="stable")  # as np.unique on rows
    e, ar = flat[order], a[order]
    start = np.r_[0, np.flatnonzero(np.diff(e)) + 1]
    size = np.diff(np.r_[start, len(e)])
    total = np.add.reduceat(ar, start)
    cum = np.cumsum(ar)
    frac = (cum - np.repeat(cum[start] - ar[start], size)) / np.repeat(total, size)
    frac[start + size - 1] = 1.0  # exact end of every element
    R = int(rays_per_element)
    u = np.repeat(np.random.default_rng(seed).random(len(start)), size)
    hi = np.floor(R * frac + u)
    lo = np.r_[0.0, hi[:-1]]
    lo[start] = 0.0  # floor(u) = 0
    counts = np.empty(len(f), dtype=np.int64)
    counts[order] = (hi - lo).astype(np.int64)
    area = np.empty(len(f))
    area[order] = (hi - lo) * np.repeat(total / R, size)
    return counts, area


def triangle_particles(vertices, faces, normals, solid: np.ndarray, dx: float) -> np.ndarray:
    """Flat lattice index (xyz grid ``solid``) of the solid particle under each triangle.

    ``-1`` where no solid particle lies within one spacing (the triangle then does not
    exchange; never seen on meshes of the same geometry as the lattice).
    """
    shape = np.asarray(solid.shape, dtype=np.int64)
    c = np.ascontiguousarray(vertices[faces].mean(axis=1) - 0.5 * dx * normals)
    return _nearest_solid(
        c, np.ascontiguousarray(solid, dtype=np.bool_).ravel(), shape, float(dx), _OFFSETS
    )


#: the 27 neighbour offsets, (0, 0, 0) first: the common case wins ties
_OFFSETS = np.array(
    [(a, b, d) for a in (0, -1, 1) for b in (0, -1, 1) for d in (0, -1, 1)], dtype=np.int64
)


@njit(cache=True)
def _nearest_solid(c, solid, shape, dx, offs):
    """Per point: the nearest solid lattice centre among the 27 cells around its cell."""
    n = c.shape[0]
    best = np.full(n, -1, np.int64)
    tie = 1e-12 * dx * dx
    for i in range(n):
        b = np.empty(3, np.int64)
        for k in range(3):
            q = int(np.floor(c[i, k] / dx))
            b[k] = min(max(q, 0), shape[k] - 1)
        dist = np.inf
        for o in range(offs.shape[0]):
            j0, j1, j2 = b[0] + offs[o, 0], b[1] + offs[o, 1], b[2] + offs[o, 2]
            if j0 < 0 or j1 < 0 or j2 < 0 or j0 >= shape[0] or j1 >= shape[1] or j2 >= shape[2]:
                continue
            flat = (j0 * shape[1] + j1) * shape[2] + j2
            if not solid[flat]:
                continue
            d0 = (j0 + 0.5) * dx - c[i, 0]
            d1 = (j1 + 0.5) * dx - c[i, 1]
            d2 = (j2 + 0.5) * dx - c[i, 2]
            d = d0 * d0 + d1 * d1 + d2 * d2
            if d < dist - tie:
                best[i] = flat
                dist = d
    return best


def radiative_links(
    ex: Exchange,
    particle_xyz: np.ndarray,
    shape_xyz,
    axis: int,
    emissivity: float,
    t_mean: float,
    area: np.ndarray | None = None,
) -> tuple[Links, dict]:
    """Links (W/K) in the flow frame of :func:`optiporous.solver.conduction.solve`.

    Parameters
    ----------
    ex : Exchange
        Exchange factors of the surface triangles.
    particle_xyz : (F,) int64
        Flat xyz-grid index of the particle of each triangle (-1: none).
    shape_xyz : tuple
        Lattice shape (nx, ny, nz).
    axis : int
        Heat-flow axis; the flow frame is ``np.moveaxis(grid, axis, 0)``.
    emissivity, t_mean : float
        Surface emissivity and linearisation temperature (K).
    area : (F,) float, optional
        Area represented by each triangle's rays (:func:`element_rays`; default its area).
    """
    shape_xyz = tuple(int(s) for s in shape_xyz)
    ff_shape = (shape_xyz[axis],) + tuple(s for a, s in enumerate(shape_xyz) if a != axis)
    ok = particle_xyz >= 0
    ijk = np.unravel_index(np.where(ok, particle_xyz, 0), shape_xyz)
    order = [axis] + [a for a in range(3) if a != axis]
    p_ff = np.ravel_multi_index(tuple(ijk[a] for a in order), ff_shape)
    p_ff = np.where(ok, p_ff, -1)
    area = ex.areas if area is None else np.asarray(area, dtype=np.float64)
    coef = 4.0 * SIGMA * fm.power_int(t_mean, 3) * emissivity * area  # W/K per unit fraction
    p, q, g = _pair_links(ex.src, ex.dst, ex.fraction, p_ff, coef)
    n = int(np.prod(ff_shape))
    hot = np.bincount(p_ff[ok], weights=(coef * ex.to_hot)[ok], minlength=n)
    cold = np.bincount(p_ff[ok], weights=(coef * ex.to_cold)[ok], minlength=n)
    info = {
        "n_triangles": int(len(ex.areas)),
        "n_rays": int(ex.n_rays),
        "rays_per_s": float(ex.rays_per_s),
        "n_backface": int(ex.n_backface),
        "n_lost": int(ex.n_lost),
        "n_unmapped": int((~ok).sum()),
        "rays_s": float(ex.trace_s),
    }
    return Links(p=p, q=q, g=g, hot=hot, cold=cold), info


@njit(cache=True, nogil=True)
def _pair_links(src, dst, fraction, particle, coef):
    """The links ``g = coef[src] fraction / 2`` between the particles of the element pairs
    whose particles exist (``>= 0``) and differ, in the pairs' order."""
    n = 0
    for t in range(src.shape[0]):
        a, b = particle[src[t]], particle[dst[t]]
        n += a >= 0 and b >= 0 and a != b
    p = np.empty(n, np.int64)
    q = np.empty(n, np.int64)
    g = np.empty(n)
    w = 0
    for t in range(src.shape[0]):
        a, b = particle[src[t]], particle[dst[t]]
        if a >= 0 and b >= 0 and a != b:
            p[w] = a
            q[w] = b
            g[w] = 0.5 * coef[src[t]] * fraction[t]
            w += 1
    return p, q, g


def start_trace(
    vertices, faces, box, axis: int, radiation, seed: int, rays=None, scene=None
) -> PendingExchange:
    """Exchange factors of ``faces`` for a ``RadiationConfig`` (``rays``: per triangle;
    ``scene``: their Embree scene, shared by the directions), traced on background threads;
    ``.result()`` gives the :class:`Exchange` (see
    :func:`optiporous.solver.rays.start_exchange_factors`)."""
    return start_exchange_factors(
        vertices,
        faces,
        box,
        axis,
        emissivity=radiation.emissivity,
        model=radiation.model,
        seed=seed,
        rays_per_element=radiation.rays_per_element if rays is None else rays,
        scene=scene,
    )


def rays_per_area(rays_per_element: float, dx: float) -> float:
    """Rays per m^2 of pore surface on the exact surfaces: ``rays_per_element`` per
    ``(ELEMENT_CELLS dx)^2`` of surface."""
    return float(rays_per_element) / (ELEMENT_CELLS * dx) ** 2


def start_implicit_trace(surface, box, axis: int, dx: float, radiation, seed: int):
    """Exchange factors between the lattice cells under the exact pore surfaces
    (:class:`optiporous.geometry.sample.PoreSurfaces`), traced on background threads without
    a mesh (:func:`optiporous.solver.rays.implicit.start_implicit_exchange`)."""
    from optiporous.solver.rays.implicit import start_implicit_exchange

    b = np.asarray(box, dtype=np.float64)
    texture = None
    if surface.texture_amplitude > 0:
        k, ph = surface.texture_modes
        texture = (
            surface.texture_amplitude,
            surface.texture_shifts,
            k,
            ph,
            surface.texture_correlation,
        )
    return start_implicit_exchange(
        surface.centres,
        surface.semi_axes,
        surface.rotations,
        surface.void,
        b,
        axis,
        dx,
        np.rint(b / dx).astype(np.int64),
        emissivity=radiation.emissivity,
        model=radiation.model,
        rays_per_area=rays_per_area(radiation.rays_per_element, dx),
        seed=seed,
        texture=texture,
    )


def cell_particles(cells: np.ndarray, solid: np.ndarray, dx: float) -> np.ndarray:
    """Flat xyz index of the solid particle of each lattice cell: the cell's own where it is
    solid, else the nearest solid one of the 27 around it (``-1``: none)."""
    shape = np.asarray(solid.shape, dtype=np.int64)
    ijk = np.stack(np.unravel_index(np.asarray(cells, dtype=np.int64), solid.shape), axis=1)
    c = np.ascontiguousarray((ijk + 0.5) * dx)
    return _nearest_solid(
        c, np.ascontiguousarray(solid, dtype=np.bool_).ravel(), shape, float(dx), _OFFSETS
    )


def trace(vertices, faces, box, axis: int, radiation, seed: int, rays=None) -> Exchange:
    """Exchange factors of ``faces`` for a ``RadiationConfig`` (``rays``: per triangle)."""
    return start_trace(vertices, faces, box, axis, radiation, seed, rays).result()

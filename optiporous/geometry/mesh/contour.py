"""Watertight mesh of a PoreSet from its implicit field by marching cubes (engine ``contour``).

Field
-----
On the nodes ``x_ijk = (i, j, k) * spacing`` of a grid spanning the sample box ``[0, box]``
(``spacing = box / n`` per axis, ``n = ceil(box / edge_length)``), the offset factor of
:func:`optiporous.geometry._implicit.offset_grid`,

.. math::  f(x) = \\min_i \\rho_i(x) / (1 + A n_i(x)),

(``rho_i`` the ellipsoidal radius of ``x`` in pore ``i``, ``A n_i`` its texture, periodic
images included) is the implicit test's own arithmetic: ``f < 1`` is "inside a pore".  The
material field is ``s = f - 1`` for a foam (``phase: void``, material outside the pores) and
``s = 1 - f`` for a packed bed (``phase: solid``); the surface is ``s = c`` with ``c ~ 0``.
``f`` is capped at ``1 + cap`` far from every pore (only the cells next to the surface use it).

Mesh
----
Lewiner et al.'s marching cubes (scikit-image; topologically consistent case tables, so the
surface is closed and 2-manifold; Lewiner, Lopes, Vieira & Tavares, J. Graphics Tools 8, 2003)
on the node values, padded by one layer of strongly negative values outside the box.  The
padding closes the surface at the box faces: every vertex on an edge from the padding to a face
node lies within ``1e-3 spacing`` of the face and is put exactly on it, so the faces of the box
are planar and the pore/face edges are the pore sections of the face.  The strip of
``spacing / 2`` triangles along each edge of the box then collapses (coincident vertices fused,
empty triangles dropped).  Node values within ``1e-3`` of ``c`` are moved to ``c +- 1e-3``
(about ``1e-3`` pore radii), so no vertex falls on a node.  The result is checked to be closed
and consistently wound (every directed edge once, its reverse once).

Volume
------
Flat triangles between surface vertices cut the sharp ridges where pores intersect (the struts
of a foam) and inscribe the curved walls: the level ``c = 0`` gives a foam too porous by
O(spacing^2), several per cent at 5 nodes per pore diameter (the measured figures are in
``benchmarks/README.md``, section Geometry).  The level is therefore calibrated: ``c`` is found by
secant steps and regula falsi (:func:`_calibrate`) so that the enclosed volume equals the
material volume of the implicit field
(:func:`material_field`: the exact material length along every grid line parallel to z, cut
at the roots of ``f`` between the nodes, and between nodes inside two different pores also at
a thin strut or gap found by a golden-section search; integrated over x and y by the
trapezoidal rule), within ``VOLUME_TOL`` of the box (and 2e-3 of the smaller phase).  The
trapezoid over x, y depends on where the pores sit on the grid: a few per cent for one sphere
at 5 nodes per radius, depending on whether it is centred on a node, less for a node-aligned
regular lattice; many pores at random positions average it out (figures in
``benchmarks/README.md``).  Not searched: walls between a pore and its own periodic image.
The shift is a uniform offset of the surface well below the spacing, like the volume
correction of the inscribed polyhedra of the ``boolean`` engine.
Sharp pore-pore edges are rounded at the scale of the spacing and pores smaller than about two
spacings are lost; where their exact shape matters use ``engine: boolean``.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from optiporous.errors import OptiporousError
from optiporous.geometry.mesh.meshops import (
    closed_oriented,
    face_areas,
    fuse_map,
    remove_flaps,
    signed_volume,
)
from optiporous.geometry.pores import PoreSet

#: Value of the padding layer outside the box (field units; the field lies in [-1, cap]).
_PAD = -1e3
#: Smallest distance of a node value from the level (field units, ~ pore radii): keeps every
#: vertex >= ~5e-4 spacings from the nodes, above the float32 resolution of scikit-image's
#: vertex coordinates up to 8,000 cells per axis.
_GAP = 1e-3
#: Volume tolerance of the level calibration, as a fraction of the box volume (half the
#: +-1e-3 to which the implicit porosity is reported), and 2e-3 of the smaller phase.
VOLUME_TOL = 5e-4
_MAX_PASSES = 5


def grid_for(box: np.ndarray, edge_length: float) -> tuple[np.ndarray, np.ndarray]:
    """Cells per axis ``n = ceil(box / edge_length)`` (>= 2) and the node spacing ``box / n``."""
    n = np.maximum(2, np.ceil(box / edge_length * (1.0 - 1e-9)).astype(np.int64))
    return n, box / n


def _cap(pores: PoreSet, spacing: float) -> float:
    """Largest offset factor evaluated: 1.5 spacings beyond the median pore (>= 1.25, <= 2),
    reduced so the scaled pores stay below half the periodic cell."""
    a = np.asarray(pores.semi_axes, float)
    med = float(np.median(a.min(axis=1)))
    cap = 1.0 + min(1.0, max(0.25, 1.5 * spacing / med))
    rb = float(np.max(pores.bounding_radii))
    # (pores within 0.2 % of half the cell: the field is capped just above the surface)
    return max(min(cap, 0.499 * float(np.min(pores.cell)) / rb), 1.0 + 1e-6)


def _index_args(pores: PoreSet, spacing: float):
    from optiporous.geometry.implicit import PoreIndex

    cap = _cap(pores, spacing)
    semi0 = np.ascontiguousarray(pores.semi_axes, dtype=np.float64)
    return cap, semi0, PoreIndex(replace(pores, semi_axes=semi0 * cap)).kernel_args()


def material_field(pores: PoreSet, n: np.ndarray, spacing: np.ndarray):
    """Padded float32 array (n + 3 per axis) of the material field ``s`` on the nodes (the
    padding set to ``_PAD``, see the module docstring) and the material volume of the implicit
    field in the box (m^3): the exact material length along every grid line parallel to z
    (:func:`optiporous.geometry._implicit.material_grid`), integrated over x and y by the
    trapezoidal rule."""
    from optiporous.geometry import _implicit

    s = np.full(tuple(int(k) + 3 for k in n), _PAD, np.float32)
    inner = s[1:-1, 1:-1, 1:-1]
    if pores.n == 0:
        inner[...] = 1.0 if pores.phase == "void" else -1.0
        lengths = np.full(inner.shape[:2], float(inner[0, 0, 0] > 0) * float(n[2] * spacing[2]))
    else:
        cap, semi0, args = _index_args(pores, float(spacing.max()))
        lengths = _implicit.material_grid(
            np.ascontiguousarray(spacing, np.float64),
            inner,
            1.0 if pores.phase == "void" else -1.0,
            cap,
            semi0,
            *args,
        )
    wx, wy = np.ones(lengths.shape[0]), np.ones(lengths.shape[1])
    wx[0] = wx[-1] = wy[0] = wy[-1] = 0.5
    return s, float((wx[:, None] * lengths * wy[None, :]).sum()) * float(spacing[0] * spacing[1])


def _level_view(s: np.ndarray, c: float) -> np.ndarray:
    """Node values moved at least ``_GAP`` away from the level ``c`` (a copy)."""
    t = s.copy()
    near = np.abs(t - c) < _GAP
    t[near] = np.where(t[near] >= c, c + _GAP, c - _GAP)
    return t


def _march(s: np.ndarray, c: float, spacing: np.ndarray, box: np.ndarray):
    """Vertices (float64, exactly on the box faces where they came from the padding or lie in
    a face's node plane) and outward-wound faces of the level ``c``."""
    from skimage.measure import marching_cubes

    # in node units (float32 from scikit-image), scaled afterwards: a vertex in a face's node
    # plane has exactly the face's index, which ``index * spacing`` would miss by an ulp
    v, f, _, _ = marching_cubes(
        _level_view(s, c), level=c, gradient_direction="ascent", allow_degenerate=True
    )
    idx = v.astype(np.float64)
    idx -= 1.0  # the padding layer is at index -1
    n = np.asarray(s.shape) - 3  # cells per axis
    np.clip(idx, 0.0, n, out=idx)
    v = idx * spacing
    for k in range(3):
        v[idx[:, k] == n[k], k] = box[k]
    v += 0.0  # -0.0 -> 0.0 (exact keys below)
    # 'ascent' winds the faces around increasing values, i.e. with normals towards lower
    # values: into the padding, out of the material
    return v, np.ascontiguousarray(f, dtype=np.int64)


def _fuse(v: np.ndarray, f: np.ndarray, box: np.ndarray):
    """Fuse coincident vertices, drop the triangles that became empty and the flaps, remove
    unused vertices.  Only vertices on the box faces can coincide (put there from the padding;
    elsewhere no vertex is within ``_GAP`` of a node), so only they are compared, exactly."""
    on = np.nonzero(((v == 0.0) | (v == box)).any(axis=1))[0]
    sub = fuse_map(np.ascontiguousarray(v[on]).view(np.int64))
    if sub is not None:
        rep = np.arange(len(v))
        rep[on] = on[sub]
        absorbed = np.zeros(len(v), dtype=bool)
        absorbed[rep[rep != np.arange(len(v))]] = True
        f = rep[f]
        f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]
        f = remove_flaps(f, absorbed)
    used = np.zeros(len(v), dtype=bool)
    used[f] = True
    new = np.cumsum(used) - 1
    return np.ascontiguousarray(v[used]), np.ascontiguousarray(new[f])


def _calibrate(s, spacing, box, target, tol, c, c_min, c_max, a_s, say, t0):
    """Marching-cubes passes at levels chosen so that the enclosed volume ``V(c)`` (decreasing
    in ``c``; the whole box for ``c < min s``) reaches ``target`` within ``tol``: secant steps,
    regula falsi (Illinois) once the target is bracketed, levels kept in ``[c_min, c_max]``.
    Returns the best pass (level, volume, vertices, faces) and the number of passes."""
    vbox = float(np.prod(box))
    tries: list = []
    best = None
    for it in range(_MAX_PASSES):
        v, f = _march(s, c, spacing, box)
        vol = signed_volume(v, f)
        say(
            f"marching cubes pass {it + 1} at level {c:+.5f}: {len(f):,} triangles, material "
            f"fraction {vol / vbox:.4f} (target {target / vbox:.4f}, "
            f"{time.perf_counter() - t0:.1f} s)"
        )
        if best is None or abs(vol - target) < abs(best[1] - target):
            best = (c, vol, v, f)
        tries.append((c, vol))
        if abs(vol - target) <= tol:
            break
        above = [t for t in tries if t[1] > target]  # level too low
        below = [t for t in tries if t[1] < target]  # level too high
        if above and below:
            (ca, va), (cb, vb) = max(above), min(below)
            w = (va - target) / (va - vb)
            # Illinois: the end that stayed put twice is pulled halfway in
            if len(tries) >= 3 and (tries[-1][1] > target) == (tries[-2][1] > target):
                w = 0.5 * (w + 0.5)
            c_new = ca + w * (cb - ca)
        elif len(tries) == 1 or tries[-1][1] == tries[-2][1]:
            # dV/dc ~ -S a (the surface moves by ~ a dc), steeper where the ridges are cut:
            # a first step with 1.5x that slope stays short of the target (benchmarks/README.md),
            # and the secant takes over
            slope = -1.5 * max(float(face_areas(v, f).sum()), 1e-30) * a_s
            c_new = c - (vol - target) / slope
        else:
            (c0, v0), (c1, v1) = tries[-2], tries[-1]
            c_new = c1 - (v1 - target) * (c1 - c0) / (v1 - v0)
        c_new = float(np.clip(c_new, c_min, c_max))
        if not np.isfinite(c_new) or c_new == c:
            break
        c = c_new
    return best, len(tries)


def contour_arrays(pores: PoreSet, edge_length: float, progress=None):
    """Vertices (V, 3) float64 in m, faces (F, 3) int64 (outward) and an info dict.

    See the module docstring.  ``edge_length`` is the node spacing (the triangles' mean edge
    is about 0.9 of it).
    """
    say = progress or (lambda msg: None)
    box = np.asarray(pores.box, float)
    n, spacing = grid_for(box, edge_length)
    t0 = time.perf_counter()
    s, target = material_field(pores, n, spacing)
    vbox = float(np.prod(box))
    say(
        f"implicit field on {int(np.prod(n + 1)):,} nodes ({n[0]} x {n[1]} x {n[2]} cells of "
        f"{spacing.max() * 1e6:.3g} um): material fraction {target / vbox:.4f} "
        f"({time.perf_counter() - t0:.1f} s)"
    )
    if target <= 0.0:
        why = (
            "every point of the box lies inside a pore"
            if pores.phase == "void"
            else "no pore reaches into the box"
        )
        raise OptiporousError(
            f"mesh: the material phase in the sample box is empty ({why}, "
            f"or all of it is thinner than the {spacing.max():.3g} m node "
            "spacing: try a smaller mesh.edge_length or mesh.engine: boolean)"
        )
    # interior values lie in [-1, cap - 1]: the level must leave some node above it (a grid
    # whose every node is in the other phase still meshes the material around its top nodes)
    lo, hi = float(s[1:-1, 1:-1, 1:-1].min()), float(s[1:-1, 1:-1, 1:-1].max())
    c_max = hi - 2 * _GAP
    tol = VOLUME_TOL * min(vbox, 4.0 * min(target, vbox - target))
    (c, vol, v, f), passes = _calibrate(
        s,
        spacing,
        box,
        target,
        tol,
        min(max(0.0, lo - 2 * _GAP), c_max),
        lo - 2 * _GAP,
        c_max,
        _surface_radius(pores),
        say,
        t0,
    )
    calibrated = abs(vol - target) <= tol
    if not calibrated:
        say(
            f"contour mesh: the level calibration stopped {abs(vol - target) / vbox:.1e} of the "
            f"box from the target after {passes} passes (tolerance {tol / vbox:.1e})"
        )
    del s
    v, f = _fuse(v, f, box)
    if not closed_oriented(f, len(v)):
        raise OptiporousError(
            "mesh: marching cubes gave a surface that is not closed and "
            "consistently wound (a bug; use mesh.engine: boolean)"
        )
    vol = signed_volume(v, f)
    info = {
        "engine": "contour",
        "edge_length_m": float(edge_length),
        "grid_cells": [int(k) for k in n],
        "grid_spacing_m": [float(x) for x in spacing],
        "level": float(c),
        "passes": passes,
        "calibrated": bool(calibrated),
        "target_volume_m3": float(target),
        "n_pores": int(pores.n),
    }
    say(
        f"contour mesh: level {c:+.5f} after {passes} passes, volume error "
        f"{(vol - target) / vbox:+.1e} of the box ({time.perf_counter() - t0:.1f} s)"
    )
    return v, f, info


def _surface_radius(pores: PoreSet) -> float:
    """Area-weighted mean semi-axis ``sum a^3 / sum a^2`` (how far the surface moves per unit
    change of the field's level)."""
    if pores.n == 0:
        return 1.0
    a = np.cbrt(np.prod(np.asarray(pores.semi_axes, float), axis=1))
    return float((a**3).sum() / (a**2).sum())

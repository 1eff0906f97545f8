"""Numba kernels on triangle meshes given as plain arrays (vertices (V, 3) float64, faces
(F, 3) int64).  Private to :mod:`optiporous.geometry.mesh`: no checks; the public wrappers
are in :mod:`.meshops` (the export calls :func:`stl_records` itself).

They replace numpy expressions whose temporaries grow with the mesh (a 55 M-triangle mesh:
``v[f]`` alone is 4 GB; the sort of all directed edges 1.3 GB per array).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def signed_volume(v, f):
    """Enclosed volume ``sum det(a, b, c) / 6`` (positive for outward winding)."""
    total = 0.0
    for t in range(f.shape[0]):
        a, b, c = f[t, 0], f[t, 1], f[t, 2]
        total += (
            v[a, 0] * (v[b, 1] * v[c, 2] - v[b, 2] * v[c, 1])
            + v[a, 1] * (v[b, 2] * v[c, 0] - v[b, 0] * v[c, 2])
            + v[a, 2] * (v[b, 0] * v[c, 1] - v[b, 1] * v[c, 0])
        )
    return total / 6.0


@njit(cache=True, inline="always")
def _normal(v, f, t):
    """``(b - a) x (c - a)`` of triangle ``t``: twice its area along its unit normal."""
    a, b, c = f[t, 0], f[t, 1], f[t, 2]
    ux, uy, uz = v[b, 0] - v[a, 0], v[b, 1] - v[a, 1], v[b, 2] - v[a, 2]
    wx, wy, wz = v[c, 0] - v[a, 0], v[c, 1] - v[a, 1], v[c, 2] - v[a, 2]
    return uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx


@njit(cache=True)
def face_areas(v, f):
    """Area of every triangle, (F,)."""
    out = np.empty(f.shape[0])
    for t in range(f.shape[0]):
        nx, ny, nz = _normal(v, f, t)
        out[t] = 0.5 * np.sqrt(nx * nx + ny * ny + nz * nz)
    return out


@njit(cache=True)
def closed_oriented(f, nv):
    """Every directed edge ``a -> b`` of the triangles occurs exactly once and its reverse
    ``b -> a`` exactly once: closed (watertight) and consistently wound.  The outgoing edges are
    bucketed per vertex (CSR); a vertex has ~6, so the searches are short."""
    nf = f.shape[0]
    start = np.zeros(nv + 1, np.int64)
    for t in range(nf):
        for k in range(3):
            start[f[t, k] + 1] += 1
    for i in range(nv):
        start[i + 1] += start[i]
    fill = start[:-1].copy()
    dest = np.empty(3 * nf, np.int64)
    for t in range(nf):
        for k in range(3):
            a = f[t, k]
            dest[fill[a]] = f[t, (k + 1) % 3]
            fill[a] += 1
    for a in range(nv):
        for e in range(start[a], start[a + 1]):
            b = dest[e]
            if b == a:
                return False
            for e2 in range(e + 1, start[a + 1]):  # a -> b once
                if dest[e2] == b:
                    return False
            back = 0
            for e2 in range(start[b], start[b + 1]):  # b -> a once
                if dest[e2] == a:
                    back += 1
            if back != 1:
                return False
    return True


@njit(cache=True)
def stl_records(v, f, lo, hi, out):
    """The 12 floats of the binary STL records of faces [lo, hi) into ``out`` (hi - lo, 12):
    the unit normal (0 for a degenerate triangle), then the three vertices."""
    for t in range(lo, hi):
        nx, ny, nz = _normal(v, f, t)
        ln = np.sqrt(nx * nx + ny * ny + nz * nz)
        if ln > 0.0:
            nx, ny, nz = nx / ln, ny / ln, nz / ln
        r = t - lo
        out[r, 0], out[r, 1], out[r, 2] = nx, ny, nz
        for k in range(3):
            p = f[t, k]
            out[r, 3 + 3 * k] = v[p, 0]
            out[r, 4 + 3 * k] = v[p, 1]
            out[r, 5 + 3 * k] = v[p, 2]


@njit(cache=True)
def face_normals(v, f):
    """Unit normal of every triangle (F, 3) (0 for a degenerate triangle)."""
    out = np.zeros((f.shape[0], 3))
    for t in range(f.shape[0]):
        nx, ny, nz = _normal(v, f, t)
        ln = np.sqrt(nx * nx + ny * ny + nz * nz)
        if ln > 0.0:
            out[t, 0], out[t, 1], out[t, 2] = nx / ln, ny / ln, nz / ln
    return out

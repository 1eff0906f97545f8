"""Per-pore tessellation of a PoreSet and its periodic images (the ``boolean`` engine's input).

Every pore, and every periodic image of it (w.r.t. ``pores.cell``) that reaches into the
sample box, is tessellated as a geodesic sphere whose frequency gives edges of about
``edge_length`` on the pore, mapped to the ellipsoid, volume-corrected, textured, rotated and
translated (:func:`pore_mesh`, :class:`PoreImages`).

Volume
------
An inscribed polyhedron is smaller than its sphere (2.2 % at 512 triangles).  The unit
geodesic template is scaled by ``(4/3 pi / V_template)^(1/3)`` so the untextured polyhedral
pore has exactly the ellipsoid's volume ``4/3 pi a b c``; the texture then displaces every
vertex radially, ``x -> x (1 + A n(x/|x|))``, the same field as the implicit test.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from optiporous.errors import OptiporousError
from optiporous.geometry.pores import PoreSet
from optiporous.texture import texture_modes, texture_values

__all__ = [
    "MAX_FREQUENCY",
    "MIN_FREQUENCY",
    "PoreImages",
    "Texture",
    "check_edge_length",
    "default_edge_length",
    "frequency_for",
    "image_bounds",
    "periodic_images",
    "pore_mesh",
]

#: Geodesic frequency bounds: 2 -> 80 triangles (icosphere level 1), 64 -> 81,920 triangles.
MIN_FREQUENCY = 2
MAX_FREQUENCY = 64
#: Chord length of an icosahedron's edge on the unit sphere.
_ICOSA_EDGE = 4.0 / math.sqrt(10.0 + 2.0 * math.sqrt(5.0))


# --------------------------------------------------------------------------------------------
# per-pore tessellation
# --------------------------------------------------------------------------------------------
def _icosahedron():
    p = (1.0 + math.sqrt(5.0)) / 2.0
    v = np.array(
        [
            [-1, p, 0],
            [1, p, 0],
            [-1, -p, 0],
            [1, -p, 0],
            [0, -1, p],
            [0, 1, p],
            [0, -1, -p],
            [0, 1, -p],
            [p, 0, -1],
            [p, 0, 1],
            [-p, 0, -1],
            [-p, 0, 1],
        ],
        dtype=float,
    )
    v /= np.linalg.norm(v, axis=1)[:, None]
    f = np.array(
        [
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ],
        dtype=np.int64,
    )
    return v, f


@cache
def _geodesic(freq: int):
    """Unit geodesic sphere of frequency ``freq`` (20 freq^2 outward-oriented triangles).

    Returns (vertices scaled so the polyhedron's volume is exactly 4/3 pi, faces); both are
    read-only and cached.
    """
    v0, f0 = _icosahedron()
    n = int(freq)
    # barycentric lattice of one face: points (i, j), i + j <= n
    ij = [(i, j) for i in range(n + 1) for j in range(n + 1 - i)]
    index = {p: q for q, p in enumerate(ij)}
    ij = np.array(ij, dtype=float)
    tris = []
    for i in range(n):
        for j in range(n - i):
            tris.append((index[(i, j)], index[(i + 1, j)], index[(i, j + 1)]))
            if i + j <= n - 2:
                tris.append((index[(i + 1, j)], index[(i + 1, j + 1)], index[(i, j + 1)]))
    tris = np.array(tris, dtype=np.int64)
    a, b, c = v0[f0[:, 0]], v0[f0[:, 1]], v0[f0[:, 2]]  # (20, 3)
    s = ij[:, 0:1] / n
    t = ij[:, 1:2] / n
    pts = a[:, None, :] + s[None] * (b - a)[:, None, :] + t[None] * (c - a)[:, None, :]
    pts = pts.reshape(-1, 3)
    pts /= np.linalg.norm(pts, axis=1)[:, None]
    faces = (tris[None, :, :] + (np.arange(20) * len(ij))[:, None, None]).reshape(-1, 3)
    # merge the copies of the vertices on shared icosahedron edges
    key = np.round(pts * 1e9).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    verts = pts[first]
    faces = inverse.reshape(-1)[faces]
    vol = _volume(verts, faces)
    verts = verts * (4.0 / 3.0 * math.pi / vol) ** (1.0 / 3.0)
    verts.setflags(write=False)
    faces.setflags(write=False)
    return verts, faces


def _volume(v, f):
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def frequency_for(radius: float, edge_length: float) -> int:
    """Geodesic frequency whose edges are about ``edge_length`` on a sphere of ``radius``."""
    n = math.ceil(_ICOSA_EDGE * float(radius) / float(edge_length) - 1e-9)
    return int(min(MAX_FREQUENCY, max(MIN_FREQUENCY, n)))


def check_edge_length(edge_length) -> float:
    """``edge_length`` (m) as a positive finite float; OptiporousError otherwise."""
    try:
        e = float(edge_length)
    except (TypeError, ValueError):
        raise OptiporousError(
            f"mesh.edge_length must be a positive number in m, but got {edge_length!r}"
        ) from None
    if not (e > 0.0 and math.isfinite(e)):
        raise OptiporousError(f"mesh.edge_length must be a positive number in m, but got {e}")
    return e


class Texture:
    """The texture field of a PoreSet (None-safe): :meth:`displace` moves the vertices of a
    pore, in its local frame (V, 3) in m, radially by ``1 + A n(x/|x|)``."""

    def __init__(self, pores: PoreSet):
        self.amplitude = float(pores.texture_amplitude)
        if self.amplitude > 0.0:
            self.k, self.ph = texture_modes(pores.texture_correlation, pores.texture_seed)
        self.shift = np.asarray(pores.texture_shift, dtype=float)

    def displace(self, local: np.ndarray, i: int) -> np.ndarray:
        if self.amplitude <= 0.0:
            return local
        u = local / np.linalg.norm(local, axis=1)[:, None]
        n = texture_values(
            np.ascontiguousarray(u), np.ascontiguousarray(self.shift[i]), self.k, self.ph
        )
        return local * (1.0 + self.amplitude * n)[:, None]


def _pore_local(pores: PoreSet, i: int, edge_length: float, texture: Texture):
    ax = np.asarray(pores.semi_axes[i], dtype=float)
    tv, tf = _geodesic(frequency_for(ax.max(), edge_length))
    local = texture.displace(tv * ax, i)
    return local, tf


def pore_mesh(pores: PoreSet, i: int, edge_length: float):
    """Triangle mesh of pore ``i`` in the global frame.

    A geodesic sphere with edges of about ``edge_length`` on the pore's longest semi-axis
    (frequency between :data:`MIN_FREQUENCY` and :data:`MAX_FREQUENCY`), scaled so that the
    smooth polyhedron has the ellipsoid's exact volume 4/3 pi a b c, mapped to the semi-axes,
    displaced by the texture, rotated by ``rotations[i]`` and moved to ``centres[i]``.

    Returns
    -------
    vertices : ndarray (V, 3) float64
    faces : ndarray (F, 3) int64, outward (counter-clockwise) oriented
    """
    e = check_edge_length(edge_length)
    if not 0 <= int(i) < pores.n:
        raise OptiporousError(f"pore index {i} out of range for {pores.n} pores")
    local, faces = _pore_local(pores, int(i), e, Texture(pores))
    rot = np.asarray(pores.rotations[i], dtype=float)
    # local @ rot.T term by term: BLAS's FMA kernels would round differently on other CPUs
    verts = local[:, 0:1] * rot[:, 0] + local[:, 1:2] * rot[:, 1] + local[:, 2:3] * rot[:, 2]
    verts += np.asarray(pores.centres[i], dtype=float)
    return verts, np.array(faces)


def _template_radius(freq: int) -> float:
    """Largest vertex radius of the volume-corrected unit template (> 1)."""
    return float(np.linalg.norm(_geodesic(freq)[0], axis=1).max())


def default_edge_length(pores: PoreSet) -> float:
    """Default target edge length: a fifth of the median equivalent pore diameter."""
    if pores.n == 0:
        return float(np.min(pores.box)) / 10.0
    return float(np.median(pores.equivalent_diameters())) / 5.0


# --------------------------------------------------------------------------------------------
# periodic images, per-image meshes, colouring
# --------------------------------------------------------------------------------------------
def image_bounds(pores: PoreSet, edge_length: float) -> tuple[np.ndarray, np.ndarray]:
    """Per pore: the geodesic frequency (N,) int64 and a conservative bounding radius (N,) in
    m of its textured polyhedron."""
    amax = np.asarray(pores.semi_axes, float).max(axis=1)
    freq = np.array([frequency_for(a, edge_length) for a in amax], dtype=np.int64)
    fac = {int(q): _template_radius(int(q)) for q in np.unique(freq)}
    f = np.array([fac[int(q)] for q in freq]) if len(freq) else np.zeros(0)
    return freq, amax * f * (1.0 + 3.0 * float(pores.texture_amplitude)) * (1.0 + 1e-9)


def periodic_images(pores: PoreSet, radii=None, lo=None, hi=None):
    """Pores and periodic images (w.r.t. ``pores.cell``) whose bounding sphere meets [lo, hi].

    ``radii`` defaults to ``pores.bounding_radii``; the region to the sample box.
    Returns (pore index (M,), image centre (M, 3)).
    """
    lo = np.zeros(3) if lo is None else np.asarray(lo, float)
    hi = np.asarray(pores.box, float) if hi is None else np.asarray(hi, float)
    cell = np.asarray(pores.cell, float)
    c = np.asarray(pores.centres, float)
    r = np.asarray(pores.bounding_radii if radii is None else radii, float)
    if len(c) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
    # image shifts k with c + k cell within [lo - r, hi + r] on every axis
    kmin = np.floor((lo - r.max() - c.max(axis=0)) / cell).astype(int)
    kmax = np.ceil((hi + r.max() - c.min(axis=0)) / cell).astype(int)
    idx, cen = [], []
    for kx in range(kmin[0], kmax[0] + 1):
        for ky in range(kmin[1], kmax[1] + 1):
            for kz in range(kmin[2], kmax[2] + 1):
                cc = c + cell * np.array([kx, ky, kz], dtype=float)
                d = np.clip(cc, lo, hi) - cc
                w = np.nonzero(np.einsum("ij,ij->i", d, d) < r * r)[0]
                if len(w):
                    idx.append(w)
                    cen.append(cc[w])
    if not idx:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
    return np.concatenate(idx), np.concatenate(cen)


class PoreImages:
    """Triangle meshes of a set of pore images, stored per tessellation frequency.

    ``idx`` (M,) are the pores of the images, ``cen`` (M, 3) their centres in m (from
    :func:`periodic_images`), ``freq`` (N,) the frequency per pore (:func:`image_bounds`).
    ``radius`` (M,) holds the actual bounding radius of each image's mesh, ``n_tri`` (M,) its
    triangles; :meth:`mesh` composes a subset into one manifold3d ``Mesh64``.
    """

    def __init__(self, pores: PoreSet, idx, cen, freq, texture: Texture):
        self.n = len(idx)
        self.blocks = []  # (image ids, vertices (m, V, 3), faces (F, 3))
        self.radius = np.zeros(self.n)  # actual bounding radius of each image's mesh
        self.n_tri = np.zeros(self.n, dtype=np.int64)
        fq = freq[idx]
        for q in np.unique(fq):
            sel = np.nonzero(fq == q)[0]
            tv, tf = _geodesic(int(q))
            pid = idx[sel]
            loc = tv[None, :, :] * np.asarray(pores.semi_axes, float)[pid][:, None, :]
            if texture.amplitude > 0.0:
                for j, i in enumerate(pid):
                    loc[j] = texture.displace(loc[j], int(i))
            self.radius[sel] = np.sqrt(np.einsum("mvk,mvk->mv", loc, loc).max(axis=1))
            rot = np.asarray(pores.rotations, float)[pid]
            glob = np.einsum("mvk,mjk->mvj", loc, rot) + cen[sel][:, None, :]
            self.blocks.append((sel, glob, tf))
            self.n_tri[sel] = len(tf)

    def mesh(self, members: np.ndarray):
        """One Mesh64 holding the images ``members`` (disjoint closed components)."""
        mask = np.zeros(self.n, dtype=bool)
        mask[members] = True
        vs, fs, off = [], [], 0
        for sel, glob, tf in self.blocks:
            pick = np.nonzero(mask[sel])[0]
            if len(pick) == 0:
                continue
            nv = glob.shape[1]
            vs.append(glob[pick].reshape(-1, 3))
            fs.append(
                (tf[None, :, :] + (off + nv * np.arange(len(pick)))[:, None, None]).reshape(-1, 3)
            )
            off += nv * len(pick)
        import manifold3d as m3

        return m3.Mesh64(
            np.ascontiguousarray(np.concatenate(vs), dtype=np.float64),
            np.ascontiguousarray(np.concatenate(fs), dtype=np.uint64),
        )

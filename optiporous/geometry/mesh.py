"""Watertight triangle mesh of a PoreSet (manifold3d) and its export (trimesh).

Route
-----
Every pore, and every periodic image of it (w.r.t. ``pores.cell``) that reaches into the
sample box, is tessellated as a geodesic sphere whose frequency gives edges of about
``edge_length`` on the pore, mapped to the ellipsoid, volume-corrected, textured, rotated and
translated (:func:`pore_mesh`).  Then

* ``phase == "void"`` (foam): ``box - union(pores)``;
* ``phase == "solid"`` (packed bed): ``union(pores) & box``.

A boolean's cost in manifold3d grows with the number of solids more than with their
triangles (a batch union of 10,000 spheres x 180 triangles plus the cut: 108 s here), so the
pore images are first coloured (greedy colouring of the overlap graph of their bounding
spheres): the images of one colour are disjoint, so each colour becomes ONE manifold with many
components without any boolean.  Overlapping random packings need only a few colours (4 for the
10,000-pore benchmark, in practice two large groups and a few stragglers).  The groups are then
combined with K - 1 booleans, smallest group first:

* void: ``((box - G1) - G2) - ...``  (10,000 pores: 26 s, against 38 s for a batch union of the
  groups then the cut);
* solid: ``(G1 & box) + (G2 & box) + ...``  (2,000 pores: 3.5 s, against 7.1 s for a batch
  union of the groups then the cut).

manifold3d returns an oriented closed 2-manifold; its status is checked.

Volume
------
An inscribed polyhedron is smaller than its sphere (2.2 % at 512 triangles).  The unit
geodesic template is scaled by ``(4/3 pi / V_template)^(1/3)`` so the untextured polyhedral
pore has exactly the ellipsoid's volume ``4/3 pi a b c``; the texture then displaces every
vertex radially, ``x -> x (1 + A n(x/|x|))``, the same field as the implicit test.

Export
------
Binary STL and PLY store float32, and trimesh fuses on load the vertices closer than 1e-8 (an
absolute tolerance: 10 nm in metres), while boolean meshes have edges down to 1e-10 m: a plain
export reloads with fused vertices and open edges.  :func:`export_mesh` rounds the vertices to
float32 and fuses beforehand exactly the vertices trimesh would fuse, checks the result is
still watertight and consistently wound, and writes atomically (temporary file in the same
folder, then rename).  Volume change on a round trip: ~1e-8 relative.
"""
from __future__ import annotations

import math
import time
import zipfile
from functools import lru_cache
from pathlib import Path

import numpy as np

from optiporous.errors import OptiporousError
from optiporous.geometry import _meshops
from optiporous.geometry.meshops import (closed_oriented, fuse_map, merge_keys, on_box_faces,
                                         remove_flaps, signed_volume)
from optiporous.geometry._texture import texture_modes, texture_values
from optiporous.geometry.pores import PoreSet

#: Geodesic frequency bounds: 2 -> 80 triangles (icosphere level 1), 64 -> 81,920 triangles.
MIN_FREQUENCY = 2
MAX_FREQUENCY = 64
#: Chord length of an icosahedron's edge on the unit sphere.
_ICOSA_EDGE = 4.0 / math.sqrt(10.0 + 2.0 * math.sqrt(5.0))
#: Formats written by :func:`export_mesh`.
EXPORT_FORMATS = (".stl", ".ply", ".obj", ".3mf")


# --------------------------------------------------------------------------------------------
# per-pore tessellation
# --------------------------------------------------------------------------------------------
def _icosahedron():
    p = (1.0 + math.sqrt(5.0)) / 2.0
    v = np.array([[-1, p, 0], [1, p, 0], [-1, -p, 0], [1, -p, 0],
                  [0, -1, p], [0, 1, p], [0, -1, -p], [0, 1, -p],
                  [p, 0, -1], [p, 0, 1], [-p, 0, -1], [-p, 0, 1]], dtype=float)
    v /= np.linalg.norm(v, axis=1)[:, None]
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
                  [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
                  [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
                  [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], dtype=np.int64)
    return v, f


@lru_cache(maxsize=None)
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
    a, b, c = v0[f0[:, 0]], v0[f0[:, 1]], v0[f0[:, 2]]             # (20, 3)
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


def _check_edge_length(edge_length) -> float:
    try:
        e = float(edge_length)
    except (TypeError, ValueError):
        raise OptiporousError(f"mesh.edge_length must be a positive number in m, but got "
                              f"{edge_length!r}") from None
    if not (e > 0.0 and math.isfinite(e)):
        raise OptiporousError(f"mesh.edge_length must be a positive number in m, but got {e}")
    return e


class _Texture:
    """The texture field of a PoreSet (None-safe)."""

    def __init__(self, pores: PoreSet):
        self.amplitude = float(pores.texture_amplitude)
        if self.amplitude > 0.0:
            self.k, self.ph = texture_modes(pores.texture_correlation, pores.texture_seed)
        self.shift = np.asarray(pores.texture_shift, dtype=float)

    def displace(self, local: np.ndarray, i: int) -> np.ndarray:
        if self.amplitude <= 0.0:
            return local
        u = local / np.linalg.norm(local, axis=1)[:, None]
        n = texture_values(np.ascontiguousarray(u), np.ascontiguousarray(self.shift[i]),
                           self.k, self.ph)
        return local * (1.0 + self.amplitude * n)[:, None]


def _pore_local(pores: PoreSet, i: int, edge_length: float, texture: _Texture):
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
    e = _check_edge_length(edge_length)
    if not 0 <= int(i) < pores.n:
        raise OptiporousError(f"pore index {i} out of range for {pores.n} pores")
    local, faces = _pore_local(pores, int(i), e, _Texture(pores))
    rot = np.asarray(pores.rotations[i], dtype=float)
    verts = local @ rot.T + np.asarray(pores.centres[i], dtype=float)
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
def _bounds(pores: PoreSet, edge_length: float):
    """(frequency, conservative bounding radius of the polyhedral pore) per pore."""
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


class _Images:
    """Triangle meshes of a set of pore images, stored per tessellation frequency."""

    def __init__(self, pores: PoreSet, idx, cen, freq, texture: _Texture):
        self.n = len(idx)
        self.blocks = []                       # (image ids, vertices (m, V, 3), faces (F, 3))
        self.radius = np.zeros(self.n)         # actual bounding radius of each image's mesh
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
            fs.append((tf[None, :, :] + (off + nv * np.arange(len(pick)))[:, None, None])
                      .reshape(-1, 3))
            off += nv * len(pick)
        import manifold3d as m3
        return m3.Mesh64(np.ascontiguousarray(np.concatenate(vs), dtype=np.float64),
                         np.ascontiguousarray(np.concatenate(fs), dtype=np.uint64))


def _colour(cen: np.ndarray, rad: np.ndarray, tol: float) -> np.ndarray:
    """Greedy colouring (largest first) of the overlap graph of the bounding spheres.

    Images of one colour have disjoint bounding spheres, so their meshes can be composed
    into one manifold without a boolean.
    """
    n = len(cen)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    from scipy.spatial import cKDTree

    pairs = cKDTree(cen).query_pairs(2.0 * float(rad.max()) + tol, output_type="ndarray")
    if len(pairs):
        d = np.linalg.norm(cen[pairs[:, 0]] - cen[pairs[:, 1]], axis=1)
        pairs = pairs[d < rad[pairs[:, 0]] + rad[pairs[:, 1]] + tol]
    a = np.concatenate([pairs[:, 0], pairs[:, 1]]) if len(pairs) else np.zeros(0, np.int64)
    b = np.concatenate([pairs[:, 1], pairs[:, 0]]) if len(pairs) else np.zeros(0, np.int64)
    order = np.argsort(a, kind="stable")
    a, b = a[order], b[order]
    start = np.searchsorted(a, np.arange(n + 1))
    col = np.full(n, -1, dtype=np.int64)
    for i in np.argsort(-rad, kind="stable").tolist():
        used = set(col[b[start[i]:start[i + 1]]].tolist())
        c = 0
        while c in used:
            c += 1
        col[i] = c
    return col


# --------------------------------------------------------------------------------------------
# the mesh of the sample
# --------------------------------------------------------------------------------------------
def _manifold(mesh64, what: str):
    import manifold3d as m3

    m = m3.Manifold(mesh64)
    if m.status() != m3.Error.NoError:
        raise OptiporousError(f"mesh: {what} is not a valid closed manifold ({m.status()})")
    return m


def build_manifold(pores: PoreSet, edge_length: float | None = None, progress=None):
    """The material phase in the sample box as a manifold3d ``Manifold`` (see :func:`build_mesh`).

    Returns (manifold, info dict with the counts of images, colours and input triangles).
    """
    import manifold3d as m3

    say = progress or (lambda msg: None)
    e = default_edge_length(pores) if edge_length is None else _check_edge_length(edge_length)
    box = np.asarray(pores.box, float)
    if not np.all(box > 0):
        raise OptiporousError(f"mesh: the sample box must have positive edges, got {box}")
    freq, rb = _bounds(pores, e)
    idx, cen = periodic_images(pores, rb)
    info = {"edge_length_m": e, "n_pores": pores.n, "n_images": int(len(idx))}
    cube = m3.Manifold.cube(tuple(float(x) for x in box))
    if len(idx) == 0:
        if pores.phase == "solid":
            raise OptiporousError("mesh: no pore reaches into the sample box, so the solid "
                                  "phase (packed bed) is empty")
        info.update(n_groups=0, n_input_triangles=0)
        return cube, info
    t0 = time.perf_counter()
    images = _Images(pores, idx, cen, freq, _Texture(pores))
    col = _colour(cen, images.radius * (1.0 + 1e-9), 1e-9 * float(box.max()))
    k = int(col.max()) + 1
    members = [np.nonzero(col == c)[0] for c in range(k)]
    members.sort(key=len)                      # smallest group first
    info.update(n_groups=k, n_input_triangles=int(images.n_tri.sum()),
                frequencies=sorted(set(int(q) for q in freq[idx])))
    say(f"tessellated {len(idx):,} pore images ({pores.n:,} pores + periodic images) into "
        f"{info['n_input_triangles']:,} triangles in {k} groups of non-overlapping pores "
        f"({time.perf_counter() - t0:.1f} s)")

    def group(c):                              # built when needed, to keep the peak memory low
        return _manifold(images.mesh(members[c]), f"pore group {c}")

    t0 = time.perf_counter()
    if pores.phase == "void":
        # box - union(pores): subtract the groups one by one, smallest first (measured: 26 s
        # against 38 s for one batch union of the groups followed by the cut, 10,000 pores)
        result = cube
        for c in range(k):
            result = result - group(c)
            n_tri = result.num_tri()            # evaluate now (booleans are lazy)
            say(f"subtracted group {c + 1}/{k} ({len(members[c]):,} pores): {n_tri:,} "
                f"triangles ({time.perf_counter() - t0:.1f} s)")
    else:
        # union(pores) & box: cut every group by the box first, then join them one by one,
        # smallest first (measured 3.5 s against 7.5 s for the union followed by the cut,
        # and 7.1 s for a batch union followed by the cut, 2,000 pores)
        result = group(0) ^ cube
        result.num_tri()
        for c in range(1, k):
            result = result + (group(c) ^ cube)
            n_tri = result.num_tri()
            say(f"joined group {c + 1}/{k} ({len(members[c]):,} pores): {n_tri:,} triangles "
                f"({time.perf_counter() - t0:.1f} s)")
    del images
    if result.status() != m3.Error.NoError:
        raise OptiporousError(f"mesh: the boolean operations failed ({result.status()})")
    if result.is_empty() or not result.volume() > 0.0:
        why = ("every point of the box lies inside a pore" if pores.phase == "void" else
               "no pore reaches into the box")
        raise OptiporousError(f"mesh: the material phase in the sample box is empty ({why})")
    return result, info


def _to_arrays(man):
    m = man.to_mesh64()
    v = np.array(m.vert_properties, dtype=np.float64)[:, :3]
    f = np.array(m.tri_verts, dtype=np.int64)
    return np.ascontiguousarray(v), f


def _contour(pores: PoreSet, edge_length: float, progress):
    try:
        from optiporous.geometry.contour import contour_arrays
    except ImportError as exc:                  # scikit-image missing or broken
        raise OptiporousError(f"mesh.engine: contour needs scikit-image ({exc}); install it "
                              "with `pip install scikit-image`, or set mesh.engine: boolean"
                              ) from None
    return contour_arrays(pores, edge_length, progress)


def _boolean(pores: PoreSet, edge_length: float, progress):
    man, info = build_manifold(pores, edge_length, progress)
    # manifold3d guarantees an oriented closed 2-manifold (status checked there); the tests
    # confirm it with trimesh, which costs ~2 s per million triangles, so it is not redone here
    v, f = _to_arrays(man)
    info["engine"] = "boolean"
    return v, f, info


#: Meshing engines: name -> function(pores, edge_length, progress) -> (vertices, faces, info).
ENGINES = {"contour": _contour, "boolean": _boolean}


def build_mesh(pores: PoreSet, edge_length: float | None = None, progress=None,
               engine: str = "contour"):
    """One watertight, consistently oriented mesh of the material phase in the sample box.

    ``phase == "void"`` (foam): ``[0, box) - union(pores)``; ``phase == "solid"`` (packed bed):
    ``union(pores) & [0, box)``.  Pores crossing a face of the sample box appear with their
    periodic images (w.r.t. ``pores.cell``) on the opposite face.

    Parameters
    ----------
    pores : PoreSet
    edge_length : float, optional
        Target edge length on the pore surfaces in m (default :func:`default_edge_length`).
    progress : callable(str), optional
        Receives progress lines.
    engine : {"contour", "boolean"}
        ``contour`` (default): marching cubes of the implicit field on nodes ``edge_length``
        apart, volume-calibrated (:mod:`optiporous.geometry.contour`; sharp pore-pore edges
        rounded at that scale; 10,000 pores in seconds, 100,000 in minutes).  ``boolean``:
        tessellated pores combined by manifold3d (exact pore-pore intersection curves; the
        cost grows with the pores' triangles, ~7.5 us each here).

    Returns
    -------
    trimesh.Trimesh (float64 vertices, outward normals); ``mesh.metadata["optiporous"]`` holds
    the build info (engine, edge length, numbers of triangles, time, ...).
    """
    import trimesh

    if engine not in ENGINES:
        raise OptiporousError(f"mesh.engine must be one of {', '.join(ENGINES)}, but got "
                              f"{engine!r}")
    e = default_edge_length(pores) if edge_length is None else _check_edge_length(edge_length)
    box = np.asarray(pores.box, float)
    if not np.all(box > 0):
        raise OptiporousError(f"mesh: the sample box must have positive edges, got {box}")
    t0 = time.perf_counter()
    v, f, info = ENGINES[engine](pores, e, progress)
    mesh = trimesh.Trimesh(vertices=v, faces=f, process=False)
    info.update(n_triangles=int(len(f)), n_vertices=int(len(v)),
                volume_m3=signed_volume(v, f), build_s=time.perf_counter() - t0,
                phase=pores.phase)
    mesh.metadata["optiporous"] = info
    if progress is not None:
        progress(f"mesh: {info['n_triangles']:,} triangles, watertight "
                 f"({info['build_s']:.1f} s)")
    return mesh


# --------------------------------------------------------------------------------------------
# metrics
# --------------------------------------------------------------------------------------------
def mesh_metrics(mesh, pores: PoreSet) -> dict:
    """Metrics of a sample mesh from :func:`build_mesh` (SI units, JSON-ready).

    * ``volume_m3``: enclosed volume of the mesh (the material phase);
    * ``porosity``: gas fraction of the sample box, ``1 - volume / box volume`` (the mesh is the
      solid for both phases: foam skeleton or packed bed);
    * ``pore_fraction``: fraction of the box inside pores (compare with
      :func:`optiporous.geometry.implicit.union_porosity`): ``porosity`` for ``void``,
      ``1 - porosity`` for ``solid``;
    * ``surface_area_m2``: area of the pore surface inside the box (solid-gas interface), i.e.
      the mesh area less the triangles lying in the box's faces;
    * ``specific_surface_area_1_per_m``: that area per sample volume;
    * ``n_triangles``, ``n_vertices``.
    """
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    box = np.asarray(pores.box, float)
    vbox = float(np.prod(box))
    vol = signed_volume(v, f)
    area = _meshops.face_areas(np.ascontiguousarray(v), np.ascontiguousarray(f))
    on = on_box_faces(v, f, box)
    pore_area = float(area[~on].sum())
    porosity = 1.0 - vol / vbox
    return {
        "volume_m3": vol,
        "porosity": porosity,
        "pore_fraction": porosity if pores.phase == "void" else 1.0 - porosity,
        "surface_area_m2": pore_area,
        "box_face_area_m2": float(area[on].sum()),
        "specific_surface_area_1_per_m": pore_area / vbox,
        "n_triangles": int(len(f)),
        "n_vertices": int(len(v)),
        "phase": pores.phase,
    }


# --------------------------------------------------------------------------------------------
# export
# --------------------------------------------------------------------------------------------
#: trimesh merges on load the vertices whose coordinates round to the same multiple of 1e-8
#: Mesh files are written in millimetres (the CAD / slicer convention for unit-less STL): the
#: 1e-8 merge grid trimesh applies on reading is then 10 pm instead of 10 nm, so the thin
#: walls of nearly touching pores survive a float32 round trip.
EXPORT_SCALE = 1e3
EXPORT_UNIT = "millimeter"


def portable_arrays(mesh, scale: float = 1.0):
    """Vertices (float32-exact, as float64) and faces of ``mesh`` that reload watertight.

    Binary STL and PLY store float32, and trimesh merges on load the vertices whose coordinates
    round to the same multiple of 1e-8 (absolute: 10 nm in metres), while a boolean mesh has
    edges down to ~1e-10 m, so a plain export can reload with two vertices fused and open edges.
    Here the vertices are rounded to float32 (moves them by < 6e-8 relative), every group of
    vertices that trimesh would fuse is fused now (to one of its vertices: this collapses the
    sub-10-nm edges), the collapsed triangles are dropped and the result is checked to be
    watertight and consistently wound.  The volume changes by ~1e-8 relative.  Raises
    OptiporousError if fusing opens the mesh (two surface sheets closer than ~10 nm, e.g. a
    nearly closed pore wall).
    """
    v = (np.asarray(mesh.vertices, dtype=np.float64) * scale).astype(np.float32).astype(np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    rep = fuse_map(merge_keys(v))
    if rep is None:
        return v, f
    keep = rep == np.arange(len(v))
    new_id = np.cumsum(keep) - 1
    ff = new_id[rep[f]]
    ok = (ff[:, 0] != ff[:, 1]) & (ff[:, 1] != ff[:, 2]) & (ff[:, 0] != ff[:, 2])
    absorbed = np.zeros(len(v), dtype=bool)         # representatives of fused groups
    absorbed[rep[~keep]] = True
    v, f = v[keep], remove_flaps(np.ascontiguousarray(ff[ok]), absorbed[keep])
    if not closed_oriented(f, len(v)):
        raise OptiporousError(
            f"mesh export: fusing the vertices closer than 1e-8 file units (as trimesh does when "
            f"it reads a mesh) opens the mesh: two surfaces are closer than {1e-8 / scale:.0e} m; "
            "re-mesh with another edge_length or change the geometry")
    used = np.zeros(len(v), dtype=bool)
    used[f.reshape(-1)] = True
    if not used.all():                             # drop vertices no triangle uses any more
        new_id = np.cumsum(used) - 1
        v, f = v[used], new_id[f]
    return v, f


def _threemf_bytes(v: np.ndarray, f: np.ndarray) -> bytes:
    """A minimal 3MF package (core spec): one mesh object, unit metre, exact coordinates."""
    types = ('<?xml version="1.0" encoding="UTF-8"?>\n'
             '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
             '<Default Extension="rels" '
             'ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
             '<Default Extension="model" '
             'ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/></Types>')
    rels = ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">'
            '<Relationship Target="/3D/3dmodel.model" Id="rel0" '
            'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/>'
            '</Relationships>')
    head = ('<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<model unit="{EXPORT_UNIT}" xml:lang="en-US" '
            'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">'
            '<metadata name="Application">optiporous</metadata>'
            '<resources><object id="1" type="model"><mesh><vertices>\n')
    verts = "".join(f'<vertex x="{x!r}" y="{y!r}" z="{z!r}"/>\n' for x, y, z in v.tolist())
    tris = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>\n' for a, b, c in f.tolist())
    model = (head + verts + "</vertices><triangles>\n" + tris +
             '</triangles></mesh></object></resources><build><item objectid="1"/></build>'
             '</model>\n')
    import io

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        z.writestr("[Content_Types].xml", types)
        z.writestr("_rels/.rels", rels)
        z.writestr("3D/3dmodel.model", model)
    return buf.getvalue()


_STL_RECORD = np.dtype([("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("attr", "<u2")])


def _stl_chunks(v: np.ndarray, f: np.ndarray, chunk: int = 1 << 20):
    """Binary STL in chunks of ``chunk`` triangles: 80-byte header, uint32 count, then per
    triangle the unit normal and the three vertices (float32, little-endian) and a zero
    attribute word (trimesh's exporter computed and validated the normals through its cache:
    ~3 s at 2.9 M triangles; one buffer of the whole file is 50 bytes per triangle)."""
    v = np.ascontiguousarray(v, np.float64)
    f = np.ascontiguousarray(f, np.int64)
    yield (b"optiporous binary STL (mm)".ljust(80, b" ")
           + np.uint32(len(f)).astype("<u4").tobytes())
    for lo in range(0, len(f), chunk):
        hi = min(len(f), lo + chunk)
        buf = np.empty((hi - lo, 12), np.float32)
        _meshops.stl_records(v, f, lo, hi, buf)
        rec = np.zeros(hi - lo, dtype=_STL_RECORD)
        rec["n"] = buf[:, :3]
        rec["v"] = buf[:, 3:].reshape(-1, 3, 3)
        yield rec.tobytes()


def _obj_digits(v: np.ndarray) -> int:
    """Decimals that write float32-exact coordinates so that they parse back exactly."""
    nz = np.abs(v[v != 0])
    if len(nz) == 0:
        return 8
    # 17 significant decimals of the smallest coordinate: every value parses back exactly
    return int(min(40, max(8, 17 - math.floor(math.log10(float(nz.min()))))))


def export_mesh(mesh, path) -> None:
    """Write ``mesh`` to ``path`` by extension: .stl (binary), .ply (binary), .obj, .3mf, with
    coordinates in **millimetres** (``EXPORT_SCALE``; 3MF declares ``unit="millimeter"``).

    The vertices are first snapped to a float32-exact grid (:func:`portable_arrays`; moves
    vertices by < 1e-8 m), so every format, float32 STL/PLY included, reloads with trimesh as
    the same watertight mesh.  The file is written atomically (temporary file in the same
    folder, then renamed).  OBJ and 3MF store the snapped coordinates exactly.
    """
    import trimesh

    from optiporous.io import atomic_write_bytes

    path = Path(path)
    ext = path.suffix.lower()
    if ext not in EXPORT_FORMATS:
        raise OptiporousError(f"mesh.export: unknown mesh format {path.suffix or '(none)'!r} in "
                              f"{str(path)!r}; use one of {', '.join(EXPORT_FORMATS)}")
    v, f = portable_arrays(mesh, EXPORT_SCALE)
    if ext == ".stl":
        data = _stl_chunks(v, f)
    elif ext == ".ply":
        data = trimesh.Trimesh(vertices=v, faces=f, process=False).export(
            file_type="ply", encoding="binary")
    elif ext == ".obj":
        data = trimesh.Trimesh(vertices=v, faces=f, process=False).export(
            file_type="obj", digits=_obj_digits(v), include_normals=False, include_color=False,
            include_texture=False)
    else:
        data = _threemf_bytes(v, f)
    if isinstance(data, str):
        data = data.encode("utf-8")
    atomic_write_bytes(path, data)

"""The ``boolean`` meshing engine: tessellated pores combined by manifold3d.

Route
-----
The pores and their periodic images are tessellated
(:mod:`optiporous.geometry.mesh.tessellation`).  Then

* ``phase == "void"`` (foam): ``box - union(pores)``;
* ``phase == "solid"`` (packed bed): ``union(pores) & box``.

A boolean's cost in manifold3d grows with the number of solids more than with their
triangles, so the pore images are first coloured (greedy colouring of the overlap graph of
their bounding spheres, :func:`colour_images`): the images of one colour are disjoint, so each
colour becomes ONE manifold with many components without any boolean.  Overlapping random
packings need only a few colours (in practice two large groups and a few stragglers).  The
groups are then combined with K - 1 booleans, smallest group first:

* void: ``((box - G1) - G2) - ...``;
* solid: ``(G1 & box) + (G2 & box) + ...``;

both cheaper than one batch union of the groups followed by the cut (the timings are in
``benchmarks/README.md``, section Geometry).  manifold3d returns an oriented closed
2-manifold; its status is checked.  manifold3d is imported when the engine runs (it is an
optional backend: :mod:`optiporous.geometry.mesh` reports it missing with the fix).
"""

from __future__ import annotations

import time

import numpy as np

from optiporous.errors import OptiporousError
from optiporous.geometry.mesh.tessellation import (
    PoreImages,
    Texture,
    check_edge_length,
    default_edge_length,
    image_bounds,
    periodic_images,
)
from optiporous.geometry.pores import PoreSet

__all__ = ["boolean_arrays", "build_manifold", "colour_images"]


def colour_images(cen: np.ndarray, rad: np.ndarray, tol: float) -> np.ndarray:
    """Greedy colouring (largest first) of the overlap graph of the bounding spheres (centres
    ``cen`` (M, 3) and radii ``rad`` (M,) in m, touching within ``tol`` m); returns the colour
    (M,) int64 of every image.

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
        used = set(col[b[start[i] : start[i + 1]]].tolist())
        c = 0
        while c in used:
            c += 1
        col[i] = c
    return col


def _manifold(mesh64, what: str):
    import manifold3d as m3

    m = m3.Manifold(mesh64)
    if m.status() != m3.Error.NoError:
        raise OptiporousError(f"mesh: {what} is not a valid closed manifold ({m.status()})")
    return m


def build_manifold(pores: PoreSet, edge_length: float | None = None, progress=None):
    """The material phase in the sample box as a manifold3d ``Manifold`` (see
    :func:`optiporous.geometry.mesh.build_mesh`); ``edge_length`` in m.

    Returns (manifold, info dict with the counts of images, colours and input triangles).
    """
    import manifold3d as m3

    say = progress or (lambda msg: None)
    e = default_edge_length(pores) if edge_length is None else check_edge_length(edge_length)
    box = np.asarray(pores.box, float)
    if not np.all(box > 0):
        raise OptiporousError(f"mesh: the sample box must have positive edges, got {box}")
    freq, rb = image_bounds(pores, e)
    idx, cen = periodic_images(pores, rb)
    info = {"edge_length_m": e, "n_pores": pores.n, "n_images": int(len(idx))}
    cube = m3.Manifold.cube(tuple(float(x) for x in box))
    if len(idx) == 0:
        if pores.phase == "solid":
            raise OptiporousError(
                "mesh: no pore reaches into the sample box, so the solid "
                "phase (packed bed) is empty"
            )
        info.update(n_groups=0, n_input_triangles=0)
        return cube, info
    t0 = time.perf_counter()
    images = PoreImages(pores, idx, cen, freq, Texture(pores))
    col = colour_images(cen, images.radius * (1.0 + 1e-9), 1e-9 * float(box.max()))
    k = int(col.max()) + 1
    members = [np.nonzero(col == c)[0] for c in range(k)]
    members.sort(key=len)  # smallest group first
    info.update(
        n_groups=k,
        n_input_triangles=int(images.n_tri.sum()),
        frequencies=sorted(set(int(q) for q in freq[idx])),
    )
    say(
        f"tessellated {len(idx):,} pore images ({pores.n:,} pores + periodic images) into "
        f"{info['n_input_triangles']:,} triangles in {k} groups of non-overlapping pores "
        f"({time.perf_counter() - t0:.1f} s)"
    )

    def group(c):  # built when needed, to keep the peak memory low
        return _manifold(images.mesh(members[c]), f"pore group {c}")

    t0 = time.perf_counter()
    if pores.phase == "void":
        # box - union(pores): subtract the groups one by one, smallest first (each pass
        # handles the whole accumulated mesh, so the big groups come last)
        result = cube
        for c in range(k):
            result = result - group(c)
            n_tri = result.num_tri()  # evaluate now (booleans are lazy)
            say(
                f"subtracted group {c + 1}/{k} ({len(members[c]):,} pores): {n_tri:,} "
                f"triangles ({time.perf_counter() - t0:.1f} s)"
            )
    else:
        # union(pores) & box: cut every group by the box first (the parts outside never
        # enter a union), then join them one by one, smallest first
        result = group(0) ^ cube
        result.num_tri()
        for c in range(1, k):
            result = result + (group(c) ^ cube)
            n_tri = result.num_tri()
            say(
                f"joined group {c + 1}/{k} ({len(members[c]):,} pores): {n_tri:,} triangles "
                f"({time.perf_counter() - t0:.1f} s)"
            )
    images = None  # the tessellations: freed before the repair
    if result.status() != m3.Error.NoError:
        raise OptiporousError(f"mesh: the boolean operations failed ({result.status()})")
    if result.is_empty() or not result.volume() > 0.0:
        why = (
            "every point of the box lies inside a pore"
            if pores.phase == "void"
            else "no pore reaches into the box"
        )
        raise OptiporousError(f"mesh: the material phase in the sample box is empty ({why})")
    return result, info


def _to_arrays(man) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) float64 (contiguous) and faces (F, 3) int64 of a ``Manifold``."""
    m = man.to_mesh64()
    v = np.array(m.vert_properties, dtype=np.float64)[:, :3]
    f = np.array(m.tri_verts, dtype=np.int64)
    return np.ascontiguousarray(v), f


def boolean_arrays(pores: PoreSet, edge_length: float, progress=None):
    """The ``boolean`` engine: vertices (V, 3) float64 in m, faces (F, 3) int64 (outward) and
    the info dict of :func:`build_manifold` (``engine: "boolean"`` added)."""
    man, info = build_manifold(pores, edge_length, progress)
    # manifold3d guarantees an oriented closed 2-manifold (status checked there); the tests
    # confirm it with trimesh, whose check would cost more than the conversion, so it is not
    # redone here
    v, f = _to_arrays(man)
    info["engine"] = "boolean"
    return v, f, info

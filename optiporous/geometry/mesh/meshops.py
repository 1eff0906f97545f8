"""Operations on triangle meshes given as plain arrays (vertices (V, 3) float64, faces (F, 3)
int64): volume, face areas and normals, closedness and winding, the sample box's face
triangles, and the vertex fusing and flap removal that make an export survive a float32 round
trip.

Shared by the engines, the export and the metrics of :mod:`optiporous.geometry.mesh`, the
rendered view (:mod:`optiporous.geometry.pictures`) and the radiation's surface
(:mod:`optiporous.solver.radiation`); the large-mesh numba kernels are in :mod:`._kernels`.
"""

from __future__ import annotations

import numpy as np

from optiporous.geometry.mesh import _kernels

__all__ = [
    "TRIMESH_MERGE",
    "closed_oriented",
    "face_areas",
    "face_normals",
    "fuse_map",
    "merge_keys",
    "on_box_faces",
    "remove_flaps",
    "signed_volume",
]


def signed_volume(v: np.ndarray, f: np.ndarray) -> float:
    """Enclosed volume of a closed mesh (positive for outward winding)."""
    return float(
        _kernels.signed_volume(
            np.ascontiguousarray(v, np.float64), np.ascontiguousarray(f, np.int64)
        )
    )


def face_areas(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Area of every triangle, (F,) in the square of the vertices' unit."""
    return _kernels.face_areas(
        np.ascontiguousarray(v, np.float64), np.ascontiguousarray(f, np.int64)
    )


def face_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Unit normal of every triangle (F, 3), right-hand rule on the vertex order (0 for a
    degenerate triangle)."""
    return _kernels.face_normals(
        np.ascontiguousarray(v, np.float64), np.ascontiguousarray(f, np.int64)
    )


def on_box_faces(v: np.ndarray, f: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Triangles lying in a face plane of the sample box (all three vertices in the plane)."""
    tol = 1e-6 * float(box.max())  # >> float32 rounding of an exported mesh (6e-8 rel.)
    on = np.zeros(len(f), dtype=bool)
    for k in range(3):
        x = v[:, k]
        for plane in (0.0, float(box[k])):
            near = np.abs(x - plane) <= tol
            on |= near[f[:, 0]] & near[f[:, 1]] & near[f[:, 2]]
    return on


#: trimesh merges, on reading, the vertices whose coordinates round to the same multiple of this
#: (absolute, in file units).
TRIMESH_MERGE = 1e-8


def merge_keys(v: np.ndarray) -> np.ndarray:
    """The integer grid keys under which trimesh would merge vertices."""
    return np.round(v / TRIMESH_MERGE).astype(np.int64)


def fuse_map(keys: np.ndarray):
    """For integer keys (V, 3): rep[i] = the smallest index with the same key (None if all keys
    are distinct).  A 64-bit hash finds the candidates; they are compared exactly."""
    k = keys.astype(np.int64)
    h = (
        (k[:, 0] * np.int64(73856093))
        ^ (k[:, 1] * np.int64(19349663))
        ^ (k[:, 2] * np.int64(83492791))
    )
    order = np.argsort(h, kind="stable")
    hs = h[order]
    dup = np.zeros(len(h), dtype=bool)
    same = hs[1:] == hs[:-1]
    dup[1:] |= same
    dup[:-1] |= same
    if not dup.any():
        return None
    cand = np.sort(order[dup])
    _, first, inv = np.unique(k[cand], axis=0, return_index=True, return_inverse=True)
    if len(first) == len(cand):
        return None
    rep = np.arange(len(k))
    rep[cand] = cand[first][inv.reshape(-1)]  # first = smallest index (cand is sorted)
    return rep


def remove_flaps(f: np.ndarray, touched: np.ndarray | None = None) -> np.ndarray:
    """Drop pairs of triangles on the same three vertices with opposite orientation.

    Collapsing a tiny edge whose ends share a third neighbour on both sides folds a sliver into
    such a zero-volume "flap"; removing both triangles leaves the surface closed.  With
    ``touched`` (bool per vertex: the fused ones), only the triangles with a touched vertex are
    searched (flaps arise nowhere else).
    """
    if touched is not None:
        sub = np.nonzero(touched[f].any(axis=1))[0]
        kept = remove_flaps(f[sub])
        if len(kept) == len(sub):
            return f
        keep = np.ones(len(f), dtype=bool)
        keep[sub] = False
        return np.concatenate([f[keep], kept])
    s = np.sort(f, axis=1)
    h = (
        (s[:, 0] * np.int64(73856093))
        ^ (s[:, 1] * np.int64(19349663))
        ^ (s[:, 2] * np.int64(83492791))
    )
    order = np.argsort(h, kind="stable")
    hs = h[order]
    same = hs[1:] == hs[:-1]
    if not same.any():
        return f
    dup = np.zeros(len(f), dtype=bool)
    dup[1:] |= same
    dup[:-1] |= same
    cand = order[dup]
    # even permutations of the sorted triple (a < b < c): abc, bca, cab
    a, b, c = f[cand, 0], f[cand, 1], f[cand, 2]
    even = ((a < b) & (b < c)) | ((b < c) & (c < a)) | ((c < a) & (a < b))
    groups: dict = {}
    for j, key in enumerate(map(tuple, s[cand].tolist())):
        groups.setdefault(key, ([], []))[0 if even[j] else 1].append(int(cand[j]))
    drop = []
    for ev, od in groups.values():
        m = min(len(ev), len(od))
        drop += ev[:m] + od[:m]
    if not drop:
        return f
    keep = np.ones(len(f), dtype=bool)
    keep[drop] = False
    return f[keep]


def closed_oriented(f: np.ndarray, nv: int) -> bool:
    """Every directed edge occurs once and its reverse occurs too: watertight and consistently
    wound (the conditions trimesh's is_watertight and is_winding_consistent test)."""
    return bool(_kernels.closed_oriented(np.ascontiguousarray(f, np.int64), int(nv)))

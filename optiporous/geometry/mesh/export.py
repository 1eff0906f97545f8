"""Export of a sample mesh: binary STL, binary PLY, OBJ and 3MF, in millimetres.

The files are written in millimetres (:data:`EXPORT_SCALE`, the CAD / slicer convention for
unit-less STL; 3MF declares ``unit="millimeter"``).  Binary STL and PLY store float32, and
trimesh fuses on load the vertices whose coordinates round to the same multiple of 1e-8 file
units (10 pm at this scale), while boolean meshes have edges down to 1e-10 m: a plain export
could reload with fused vertices and open edges.  :func:`export_mesh` rounds the vertices to
float32 and fuses beforehand exactly the vertices trimesh would fuse
(:func:`portable_arrays`), checks the result is still watertight and consistently wound, and
writes atomically (temporary file in the same folder, then rename).  Volume change on a round
trip: ~1e-8 relative.
"""

from __future__ import annotations

import io
import math
import zipfile
from pathlib import Path

import numpy as np

from optiporous.errors import OptiporousError
from optiporous.geometry.mesh import _kernels
from optiporous.geometry.mesh.meshops import closed_oriented, fuse_map, merge_keys, remove_flaps

__all__ = ["EXPORT_FORMATS", "EXPORT_SCALE", "EXPORT_UNIT", "export_mesh", "portable_arrays"]

#: Mesh files are written in millimetres (the CAD / slicer convention for unit-less STL): the
#: 1e-8 merge grid trimesh applies on reading is then 10 pm instead of 10 nm, so the thin
#: walls of nearly touching pores survive a float32 round trip.
EXPORT_SCALE = 1e3
EXPORT_UNIT = "millimeter"


def portable_arrays(mesh, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (float32-exact, as float64) and faces of ``mesh`` that reload watertight.

    Binary STL and PLY store float32, and trimesh merges on load the vertices whose coordinates
    round to the same multiple of 1e-8 file units (absolute: 10 nm at ``scale`` 1), while a
    boolean mesh has edges down to ~1e-10 m, so a plain export can reload with two vertices
    fused and open edges.  Here the vertices (scaled by ``scale``) are rounded to float32
    (moves them by < 6e-8 relative), every group of vertices that trimesh would fuse is fused
    now (to one of its vertices: this collapses the edges shorter than the merge grid), the
    collapsed triangles are dropped and the result is checked to be watertight and
    consistently wound.  The volume changes by ~1e-8 relative.  Raises OptiporousError if
    fusing opens the mesh (two surface sheets closer than ``1e-8 / scale`` m, e.g. a nearly
    closed pore wall).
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
    absorbed = np.zeros(len(v), dtype=bool)  # representatives of fused groups
    absorbed[rep[~keep]] = True
    v, f = v[keep], remove_flaps(np.ascontiguousarray(ff[ok]), absorbed[keep])
    if not closed_oriented(f, len(v)):
        raise OptiporousError(
            f"mesh export: fusing the vertices closer than 1e-8 file units (as trimesh does when "
            f"it reads a mesh) opens the mesh: two surfaces are closer than {1e-8 / scale:.0e} m; "
            "re-mesh with another edge_length or change the geometry"
        )
    used = np.zeros(len(v), dtype=bool)
    used[f.reshape(-1)] = True
    if not used.all():  # drop vertices no triangle uses any more
        new_id = np.cumsum(used) - 1
        v, f = v[used], new_id[f]
    return v, f


def _threemf_bytes(v: np.ndarray, f: np.ndarray) -> bytes:
    """A minimal 3MF package (core spec): one mesh object in :data:`EXPORT_UNIT`
    (millimetres: ``v`` is already scaled), exact coordinates."""
    types = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
        '<Default Extension="rels" '
        'ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
        '<Default Extension="model" '
        'ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/></Types>'
    )
    rels = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">'
        '<Relationship Target="/3D/3dmodel.model" Id="rel0" '
        'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/>'
        "</Relationships>"
    )
    head = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<model unit="{EXPORT_UNIT}" xml:lang="en-US" '
        'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">'
        '<metadata name="Application">optiporous</metadata>'
        '<resources><object id="1" type="model"><mesh><vertices>\n'
    )
    verts = "".join(f'<vertex x="{x!r}" y="{y!r}" z="{z!r}"/>\n' for x, y, z in v.tolist())
    tris = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>\n' for a, b, c in f.tolist())
    model = (
        head
        + verts
        + "</vertices><triangles>\n"
        + tris
        + '</triangles></mesh></object></resources><build><item objectid="1"/></build>'
        "</model>\n"
    )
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
    attribute word.  The normals come from a numba kernel and the file is streamed, so no
    buffer of the whole file (50 bytes per triangle) is held."""
    v = np.ascontiguousarray(v, np.float64)
    f = np.ascontiguousarray(f, np.int64)
    yield (
        b"optiporous binary STL (mm)".ljust(80, b" ") + np.uint32(len(f)).astype("<u4").tobytes()
    )
    for lo in range(0, len(f), chunk):
        hi = min(len(f), lo + chunk)
        buf = np.empty((hi - lo, 12), np.float32)
        _kernels.stl_records(v, f, lo, hi, buf)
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


def _ply_bytes(v: np.ndarray, f: np.ndarray) -> bytes:
    """Binary PLY (trimesh's writer)."""
    import trimesh

    return trimesh.Trimesh(vertices=v, faces=f, process=False).export(
        file_type="ply", encoding="binary"
    )


def _obj_text(v: np.ndarray, f: np.ndarray) -> str:
    """OBJ with enough decimals to store the float32-exact coordinates exactly (trimesh's
    writer)."""
    import trimesh

    return trimesh.Trimesh(vertices=v, faces=f, process=False).export(
        file_type="obj",
        digits=_obj_digits(v),
        include_normals=False,
        include_color=False,
        include_texture=False,
    )


#: The writers by file extension: (vertices, faces) in file units -> bytes, str or an
#: iterable of bytes.
_WRITERS = {".stl": _stl_chunks, ".ply": _ply_bytes, ".obj": _obj_text, ".3mf": _threemf_bytes}
#: Formats written by :func:`export_mesh`.
EXPORT_FORMATS = tuple(_WRITERS)


def export_mesh(mesh, path: str | Path) -> None:
    """Write ``mesh`` to ``path`` by extension: .stl (binary), .ply (binary), .obj, .3mf, with
    coordinates in **millimetres** (``EXPORT_SCALE``; 3MF declares ``unit="millimeter"``).

    The vertices are first snapped to a float32-exact grid (:func:`portable_arrays`; moves
    vertices by < 1e-8 m), so every format, float32 STL/PLY included, reloads with trimesh as
    the same watertight mesh.  The file is written atomically (temporary file in the same
    folder, then renamed).  OBJ and 3MF store the snapped coordinates exactly.
    """
    from optiporous.io import atomic_write_bytes

    path = Path(path)
    ext = path.suffix.lower()
    if ext not in EXPORT_FORMATS:
        raise OptiporousError(
            f"mesh.export: unknown mesh format {path.suffix or '(none)'!r} in "
            f"{str(path)!r}; use one of {', '.join(EXPORT_FORMATS)}"
        )
    v, f = portable_arrays(mesh, EXPORT_SCALE)
    data = _WRITERS[ext](v, f)
    if isinstance(data, str):
        data = data.encode("utf-8")
    atomic_write_bytes(path, data)

"""Metrics of a sample mesh: volume, porosity, pore surface area (:func:`mesh_metrics`)."""

from __future__ import annotations

import numpy as np

from optiporous.geometry.mesh.meshops import face_areas, on_box_faces, signed_volume
from optiporous.geometry.pores import PoreSet

__all__ = ["mesh_metrics"]


def mesh_metrics(mesh, pores: PoreSet) -> dict:
    """Metrics of a sample mesh from :func:`optiporous.geometry.mesh.build_mesh` (SI units,
    JSON-ready).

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
    area = face_areas(v, f)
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

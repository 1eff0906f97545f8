"""Watertight triangle mesh of a PoreSet, its metrics and its export.

:func:`build_mesh` meshes the material phase in the sample box with one of the engines of
:data:`ENGINES`:

* ``contour`` (the default): marching cubes of the implicit field, the level calibrated to
  the implicit material volume (:mod:`.contour`; needs scikit-image);
* ``boolean``: geodesic pore tessellations (:mod:`.tessellation`) combined by manifold3d
  booleans in colour groups (:mod:`.boolean`; needs manifold3d).

The engines are registered by name with the module and function that build them and the
optional packages they need.  Nothing of an engine is imported before it is used, and a
missing package is reported when its engine is asked for, with the fix in the message (as
trimesh defers the import errors of its optional backends).

Modules
-------
* :mod:`.tessellation`: per-pore geodesic tessellation, periodic images;
* :mod:`.boolean`: the manifold3d engine;
* :mod:`.contour`: the marching-cubes engine;
* :mod:`.meshops`: operations on meshes given as plain arrays (volume, areas, normals,
  closedness, the box's face triangles, vertex fusing); :mod:`._kernels` their numba kernels;
* :mod:`.metrics`: :func:`mesh_metrics`;
* :mod:`.export`: :func:`export_mesh` (STL, PLY, OBJ, 3MF, in millimetres).
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from optiporous.errors import OptiporousError
from optiporous.geometry.mesh.boolean import build_manifold
from optiporous.geometry.mesh.export import (
    EXPORT_FORMATS,
    EXPORT_SCALE,
    EXPORT_UNIT,
    export_mesh,
    portable_arrays,
)
from optiporous.geometry.mesh.meshops import signed_volume
from optiporous.geometry.mesh.metrics import mesh_metrics
from optiporous.geometry.mesh.tessellation import (
    MAX_FREQUENCY,
    MIN_FREQUENCY,
    check_edge_length,
    default_edge_length,
    frequency_for,
    periodic_images,
    pore_mesh,
)
from optiporous.geometry.pores import PoreSet
from optiporous.machine import check_fits

__all__ = [
    "ENGINES",
    "ENGINE_NAMES",
    "EXPORT_FORMATS",
    "EXPORT_SCALE",
    "EXPORT_UNIT",
    "Engine",
    "MAX_FREQUENCY",
    "MIN_FREQUENCY",
    "build_manifold",
    "build_mesh",
    "default_edge_length",
    "engine_function",
    "export_mesh",
    "frequency_for",
    "mesh_metrics",
    "periodic_images",
    "pore_mesh",
    "portable_arrays",
]


@dataclass(frozen=True)
class Engine:
    """A meshing engine: ``module.function(pores, edge_length, progress)`` returns (vertices
    (V, 3) float64 in m, faces (F, 3) int64 outward, info dict); ``needs`` are the optional
    packages it imports (module names), ``fix`` says how to get them."""

    name: str
    module: str
    function: str
    needs: tuple[str, ...]
    fix: str


#: Meshing engines by name (the first is the default).
ENGINES: dict[str, Engine] = {
    "contour": Engine(
        "contour",
        "optiporous.geometry.mesh.contour",
        "contour_arrays",
        ("skimage.measure",),
        "install it with `pip install scikit-image`, or set mesh.engine: boolean",
    ),
    "boolean": Engine(
        "boolean",
        "optiporous.geometry.mesh.boolean",
        "boolean_arrays",
        ("manifold3d",),
        "install it with `pip install manifold3d`, or set mesh.engine: contour",
    ),
}
ENGINE_NAMES = tuple(ENGINES)


def engine_function(name: str) -> Callable:
    """The build function of engine ``name``, its optional packages imported now.

    Raises OptiporousError for an unknown engine, and for a package the engine needs that is
    missing or broken (with the fix).
    """
    if name not in ENGINES:
        raise OptiporousError(f"mesh.engine must be one of {', '.join(ENGINES)}, but got {name!r}")
    engine = ENGINES[name]
    try:
        for package in engine.needs:
            importlib.import_module(package)
        module = importlib.import_module(engine.module)
    except ImportError as exc:  # an optional package missing or broken
        package = engine.needs[0].split(".")[0]
        raise OptiporousError(
            f"mesh.engine: {name} needs {_DISTRIBUTIONS.get(package, package)}"
            f" ({exc}); {engine.fix}"
        ) from None
    return getattr(module, engine.function)


#: pip distribution of an imported package, for the messages.
_DISTRIBUTIONS = {"skimage": "scikit-image"}


#: Peak memory of the contour engine per node of its grid (bytes): 5.9 GB for the paper PSD's
#: 469^3 nodes at 10 um, triangles included; of the boolean engine per pore triangle:
#: 1.7 GB for 2.9 M (benchmarks/README.md, "Geometry").
BYTES_PER_NODE, BYTES_PER_TRIANGLE = 60, 600


def check_mesh_size(pores: PoreSet, edge_length: float, engine: str) -> None:
    """Refuse a mesh that cannot fit the available memory, before it is built: the contour
    engine's grid nodes, or the boolean engine's pore triangles (equilateral triangles of edge
    ``edge_length`` on the pores' equivalent spheres)."""
    e = float(edge_length)
    fix = "choose a larger mesh edge length (mesh.edge_length) or a smaller box"
    if engine == "contour":
        nodes = int(np.prod(np.ceil(np.asarray(pores.box, float) / e) + 1.0))
        check_fits(f"the contour mesh at edge {e:.3g} m", nodes, "nodes", BYTES_PER_NODE, fix)
        return
    area = float(np.sum(np.pi * pores.equivalent_diameters() ** 2))
    triangles = int(area / (0.25 * np.sqrt(3.0) * e * e))
    check_fits(
        f"the {engine} mesh at edge {e:.3g} m", triangles, "triangles", BYTES_PER_TRIANGLE, fix
    )


def build_mesh(
    pores: PoreSet, edge_length: float | None = None, progress=None, engine: str = "contour"
):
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
        apart, volume-calibrated (:mod:`optiporous.geometry.mesh.contour`; sharp pore-pore
        edges rounded at that scale; the faster engine by far, see ``benchmarks/README.md``).
        ``boolean``: tessellated pores combined by manifold3d (exact pore-pore intersection
        curves; the cost grows with the pores' triangles).

    Returns
    -------
    trimesh.Trimesh (float64 vertices, outward normals); ``mesh.metadata["optiporous"]`` holds
    the build info (engine, edge length, numbers of triangles, time, ...).
    """
    import trimesh

    build = engine_function(engine)
    e = default_edge_length(pores) if edge_length is None else check_edge_length(edge_length)
    box = np.asarray(pores.box, float)
    if not np.all(box > 0):
        raise OptiporousError(f"mesh: the sample box must have positive edges, got {box}")
    check_mesh_size(pores, e, engine)
    t0 = time.perf_counter()
    v, f, info = build(pores, e, progress)
    mesh = trimesh.Trimesh(vertices=v, faces=f, process=False)
    info.update(
        n_triangles=int(len(f)),
        n_vertices=int(len(v)),
        volume_m3=signed_volume(v, f),
        build_s=time.perf_counter() - t0,
        phase=pores.phase,
    )
    mesh.metadata["optiporous"] = info
    if progress is not None:
        progress(f"mesh: {info['n_triangles']:,} triangles, watertight ({info['build_s']:.1f} s)")
    return mesh

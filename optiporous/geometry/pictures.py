"""Pictures of a geometry: three orthogonal mid-plane slices (pore / material)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from optiporous.geometry.pores import PoreSet
from optiporous.io import atomic_write_bytes


def slice_images(pores: PoreSet, pixels: int = 400):
    """Boolean images (True = pore) of the planes x = box_x/2, y = box_y/2, z = box_z/2 of the
    sample, evaluated with the implicit pore test. Returns [(name, image, extent_mm)]."""
    from optiporous.geometry.implicit import PoreIndex

    idx = PoreIndex(pores)
    b = pores.box
    h = float(b.max()) / pixels
    out = []
    for k, name in enumerate("xyz"):
        u, v = [j for j in range(3) if j != k]
        nu, nv = max(1, int(round(b[u] / h))), max(1, int(round(b[v] / h)))
        gu = (np.arange(nu) + 0.5) * b[u] / nu
        gv = (np.arange(nv) + 0.5) * b[v] / nv
        U, V = np.meshgrid(gu, gv, indexing="ij")
        pts = np.empty((U.size, 3))
        pts[:, k] = 0.5 * b[k]
        pts[:, u] = U.ravel()
        pts[:, v] = V.ravel()
        img = idx.inside(pts).reshape(nu, nv)
        out.append(
            (
                f"{name} = {0.5 * b[k] * 1e3:.3g} mm",
                img,
                "xyz"[u],
                "xyz"[v],
                (0, b[u] * 1e3, 0, b[v] * 1e3),
            )
        )
    return out


def plot_slices(pores: PoreSet, path: str | Path, title: str = "") -> None:
    """PNG of the three mid-plane slices; material black, pores white (foam) — for a packed
    bed (phase solid) the pores are the material and are drawn black."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4.6), constrained_layout=True)
    for ax, (name, img, lu, lv, ext) in zip(axes, slice_images(pores)):
        material = ~img if pores.phase == "void" else img
        ax.imshow(
            material.T,
            origin="lower",
            extent=ext,
            cmap="gray_r",
            vmin=0,
            vmax=1,
            interpolation="nearest",
        )
        ax.set_xlabel(f"{lu} / mm")
        ax.set_ylabel(f"{lv} / mm")
        ax.set_title(f"{name}: pore fraction {img.mean():.3f}")
    if title:
        fig.suptitle(title)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def render_mesh(mesh, path: str | Path, pixels: int = 500) -> None:
    """PNG of the mesh seen from the (+x, -y, +z) diagonal: orthographic projection, z-buffer
    rasterisation (:mod:`optiporous.geometry._raster`) and Lambert shading of the face
    normals (no ray tracer: its acceleration structure would cost more than the picture;
    benchmarks/README.md, "Geometry")."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from optiporous.geometry._raster import rasterize
    from optiporous.geometry.mesh.meshops import face_normals

    v = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = 0.5 * (lo + hi)
    size = float(np.linalg.norm(hi - lo))
    view = np.array([1.0, -1.3, 0.9])
    view /= np.linalg.norm(view)
    up = np.array([0.0, 0.0, 1.0])
    right = np.cross(up, view)
    right /= np.linalg.norm(right)
    up = np.cross(view, right)
    d = v - centre
    scale = pixels / (0.95 * size)
    uv = np.column_stack([d @ right * scale + 0.5 * pixels, 0.5 * pixels - d @ up * scale])
    depth = -(d @ view)
    light = view + 0.4 * up
    light /= np.linalg.norm(light)
    # numba normals: trimesh's face_normals holds v[f] (72 bytes per triangle) and more
    shade = 0.15 + 0.85 * np.abs(face_normals(v, faces) @ light)
    img = rasterize(uv, depth, faces, shade, pixels, pixels)
    img = np.where(np.isnan(img), 1.0, img)
    fig, ax = plt.subplots(figsize=(6, 6), constrained_layout=True)
    ax.imshow(img, cmap="gray", vmin=0, vmax=1)
    ax.set_axis_off()
    ax.set_title(f"mesh: {len(faces):,} triangles")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())

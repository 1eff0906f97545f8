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


def plot_slices(
    pores: PoreSet, path: str | Path, title: str = "", heat_axis: str | None = None
) -> None:
    """PNG of the three mid-plane slices; material black, pores white (foam) — for a packed
    bed (phase solid) the pores are the material and are drawn black. A legend names the
    colours; with ``heat_axis`` an arrow on each slice that contains it shows the heat flow
    (hot plate at 0, cold at the far face)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    fig, axes = plt.subplots(1, 3, figsize=(13, 4.9), constrained_layout=True)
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
        if heat_axis in (lu, lv):
            _heat_arrow(ax, ext, along_u=heat_axis == lu)
    gas = "gas (pores)" if pores.phase == "void" else "gas"
    fig.legend(
        handles=[
            Patch(facecolor="black", edgecolor="black", label="material"),
            Patch(facecolor="white", edgecolor="black", label=gas),
        ]
        + ([Patch(facecolor="tab:red", label="heat flow")] if heat_axis else []),
        loc="lower center",
        ncol=3,
        fontsize=9,
        bbox_to_anchor=(0.5, -0.07),
    )
    if title:
        fig.suptitle(title)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def _heat_arrow(ax, ext, along_u: bool) -> None:
    """A red arrow along the slice's u axis at its lower edge (or along v at its left)."""
    u0, u1, v0, v1 = ext
    if along_u:
        xy, xytext = (
            (u0 + 0.9 * (u1 - u0), v0 + 0.04 * (v1 - v0)),
            (u0 + 0.1 * (u1 - u0), v0 + 0.04 * (v1 - v0)),
        )
    else:
        xy, xytext = (
            (u0 + 0.04 * (u1 - u0), v0 + 0.9 * (v1 - v0)),
            (u0 + 0.04 * (u1 - u0), v0 + 0.1 * (v1 - v0)),
        )
    ax.annotate(
        "", xy=xy, xytext=xytext, arrowprops={"arrowstyle": "-|>", "color": "tab:red", "lw": 2.5}
    )


def render_mesh(mesh, path: str | Path, pixels: int = 500, heat_axis: str | None = None) -> None:
    """PNG of the mesh seen from the (+x, -y, +z) diagonal: orthographic projection, z-buffer
    rasterisation (:mod:`optiporous.geometry._raster`) and Lambert shading of the face
    normals (no ray tracer: its acceleration structure would cost more than the picture;
    benchmarks/README.md, "Geometry"). A triad in the corner shows the projected x, y, z
    axes, the heat-flow axis (``heat_axis``) in red."""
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
    _axis_triad(ax, right, up, pixels, heat_axis)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def _axis_triad(ax, right: np.ndarray, up: np.ndarray, pixels: int, heat_axis: str | None) -> None:
    """Projected unit axes x, y, z drawn from the lower-left corner of the image."""
    o = np.array([0.1 * pixels, 0.9 * pixels])
    for k, name in enumerate("xyz"):
        e = np.eye(3)[k]
        d = 0.08 * pixels * np.array([e @ right, -(e @ up)])
        color = "tab:red" if name == heat_axis else "tab:blue"
        ax.annotate(
            "",
            xy=tuple(o + d),
            xytext=tuple(o),
            arrowprops={"arrowstyle": "-|>", "color": color, "lw": 2},
        )
        label = name + (" (heat flow)" if name == heat_axis else "")
        ax.text(*(o + 1.35 * d), label, color=color, fontsize=9, ha="center", va="center")

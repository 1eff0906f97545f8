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
        out.append((f"{name} = {0.5 * b[k] * 1e3:.3g} mm", img, "xyz"[u], "xyz"[v],
                    (0, b[u] * 1e3, 0, b[v] * 1e3)))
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
        ax.imshow(material.T, origin="lower", extent=ext, cmap="gray_r", vmin=0, vmax=1,
                  interpolation="nearest")
        ax.set_xlabel(f"{lu} / mm")
        ax.set_ylabel(f"{lv} / mm")
        ax.set_title(f"{name}: pore fraction {img.mean():.3f}")
    if title:
        fig.suptitle(title)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())

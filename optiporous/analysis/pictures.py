"""Pictures of an image analysis: slices with the fitted spheres, PSD and overlap plots.

PNG via matplotlib's Agg backend, written atomically (:func:`optiporous.io.atomic_write_bytes`).
Slices are the plane ``z = (k + 1/2) s`` (file slice ``k``, the middle one), drawn with x to the
right and y up; a fitted sphere of centre ``c`` and radius ``r`` cuts it in a circle of radius
``sqrt(r^2 - (z - c_z)^2)`` where ``|z - c_z| < r``.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from optiporous.io import atomic_write_bytes

__all__ = ["plot_psd", "plot_slices", "replica_slice"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | Path) -> None:
    plt = _plt()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(Path(path), buf.getvalue())


def replica_slice(pores, voxel_size: float, shape_xy: tuple[int, int], z: float) -> np.ndarray:
    """Boolean ``(nx, ny)`` pore image of the plane ``z`` of a PoreSet at the image's pixels."""
    from optiporous.geometry.implicit import PoreIndex

    nx, ny = shape_xy
    gx = (np.arange(nx) + 0.5) * voxel_size
    gy = (np.arange(ny) + 0.5) * voxel_size
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, z)])
    return PoreIndex(pores).inside(pts).reshape(nx, ny)


def plot_slices(
    path: str | Path,
    grey_yx: np.ndarray | None,
    pore_xyz: np.ndarray,
    voxel_size: float,
    centres: np.ndarray,
    radii: np.ndarray,
    k: int,
    replica_xy: np.ndarray | None = None,
    title: str = "",
) -> None:
    """Image slice | binarised slice with the fitted spheres' circles | replica slice.

    Parameters
    ----------
    grey_yx : ndarray (ny, nx) or None
        The grey slice as stored in the file (rows y, columns x).
    pore_xyz : ndarray of bool (nx, ny, nz)
    voxel_size : float
    centres, radii : ndarray
        Fitted spheres (m).
    k : int
        Slice index along z.
    replica_xy : ndarray of bool (nx', ny'), optional
        The replica's pores on the same plane.
    """
    plt = _plt()
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    nx, ny, nz = pore_xyz.shape
    mm = voxel_size * 1e3
    ext = (0, nx * mm, 0, ny * mm)
    panels = ["fit"]
    if grey_yx is not None:
        panels.insert(0, "grey")
    if replica_xy is not None:
        panels.append("replica")
    fig, axes = plt.subplots(
        1, len(panels), figsize=(4.6 * len(panels), 4.6), constrained_layout=True, squeeze=False
    )
    z = (k + 0.5) * voxel_size
    for ax, p in zip(axes[0], panels):
        if p == "grey":
            ax.imshow(grey_yx, origin="lower", extent=ext, cmap="gray", interpolation="nearest")
            ax.set_title(f"image, slice z = {z * 1e3:.3g} mm (file slice {k})", fontsize=9)
        elif p == "fit":
            sl = pore_xyz[:, :, k]
            ax.imshow(
                ~sl.T,
                origin="lower",
                extent=ext,
                cmap="gray",
                vmin=0,
                vmax=1,
                interpolation="nearest",
            )
            h = z - centres[:, 2]
            cut = np.abs(h) < radii
            rr = np.sqrt(np.maximum(radii[cut] ** 2 - h[cut] ** 2, 0.0))
            circles = [
                Circle((x * 1e3, y * 1e3), r * 1e3) for (x, y), r in zip(centres[cut, :2], rr)
            ]
            ax.add_collection(
                PatchCollection(circles, facecolor="none", edgecolor="tab:red", linewidth=0.7)
            )
            ax.set_xlim(ext[0], ext[1])
            ax.set_ylim(ext[2], ext[3])
            ax.set_title(
                f"pores (black) and {int(cut.sum())} fitted spheres cut by the slice", fontsize=9
            )
        else:
            rx, ry = replica_xy.shape
            ax.imshow(
                ~replica_xy.T,
                origin="lower",
                extent=(0, rx * mm, 0, ry * mm),
                cmap="gray",
                vmin=0,
                vmax=1,
                interpolation="nearest",
            )
            ax.set_title(
                f"replica (pores black), z = {z * 1e3:.3g} mm: pore fraction "
                f"{replica_xy.mean():.3f}",
                fontsize=9,
            )
        ax.set_xlabel("x / mm")
        ax.set_ylabel("y / mm")
    if title:
        fig.suptitle(title, fontsize=10)
    _save(fig, path)


def _steps(ax, edges, values, label, **kw):
    e = np.asarray(edges) * 1e6
    v = np.asarray(values, dtype=float)
    ax.stairs(v, e, label=label, **kw)


def plot_psd(
    path: str | Path, image: dict[str, Any], replica: dict[str, Any] | None = None, title: str = ""
) -> None:
    """PSD (volume per diameter), number density with the fits, overlap versus diameter.

    ``image`` and ``replica`` are :func:`optiporous.analysis.stats.sphere_statistics` dicts
    (the replica's measured on the image's bins).
    """
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4), constrained_layout=True)
    _psd_volume_panel(axes[0], image, replica)
    _psd_number_panel(axes[1], image, replica)
    _psd_overlap_panel(axes[2], image, replica)
    if title:
        fig.suptitle(title, fontsize=10)
    _save(fig, path)


def _psd_volume_panel(ax: Any, image: dict[str, Any], replica: dict[str, Any] | None) -> None:
    """Draw the pore volume fraction per diameter bin of the image and the replica."""
    for st, label, kw in (
        (image, "image", {"color": "k", "linewidth": 1.6}),
        (replica, "replica", {"color": "tab:red", "linewidth": 1.2}),
    ):
        if st is None:
            continue
        _steps(ax, st["psd"]["bin_edges_m"], st["psd"]["volume_fraction"], label, **kw)
    ax.set_xscale("log")
    ax.set_xlabel("pore diameter / µm")
    ax.set_ylabel("pore volume fraction per bin")
    ax.set_title("pore volume per diameter", fontsize=9)
    ax.legend(fontsize=8)


def _psd_number_panel(ax: Any, image: dict[str, Any], replica: dict[str, Any] | None) -> None:
    """Draw the number density per diameter of the image and the replica, with the fits."""
    for st, label, kw in (
        (image, "image", {"color": "k", "linewidth": 1.6}),
        (replica, "replica", {"color": "tab:red", "linewidth": 1.2}),
    ):
        if st is None:
            continue
        npsd = st["number_psd"]
        _steps(
            ax, npsd["bin_edges_m"], np.asarray(npsd["number_density_per_m"]) * 1e-6, label, **kw
        )
    _psd_fit_curves(ax, image)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("pore diameter / µm")
    ax.set_ylabel("number density / (1/µm)")
    ax.set_title("number of pores per diameter (fits by number)", fontsize=9)
    ax.legend(fontsize=8)


def _psd_fit_curves(ax: Any, image: dict[str, Any]) -> None:
    """Draw the exponential and lognormal number-PDF fits of the image."""
    from optiporous.packing.psd import ExponentialPSD, LognormalPSD

    fits = image.get("fits") or {}
    d = np.geomspace(image["moments"]["min_diameter_m"], image["moments"]["max_diameter_m"], 200)
    ex, ln = fits.get("exponential"), fits.get("lognormal")
    if ex is not None:
        pdf = ExponentialPSD(
            ex["mean_diameter_m"], ex["min_diameter_m"], ex["max_diameter_m"]
        ).number_pdf(d)
        ax.plot(
            d * 1e6,
            pdf * 1e-6,
            "--",
            color="tab:blue",
            label=f"exponential fit (KS {ex['ks_statistic']:.3f})",
        )
    if ln is not None and ln["min_diameter_m"] < ln["median_diameter_m"] < ln["max_diameter_m"]:
        pdf = LognormalPSD(
            ln["median_diameter_m"], ln["sigma"], ln["min_diameter_m"], ln["max_diameter_m"]
        ).number_pdf(d)
        ax.plot(
            d * 1e6,
            pdf * 1e-6,
            ":",
            color="tab:green",
            label=f"lognormal fit (KS {ln['ks_statistic']:.3f})",
        )


def _psd_overlap_panel(ax: Any, image: dict[str, Any], replica: dict[str, Any] | None) -> None:
    """Draw the mean overlap with neighbours per diameter of the image and the replica."""
    for st, label, kw in (
        (image, "image", {"color": "k", "marker": "o"}),
        (replica, "replica", {"color": "tab:red", "marker": "s"}),
    ):
        if st is None:
            continue
        ov = st["overlap_vs_diameter"]
        e = np.asarray(ov["bin_edges_m"])
        c = np.sqrt(e[:-1] * e[1:]) * 1e6
        m = np.array([np.nan if v is None else v for v in ov["mean_overlap"]])
        ax.plot(c, m, label=f"{label} (mean {st['mean_overlap']:.3f})", linestyle="-", **kw)
    ax.set_xscale("log")
    ax.set_xlabel("pore diameter / µm")
    ax.set_ylabel("mean overlap with neighbours")
    ax.set_ylim(bottom=0)
    ax.set_title("overlap o = (r_i + r_j - d) / (2 min r) vs diameter", fontsize=9)
    ax.legend(fontsize=8)

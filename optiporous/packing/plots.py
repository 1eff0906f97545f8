"""Picture of a packing: a mid-plane slice and the pore volume per diameter."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from optiporous.io import atomic_write_bytes
from optiporous.packing.pack import Packing
from optiporous.packing.psd import volume_per_diameter


def plot_packing(p: Packing, path: str | Path, psd=None) -> None:
    """Write a PNG with (left) the cut of the spheres by the plane z = box_z / 2 (periodic
    images included) and (right) the realised pore volume per diameter, with the requested
    distribution's volume density when ``psd`` is given (rescaled like the packing)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 5), constrained_layout=True)
    z0 = 0.5 * p.box[2]
    dz = p.centres[:, 2] - z0
    dz -= p.box[2] * np.round(dz / p.box[2])
    cut = np.abs(dz) < p.radii
    circles = []
    for c, r, h in zip(p.centres[cut], p.radii[cut], dz[cut]):
        rc = np.sqrt(r * r - h * h)
        for sx in (-1, 0, 1):
            for sy in (-1, 0, 1):
                x, y = c[0] + sx * p.box[0], c[1] + sy * p.box[1]
                if -rc < x < p.box[0] + rc and -rc < y < p.box[1] + rc:
                    circles.append(Circle((x * 1e3, y * 1e3), rc * 1e3))
    ax0.add_collection(PatchCollection(circles, facecolor="#4c72b0", edgecolor="k", lw=0.3))
    ax0.set_xlim(0, p.box[0] * 1e3)
    ax0.set_ylim(0, p.box[1] * 1e3)
    ax0.set_aspect("equal")
    ax0.set_xlabel("x / mm")
    ax0.set_ylabel("y / mm")
    ax0.set_title(f"slice z = {z0 * 1e3:.3g} mm: {p.n:,} spheres, phi = {p.packing_fraction:.4f}")

    h = volume_per_diameter(2.0 * p.radii)
    e = np.asarray(h["bin_edges_m"]) * 1e6
    ax1.stairs(
        np.asarray(h["volume_density_per_m"]) * 1e-6, e, fill=True, alpha=0.5, label="packing"
    )
    if psd is not None and len(e) > 2:
        scale = np.mean(2.0 * p.radii) / psd.mean_diameter_number()
        d = np.linspace(e[0], e[-1], 400) / scale * 1e-6
        cdf = np.asarray(psd.volume_cdf(d))
        dens = np.gradient(cdf, d * scale * 1e6)
        ax1.plot(d * scale * 1e6, dens, "k-", lw=1, label="requested (rescaled)")
    ax1.set_xlabel("pore diameter / um")
    ax1.set_ylabel("pore volume fraction per um")
    ax1.set_title("pore volume per diameter")
    ax1.legend()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())

"""Geometry metrics: pore sizes, PSD, open-cell fraction and the overlap of neighbours.

Overlap (the paper's "overlap between neighbouring pores", Fig. pore-metrics): for two pores
with equivalent-sphere radii ``r_i, r_j`` whose centres are ``d_ij`` apart (periodic minimum
image) and ``d_ij < r_i + r_j``, the pair overlap is

    o_ij = (r_i + r_j - d_ij) / (2 min(r_i, r_j))      in (0, 1]

(the depth of the lens relative to the smaller pore's diameter: 1 = the smaller pore lies
inside the larger one). A pore's overlap is the mean over its overlapping neighbours; the
open-cell fraction is the fraction of pores with at least one overlapping neighbour. Both use
equivalent spheres (exact for spherical pores, an approximation for ellipsoids).
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from optiporous.geometry.pores import PoreSet
from optiporous.packing.psd import volume_per_diameter


def overlap_metrics(pores: PoreSet, bins: int = 12) -> dict:
    r = 0.5 * pores.equivalent_diameters()
    n = pores.n
    out = {"open_cell_fraction": 0.0, "mean_overlap": 0.0,
           "overlap_vs_diameter": {"bin_edges_m": [], "mean_overlap": [], "count": []}}
    if n < 2:
        return out
    tree = cKDTree(np.mod(pores.centres, pores.cell), boxsize=pores.cell)
    pairs = tree.query_pairs(2.0 * float(r.max()), output_type="ndarray")
    if len(pairs) == 0:
        return out
    d = pores.centres[pairs[:, 0]] - pores.centres[pairs[:, 1]]
    d -= pores.cell * np.round(d / pores.cell)
    dist = np.linalg.norm(d, axis=1)
    ri, rj = r[pairs[:, 0]], r[pairs[:, 1]]
    hit = dist < ri + rj
    pairs, dist, ri, rj = pairs[hit], dist[hit], ri[hit], rj[hit]
    o = np.clip((ri + rj - dist) / (2.0 * np.minimum(ri, rj)), 0.0, 1.0)
    s = np.zeros(n)
    c = np.zeros(n)
    np.add.at(s, pairs[:, 0], o)
    np.add.at(s, pairs[:, 1], o)
    np.add.at(c, pairs[:, 0], 1)
    np.add.at(c, pairs[:, 1], 1)
    has = c > 0
    per = np.where(has, s / np.maximum(c, 1), 0.0)
    dia = 2 * r
    edges = np.geomspace(dia.min(), dia.max() * (1 + 1e-9), bins + 1) if dia.max() > dia.min() \
        else np.array([dia.min() * 0.995, dia.min() * 1.005])
    k = np.clip(np.searchsorted(edges, dia, side="right") - 1, 0, len(edges) - 2)
    mo, cnt = [], []
    for b in range(len(edges) - 1):
        m = (k == b) & has
        cnt.append(int(m.sum()))
        mo.append(float(per[m].mean()) if m.any() else None)
    out["open_cell_fraction"] = float(has.mean())
    out["mean_overlap"] = float(per[has].mean()) if has.any() else 0.0
    out["overlap_vs_diameter"] = {"bin_edges_m": edges.tolist(), "mean_overlap": mo,
                                  "count": cnt}
    return out


def geometry_metrics(pores: PoreSet, porosity: float, porosity_error: float) -> dict:
    """metrics.json content (without mesh quantities)."""
    d = pores.equivalent_diameters()
    return {
        "porosity": float(porosity),
        "porosity_error": float(porosity_error),
        "n_pores": pores.n,
        "phase": pores.phase,
        "cell_m": pores.cell.tolist(),
        "box_m": pores.box.tolist(),
        "mean_pore_diameter_m": float(d.mean()),
        "median_pore_diameter_m": float(np.median(d)),
        "psd": volume_per_diameter(d),
        **overlap_metrics(pores),
    }

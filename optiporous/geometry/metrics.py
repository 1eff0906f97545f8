"""Geometry metrics: pore sizes, PSD, open-cell fraction and the overlap of neighbours.

Overlap (the paper's "overlap between neighbouring pores", Fig. pore-metrics): for two pores
with equivalent-sphere radii ``r_i, r_j`` whose centres are ``d_ij`` apart (periodic minimum
image) and ``d_ij < r_i + r_j``, the pair overlap is

    o_ij = (r_i + r_j - d_ij) / (2 min(r_i, r_j))      in (0, 1]

(the depth of the lens relative to the smaller pore's diameter: 1 = the smaller pore lies
inside the larger one). A pore's overlap is the mean over its overlapping neighbours; the
open-cell fraction is the fraction of pores with at least one overlapping neighbour. Both use
equivalent spheres (exact for spherical pores, an approximation for ellipsoids). The same
functions (:func:`pair_overlaps`, :func:`overlap_statistics`, weighted) serve the spheres
fitted to an image (:mod:`optiporous.analysis.stats`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from optiporous.geometry.pores import PoreSet
from optiporous.packing.psd import volume_per_diameter


def pair_overlaps(centres: np.ndarray, radii: np.ndarray, cell: np.ndarray | None = None):
    """Overlapping pairs and their overlap :math:`o_{ij}`.

    Parameters
    ----------
    centres : ndarray, shape (N, 3)
        Sphere centres (m).
    radii : ndarray, shape (N,)
    cell : ndarray, shape (3,), optional
        Periodic cell (minimum image); None: plain distances.

    Returns
    -------
    pairs : ndarray of int, shape (P, 2)
    overlap : ndarray, shape (P,)
        :math:`o_{ij}`, clipped to [0, 1].
    """
    c = np.asarray(centres, dtype=np.float64)
    r = np.asarray(radii, dtype=np.float64)
    if r.size < 2:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    if cell is not None:
        cell = np.asarray(cell, dtype=np.float64)
        tree = cKDTree(np.mod(c, cell) % cell, boxsize=cell)
    else:
        tree = cKDTree(c)
    pairs = tree.query_pairs(2.0 * float(r.max()), output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    dv = c[pairs[:, 0]] - c[pairs[:, 1]]
    if cell is not None:
        dv -= cell * np.round(dv / cell)
    dist = np.linalg.norm(dv, axis=1)
    ri, rj = r[pairs[:, 0]], r[pairs[:, 1]]
    hit = dist < ri + rj
    pairs, dist, ri, rj = pairs[hit], dist[hit], ri[hit], rj[hit]
    o = np.clip((ri + rj - dist) / (2.0 * np.minimum(ri, rj)), 0.0, 1.0)
    return pairs, o


def overlap_statistics(
    centres: np.ndarray,
    radii: np.ndarray,
    edges: np.ndarray,
    cell: np.ndarray | None = None,
    weights: np.ndarray | None = None,
) -> dict[str, Any]:
    """Mean overlap, open-cell fraction and overlap versus diameter (bins ``edges``, m).

    Parameters
    ----------
    centres, radii
        All spheres (every one is a possible neighbour).
    edges
        Diameter bin edges (m).
    cell
        Periodic cell, or None.
    weights
        Weight of each sphere in the averages (0: a neighbour only, e.g. cut by the image
        border); None: 1.

    Returns
    -------
    dict
        ``mean_overlap`` (weighted mean of the per-sphere mean overlap over the spheres that
        have an overlapping neighbour), ``open_cell_fraction`` (weighted fraction of spheres
        with one), ``n_overlapping_pairs`` and ``overlap_vs_diameter = {bin_edges_m,
        mean_overlap (None for an empty bin), count}`` (``count``: spheres with weight > 0 and
        an overlapping neighbour in the bin).
    """
    r = np.asarray(radii, dtype=np.float64)
    n = r.size
    w = np.ones_like(r) if weights is None else np.asarray(weights, dtype=np.float64)
    pairs, o = pair_overlaps(centres, r, cell)
    s = np.zeros(n)
    cnt = np.zeros(n)
    if len(o):
        np.add.at(s, pairs[:, 0], o)
        np.add.at(s, pairs[:, 1], o)
        np.add.at(cnt, pairs[:, 0], 1)
        np.add.at(cnt, pairs[:, 1], 1)
    has = cnt > 0
    per = np.where(has, s / np.maximum(cnt, 1), 0.0)
    k = np.clip(np.searchsorted(edges, 2 * r, side="right") - 1, 0, len(edges) - 2)
    mo, c = [], []
    for b in range(len(edges) - 1):
        m = (k == b) & has & (w > 0)
        c.append(int(m.sum()))
        mo.append(float(np.sum(w[m] * per[m]) / np.sum(w[m])) if m.any() else None)
    wh = w * has
    return {
        "mean_overlap": float(np.sum(wh * per) / np.sum(wh)) if wh.sum() > 0 else 0.0,
        "open_cell_fraction": float(wh.sum() / w.sum()) if w.sum() > 0 else 0.0,
        "n_overlapping_pairs": int(len(o)),
        "overlap_vs_diameter": {
            "bin_edges_m": np.asarray(edges).tolist(),
            "mean_overlap": mo,
            "count": c,
        },
    }


def overlap_metrics(pores: PoreSet, bins: int = 12) -> dict:
    """Open-cell fraction, mean overlap and overlap versus diameter (``bins`` geometric bins)
    of a PoreSet's equivalent spheres (periodic), the metrics.json part of the module's
    definition (:func:`overlap_statistics` with unit weights)."""
    r = 0.5 * pores.equivalent_diameters()
    out = {
        "open_cell_fraction": 0.0,
        "mean_overlap": 0.0,
        "overlap_vs_diameter": {"bin_edges_m": [], "mean_overlap": [], "count": []},
    }
    if pores.n < 2:
        return out
    dia = 2 * r
    edges = (
        np.geomspace(dia.min(), dia.max() * (1 + 1e-9), bins + 1)
        if dia.max() > dia.min()
        else np.array([dia.min() * 0.995, dia.min() * 1.005])
    )
    st = overlap_statistics(pores.centres, r, edges, cell=pores.cell)
    return {k: st[k] for k in out}


def orientation_tensors(pores: PoreSet) -> dict:
    """Second-order orientation tensors ``A = <n n^T>`` (Advani & Tucker 1987) of the pores'
    long axes (local x) and short axes (local y), in the global frame, weighted by volume
    (the pores that fill the space count by what they fill; overlaps are counted in each
    pore): trace 1; ``I / 3`` isotropic, ``e e^T`` all along ``e``; None without pores.
    Spherical pores have no axes: the tensors of a sphere are reported as they were drawn."""
    w = pores.volumes
    total = math.fsum(w)
    out = {}
    for name, k in (("long_axis_tensor", 0), ("short_axis_tensor", 1)):
        n = pores.rotations[:, :, k]
        # correctly rounded sums (math.fsum): the same bytes on every machine
        out[name] = [
            [math.fsum(w * n[:, i] * n[:, j]) / total if pores.n else None for j in range(3)]
            for i in range(3)
        ]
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
        "orientation": orientation_tensors(pores),
        **overlap_metrics(pores),
    }

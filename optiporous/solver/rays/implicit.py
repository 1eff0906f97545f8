r"""Radiative exchange on the exact surface of a union of ellipsoids, traced without a mesh.

The pores of a generated sample are ellipsoids, so the rays need no mesh: every ray is
intersected with the ellipsoids themselves (the two roots of a quadratic per ellipsoid, found
through a uniform grid over the sample box; :mod:`._implicit`), and a crossing counts only
where it lies on the surface of the union — inside no other pore.  The physics is that of the
mesh tracer (:mod:`.tracer`, Notes): Lambert emission into the gas, black plates at both ends
of ``axis``, specular mirrors at the four side faces, absorption at the first hit (``paper``:
view factors) or with probability :math:`\varepsilon` and diffuse re-emission otherwise
(``gray``: Gebhart factors).

Elements
--------
Emission points are drawn uniform in area on every ellipsoid (``rays_per_area`` per m^2 of
surface; a point of the unit sphere ``s`` maps to ``x = C + R diag(a, b, c) s`` and is kept
with probability :math:`J(s)/J_{max}`, :math:`J = abc\,|s/(a, b, c)|` the area element of the
map), and kept where they lie on the union's surface inside the box.  Each ray carries the
area :math:`1/\rho` (``rho = rays_per_area``), so the surface area is estimated by the rays
themselves, without bias.  The elements of the exchange are the lattice cells of spacing
``dx``: a ray belongs to the cell half a spacing behind its emission point (into the solid)
and is absorbed by the cell half a spacing behind its absorption point — the resolution the
lattice's particles have.  An element's exchange fraction to another is the fraction of its
rays that the other absorbed, its area the rays it emitted times :math:`1/\rho`.

Textured pores
--------------
The surface ``r(u) = r_0(u) (1 + A n(u))`` (:mod:`optiporous.texture`) lies in the shell
between the ellipsoids scaled by ``1 -+ 3A``; a ray's crossing is the first change of sign
of ``F = rho - 1 - A n(u)`` along it in that shell, found by a scan and refined by regula
falsi (:mod:`._shape`).  An emission point of the ellipsoid is moved along its direction from
the centre onto the textured surface and emits, in expectation, as many rays as the ratio of
the textured area element to the smooth one (``floor(w + U)``), so the rays stay uniform in
the textured area.

References: Amanatides & Woo, "A fast voxel traversal algorithm for ray tracing",
Eurographics 1987 (the grid walk); Modest, *Radiative Heat Transfer* (3rd ed., 2013), ch. 8.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from optiporous import fixedmath as fm
from optiporous.solver.rays import _implicit, _kernels, _shape, _union, pool
from optiporous.solver.rays.tracer import NUDGE, Exchange, PendingExchange, read_only
from optiporous.texture import N_CLIP

__all__ = ["CellExchange", "start_implicit_exchange"]


@dataclass(frozen=True, eq=False)
class CellExchange(Exchange):
    """An :class:`~optiporous.solver.rays.tracer.Exchange` whose elements are lattice cells.

    Attributes
    ----------
    cells : (E,) int64
        Flat index ``(i * ny + j) * nz + k`` of each element's lattice cell (increasing);
        ``areas`` is the surface each emitted (m^2; 0 for a cell that only absorbed),
        ``normals`` zeros (a cell has no single normal).
    """

    cells: np.ndarray


def _grid(box: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Grid cells per axis: edge about the median bounding radius, at most ~``8 M + 1000``
    cells in all (the ellipsoids' hash of :mod:`optiporous.geometry.implicit` does the same)."""
    cap = 8 * len(radii) + 1000
    h = max(float(np.median(radii)), fm.cbrt_scalar(float(np.prod(box)) / cap))
    while True:
        g = np.maximum(1, np.floor(box / h)).astype(np.int64)
        if int(np.prod(g)) <= cap:
            return g
        h *= 1.05


def _texture(texture: tuple | None, m: int) -> _shape.Texture:
    """The kernels' :class:`._shape.Texture` (``amp = 0`` and empty arrays: smooth)."""
    if texture is None or float(texture[0]) == 0.0:
        return _shape.Texture(
            0.0, np.zeros((0, 3)), np.zeros((3, 0)), np.zeros(0), 0.0, np.zeros((2, 0))
        )
    amp, shifts, k, ph, correlation = texture
    return _shape.Texture(
        float(amp),
        np.ascontiguousarray(shifts, dtype=np.float64).reshape(m, 3),
        np.ascontiguousarray(k, dtype=np.float64).reshape(3, -1),
        np.ascontiguousarray(ph, dtype=np.float64).reshape(-1),
        min(0.25 * float(correlation), 0.25),
        np.zeros((2, 0)),  # each range allocates its own
    )


def start_implicit_exchange(
    centres,
    semi_axes,
    rotations,
    void: bool,
    box,
    axis: int,
    dx: float,
    lattice,
    *,
    emissivity: float = 0.9,
    model: str = "paper",
    rays_per_area: float,
    seed: int = 0,
    max_bounces: int = 100,
    max_mirrors: int = 1000,
    helpers: int | None = None,
    exit_search: str = "hops",
    texture: tuple | None = None,
) -> PendingExchange:
    """Exchange factors between the lattice cells under the surface of a union of ellipsoids,
    begun on ``helpers`` background threads (default: the usable cores minus one).

    Parameters
    ----------
    centres, semi_axes : (M, 3) float
        The ellipsoids that cut the box (periodic images included), m.
    rotations : (M, 3, 3) float
        Local-to-global rotations (column k = local axis k).
    void : bool
        True where the ellipsoids are the gas (a foam), False where they are solid.
    box : (3,) float
        The sample ``[0, box]``, m.
    axis : int
        Heat-flow axis: hot plate at coordinate 0, cold plate at ``box[axis]``.
    dx : float
        Lattice spacing (m); ``lattice`` (3,) int the cells per axis.
    emissivity, model, max_bounces, max_mirrors
        As :func:`optiporous.solver.rays.exchange_factors`.
    rays_per_area : float
        Emitted rays per m^2 of pore surface.
    seed : int
        Root of the random streams (one per fixed range of ellipsoids).
    exit_search : {"hops", "grid"}
        How a ray in the gas of a foam finds where it leaves the union: from pore to pore
        through the windows (``hops``, :func:`._union.exit_of_union`), or by walking the
        grid cells and testing every ellipsoid there (``grid``, as around solid pores).  Both
        give the same bits; ``grid`` is the check of ``hops`` (smooth pores only).
    texture : (amplitude, shifts, wave_vectors, phases, correlation), optional
        Textured ellipsoids (:mod:`optiporous.texture`): ``r(u) = r_0(u) (1 + A n(u))`` with
        each ellipsoid's field shift (M, 3), the field's modes (3, Q) and (Q,), and its
        correlation length; the rays scan for the surface in steps of a quarter of it (at
        most a quarter of the smallest semi-axis; :mod:`._shape`).

    Returns
    -------
    PendingExchange
        ``.result()`` gives the :class:`CellExchange`.
    """
    cen = np.ascontiguousarray(centres, dtype=np.float64).reshape(-1, 3)
    semi = np.ascontiguousarray(semi_axes, dtype=np.float64).reshape(-1, 3)
    rot = np.ascontiguousarray(rotations, dtype=np.float64).reshape(-1, 3, 3)
    b = np.ascontiguousarray(box, dtype=np.float64)
    lat = np.ascontiguousarray(lattice, dtype=np.int64)
    tx = _texture(texture, len(cen))
    if tx.amp > 0.0 and void and exit_search != "hops":
        raise ValueError("exit_search='grid' traces smooth pores only; textured foams hop")
    srt = np.sort(semi, axis=1)
    lam = float(rays_per_area) * 4.0 * np.pi * srt[:, 1] * srt[:, 2]  # proposals per ellipsoid
    radii = srt[:, 2] * (1.0 + N_CLIP * tx.amp) * (1.0 + 1e-9) + 1e-12 * float(b.max())
    ng = _grid(b, radii) if len(radii) else np.ones(3, np.int64)
    h = b / ng
    start, items = _union.build_grid(cen, radii, h, ng)
    args = (
        lam, cen, rot, 1.0 / semi, semi, radii * radii, start, items, h, ng, b, int(axis),
        bool(void), exit_search == "hops", float(dx), lat, model == "gray", float(emissivity),
        int(max_bounces), int(max_mirrors), NUDGE * float(b.max()),
    )  # fmt: skip
    cum = np.concatenate([[0.0], np.cumsum(lam)])
    bounds = np.searchsorted(cum, np.linspace(0.0, cum[-1], pool.CHUNKS + 1)[1:-1])
    edges = np.unique(np.concatenate([[0], bounds, [len(lam)]]))
    streams = np.random.SeedSequence(seed).spawn(len(edges) - 1)
    jobs = [
        (int(lo), int(hi), int(s.generate_state(1)[0]))
        for lo, hi, s in zip(edges[:-1], edges[1:], streams)
    ]

    def one(lo: int, hi: int, s: int):
        cap = int(cum[hi] - cum[lo]) + 1024
        keys, stats = _implicit.trace_range(lo, hi, s, *args, cap, tx)
        keys.sort(kind="stable")  # radix sort, on the range's thread
        return _kernels.runs(keys, np.zeros(0, np.int64)), stats

    n_threads = pool.usable_threads() - 1 if helpers is None else helpers
    stride = int(np.prod(lat)) + 3

    def merge(parts):
        return _collect(parts, bg, stride, 1.0 / float(rays_per_area))

    # the thread that ends the last range merges them: a helper, while the caller still solves
    bg = pool.BackgroundMap(one, jobs, n_threads, finish=merge)
    return PendingExchange(lambda parts: bg.final if jobs else merge(parts), bg)


def _collect(parts, bg, stride: int, ray_area: float) -> CellExchange:
    """Merge the ranges' distinct keys ``src * stride + dst`` and their counts into a
    :class:`CellExchange`."""
    t_merge = time.perf_counter()
    stats = sum(p[1] for p in parts) if parts else np.zeros(_implicit.N_STATS, np.int64)
    keys = np.concatenate([p[0][0] for p in parts]) if parts else np.zeros(0, np.int64)
    counts = np.concatenate([p[0][1] for p in parts]) if parts else np.zeros(0, np.int64)
    bounds = np.cumsum([0] + [len(p[0][0]) for p in parts], dtype=np.int64)
    uk, cnt = _kernels.merge_runs(keys, counts, bounds)  # each range's keys are sorted
    cells, src, dst, fraction, hot, cold, lost, emitted = _kernels.cell_exchange(uk, cnt, stride)
    traced = 0.0 if bg.first_start is None else bg.last_end - bg.first_start
    trace_s = traced + time.perf_counter() - t_merge
    n_rays = int(stats[0])
    return CellExchange(
        *read_only(
            src, dst, fraction, hot, cold, lost, emitted * ray_area, np.zeros((len(cells), 3))
        ),
        n_rays=n_rays,
        n_backface=0,
        n_lost=int(stats[1]),
        trace_s=trace_s,
        rays_per_s=n_rays / trace_s if trace_s > 0 else 0.0,
        cells=read_only(cells)[0],
    )

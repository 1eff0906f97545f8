r"""Monte-Carlo radiative exchange factors between the pore-surface triangles of a sample.

The sample is the box ``[0, Lx] x [0, Ly] x [0, Lz]``; heat flows along ``axis``. The box face
at coordinate 0 of that axis is the hot plate, the face at ``L[axis]`` the cold plate (both
black absorbers); the four other faces are adiabatic and act as specular mirrors, which is
the same as tracing in the periodically mirrored geometry. Every triangle of the pore
surface emits diffusely into the side its normal points to (the void). Rays are traced with
Embree (:mod:`embreex`, robust/watertight mode; :mod:`.scene`) in batches; everything else
(ray generation, box exit, mirroring, diffuse re-emission, bookkeeping) runs in numba kernels
on plain arrays (:mod:`._kernels`), so no Python code runs per ray.  The rays are split into
fixed ranges with their own random streams, traced by a pool of threads (:mod:`.pool`).

Notes
-----
**Emission.** Triangle ``i`` (area :math:`A_i` in m^2, temperature :math:`T_i` in K) is a
diffuse (Lambert) emitter sending :math:`\varepsilon \sigma A_i T_i^4` (W) into the void,
:math:`\sigma = 5.670 \times 10^{-8}` W m^-2 K^-4. Its emission is represented by
``rays_per_element`` rays of equal power, with origins uniform on the triangle
(:math:`p = (1 - \sqrt{\xi_1}) v_0 + \sqrt{\xi_1}(1 - \xi_2) v_1 + \sqrt{\xi_1}\xi_2 v_2`)
and directions cosine-distributed about its normal (:math:`\sin\theta = \sqrt{\xi_3}`,
:math:`\phi = 2\pi\xi_4`), the standard Monte Carlo sampling of diffuse surface
exchange [1]_.

**Boundaries.** The hot plate (coordinate 0 of ``axis``) and the cold plate (coordinate
``box[axis]``) are black: every ray reaching them is absorbed there. The four side faces
are adiabatic; a ray reaching one is reflected specularly (the component of its
direction normal to that face changes sign), which is the same as tracing in the
geometry mirrored at that face.

**Exchange factors.** With ``model="paper"`` every ray is absorbed by the first
triangle it hits, so ``fraction`` estimates the diffuse view factor :math:`F_{ij}` (the
exchange of black surfaces, the emission scaled by :math:`\varepsilon`). With
``model="gray"`` (opaque gray diffuse surfaces, reflectivity :math:`\rho = 1 -
\varepsilon`) a ray hitting a triangle is absorbed with probability
:math:`\varepsilon` and otherwise re-emitted diffusely from the hit point, so
``fraction`` estimates Gebhart's absorption factor :math:`B_{ij}` [2]_, the fraction of
the emission of ``i`` eventually absorbed by ``j``, which solves

.. math:: B_{ij} = F_{ij} \varepsilon + \sum_k F_{ik} (1 - \varepsilon) B_{kj}

(the plates entering as black :math:`k` with :math:`B_{kj} = 0`). In both models the
estimates conserve energy exactly, :math:`\sum_j F_{ij} + F_{i,hot} + F_{i,cold} = 1`
(with ``lost``; ``to_hot`` and ``to_cold`` are :math:`F_{i,hot}`, :math:`F_{i,cold}`),
and obey reciprocity up to the Monte-Carlo noise, :math:`A_i F_{ij} = A_j F_{ji}`
(gray: :math:`\varepsilon A_i B_{ij} = \varepsilon A_j B_{ji}`).

**Conductances.** The net exchange between two triangles is :math:`Q_{ij} =
\varepsilon \sigma A_i F_{ij} (T_i^4 - T_j^4)` (W); linearised about the mean
temperature :math:`\bar T`, :math:`Q_{ij} \approx G_{ij} (T_i - T_j)` with the
conductance (W/K)

.. math:: G_{ij} = 4 \sigma \bar T^3 \varepsilon A_i F_{ij}

(:math:`B_{ij}` in place of :math:`F_{ij}` for ``gray``). The caller symmetrises it,
:math:`(G_{ij} + G_{ji}) / 2`, to remove the statistical violation of reciprocity; the
plates enter the same way through ``to_hot`` and ``to_cold``.

**Tracing.** The next event of a ray is the nearer of the first triangle hit (Embree,
float32, robust mode, i.e. watertight along shared edges; the search is limited to the
box) and its analytic exit through the box (float64). Origins of emitted and reflected
rays are moved ``NUDGE`` (1e-7) times the largest box edge off their triangle along its
normal. A hit of the triangle the ray has just left (impossible for a flat triangle; a
float32 artefact) is re-traced from an origin moved one more nudge in front of it. A hit
on the *back* side of a triangle (direction . normal > 0) means the ray leaked into the
solid through a crack in the mesh: it is absorbed there and counted in
``n_backface``. Rays are traced in waves of at most ``batch`` primary rays, each wave's
survivors (mirrored or reflected rays) being re-traced until none is left, so that the
memory does not grow with the mesh; no Python code runs per ray.

References
----------
.. [1] M. F. Modest, *Radiative Heat Transfer*, 3rd ed., Academic Press, 2013,
   ch. 8 "The Monte Carlo method for surface exchange".
.. [2] B. Gebhart, "Surface temperature calculations in radiant surroundings of arbitrary
   complexity - for gray, diffuse radiation", Int. J. Heat Mass Transfer 3 (1961)
   341-346.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from optiporous.solver.rays import _kernels, pool
from optiporous.solver.rays.checks import validate_inputs
from optiporous.solver.rays.scene import LazyScene, trace_range

__all__ = [
    "NUDGE",
    "Exchange",
    "PendingExchange",
    "exchange_factors",
    "shared_scene",
    "start_exchange_factors",
]

#: Origins of emitted and re-emitted rays are moved this far (relative to the largest box
#: edge) off their triangle along its normal. Embree works in float32 (after centring the
#: geometry at the origin, one float32 unit is <= 6e-8 of the largest edge), so 1e-7 keeps
#: the origin in front of its own triangle (a self-hit that still happens is detected and
#: re-traced, see ``_kernels.resolve``; the rates measured are in ``benchmarks/README.md``).
#: The shift is far below a mesh edge, so it does not bias the view factors.
NUDGE = 1e-7


@dataclass(frozen=True, eq=False)
class Exchange:
    """Monte-Carlo exchange factors of the triangles of a pore surface (see
    :func:`exchange_factors`).

    Attributes
    ----------
    src, dst : (P,) int64
        Source (emitting) and absorbing triangle of each nonzero pair, unique pairs sorted by
        ``(src, dst)``; ``src == dst`` (self-absorption after reflections or mirrors) included.
    fraction : (P,) float64
        Fraction of the rays emitted by ``src`` that were absorbed by ``dst``: the view factor
        ``F_ij`` (model ``"paper"``) or the Gebhart factor ``B_ij`` (model ``"gray"``).
    to_hot, to_cold : (F,) float64
        Fraction of each triangle's rays absorbed by the hot plate (coordinate 0 of ``axis``)
        and by the cold plate (coordinate ``L[axis]``).
    lost : (F,) float64
        Fraction of each triangle's rays given up (more than ``max_mirrors`` mirror reflections
        in a row; should be rare). For every triangle ``i``:
        ``sum(fraction[src == i]) + to_hot[i] + to_cold[i] + lost[i] == 1``.
    areas : (F,) float64
        Triangle areas in m^2.
    normals : (F, 3) float64
        Unit normals (right-hand rule on the vertex order), pointing into the void.
    n_rays : int
        Ray segments traced by Embree, including re-emissions and segments after mirrors.
    n_backface : int
        Rays that hit the back side of a triangle (leaked into the solid through a crack in
        the mesh); absorbed at that triangle.
    n_lost : int
        Rays given up after ``max_mirrors`` mirror reflections in a row
        (``sum(lost) * rays_per_element``).
    trace_s : float
        Wall time of building the Embree scene and tracing, in s.
    rays_per_s : float
        ``n_rays / trace_s``.
    """

    src: np.ndarray
    dst: np.ndarray
    fraction: np.ndarray
    to_hot: np.ndarray
    to_cold: np.ndarray
    lost: np.ndarray
    areas: np.ndarray
    normals: np.ndarray
    n_rays: int
    n_backface: int
    n_lost: int
    trace_s: float
    rays_per_s: float


def read_only(*arrays):
    for a in arrays:
        a.flags.writeable = False
    return arrays


def exchange_factors(
    vertices,
    faces,
    box,
    axis,
    *,
    emissivity=0.9,
    model="paper",
    rays_per_element=64,
    seed=0,
    max_bounces=100,
    max_mirrors=1000,
    batch=1 << 20,
) -> Exchange:
    r"""Radiative exchange factors of the pore-surface triangles by Monte-Carlo ray tracing.

    Every triangle emits ``rays_per_element`` diffuse rays into the void; each ray is
    followed through the sample box (side faces mirrors, hot and cold plates black) until a
    triangle or a plate absorbs it. The result is, per source triangle, the fraction of its
    rays absorbed by every other triangle (the view factor :math:`F_{ij}` for
    ``model="paper"``, the Gebhart factor :math:`B_{ij}` for ``model="gray"``) and by the
    two plates. See the module docstring (Notes) for the physics and the tracing.

    Parameters
    ----------
    vertices : (V, 3) array_like of float
        Vertex positions in m, inside the box ``[0, box]`` (1e-6 of the box tolerated).
    faces : (F, 3) array_like of int
        Triangles (vertex indices); the normal :math:`(v_1 - v_0) \times (v_2 - v_0)` points
        into the void, the side the triangle emits into. Triangles lying on the box faces
        must already be removed. ``F = 0`` gives an empty result.
    box : (3,) array_like of float
        Edge lengths ``(Lx, Ly, Lz)`` of the sample box ``[0, Lx] x [0, Ly] x [0, Lz]``, m.
    axis : int
        Heat-flow axis (0, 1, 2 for x, y, z): the hot plate is the box face at coordinate 0
        of this axis, the cold plate the face at ``box[axis]``.
    emissivity : float, optional
        Hemispherical total emissivity :math:`\varepsilon \in (0, 1]` of the pore surface.
        Only the ``gray`` tracing depends on it (``paper`` factors are geometric).
    model : {"paper", "gray"}, optional
        ``"paper"``: absorption at the first triangle hit (view factors). ``"gray"``:
        absorption with probability :math:`\varepsilon`, diffuse reflection otherwise
        (Gebhart factors).
    rays_per_element : int or (F,) int array, optional
        Rays emitted per triangle (>= 1), or a number per triangle (>= 0; a triangle without
        rays gets zero fractions). The statistical error of a fraction ``p`` is
        :math:`\sqrt{p (1 - p) / N}`, ``N`` = the triangle's rays.
    seed : int or None, optional
        Root of a :class:`numpy.random.SeedSequence` spawned into one stream per fixed range
        of rays, the only source of randomness: the same seed (and ``batch``) gives identical
        results, whatever the number of threads that trace the ranges.
    max_bounces : int, optional
        ``gray`` only (>= 0): a ray reflected this many times is absorbed by the next
        triangle it hits.
    max_mirrors : int, optional
        A ray needing more than this many mirror reflections in a row (no triangle hit in
        between; re-traced self-hits, see the module's Notes, count too) is given up and counted in
        ``lost`` (>= 0).
    batch : int, optional
        Primary rays per wave (>= 1); the working memory is about 200 bytes per ray
        (200 MB at the default), plus 24 bytes per distinct (src, dst) pair.

    Returns
    -------
    Exchange
        Sparse exchange fractions ``(src, dst, fraction)``, the plate fractions ``to_hot``,
        ``to_cold``, the ``lost`` fraction, triangle ``areas`` (m^2) and unit ``normals``,
        and ray statistics; all arrays are read-only.

    Raises
    ------
    ValueError
        On an input breaking the rule stated in the message (shapes, dtypes, face indices,
        degenerate triangles, triangles outside the box, parameter types and ranges).

    """
    return start_exchange_factors(
        vertices,
        faces,
        box,
        axis,
        emissivity=emissivity,
        model=model,
        rays_per_element=rays_per_element,
        seed=seed,
        max_bounces=max_bounces,
        max_mirrors=max_mirrors,
        batch=batch,
    ).result()


class PendingExchange:
    """Exchange factors being traced in the background (:func:`start_exchange_factors`)."""

    def __init__(self, finish, pool=None):
        self._finish, self._pool = finish, pool

    def cancel(self) -> None:
        """Stop starting new ray ranges (for a caller that gave up)."""
        if self._pool is not None:
            self._pool.cancel()

    def result(self) -> Exchange:
        """The :class:`Exchange`; traces the ranges still left in the calling thread."""
        return self._finish(None if self._pool is None else self._pool.result())


def shared_scene(vertices, faces, box) -> LazyScene:
    """The Embree scene of the triangles ``faces`` on ``vertices`` in the ``box`` (built on
    first use), for several :func:`start_exchange_factors` calls on the same triangles."""
    v = np.asarray(vertices, dtype=np.float64)
    return LazyScene(v, np.asarray(faces), 0.5 * np.asarray(box, dtype=np.float64))


def start_exchange_factors(
    vertices,
    faces,
    box,
    axis,
    *,
    emissivity=0.9,
    model="paper",
    rays_per_element=64,
    seed=0,
    max_bounces=100,
    max_mirrors=1000,
    batch=1 << 20,
    helpers: int | None = None,
    scene: LazyScene | None = None,
) -> PendingExchange:
    """:func:`exchange_factors` (same parameters, checked now) begun on ``helpers`` background
    threads (default: the usable cores minus one), so that the caller can do other work —
    the conduction solve — meanwhile; :meth:`PendingExchange.result` joins in with the calling
    thread and returns the same :class:`Exchange` as :func:`exchange_factors` (the ray ranges
    and their random streams are fixed). ``trace_s`` is the wall time from the start of the
    first range to the end of the last one, shared cores included.  ``scene``: the Embree
    scene of these triangles from an earlier call (:func:`shared_scene`; the heat-flow
    directions of one sample share it), else it is built here.
    """
    (v, f, b, axis, emissivity, model, R, max_bounces, max_mirrors, batch) = validate_inputs(
        vertices,
        faces,
        box,
        axis,
        emissivity,
        model,
        rays_per_element,
        max_bounces,
        max_mirrors,
        batch,
    )
    nf = len(f)
    areas, (v0, e1, e2, nrm, t1, t2) = _triangle_frames(v, f)
    if nf == 0:
        empty = _empty_exchange(areas, nrm)
        return PendingExchange(lambda parts: empty)

    center = 0.5 * b  # centre the float32 geometry: halves its rounding
    scene = LazyScene(v, f, center) if scene is None else scene
    eps = NUDGE * float(b.max())
    gray = model == "gray"

    counts = np.full(nf, R, dtype=np.int64) if np.ndim(R) == 0 else R
    cum = np.concatenate([[0], np.cumsum(counts)])
    n_total = int(cum[-1])
    geo = (
        counts,
        cum,
        v0,
        e1,
        e2,
        nrm,
        t1,
        t2,
        eps,
        b,
        axis,
        center,
        gray,
        emissivity,
        max_bounces,
        max_mirrors,
        nf,
        batch,
    )

    # Embree and the kernels release the GIL, so the fixed ranges are traced in parallel by
    # helper threads and the caller
    jobs = pool.ray_ranges(n_total, seed)
    bg = pool.BackgroundMap(
        lambda lo, hi, rng: trace_range(scene.get(), geo, lo, hi, rng),
        jobs,
        pool.usable_threads() - 1 if helpers is None else helpers,
    )
    return PendingExchange(lambda parts: _collect(parts, bg, nf, counts, areas, nrm), bg)


def _triangle_frames(v: np.ndarray, f: np.ndarray):
    """Triangle areas (F,) in m^2 and the frames the kernels use, each (F, 3) contiguous: the
    first vertex ``v0``, the edges ``e1 = v1 - v0``, ``e2 = v2 - v0``, the unit normal ``nrm``
    and the unit tangents ``t1`` (along ``e1``) and ``t2 = nrm x t1``.  ValueError for a
    degenerate triangle."""
    nf = len(f)
    v0 = v[f[:, 0]]
    e1 = v[f[:, 1]] - v0
    e2 = v[f[:, 2]] - v0
    cr = np.cross(e1, e2)
    dbl = np.linalg.norm(cr, axis=1)
    bad = np.flatnonzero(~(dbl > 0.0))
    if len(bad):
        raise ValueError(
            f"exchange_factors: triangles must have a nonzero area, but "
            f"{len(bad)} are degenerate (first: {bad[:5].tolist()})"
        )
    areas = 0.5 * dbl
    nrm = cr / dbl[:, None] if nf else np.zeros((0, 3))
    t1 = e1 / np.linalg.norm(e1, axis=1)[:, None] if nf else np.zeros((0, 3))
    t2 = np.cross(nrm, t1)
    return areas, tuple(np.ascontiguousarray(a) for a in (v0, e1, e2, nrm, t1, t2))


def _empty_exchange(areas: np.ndarray, nrm: np.ndarray) -> Exchange:
    """The :class:`Exchange` of a surface without triangles."""
    e = np.zeros(0)
    ei = np.zeros(0, np.int64)
    return Exchange(
        *read_only(ei, ei.copy(), e, e.copy(), e.copy(), e.copy(), areas, nrm),
        n_rays=0,
        n_backface=0,
        n_lost=0,
        trace_s=0.0,
        rays_per_s=0.0,
    )


def _collect(parts, bg, nf, counts, areas, nrm) -> Exchange:
    """Merge the traced ranges of :func:`start_exchange_factors` into an :class:`Exchange`;
    ``trace_s`` from the start of the first range (the scene build included) to the end of
    the merge, without the time between the last range and the merge."""
    t_merge = time.perf_counter()
    hot = sum(p[2] for p in parts)
    cold = sum(p[3] for p in parts)
    lostc = sum(p[4] for p in parts)
    stats = sum(p[5] for p in parts)
    n_rays = sum(p[6] for p in parts)
    part_keys = [k for p in parts for k in p[0]]
    part_counts = [c for p in parts for c in p[1]]

    # the waves cover consecutive sources, so the parts are sorted but for their ends
    allk = np.concatenate(part_keys)
    order = np.argsort(allk, kind="stable")
    uk, cnt = _kernels.runs(allk[order], np.concatenate(part_counts)[order])
    traced = 0.0 if bg.first_start is None else bg.last_end - bg.first_start
    trace_s = traced + time.perf_counter() - t_merge
    per = np.maximum(counts, 1).astype(np.float64)  # a triangle without rays: zeros

    return Exchange(
        *read_only(
            uk // nf, uk % nf, cnt / per[uk // nf], hot / per, cold / per, lostc / per, areas, nrm
        ),
        n_rays=int(n_rays),
        n_backface=int(stats[0]),
        n_lost=int(stats[1]),
        trace_s=trace_s,
        rays_per_s=n_rays / trace_s if trace_s > 0 else 0.0,
    )

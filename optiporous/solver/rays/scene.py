"""The Embree scene of the pore surface and the tracing of one range of rays in waves.

Embree (:mod:`embreex`, robust/watertight mode, float32) finds the first triangle hit; the
numba kernels (:mod:`._kernels`) do everything else, so no Python code runs per ray.
"""

from __future__ import annotations

import threading
from collections import namedtuple

import numpy as np

from optiporous.solver.rays import _kernels

__all__ = ["LazyScene", "trace_range"]


class LazyScene:
    """The Embree scene of triangles ``f`` (F, 3) on vertices ``v`` (V, 3) in m, moved by
    ``-center`` (centring the float32 geometry halves its rounding), built (BVH committed) by
    the first thread that calls :meth:`get`.  :mod:`embreex` is imported now, in the caller's
    thread."""

    def __init__(self, v: np.ndarray, f: np.ndarray, center: np.ndarray):
        from embreex import rtcore_scene as rtcs
        from embreex.mesh_construction import TriangleMesh

        self._rtcs, self._mesh = rtcs, TriangleMesh
        self._v, self._f, self._center = v, f, center
        self._built: list = []
        self._lock = threading.Lock()

    def get(self):
        """The committed scene (built on the first call, shared by all threads)."""
        with self._lock:
            if not self._built:
                sc = self._rtcs.EmbreeScene(robust=True)  # watertight: no leaks along edges
                self._mesh(
                    scene=sc,
                    vertices=(self._v - self._center).astype(np.float32),
                    indices=self._f.astype(np.int32),
                )
                sc.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32))  # commit
                self._built.append(sc)
        return self._built[0]


#: The fields of the ``geo`` tuple :func:`optiporous.solver.rays.tracer.start_exchange_factors`
#: packs, in its order.
_Geo = namedtuple(
    "_Geo",
    "counts cum v0 e1 e2 nrm t1 t2 eps b axis center gray emissivity max_bounces max_mirrors "
    "nf batch",
)


class _Rays:
    """The state of the live rays of one wave (at most ``m``): origin, direction, source and
    last triangle, bounce and mirror counts, box exit, the float32 Embree query and the keys
    ``src * F + dst`` recorded."""

    def __init__(self, m: int):
        self.org = np.empty((m, 3))
        self.dirs = np.empty((m, 3))
        self.src = np.empty(m, np.int64)
        self.last = np.empty(m, np.int64)
        self.nbounce = np.empty(m, np.int32)
        self.nmirror = np.empty(m, np.int32)
        self.texit = np.empty(m)
        self.face = np.empty(m, np.int32)
        self.o32 = np.empty((m, 3), np.float32)
        self.d32 = np.empty((m, 3), np.float32)
        self.t32 = np.empty(m, np.float32)
        self.keys = np.empty(m, np.int64)
        self.no_u = np.zeros((0, 3))
        self.no_counts = np.zeros(0, np.int64)


class _Tallies:
    """What a range of rays adds up over the ``nf`` source triangles: absorbed by the hot
    plate, the cold plate, lost; and the counters (N_STATS,)."""

    def __init__(self, nf: int):
        self.hot = np.zeros(nf, np.int64)
        self.cold = np.zeros(nf, np.int64)
        self.lost = np.zeros(nf, np.int64)
        self.stats = np.zeros(_kernels.N_STATS, np.int64)


def trace_range(scene, geo: tuple, lo: int, hi: int, rng) -> tuple:
    """Trace the primary rays ``lo:hi`` (and their descendants) in waves of ``batch``.

    ``scene`` is the committed Embree scene (:meth:`LazyScene.get`), ``geo`` the triangle
    frames and parameters :func:`optiporous.solver.rays.tracer.start_exchange_factors` packs,
    ``rng`` the range's own generator.  Returns (per wave: distinct keys ``src * F + dst``
    and their counts; absorbed by the hot plate, the cold plate, lost, per source triangle
    (F,) int64; the counters (N_STATS,); the ray segments traced).
    """
    g = _Geo._make(geo)
    rays = _Rays(min(g.batch, hi - lo))
    tally = _Tallies(g.nf)
    n_rays = 0
    part_keys, part_counts = [], []
    for first in range(lo, hi, g.batch):
        uk, cnt, traced = _trace_wave(scene, g, rays, tally, first, min(g.batch, hi - first), rng)
        n_rays += traced
        part_keys.append(uk)
        part_counts.append(cnt)
    return part_keys, part_counts, tally.hot, tally.cold, tally.lost, tally.stats, n_rays


def _trace_wave(scene, g: _Geo, rays: _Rays, tally: _Tallies, first: int, n: int, rng) -> tuple:
    """Trace the ``n`` primary rays from ``first`` on until none is left; returns (distinct
    keys, their counts, the ray segments traced)."""
    _emit_primaries(g, rays, first, n, rng)
    nkeys = 0
    n_rays = 0
    while n > 0:
        prim, tfar, u = _first_hits(scene, g, rays, n, rng)
        n_rays += n
        n, nkeys = _resolve_hits(g, rays, tally, n, nkeys, prim, tfar, u)
    uk, cnt = _kernels.runs(np.sort(rays.keys[:nkeys]), rays.no_counts)
    return uk, cnt, n_rays


def _emit_primaries(g: _Geo, rays: _Rays, first: int, n: int, rng) -> None:
    """Start the primary rays ``first:first + n`` on their triangles (4 draws per ray)."""
    i0 = int(np.searchsorted(g.cum, first, side="right")) - 1
    _kernels.emit(
        i0,
        first - int(g.cum[i0]),
        n,
        g.counts,
        g.v0,
        g.e1,
        g.e2,
        g.nrm,
        g.t1,
        g.t2,
        rng.random((n, 4)),
        g.eps,
        g.b,
        rays.org,
        rays.dirs,
        rays.src,
        rays.last,
        rays.nbounce,
        rays.nmirror,
    )


def _first_hits(scene, g: _Geo, rays: _Rays, n: int, rng) -> tuple:
    """The triangle each of the ``n`` live rays hits first before leaving the box (Embree),
    the hit distance and the rays' 3 draws each (both only for the gray model)."""
    _kernels.box_exit(
        n,
        rays.org,
        rays.dirs,
        g.b,
        g.axis,
        g.center,
        rays.texit,
        rays.face,
        rays.o32,
        rays.d32,
        rays.t32,
    )
    if g.gray:
        res = scene.run(rays.o32[:n], rays.d32[:n], dists=rays.t32[:n], output=1)
        return res["primID"], res["tfar"], rng.random((n, 3))
    # hit distance not needed: cheaper query
    prim = scene.run(rays.o32[:n], rays.d32[:n], dists=rays.t32[:n])
    return prim, rays.t32, rays.no_u


def _resolve_hits(g: _Geo, rays: _Rays, tally: _Tallies, n, nkeys, prim, tfar, u) -> tuple:
    """Apply the next event of each of the ``n`` live rays (:func:`._kernels.resolve`);
    returns (the rays still live, compacted to the front; the keys recorded so far)."""
    return _kernels.resolve(
        n,
        rays.org,
        rays.dirs,
        rays.src,
        rays.last,
        rays.nbounce,
        rays.nmirror,
        prim,
        tfar,
        rays.texit,
        rays.face,
        u,
        g.gray,
        g.emissivity,
        g.max_bounces,
        g.max_mirrors,
        g.axis,
        g.v0,
        g.nrm,
        g.t1,
        g.t2,
        g.eps,
        g.b,
        rays.keys,
        nkeys,
        g.nf,
        tally.hot,
        tally.cold,
        tally.lost,
        tally.stats,
    )

"""The Embree scene of the pore surface and the tracing of one range of rays in waves.

Embree (:mod:`embreex`, robust/watertight mode, float32) finds the first triangle hit; the
numba kernels (:mod:`._kernels`) do everything else, so no Python code runs per ray.
"""

from __future__ import annotations

import threading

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


def trace_range(scene, geo: tuple, lo: int, hi: int, rng) -> tuple:
    """Trace the primary rays ``lo:hi`` (and their descendants) in waves of ``batch``.

    ``scene`` is the committed Embree scene (:meth:`LazyScene.get`), ``geo`` the triangle
    frames and parameters :func:`optiporous.solver.rays.tracer.start_exchange_factors` packs,
    ``rng`` the range's own generator.  Returns (per wave: distinct keys ``src * F + dst``
    and their counts; absorbed by the hot plate, the cold plate, lost, per source triangle
    (F,) int64; the counters (N_STATS,); the ray segments traced).
    """
    (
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
    ) = geo
    m = min(batch, hi - lo)
    org = np.empty((m, 3))
    dirs = np.empty((m, 3))
    src = np.empty(m, np.int64)
    last = np.empty(m, np.int64)
    nbounce = np.empty(m, np.int32)
    nmirror = np.empty(m, np.int32)
    texit = np.empty(m)
    face = np.empty(m, np.int32)
    o32 = np.empty((m, 3), np.float32)
    d32 = np.empty((m, 3), np.float32)
    t32 = np.empty(m, np.float32)
    keys = np.empty(m, np.int64)
    hot = np.zeros(nf, np.int64)
    cold = np.zeros(nf, np.int64)
    lostc = np.zeros(nf, np.int64)
    stats = np.zeros(_kernels.N_STATS, np.int64)
    no_u = np.zeros((0, 3))
    no_counts = np.zeros(0, np.int64)
    n_rays = 0
    part_keys, part_counts = [], []
    for first in range(lo, hi, batch):
        n = min(batch, hi - first)
        i0 = int(np.searchsorted(cum, first, side="right")) - 1
        _kernels.emit(
            i0,
            first - int(cum[i0]),
            n,
            counts,
            v0,
            e1,
            e2,
            nrm,
            t1,
            t2,
            rng.random((n, 4)),
            eps,
            b,
            org,
            dirs,
            src,
            last,
            nbounce,
            nmirror,
        )
        nkeys = 0
        while n > 0:
            _kernels.box_exit(n, org, dirs, b, axis, center, texit, face, o32, d32, t32)
            if gray:
                res = scene.run(o32[:n], d32[:n], dists=t32[:n], output=1)
                prim, tfar = res["primID"], res["tfar"]
                u = rng.random((n, 3))
            else:  # hit distance not needed: cheaper query
                prim = scene.run(o32[:n], d32[:n], dists=t32[:n])
                tfar, u = t32, no_u
            n_rays += n
            n, nkeys = _kernels.resolve(
                n,
                org,
                dirs,
                src,
                last,
                nbounce,
                nmirror,
                prim,
                tfar,
                texit,
                face,
                u,
                gray,
                emissivity,
                max_bounces,
                max_mirrors,
                axis,
                v0,
                nrm,
                t1,
                t2,
                eps,
                b,
                keys,
                nkeys,
                nf,
                hot,
                cold,
                lostc,
                stats,
            )
        uk, cnt = _kernels.runs(np.sort(keys[:nkeys]), no_counts)
        part_keys.append(uk)
        part_counts.append(cnt)
    return part_keys, part_counts, hot, cold, lostc, stats, n_rays

"""Monte-Carlo radiative exchange factors between the pore-surface triangles of a sample.

The sample is the box ``[0, Lx] x [0, Ly] x [0, Lz]``; heat flows along ``axis``. The box face
at coordinate 0 of that axis is the hot plate, the face at ``L[axis]`` the cold plate (both
black absorbers); the four other faces are adiabatic and act as specular mirrors, which is
the same as tracing in the periodically mirrored geometry. Every triangle of the pore
surface emits diffusely into the side its normal points to (the void). Rays are traced with
Embree (:mod:`embreex`, robust/watertight mode) in batches; everything else (ray generation,
box exit, mirroring, diffuse re-emission, bookkeeping) runs in numba kernels on plain arrays,
so no Python code runs per ray.
"""
from __future__ import annotations

import math
import numbers
import os
import threading
import time
from dataclasses import dataclass

import numpy as np
from numba import njit

from optiporous.solver._background import BackgroundMap

#: Origins of emitted and re-emitted rays are moved this far (relative to the largest box
#: edge) off their triangle along its normal. Embree works in float32 (after centring the
#: geometry at the origin, one float32 unit is <= 6e-8 of the largest edge), so 1e-7 keeps
#: the origin in front of its own triangle; with 1e-8 about 6 % of the rays re-hit their own
#: triangle (which is detected and re-traced, see ``_resolve``), with 1e-7 none did in the
#: tests. The shift is far below a mesh edge, so it does not bias the view factors.
NUDGE = 1e-7

# ray fates written by the resolve kernel
_ALIVE, _ELEMENT, _HOT, _COLD, _LOST = 0, 1, 2, 3, 4
# counters of _resolve: [n_backface, n_lost, n_selfhit_retries, n_mirrors, n_reflections]
_N_STATS = 5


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


# --------------------------------------------------------------------------------------------
# numba kernels (no validation; plain float64/int64 arrays)
# --------------------------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def _cosine_dir(n, t1, t2, u1, u2, out):
    """Write into ``out`` a direction cosine-distributed (Lambert) about the unit normal ``n``
    (tangents ``t1``, ``t2``): ``sin(theta) = sqrt(u1)``, ``phi = 2 pi u2``; cos(theta) > 0."""
    r = math.sqrt(u1)
    c = math.cos(2.0 * math.pi * u2)
    x = r * c
    y = r * math.sqrt(max(0.0, 1.0 - c * c))      # sin(phi), phi in [0, pi) ...
    if u2 >= 0.5:                                   # ... or [pi, 2 pi)
        y = -y
    z = math.sqrt(1.0 - u1)
    for k in range(3):
        out[k] = x * t1[k] + y * t2[k] + z * n[k]


@njit(cache=True, nogil=True)
def _clamp_to_box(p, box):
    for k in range(3):
        if p[k] < 0.0:
            p[k] = 0.0
        elif p[k] > box[k]:
            p[k] = box[k]


@njit(cache=True, nogil=True)
def _emit(i, c, n, counts, v0, e1, e2, nrm, t1, t2, u, eps, box,
          org, dirs, src, last, nbounce, nmirror):
    """The next ``n`` primary rays, starting with ray ``c`` of triangle ``i`` (triangle ``i``
    emits ``counts[i]`` rays, possibly none): origin uniform on the triangle (``sqrt`` trick),
    nudged by ``eps`` along the normal and clamped into the box; Lambert direction about the
    normal."""
    for r in range(n):
        while c == counts[i]:
            i += 1
            c = 0
        c += 1
        s = math.sqrt(u[r, 0])
        b = u[r, 1]
        a1 = s * (1.0 - b)
        a2 = s * b
        for k in range(3):
            p = v0[i, k] + a1 * e1[i, k] + a2 * e2[i, k] + eps * nrm[i, k]
            org[r, k] = min(max(p, 0.0), box[k])
        # Lambert direction, as _cosine_dir (inlined: this loop runs once per ray)
        rr = math.sqrt(u[r, 2])
        cp = math.cos(2.0 * math.pi * u[r, 3])
        x = rr * cp
        y = rr * math.sqrt(max(0.0, 1.0 - cp * cp))
        if u[r, 3] >= 0.5:
            y = -y
        z = math.sqrt(1.0 - u[r, 2])
        for k in range(3):
            dirs[r, k] = x * t1[i, k] + y * t2[i, k] + z * nrm[i, k]
        src[r] = i
        last[r] = i
        nbounce[r] = 0
        nmirror[r] = 0


@njit(cache=True, nogil=True)
def _box_exit(n, org, dirs, box, axis, center, texit, face, o32, d32, t32):
    """Distance ``texit`` along each ray to where it leaves the box and the face it leaves by
    (``2 k`` for coordinate 0 of axis ``k``, ``2 k + 1`` for ``L[k]``; ties go to the plates);
    also writes the float32 copies Embree needs (origins relative to ``center``) and the
    search distance ``t32 = texit``, so Embree reports only hits inside the box."""
    for r in range(n):
        best = np.inf
        bf = -1
        for k in range(3):
            dk = dirs[r, k]
            if dk > 0.0:
                t = (box[k] - org[r, k]) / dk
                f = 2 * k + 1
            elif dk < 0.0:
                t = -org[r, k] / dk
                f = 2 * k
            else:
                continue
            if t < 0.0:
                t = 0.0
            if t < best or (t == best and k == axis):
                best = t
                bf = f
        texit[r] = best
        face[r] = bf
        t32[r] = np.float32(best)
        for k in range(3):
            o32[r, k] = np.float32(org[r, k] - center[k])
            d32[r, k] = np.float32(dirs[r, k])


@njit(cache=True, nogil=True)
def _resolve(n, org, dirs, src, last, nbounce, nmirror, prim, tfar, texit, face, u,
             gray, emissivity, max_bounces, max_mirrors, axis, v0, nrm, t1, t2, eps, box,
             keys, nkeys, n_elem, hot, cold, lost, stats):
    """Apply the next event of each of the ``n`` live rays, record the absorbed ones and
    compact the survivors to the front of the state arrays. Returns ``(n_alive, nkeys)``.

    Events: a hit of the triangle the segment started from (impossible for a flat triangle,
    so a float32 artefact) re-traces from an origin moved further in front of it; a
    back-side hit is absorbed there and counted; a front hit is absorbed (``paper``; ``gray``
    with probability ``emissivity``, or after ``max_bounces`` reflections) or diffusely
    re-emitted from the hit point; no hit means the ray leaves the box: absorbed by a plate,
    or mirrored at a side face (lost after ``max_mirrors``).
    """
    w = 0
    for r in range(n):
        fate = _ALIVE
        j = prim[r]
        if j >= 0:
            dn = dirs[r, 0] * nrm[j, 0] + dirs[r, 1] * nrm[j, 1] + dirs[r, 2] * nrm[j, 2]
            if j == last[r]:
                # spurious self-hit (the origin lies on the plane of j, which the ray
                # leaves): move the origin one more nudge in front of j and re-trace
                for k in range(3):
                    org[r, k] += eps * nrm[j, k]
                _clamp_to_box(org[r], box)
                stats[2] += 1
                nmirror[r] += 1
                if nmirror[r] > max_mirrors:
                    fate = _LOST
            elif dn > 0.0:
                stats[0] += 1
                fate = _ELEMENT
            elif not gray:
                fate = _ELEMENT
            elif u[r, 0] < emissivity or nbounce[r] >= max_bounces:
                fate = _ELEMENT
            else:
                # diffuse reflection: new origin on the plane of j, nudged into the void
                t = tfar[r]
                h = 0.0
                for k in range(3):
                    org[r, k] += t * dirs[r, k]
                    h += (org[r, k] - v0[j, k]) * nrm[j, k]
                for k in range(3):
                    org[r, k] += (eps - h) * nrm[j, k]
                _clamp_to_box(org[r], box)
                _cosine_dir(nrm[j], t1[j], t2[j], u[r, 1], u[r, 2], dirs[r])
                last[r] = j
                nbounce[r] += 1
                nmirror[r] = 0
                stats[4] += 1
        else:
            f = face[r]
            k = f // 2
            if k == axis:
                fate = _HOT if f % 2 == 0 else _COLD
            elif nmirror[r] >= max_mirrors:
                fate = _LOST
            else:
                t = texit[r]
                for m in range(3):
                    org[r, m] += t * dirs[r, m]
                _clamp_to_box(org[r], box)
                org[r, k] = 0.0 if f % 2 == 0 else box[k]
                dirs[r, k] = -dirs[r, k]
                last[r] = -1
                nmirror[r] += 1
                stats[3] += 1
        if fate == _ALIVE:
            if w != r:
                for k in range(3):
                    org[w, k] = org[r, k]
                    dirs[w, k] = dirs[r, k]
                src[w] = src[r]
                last[w] = last[r]
                nbounce[w] = nbounce[r]
                nmirror[w] = nmirror[r]
            w += 1
        elif fate == _ELEMENT:
            keys[nkeys] = src[r] * n_elem + j
            nkeys += 1
        elif fate == _HOT:
            hot[src[r]] += 1
        elif fate == _COLD:
            cold[src[r]] += 1
        else:
            lost[src[r]] += 1
            stats[1] += 1
    return w, nkeys


@njit(cache=True, nogil=True)
def _runs(keys, counts):
    """Distinct values of the sorted ``keys`` and the summed ``counts`` of each (every key
    counting 1 when ``counts`` is empty)."""
    n = keys.shape[0]
    m = 0
    for r in range(n):
        if r == 0 or keys[r] != keys[r - 1]:
            m += 1
    uk = np.empty(m, np.int64)
    uc = np.zeros(m, np.int64)
    w = -1
    unit = counts.shape[0] == 0
    for r in range(n):
        if r == 0 or keys[r] != keys[r - 1]:
            w += 1
            uk[w] = keys[r]
        uc[w] += 1 if unit else counts[r]
    return uk, uc


# --------------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------------
def _is_int(x) -> bool:
    return isinstance(x, numbers.Integral) and not isinstance(x, (bool, np.bool_))


def _check_int(name, value, lo):
    if not _is_int(value) or value < lo:
        raise ValueError(f"exchange_factors: {name} must be an integer >= {lo}, but got "
                         f"{value!r}")
    return int(value)


def _validate(vertices, faces, box, axis, emissivity, model, rays_per_element, max_bounces,
              max_mirrors, batch):
    v = np.asarray(vertices)
    if v.dtype.kind not in "iuf" or v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"exchange_factors: vertices must be a real (V, 3) array in m, but got "
                         f"shape {v.shape} and dtype {v.dtype}")
    v = v.astype(np.float64)
    if not np.all(np.isfinite(v)):
        raise ValueError("exchange_factors: vertices must be finite, but got "
                         f"{int(np.sum(~np.isfinite(v).all(axis=1)))} vertices with NaN/inf")
    f = np.asarray(faces)
    if f.size == 0 and f.dtype.kind in "iuf" and f.shape in ((0,), (0, 3)):
        f = np.zeros((0, 3), np.int64)          # also [] (which numpy makes float64)
    elif f.dtype.kind not in "iu" or f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"exchange_factors: faces must be an integer (F, 3) array, but got "
                         f"shape {f.shape} and dtype {f.dtype}")
    f = f.astype(np.int64)
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError(f"exchange_factors: faces must index vertices 0..{len(v) - 1}, but got "
                         f"indices from {f.min()} to {f.max()}")
    b = np.asarray(box)
    if b.dtype.kind not in "iuf" or b.shape != (3,):
        raise ValueError(f"exchange_factors: box must be 3 edge lengths (Lx, Ly, Lz) in m, but "
                         f"got {box!r}")
    b = b.astype(np.float64)
    if not np.all(np.isfinite(b)) or np.any(b <= 0.0):
        raise ValueError(f"exchange_factors: box edges must be positive and finite, but got "
                         f"{b.tolist()}")
    if not _is_int(axis) or axis not in (0, 1, 2):
        raise ValueError(f"exchange_factors: axis must be 0, 1 or 2 (x, y, z), but got {axis!r}")
    if (not isinstance(emissivity, numbers.Real) or isinstance(emissivity, (bool, np.bool_))
            or not 0.0 < float(emissivity) <= 1.0):
        raise ValueError(f"exchange_factors: emissivity must be a number in (0, 1], but got "
                         f"{emissivity!r}")
    if model not in ("paper", "gray"):
        raise ValueError(f"exchange_factors: model must be 'paper' or 'gray', but got {model!r}")
    if np.ndim(rays_per_element) == 0:
        rays_per_element = _check_int("rays_per_element", rays_per_element, 1)
    else:
        r = np.asarray(rays_per_element)
        if r.shape != (len(f),) or not np.issubdtype(r.dtype, np.integer) or \
                (r.size and r.min() < 0):
            raise ValueError(f"exchange_factors: rays_per_element must be an int >= 1 or one "
                             f"int >= 0 per triangle (shape ({len(f)},)), but got an array "
                             f"of shape {r.shape} and dtype {r.dtype}")
        rays_per_element = np.ascontiguousarray(r, dtype=np.int64)
    max_bounces = _check_int("max_bounces", max_bounces, 0)
    max_mirrors = _check_int("max_mirrors", max_mirrors, 0)
    batch = _check_int("batch", batch, 1)
    if len(f):
        used = v[np.unique(f)]
        tol = 1e-6 * b.max()
        if np.any(used < -tol) or np.any(used > b + tol):
            lo, hi = used.min(axis=0), used.max(axis=0)
            raise ValueError(f"exchange_factors: the triangles must lie in the box [0, "
                             f"{b.tolist()}], but their vertices span {lo.tolist()} .. "
                             f"{hi.tolist()}")
    return (v, f, b, int(axis), float(emissivity), model, rays_per_element, max_bounces,
            max_mirrors, batch)


def _read_only(*arrays):
    for a in arrays:
        a.flags.writeable = False
    return arrays


# --------------------------------------------------------------------------------------------
# public function
# --------------------------------------------------------------------------------------------
def exchange_factors(vertices, faces, box, axis, *, emissivity=0.9, model="paper",
                     rays_per_element=64, seed=0, max_bounces=100, max_mirrors=1000,
                     batch=1 << 20) -> Exchange:
    r"""Radiative exchange factors of the pore-surface triangles by Monte-Carlo ray tracing.

    Every triangle emits ``rays_per_element`` diffuse rays into the void; each ray is
    followed through the sample box (side faces mirrors, hot and cold plates black) until a
    triangle or a plate absorbs it. The result is, per source triangle, the fraction of its
    rays absorbed by every other triangle (the view factor :math:`F_{ij}` for
    ``model="paper"``, the Gebhart factor :math:`B_{ij}` for ``model="gray"``) and by the
    two plates. See the Notes for the physics and the tracing.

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
        between; re-traced self-hits, see the Notes, count too) is given up and counted in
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
    return start_exchange_factors(
        vertices, faces, box, axis, emissivity=emissivity, model=model,
        rays_per_element=rays_per_element, seed=seed, max_bounces=max_bounces,
        max_mirrors=max_mirrors, batch=batch).result()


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


def start_exchange_factors(vertices, faces, box, axis, *, emissivity=0.9, model="paper",
                           rays_per_element=64, seed=0, max_bounces=100, max_mirrors=1000,
                           batch=1 << 20, helpers: int | None = None) -> PendingExchange:
    """:func:`exchange_factors` (same parameters, checked now) begun on ``helpers`` background
    threads (default: the usable cores minus one), so that the caller can do other work —
    the conduction solve — meanwhile; :meth:`PendingExchange.result` joins in with the calling
    thread and returns the same :class:`Exchange` as :func:`exchange_factors` (the ray ranges
    and their random streams are fixed). ``trace_s`` is the wall time from the start of the
    first range to the end of the last one, shared cores included.
    """
    (v, f, b, axis, emissivity, model, R, max_bounces, max_mirrors, batch) = _validate(
        vertices, faces, box, axis, emissivity, model, rays_per_element, max_bounces,
        max_mirrors, batch)
    nf = len(f)

    v0 = v[f[:, 0]]
    e1 = v[f[:, 1]] - v0
    e2 = v[f[:, 2]] - v0
    cr = np.cross(e1, e2)
    dbl = np.linalg.norm(cr, axis=1)
    bad = np.flatnonzero(~(dbl > 0.0))
    if len(bad):
        raise ValueError(f"exchange_factors: triangles must have a nonzero area, but "
                         f"{len(bad)} are degenerate (first: {bad[:5].tolist()})")
    areas = 0.5 * dbl
    nrm = cr / dbl[:, None] if nf else np.zeros((0, 3))
    t1 = e1 / np.linalg.norm(e1, axis=1)[:, None] if nf else np.zeros((0, 3))
    t2 = np.cross(nrm, t1)
    v0, e1, e2, nrm, t1, t2 = (np.ascontiguousarray(a) for a in (v0, e1, e2, nrm, t1, t2))

    if nf == 0:
        e = np.zeros(0)
        ei = np.zeros(0, np.int64)
        empty = Exchange(*_read_only(ei, ei.copy(), e, e.copy(), e.copy(), e.copy(), areas,
                                     nrm), n_rays=0, n_backface=0, n_lost=0, trace_s=0.0,
                         rays_per_s=0.0)
        return PendingExchange(lambda parts: empty)

    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh

    center = 0.5 * b                    # centre the float32 geometry: halves its rounding
    built: list = []
    lock = threading.Lock()

    def scene():
        """The Embree scene, built (BVH committed) by the first thread that needs it."""
        with lock:
            if not built:
                sc = rtcs.EmbreeScene(robust=True)   # watertight: no leaks along shared edges
                TriangleMesh(scene=sc, vertices=(v - center).astype(np.float32),
                             indices=f.astype(np.int32))
                sc.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32))  # commit
                built.append(sc)
        return built[0]
    eps = NUDGE * float(b.max())
    gray = model == "gray"

    counts = np.full(nf, R, dtype=np.int64) if np.ndim(R) == 0 else R
    cum = np.concatenate([[0], np.cumsum(counts)])
    n_total = int(cum[-1])
    geo = (counts, cum, v0, e1, e2, nrm, t1, t2, eps, b, axis, center, gray, emissivity,
           max_bounces, max_mirrors, nf, batch)

    # the rays in _CHUNKS fixed consecutive ranges, each with its own random stream (so the
    # result does not depend on the number of threads); Embree and the kernels release the
    # GIL, so the ranges are traced by helper threads (2 cores: 2.1x) and the caller
    bounds = np.linspace(0, n_total, _CHUNKS + 1).astype(np.int64)
    streams = np.random.SeedSequence(seed).spawn(_CHUNKS)
    jobs = [(int(bounds[c]), int(bounds[c + 1]), np.random.default_rng(streams[c]))
            for c in range(_CHUNKS) if bounds[c + 1] > bounds[c]]
    pool = BackgroundMap(lambda lo, hi, rng: _trace_range(scene(), geo, lo, hi, rng), jobs,
                         _threads() - 1 if helpers is None else helpers)
    return PendingExchange(lambda parts: _collect(parts, pool, nf, counts, areas, nrm), pool)


def _collect(parts, pool, nf, counts, areas, nrm) -> Exchange:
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
    uk, cnt = _runs(allk[order], np.concatenate(part_counts)[order])
    traced = 0.0 if pool.first_start is None else pool.last_end - pool.first_start
    trace_s = traced + time.perf_counter() - t_merge
    per = np.maximum(counts, 1).astype(np.float64)       # a triangle without rays: zeros

    return Exchange(*_read_only(uk // nf, uk % nf, cnt / per[uk // nf], hot / per, cold / per,
                                lostc / per, areas, nrm),
                    n_rays=int(n_rays), n_backface=int(stats[0]), n_lost=int(stats[1]),
                    trace_s=trace_s, rays_per_s=n_rays / trace_s if trace_s > 0 else 0.0)


#: Fixed number of ray ranges (independent random streams) of :func:`exchange_factors`.
_CHUNKS = 8


def _threads() -> int:
    """Threads for the ray tracing: the CPUs this process may use, at most ``OMP_NUM_THREADS``
    where that is set (the study runner's workers set it to 1: the pool is the parallelism)."""
    try:
        n = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        n = os.cpu_count() or 1
    limit = os.environ.get("OMP_NUM_THREADS", "").strip()
    if limit.isdigit() and int(limit) > 0:
        n = min(n, int(limit))
    return max(n, 1)


def _trace_range(scene, geo, lo: int, hi: int, rng):
    """Trace the primary rays ``lo:hi`` (and their descendants) in waves of ``batch``."""
    (counts, cum, v0, e1, e2, nrm, t1, t2, eps, b, axis, center, gray, emissivity,
     max_bounces, max_mirrors, nf, batch) = geo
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
    stats = np.zeros(_N_STATS, np.int64)
    no_u = np.zeros((0, 3))
    no_counts = np.zeros(0, np.int64)
    n_rays = 0
    part_keys, part_counts = [], []
    for first in range(lo, hi, batch):
        n = min(batch, hi - first)
        i0 = int(np.searchsorted(cum, first, side="right")) - 1
        _emit(i0, first - int(cum[i0]), n, counts, v0, e1, e2, nrm, t1, t2,
              rng.random((n, 4)), eps, b, org, dirs, src, last, nbounce, nmirror)
        nkeys = 0
        while n > 0:
            _box_exit(n, org, dirs, b, axis, center, texit, face, o32, d32, t32)
            if gray:
                res = scene.run(o32[:n], d32[:n], dists=t32[:n], output=1)
                prim, tfar = res["primID"], res["tfar"]
                u = rng.random((n, 3))
            else:                        # hit distance not needed: cheaper query
                prim = scene.run(o32[:n], d32[:n], dists=t32[:n])
                tfar, u = t32, no_u
            n_rays += n
            n, nkeys = _resolve(n, org, dirs, src, last, nbounce, nmirror, prim, tfar, texit,
                                face, u, gray, emissivity, max_bounces, max_mirrors, axis, v0, nrm,
                                t1, t2, eps, b, keys, nkeys, nf, hot, cold, lostc, stats)
        uk, cnt = _runs(np.sort(keys[:nkeys]), no_counts)
        part_keys.append(uk)
        part_counts.append(cnt)
    return part_keys, part_counts, hot, cold, lostc, stats, n_rays

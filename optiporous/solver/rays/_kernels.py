"""Numba kernels of the ray tracer (:mod:`optiporous.solver.rays.tracer`): ray generation, box
exit, event resolution (absorption, diffuse reflection, mirrors) and the run-length merge of
the absorption keys.

Private to :mod:`optiporous.solver.rays`: no validation; plain float64/int64 arrays, the
shapes the tracer allocates.  Every kernel releases the GIL (``nogil``), so the ray ranges
are traced in parallel by threads.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from optiporous.fixedmath import cos_scalar

#: Ray fates written by :func:`resolve`.
ALIVE, ELEMENT, HOT, COLD, LOST = 0, 1, 2, 3, 4
#: Counters of :func:`resolve`: [n_backface, n_lost, n_selfhit_retries, n_mirrors,
#: n_reflections].
N_STATS = 5


@njit(cache=True, nogil=True)
def cosine_dir(n, t1, t2, u1, u2, out):
    """Write into ``out`` a direction cosine-distributed (Lambert) about the unit normal ``n``
    (tangents ``t1``, ``t2``): ``sin(theta) = sqrt(u1)``, ``phi = 2 pi u2``; cos(theta) > 0."""
    r = math.sqrt(u1)
    c = cos_scalar(2.0 * math.pi * u2)
    x = r * c
    y = r * math.sqrt(max(0.0, 1.0 - c * c))  # sin(phi), phi in [0, pi) ...
    if u2 >= 0.5:  # ... or [pi, 2 pi)
        y = -y
    z = math.sqrt(1.0 - u1)
    for k in range(3):
        out[k] = x * t1[k] + y * t2[k] + z * n[k]


@njit(cache=True, nogil=True)
def clamp_to_box(p, box):
    for k in range(3):
        if p[k] < 0.0:
            p[k] = 0.0
        elif p[k] > box[k]:
            p[k] = box[k]


@njit(cache=True, nogil=True)
def emit(
    i, c, n, counts, v0, e1, e2, nrm, t1, t2, u, eps, box, org, dirs, src, last, nbounce, nmirror
):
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
        # Lambert direction, as cosine_dir (inlined: this loop runs once per ray)
        rr = math.sqrt(u[r, 2])
        cp = cos_scalar(2.0 * math.pi * u[r, 3])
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


@njit(cache=True, nogil=True, inline="always")
def exit_of_box(o, d, box, axis):
    """Distance along the ray ``o + t d`` to where it leaves the box and the face it leaves
    by (``2 k`` for coordinate 0 of axis ``k``, ``2 k + 1`` for ``L[k]``; ties go to the
    plates)."""
    best = np.inf
    bf = -1
    for k in range(3):
        if d[k] > 0.0:
            t = (box[k] - o[k]) / d[k]
            f = 2 * k + 1
        elif d[k] < 0.0:
            t = -o[k] / d[k]
            f = 2 * k
        else:
            continue
        if t < 0.0:
            t = 0.0
        if t < best or (t == best and k == axis):
            best = t
            bf = f
    return best, bf


@njit(cache=True, nogil=True)
def box_exit(n, org, dirs, box, axis, center, texit, face, o32, d32, t32):
    """Distance ``texit`` along each ray to where it leaves the box and the face it leaves by
    (:func:`exit_of_box`); also writes the float32 copies Embree needs (origins relative to
    ``center``) and the search distance ``t32 = texit``, so Embree reports only hits inside
    the box."""
    for r in range(n):
        best, bf = exit_of_box(org[r], dirs[r], box, axis)
        texit[r] = best
        face[r] = bf
        t32[r] = np.float32(best)
        for k in range(3):
            o32[r, k] = np.float32(org[r, k] - center[k])
            d32[r, k] = np.float32(dirs[r, k])


@njit(cache=True, nogil=True)
def resolve(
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
    box,
    keys,
    nkeys,
    n_elem,
    hot,
    cold,
    lost,
    stats,
):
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
        fate = ALIVE
        j = prim[r]
        if j >= 0:
            dn = dirs[r, 0] * nrm[j, 0] + dirs[r, 1] * nrm[j, 1] + dirs[r, 2] * nrm[j, 2]
            if j == last[r]:
                # spurious self-hit (the origin lies on the plane of j, which the ray
                # leaves): move the origin one more nudge in front of j and re-trace
                for k in range(3):
                    org[r, k] += eps * nrm[j, k]
                clamp_to_box(org[r], box)
                stats[2] += 1
                nmirror[r] += 1
                if nmirror[r] > max_mirrors:
                    fate = LOST
            elif dn > 0.0:
                stats[0] += 1
                fate = ELEMENT
            elif not gray:
                fate = ELEMENT
            elif u[r, 0] < emissivity or nbounce[r] >= max_bounces:
                fate = ELEMENT
            else:
                # diffuse reflection: new origin on the plane of j, nudged into the void
                t = tfar[r]
                h = 0.0
                for k in range(3):
                    org[r, k] += t * dirs[r, k]
                    h += (org[r, k] - v0[j, k]) * nrm[j, k]
                for k in range(3):
                    org[r, k] += (eps - h) * nrm[j, k]
                clamp_to_box(org[r], box)
                cosine_dir(nrm[j], t1[j], t2[j], u[r, 1], u[r, 2], dirs[r])
                last[r] = j
                nbounce[r] += 1
                nmirror[r] = 0
                stats[4] += 1
        else:
            f = face[r]
            k = f // 2
            if k == axis:
                fate = HOT if f % 2 == 0 else COLD
            elif nmirror[r] >= max_mirrors:
                fate = LOST
            else:
                t = texit[r]
                for m in range(3):
                    org[r, m] += t * dirs[r, m]
                clamp_to_box(org[r], box)
                org[r, k] = 0.0 if f % 2 == 0 else box[k]
                dirs[r, k] = -dirs[r, k]
                last[r] = -1
                nmirror[r] += 1
                stats[3] += 1
        if fate == ALIVE:
            if w != r:
                for k in range(3):
                    org[w, k] = org[r, k]
                    dirs[w, k] = dirs[r, k]
                src[w] = src[r]
                last[w] = last[r]
                nbounce[w] = nbounce[r]
                nmirror[w] = nmirror[r]
            w += 1
        elif fate == ELEMENT:
            keys[nkeys] = src[r] * n_elem + j
            nkeys += 1
        elif fate == HOT:
            hot[src[r]] += 1
        elif fate == COLD:
            cold[src[r]] += 1
        else:
            lost[src[r]] += 1
            stats[1] += 1
    return w, nkeys


@njit(cache=True, nogil=True)
def runs(keys, counts):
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


@njit(cache=True, nogil=True)
def merge_runs(keys, counts, bounds):
    """:func:`runs` of the concatenation of sorted parts ``keys[bounds[p]:bounds[p + 1]]``
    (each sorted), without sorting it: a k-way merge (the next key is the least of the parts'
    heads, ties to the lowest part), equal keys summed."""
    k = bounds.shape[0] - 1
    head = bounds[:-1].copy()
    uk = np.empty(keys.shape[0], np.int64)
    uc = np.zeros(keys.shape[0], np.int64)
    w = -1
    for _ in range(keys.shape[0]):
        best = -1
        for p in range(k):
            if head[p] < bounds[p + 1] and (best < 0 or keys[head[p]] < keys[head[best]]):
                best = p
        r = head[best]
        head[best] += 1
        if w < 0 or keys[r] != uk[w]:
            w += 1
            uk[w] = keys[r]
        uc[w] += counts[r]
    return uk[: w + 1].copy(), uc[: w + 1].copy()


@njit(cache=True, nogil=True)
def cell_exchange(uk, cnt, stride):
    """The exchange between lattice cells from the distinct keys ``uk = src * stride + dst``
    (sorted) and their ray counts ``cnt``; ``dst >= stride - 3`` are the hot plate, the cold
    plate and the lost rays.

    Returns ``(cells, src, dst, fraction, to_hot, to_cold, lost, emitted)``: the cells that
    emitted or absorbed (increasing; element ``e`` is ``cells[e]``), the element pairs and the
    fraction of the source's rays each carries, the fractions to the plates and lost, and the
    rays each element emitted."""
    ncell = stride - 3
    used = np.zeros(stride, np.bool_)
    n_pairs = 0
    for r in range(uk.shape[0]):
        s, d = uk[r] // stride, uk[r] % stride
        used[s] = True
        used[d] = True
        n_pairs += d < ncell
    element = np.empty(stride, np.int64)
    ne = 0
    for c in range(stride):
        element[c] = ne
        ne += used[c] and c < ncell
    cells = np.empty(ne, np.int64)
    for c in range(ncell):
        if used[c]:
            cells[element[c]] = c
    emitted = np.zeros(ne)
    for r in range(uk.shape[0]):
        emitted[element[uk[r] // stride]] += cnt[r]
    plates = np.zeros((3, ne))
    src = np.empty(n_pairs, np.int64)
    dst = np.empty(n_pairs, np.int64)
    fraction = np.empty(n_pairs)
    w = 0
    for r in range(uk.shape[0]):
        s, d = uk[r] // stride, uk[r] % stride
        e = element[s]
        if d < ncell:
            src[w] = e
            dst[w] = element[d]
            fraction[w] = cnt[r] / max(emitted[e], 1.0)
            w += 1
        else:
            plates[d - ncell, e] += cnt[r]
    for e in range(ne):
        per = max(emitted[e], 1.0)
        for p in range(3):
            plates[p, e] /= per
    return cells, src, dst, fraction, plates[0], plates[1], plates[2], emitted

"""Numba kernels of the event-driven MD / Lubachevsky–Stillinger packing engine.

Private module: the kernels check nothing; :mod:`optiporous.packing.engine` validates inputs,
allocates the state arrays and drives the phases.

Why one module of ~700 lines: the kernels are one event loop over one state (the arrays'
layout, the event heap, the neighbour lists and the grid are shared by every event type and
its helpers), so the whole path of an event — prediction, collision, list rebuild, heap
update — reads in one place.

Model (reduced units: particle mass m = 1, k_B T = 1, lengths in units of the number-mean
final diameter)
------------------------------------------------------------------------------------------
* Radii grow uniformly in proportion to their own size: ``r_i(t) = a_i * sigma(t)`` with
  ``sigma(t) = sigma_base + gamma * (t - t_base)``; ``a_i`` is the *final* radius, reached at
  ``sigma = 1`` (the target packing fraction).
* Collision of i and j (r = r_i - r_j minimum image, v = v_i - v_j, contact distance
  ``S + G t`` with ``S = (a_i + a_j) sigma``, ``G = (a_i + a_j) gamma``) is the first positive
  root of ``A t^2 + 2 b t + c = 0`` with ``A = v.v - G^2``, ``b = r.v - S G``,
  ``c = r.r - S^2``; the root is taken in the cancellation-free form ``c / (-b + sqrt(b^2 - A c))``
  (Bannerman et al., arXiv:1211.6718). A pair found at or inside contact by round-off
  (``c <= 0``) that approaches (``b < 0``) collides at once, so round-off never lets spheres
  interpenetrate.
* Collision rule (Lubachevsky & Stillinger 1990; Donev, Torquato & Stillinger, J. Comput. Phys.
  202, 737 (2005)): elastic reflection in the frame of the growing surfaces, i.e. the normal
  relative velocity becomes ``v_n' = 2 G - v_n``; each sphere (equal masses) receives
  ``±(G - v_n) n``. Total momentum is conserved exactly; the injected kinetic energy is removed
  by rescaling the velocities to ``k_B T = 1`` after every N collisions.
* Neighbour lists with bounding spheres (Donev et al. 2005; F. Smallenburg, EPJE 45:22 (2022)):
  particle i lives inside a bounding sphere (centre ``X_i``, radius ``B_i``); i and j can only
  collide if their bounding spheres overlap, so each particle predicts collisions only with
  its (symmetric) neighbour list. Leaving the bounding sphere,
  ``|p_i(t) - X_i| + r_i(t) = B_i``, is an event that rebuilds i's sphere and lists.
  Bounding spheres are binned in a hierarchical grid (cell size doubling per level, each sphere
  in the finest level whose cells are at least its diameter), so wide size distributions cost
  about the same per event as monodisperse ones.
* One event per particle (its earliest: a collision or a bounding-sphere exit) in an indexed
  binary heap; a collision event is valid only if the partner has not collided since it was
  predicted (collision counters).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from optiporous.fixedmath import cbrt_scalar

# Hot helpers are inlined at the numba IR level (inline="always"): a plain call between
# njit functions increments and decrements the reference count of every array argument
# with atomic instructions, which took ~45 % of the run time before.

# columns of the per-particle float state F (N, NF)
# the first 8 columns (one 64-byte cache line) are all that a collision prediction reads
PX, PY, PZ, VX, VY, VZ, TL, AR, XX, XY, XZ, BR = range(12)
NF = 16  # 128-byte rows
# columns of the per-particle int state I (N, NI)
PARTNER, PCNT, CNT, NBS, NBL, NBC, CELL, SLOT, LEV = range(9)
NI = 9
# scalar float state S
(
    S_NOW,
    S_SIGB,
    S_TB,
    S_GAMMA,
    S_TSTOP,
    S_VIR,
    S_WT0,
    S_WK0,
    S_Z,
    S_SKIN,
    S_KAPPA,
    S_PHIT,
    S_ZMAX,
    S_BCAP,
) = range(14)
NS = 14
# scalar int state C
(
    C_COLL,
    C_EVENTS,
    C_REBUILD,
    C_INVALID,
    C_POOLTOP,
    C_NEXTTH,
    C_COLLTARGET,
    C_NLEV,
    C_MAXCOLL,
    C_WIN,
) = range(10)
NC = 10

# return codes of run()
RC_STOP, RC_COLL_TARGET, RC_CHUNK, RC_JAMMED, RC_POOL, RC_STALLED, RC_CELL = range(7)

INF = np.inf


@njit(cache=True, inline="always", _nrt=False)
def _sigma(S, t):
    return S[S_SIGB] + S[S_GAMMA] * (t - S[S_TB])


@njit(cache=True, _nrt=False)
def _min_image(d, L):
    # branches instead of floor(): libm's floor is an out-of-line call here and was a
    # quarter of the run time; |d| < 1.5 L always holds (bounding spheres are < L/4)
    if d > 0.5 * L:
        d -= L
        if d > 0.5 * L:
            d -= L * np.floor(d / L + 0.5)
    elif d < -0.5 * L:
        d += L
        if d < -0.5 * L:
            d -= L * np.floor(d / L + 0.5)
    return d


# ---------------------------------------------------------------------------------- heap
@njit(cache=True, inline="always", _nrt=False)
def _heap_up(heap, hpos, key, k):
    i = heap[k]
    t = key[i]
    while k > 0:
        p = (k - 1) >> 1
        q = heap[p]
        if key[q] <= t:
            break
        heap[k] = q
        hpos[q] = k
        k = p
    heap[k] = i
    hpos[i] = k


@njit(cache=True, inline="always", _nrt=False)
def _heap_down(heap, hpos, key, k, n):
    i = heap[k]
    t = key[i]
    while True:
        c = 2 * k + 1
        if c >= n:
            break
        if c + 1 < n and key[heap[c + 1]] < key[heap[c]]:
            c += 1
        q = heap[c]
        if key[q] >= t:
            break
        heap[k] = q
        hpos[q] = k
        k = c
    heap[k] = i
    hpos[i] = k


@njit(cache=True, inline="always", _nrt=False)
def _heap_update(heap, hpos, key, i, n):
    k = hpos[i]
    if k > 0 and key[heap[(k - 1) >> 1]] > key[i]:
        _heap_up(heap, hpos, key, k)
    else:
        _heap_down(heap, hpos, key, k, n)


@njit(cache=True, _nrt=False)
def _heapify(heap, hpos, key, n):
    for k in range(n):
        heap[k] = k
        hpos[k] = k
    for k in range(n // 2 - 1, -1, -1):
        _heap_down(heap, hpos, key, k, n)


# ------------------------------------------------------------------------------ geometry
@njit(cache=True, inline="always", _nrt=False)
def _advance(F, i, t, L):
    dt = t - F[i, TL]
    for k in range(3):
        x = F[i, PX + k] + F[i, VX + k] * dt
        if x >= L[k] or x < 0.0:
            x -= L[k] * np.floor(x / L[k])
            if x >= L[k]:  # round-off
                x = 0.0
        F[i, PX + k] = x
    F[i, TL] = t


@njit(cache=True, inline="always", _nrt=False)
def _pair_time(F, i, j, now, L, sig, gamma):
    """Absolute time of the next collision of i and j (inf if none)."""
    dti = now - F[i, TL]
    dtj = now - F[j, TL]
    rx = _min_image((F[i, PX] + F[i, VX] * dti) - (F[j, PX] + F[j, VX] * dtj), L[0])
    ry = _min_image((F[i, PY] + F[i, VY] * dti) - (F[j, PY] + F[j, VY] * dtj), L[1])
    rz = _min_image((F[i, PZ] + F[i, VZ] * dti) - (F[j, PZ] + F[j, VZ] * dtj), L[2])
    vx = F[i, VX] - F[j, VX]
    vy = F[i, VY] - F[j, VY]
    vz = F[i, VZ] - F[j, VZ]
    asum = F[i, AR] + F[j, AR]
    s = asum * sig
    g = asum * gamma
    b = rx * vx + ry * vy + rz * vz - s * g
    A = vx * vx + vy * vy + vz * vz - g * g
    c = rx * rx + ry * ry + rz * rz - s * s
    if c <= 0.0:  # at or (by round-off) inside contact
        if b < 0.0:
            return now
        if A < 0.0:
            return now - b / A
        return INF
    if b < 0.0:
        disc = b * b - A * c
        if disc < 0.0:
            return INF
        return now + c / (-b + np.sqrt(disc))
    if A < 0.0:
        disc = b * b - A * c
        return now + (-b - np.sqrt(disc)) / A
    return INF


@njit(cache=True, inline="always", _nrt=False)
def _exit_time(F, i, now, L, sig, gamma):
    """Absolute time at which sphere i touches the inside of its bounding sphere."""
    dti = now - F[i, TL]
    dx = _min_image(F[i, PX] + F[i, VX] * dti - F[i, XX], L[0])
    dy = _min_image(F[i, PY] + F[i, VY] * dti - F[i, XY], L[1])
    dz = _min_image(F[i, PZ] + F[i, VZ] * dti - F[i, XZ], L[2])
    vx = F[i, VX]
    vy = F[i, VY]
    vz = F[i, VZ]
    W = F[i, BR] - F[i, AR] * sig
    if W <= 0.0:
        return now
    g = F[i, AR] * gamma
    A = vx * vx + vy * vy + vz * vz - g * g
    b = dx * vx + dy * vy + dz * vz + W * g
    c = dx * dx + dy * dy + dz * dz - W * W
    if c >= 0.0:
        return now
    disc = b * b - A * c
    if disc < 0.0:
        disc = 0.0
    if b > 0.0:
        dt = -c / (b + np.sqrt(disc))
    elif A > 0.0:
        dt = (-b + np.sqrt(disc)) / A
    elif A == 0.0 and b == 0.0:  # at rest and not growing
        return INF
    else:  # not reachable in exact arithmetic; rebuild now to be safe
        return now
    return now + dt * (1.0 - 1e-9)


# ------------------------------------------------------------------------ hierarchical grid
@njit(cache=True, inline="always", _nrt=False)
def _level_of(B, cs, nlev):
    d = 2.0 * B
    for lv in range(nlev):
        if cs[lv] >= d:
            return lv
    return nlev - 1


@njit(cache=True, inline="always", _nrt=False)
def _cell_index(x, y, z, lv, ncell, width, offs):
    ix = int(np.floor(x / width[lv, 0]))
    iy = int(np.floor(y / width[lv, 1]))
    iz = int(np.floor(z / width[lv, 2]))
    nx = ncell[lv, 0]
    ny = ncell[lv, 1]
    nz = ncell[lv, 2]
    ix = min(max(ix, 0), nx - 1)
    iy = min(max(iy, 0), ny - 1)
    iz = min(max(iz, 0), nz - 1)
    return offs[lv] + (ix * ny + iy) * nz + iz


@njit(cache=True, inline="always", _nrt=False)
def _grid_remove(I, gcnt, grid, lvcount, i):
    """Remove i from its cell: the cell's last entry moves into i's slot."""
    c = I[i, CELL]
    if c < 0:
        return
    lvcount[I[i, LEV]] -= 1
    k = I[i, SLOT]
    last = gcnt[c] - 1
    if k != last:
        for q in range(5):
            grid[c, k, q] = grid[c, last, q]
        I[int(grid[c, k, 4]), SLOT] = k
    gcnt[c] = last
    I[i, CELL] = -1


@njit(cache=True, inline="always", _nrt=False)
def _grid_insert(F, I, gcnt, grid, lvcount, i, c, lv):
    """Append i's bounding sphere (X, B, id) to cell c (the caller checked the capacity)."""
    lvcount[lv] += 1
    I[i, LEV] = lv
    k = gcnt[c]
    grid[c, k, 0] = F[i, XX]
    grid[c, k, 1] = F[i, XY]
    grid[c, k, 2] = F[i, XZ]
    grid[c, k, 3] = F[i, BR]
    grid[c, k, 4] = i
    gcnt[c] = k + 1
    I[i, CELL] = c
    I[i, SLOT] = k


@njit(cache=True, inline="always", _nrt=False)
def _cell_range(x, R, w, n):
    lo = int(np.floor((x - R) / w))
    hi = int(np.floor((x + R) / w))
    if hi - lo + 1 >= n:
        return 0, n - 1
    return lo, hi


@njit(cache=True, _nrt=False)
def _grid_search(F, I, gcnt, grid, lvcount, i, L, cs, ncell, width, offs, nlev, scratch):
    """Indices j != i whose bounding spheres overlap i's, written to scratch; returns count
    (or -1 if scratch is too small). Empty levels are skipped."""
    n = 0
    cap = scratch.shape[0]
    X0 = F[i, XX]
    X1 = F[i, XY]
    X2 = F[i, XZ]
    Bi = F[i, BR]
    for lv in range(nlev):
        if lvcount[lv] == 0:
            continue
        R = Bi + 0.5 * cs[lv]
        nx = ncell[lv, 0]
        ny = ncell[lv, 1]
        nz = ncell[lv, 2]
        lo0, hi0 = _cell_range(X0, R, width[lv, 0], nx)
        lo1, hi1 = _cell_range(X1, R, width[lv, 1], ny)
        lo2, hi2 = _cell_range(X2, R, width[lv, 2], nz)
        base = offs[lv]
        for ax in range(lo0, hi0 + 1):
            cx = ax % nx
            for ay in range(lo1, hi1 + 1):
                cxy = (cx * ny + ay % ny) * nz
                for az in range(lo2, hi2 + 1):
                    c = base + cxy + az % nz
                    for e in range(gcnt[c]):
                        dx = _min_image(grid[c, e, 0] - X0, L[0])
                        dy = _min_image(grid[c, e, 1] - X1, L[1])
                        dz = _min_image(grid[c, e, 2] - X2, L[2])
                        rr = (Bi + grid[c, e, 3]) * (1.0 + 1e-9)
                        if dx * dx + dy * dy + dz * dz < rr * rr:
                            j = int(grid[c, e, 4])
                            if j != i:
                                if n >= cap:
                                    return -1
                                scratch[n] = j
                                n += 1
    return n


# ------------------------------------------------------------------------ neighbour lists
@njit(cache=True, inline="always", _nrt=False)
def _skin(S, a, sig):
    """Bounding-sphere radius of a sphere of final radius a at sigma: ``r + lambda r_mean``.

    The shell ``lambda r_mean`` is the same for every size (all spheres have the same thermal
    speed, so equal shells give equal rebuild rates; a shell proportional to the own radius
    made the many small spheres of a wide distribution rebuild ~10x per collision), with
    ``lambda = max(skin, kappa * 2 ((pi/6 / phi_n)^(1/3) - 1))`` (``phi_n = n pi d_mean^3 / 6``,
    the number density as a packing fraction): thin in dense packings, of the
    order of the mean gap at low density. ``r_mean = 0.5 sigma`` (number-mean final diameter
    is the length unit).
    """
    phi = S[S_PHIT] * sig * sig * sig
    lam = S[S_KAPPA] * 2.0 * (cbrt_scalar(0.5235987755982988 / phi) - 1.0)
    if lam > 1.5:  # at most 0.75 mean diameters: huge shells make lists and grid scans long
        lam = 1.5
    if lam < S[S_SKIN]:
        lam = S[S_SKIN]
    r = a * sig
    B = r + lam * 0.5 * sig
    if B > S[S_BCAP]:  # keep B_i + B_j < L_min / 2 (unique minimum image)
        B = max(S[S_BCAP], r + S[S_SKIN] * 0.5 * sig)
    return B


@njit(cache=True, _nrt=False)
def _rebuild(F, I, S, C, pool, epoch, gcnt, grid, lvcount, i, L, cs, ncell, width, offs, scratch):
    """Re-centre i's bounding sphere at its current position and rebuild its lists.

    Returns 0, or (changing nothing) 1 if the pool has no room, 2 if the target grid cell is
    full; the caller grows the pool or the cells and retries.
    """
    now = S[S_NOW]
    sig = _sigma(S, now)
    nlev = C[C_NLEV]
    # new bounding sphere (tentatively; restored if we must bail out)
    oldX0 = F[i, XX]
    oldX1 = F[i, XY]
    oldX2 = F[i, XZ]
    oldB = F[i, BR]
    _advance(F, i, now, L)
    F[i, XX] = F[i, PX]
    F[i, XY] = F[i, PY]
    F[i, XZ] = F[i, PZ]
    F[i, BR] = _skin(S, F[i, AR], sig)
    n = _grid_search(F, I, gcnt, grid, lvcount, i, L, cs, ncell, width, offs, nlev, scratch)
    need = 0
    if n < 0:
        need = -1
    else:
        if n > I[i, NBC]:
            need += 2 * n
        for q in range(n):
            j = scratch[q]
            if I[j, NBL] + 1 > I[j, NBC]:
                need += 2 * I[j, NBC]
    lv = _level_of(F[i, BR], cs, nlev)
    cnew = _cell_index(F[i, XX], F[i, XY], F[i, XZ], lv, ncell, width, offs)
    if cnew != I[i, CELL] and gcnt[cnew] >= grid.shape[1]:
        need = -2
    if need < 0 or C[C_POOLTOP] + need > pool.shape[0]:
        F[i, XX] = oldX0
        F[i, XY] = oldX1
        F[i, XZ] = oldX2
        F[i, BR] = oldB
        return 2 if need == -2 else 1
    # O(1) removal from the old neighbours' lists: bumping i's epoch makes every entry that
    # names i stale; stale entries are skipped and purged when those lists are next scanned
    epoch[i] += 1
    ep = epoch[i]
    # move i in the grid
    _grid_remove(I, gcnt, grid, lvcount, i)
    _grid_insert(F, I, gcnt, grid, lvcount, i, cnew, lv)
    # own list, fresh
    if n > I[i, NBC]:
        I[i, NBS] = C[C_POOLTOP]
        I[i, NBC] = 2 * n
        C[C_POOLTOP] += 2 * n
    s = I[i, NBS]
    for q in range(n):
        j = scratch[q]
        pool[s + q, 0] = j
        pool[s + q, 1] = epoch[j]
        m = I[j, NBL]
        if m + 1 > I[j, NBC]:
            ns = C[C_POOLTOP]
            os_ = I[j, NBS]
            for r in range(m):
                pool[ns + r, 0] = pool[os_ + r, 0]
                pool[ns + r, 1] = pool[os_ + r, 1]
            I[j, NBS] = ns
            C[C_POOLTOP] += 2 * I[j, NBC]
            I[j, NBC] = 2 * I[j, NBC]
        pool[I[j, NBS] + m, 0] = i
        pool[I[j, NBS] + m, 1] = ep
        I[j, NBL] = m + 1
    I[i, NBL] = n
    C[C_REBUILD] += 1
    return 0


# ------------------------------------------------------------------------------ events
@njit(cache=True, inline="always", _nrt=False)
def _predict(F, I, S, pool, epoch, evt, i, L):
    """Earliest event of i: collision with a listed neighbour or exit of its bounding sphere.

    The pair prediction of :func:`_pair_time` (the tested reference) is written out inside
    the loop (with a fast path for receding pairs without growth)."""
    now = S[S_NOW]
    sig = _sigma(S, now)
    gamma = S[S_GAMMA]
    best = _exit_time(F, i, now, L, sig, gamma)
    partner = -1
    L0 = L[0]
    L1 = L[1]
    L2 = L[2]
    dti = now - F[i, TL]
    xi = F[i, PX] + F[i, VX] * dti
    yi = F[i, PY] + F[i, VY] * dti
    zi = F[i, PZ] + F[i, VZ] * dti
    vxi = F[i, VX]
    vyi = F[i, VY]
    vzi = F[i, VZ]
    ai = F[i, AR]
    s = I[i, NBS]
    w = s  # write position: stale entries are dropped while scanning
    for q in range(s, s + I[i, NBL]):
        j = pool[q, 0]
        if pool[q, 1] != epoch[j]:
            continue
        if w != q:
            pool[w, 0] = j
            pool[w, 1] = pool[q, 1]
        w += 1
        dtj = now - F[j, TL]
        rx = _min_image(xi - (F[j, PX] + F[j, VX] * dtj), L0)
        ry = _min_image(yi - (F[j, PY] + F[j, VY] * dtj), L1)
        rz = _min_image(zi - (F[j, PZ] + F[j, VZ] * dtj), L2)
        vx = vxi - F[j, VX]
        vy = vyi - F[j, VY]
        vz = vzi - F[j, VZ]
        asum = ai + F[j, AR]
        ss = asum * sig
        g = asum * gamma
        b = rx * vx + ry * vy + rz * vz - ss * g
        c = rx * rx + ry * ry + rz * rz - ss * ss
        if b >= 0.0 and gamma == 0.0:  # receding, no growth: no collision (fast path)
            continue
        A = vx * vx + vy * vy + vz * vz - g * g
        if c <= 0.0:  # at or (by round-off) inside contact
            if b < 0.0:
                t = now
            elif A < 0.0:
                t = now - b / A
            else:
                continue
        elif b < 0.0:
            disc = b * b - A * c
            if disc < 0.0:
                continue
            t = now + c / (-b + np.sqrt(disc))
        elif A < 0.0:
            t = now + (-b - np.sqrt(b * b - A * c)) / A
        else:
            continue
        if t < best:
            best = t
            partner = j
    I[i, NBL] = w - s
    evt[i] = best
    I[i, PARTNER] = partner
    if partner >= 0:
        I[i, PCNT] = I[partner, CNT]


@njit(cache=True, inline="always", _nrt=False)
def _collide(F, I, S, i, j, L):
    """Apply the LS collision rule to the pair (i, j) at contact at time S_NOW."""
    now = S[S_NOW]
    _advance(F, i, now, L)
    _advance(F, j, now, L)
    rx = _min_image(F[i, PX] - F[j, PX], L[0])
    ry = _min_image(F[i, PY] - F[j, PY], L[1])
    rz = _min_image(F[i, PZ] - F[j, PZ], L[2])
    dist = np.sqrt(rx * rx + ry * ry + rz * rz)
    nx = rx / dist
    ny = ry / dist
    nz = rz / dist
    vn = (F[i, VX] - F[j, VX]) * nx + (F[i, VY] - F[j, VY]) * ny + (F[i, VZ] - F[j, VZ]) * nz
    g = (F[i, AR] + F[j, AR]) * S[S_GAMMA]
    dv = g - vn
    if dv < 1e-12:
        dv = 1e-12
    F[i, VX] += dv * nx
    F[i, VY] += dv * ny
    F[i, VZ] += dv * nz
    F[j, VX] -= dv * nx
    F[j, VY] -= dv * ny
    F[j, VZ] -= dv * nz
    S[S_VIR] += dv * dist
    I[i, CNT] += 1
    I[j, CNT] += 1


@njit(cache=True, _nrt=False)
def kinetic_energy(F):
    k = 0.0
    for i in range(F.shape[0]):
        k += F[i, VX] ** 2 + F[i, VY] ** 2 + F[i, VZ] ** 2
    return 0.5 * k


@njit(cache=True, _nrt=False)
def advance_all(F, S, L):
    now = S[S_NOW]
    for i in range(F.shape[0]):
        _advance(F, i, now, L)


@njit(cache=True, _nrt=False)
def predict_all(F, I, S, pool, epoch, evt, heap, hpos, L):
    """Re-predict every particle's event (after a change of gamma or a velocity rescale)."""
    n = F.shape[0]
    for i in range(n):
        _predict(F, I, S, pool, epoch, evt, i, L)
    _heapify(heap, hpos, evt, n)


@njit(cache=True, _nrt=False)
def _thermostat(F, I, S, C, pool, epoch, evt, heap, hpos, L):
    """Close the pressure window, rescale velocities to k_B T = 1, re-predict all events."""
    n = F.shape[0]
    advance_all(F, S, L)
    K = kinetic_energy(F)
    dt = S[S_NOW] - S[S_WT0]
    kT = (S[S_WK0] + K) / (3.0 * n)  # mean of window start/end, 2K/(3N) each
    if dt > 0.0 and kT > 0.0:
        S[S_Z] = 1.0 + S[S_VIR] / (3.0 * n * kT * dt)
    f = np.sqrt(1.5 * n / K)
    for i in range(n):
        F[i, VX] *= f
        F[i, VY] *= f
        F[i, VZ] *= f
    S[S_VIR] = 0.0
    S[S_WT0] = S[S_NOW]
    S[S_WK0] = 1.5 * n
    predict_all(F, I, S, pool, epoch, evt, heap, hpos, L)


@njit(cache=True, _nrt=False)
def build_all(F, I, S, C, pool, epoch, gcnt, grid, lvcount, L, cs, ncell, width, offs, scratch):
    """Initial bounding spheres and lists for all particles (S_NOW must be set). Returns 0,
    1 if the pool is too small, 2 if a grid cell is too small."""
    n = F.shape[0]
    for i in range(n):
        I[i, CELL] = -1
        I[i, NBL] = 0
        epoch[i] = 0
    gcnt[:] = 0
    lvcount[:] = 0
    sig = _sigma(S, S[S_NOW])
    nlev = C[C_NLEV]
    for i in range(n):
        _advance(F, i, S[S_NOW], L)
        F[i, XX] = F[i, PX]
        F[i, XY] = F[i, PY]
        F[i, XZ] = F[i, PZ]
        F[i, BR] = _skin(S, F[i, AR], sig)
        lv = _level_of(F[i, BR], cs, nlev)
        c = _cell_index(F[i, XX], F[i, XY], F[i, XZ], lv, ncell, width, offs)
        if gcnt[c] >= grid.shape[1]:
            return 2
        _grid_insert(F, I, gcnt, grid, lvcount, i, c, lv)
    top = 0
    for i in range(n):
        m = _grid_search(F, I, gcnt, grid, lvcount, i, L, cs, ncell, width, offs, nlev, scratch)
        if m < 0:
            return 1
        cap = max(16, 2 * m)
        if top + cap > pool.shape[0]:
            return 1
        I[i, NBS] = top
        I[i, NBC] = cap
        for q in range(m):
            pool[top + q, 0] = scratch[q]
            pool[top + q, 1] = 0
        I[i, NBL] = m
        top += cap
    C[C_POOLTOP] = top
    return 0


@njit(cache=True)
def compact_pool(I, pool, epoch, new_size):
    """Copy every list, without its stale entries, into a fresh pool of ``new_size`` rows;
    returns it and the new top."""
    n = I.shape[0]
    out = np.empty((new_size, 2), np.int32)
    top = 0
    for i in range(n):
        s = I[i, NBS]
        m = 0
        for q in range(s, s + I[i, NBL]):
            j = pool[q, 0]
            if pool[q, 1] == epoch[j]:
                out[top + m, 0] = j
                out[top + m, 1] = pool[q, 1]
                m += 1
        I[i, NBS] = top
        I[i, NBL] = m
        top += I[i, NBC]
    return out, top


@njit(cache=True, _nrt=False)
def run(
    F,
    I,
    S,
    C,
    pool,
    epoch,
    gcnt,
    grid,
    lvcount,
    evt,
    heap,
    hpos,
    L,
    cs,
    ncell,
    width,
    offs,
    scratch,
    max_events,
):
    """Process events until the stop time, the collision target, jamming, a full pool, or
    ``max_events`` events; returns one of the RC_* codes."""
    n = F.shape[0]
    done = 0
    while done < max_events:
        i = heap[0]
        t = evt[i]
        if t >= S[S_TSTOP]:
            S[S_NOW] = S[S_TSTOP]
            advance_all(F, S, L)
            return RC_STOP
        S[S_NOW] = t
        C[C_EVENTS] += 1  # counted before any early return below
        done += 1
        j = I[i, PARTNER]
        if j < 0:  # bounding-sphere exit
            r = _rebuild(
                F, I, S, C, pool, epoch, gcnt, grid, lvcount, i, L, cs, ncell, width, offs, scratch
            )
            if r != 0:  # nothing done: the event is retried after the caller grows the arrays
                C[C_EVENTS] -= 1
                return RC_POOL if r == 1 else RC_CELL
            _predict(F, I, S, pool, epoch, evt, i, L)
            _heap_update(heap, hpos, evt, i, n)
        elif I[j, CNT] != I[i, PCNT]:  # partner changed course: stale prediction
            C[C_INVALID] += 1
            _predict(F, I, S, pool, epoch, evt, i, L)
            _heap_update(heap, hpos, evt, i, n)
        else:
            _collide(F, I, S, i, j, L)
            C[C_COLL] += 1
            _predict(F, I, S, pool, epoch, evt, i, L)
            _heap_update(heap, hpos, evt, i, n)
            _predict(F, I, S, pool, epoch, evt, j, L)
            _heap_update(heap, hpos, evt, j, n)
            if C[C_COLL] >= C[C_NEXTTH]:
                C[C_NEXTTH] += C[C_WIN]
                _thermostat(F, I, S, C, pool, epoch, evt, heap, hpos, L)
                if S[S_Z] > S[S_ZMAX]:
                    return RC_JAMMED
            if C[C_COLL] >= C[C_COLLTARGET]:
                return RC_COLL_TARGET
            if C[C_COLL] >= C[C_MAXCOLL]:
                return RC_STALLED
    return RC_CHUNK


@njit(cache=True, _nrt=False)
def min_gap(F, I, pool, epoch, L, sig):
    """Smallest relative gap ``|r_ij| / (r_i + r_j) - 1`` over all listed pairs at S_NOW
    (positions must be advanced). Only listed pairs can touch, so this is the engine's own
    invariant check; tests check independently with scipy's cKDTree."""
    best = INF
    for i in range(F.shape[0]):
        s = I[i, NBS]
        for q in range(I[i, NBL]):
            j = pool[s + q, 0]
            if j > i and pool[s + q, 1] == epoch[j]:
                d2 = 0.0
                for k in range(3):
                    d = _min_image(F[i, PX + k] - F[j, PX + k], L[k])
                    d2 += d * d
                g = np.sqrt(d2) / ((F[i, AR] + F[j, AR]) * sig) - 1.0
                if g < best:
                    best = g
    return best

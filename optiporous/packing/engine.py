"""The state of one event-driven MD run and its phase driver, around the numba kernels of
:mod:`optiporous.packing._edmd` (reduced units: the mean final diameter is 1, ``k_B T = 1``).

:class:`Engine` holds the arrays the kernels work on (sphere state, neighbour pool, event
heap, hierarchical grid) and runs one phase at a time (:meth:`Engine.set_phase`,
:meth:`Engine.run`); :func:`lattice` gives the lattice start.  The stages of a packing are
built from them in :mod:`optiporous.packing.pack`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from optiporous import fixedmath as fm
from optiporous.packing import _edmd as K

#: Return codes of :meth:`Engine.run`: the stop time reached, the run jammed (reduced pressure
#: above ``z_max``) or stalled (collision budget spent).
RC_STOP, RC_JAMMED, RC_STALLED = K.RC_STOP, K.RC_JAMMED, K.RC_STALLED


def lattice(n: int, L: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """``n`` sites of a rectangular lattice filling the box; returns sites and the smallest
    lattice spacing."""
    s0 = fm.cbrt_scalar(float(np.prod(L)) / n)
    nk = np.maximum(1, np.floor(L / s0)).astype(np.int64)
    while int(np.prod(nk)) < n:
        k = int(np.argmax(L / nk))
        nk[k] += 1
    w = L / nk
    grid = np.stack(
        np.meshgrid(*[(np.arange(m) + 0.5) * w[k] for k, m in enumerate(nk)], indexing="ij"),
        axis=-1,
    ).reshape(-1, 3)
    pick = np.sort(rng.permutation(grid.shape[0])[:n])
    return grid[pick], float(w.min())


class Engine:
    """State arrays of one EDMD run (reduced units) and the phase driver."""

    def __init__(self, pos, a, L, sigma0, phi_target, rng, skin, kappa, z_max):
        n = a.shape[0]
        self.n = n
        self.L = L
        self.F = np.zeros((n, K.NF))
        self.F[:, K.PX : K.PZ + 1] = pos
        v = fm.standard_normal(rng, (n, 3))
        v -= v.mean(axis=0)
        v *= math.sqrt(1.5 * n / (0.5 * float(np.sum(v * v))))
        self.F[:, K.VX : K.VZ + 1] = v
        self.F[:, K.AR] = a
        self.I = np.zeros((n, K.NI), np.int64)
        self.I[:, K.PARTNER] = -1
        self.S = np.zeros(K.NS)
        self.S[K.S_SIGB] = sigma0
        self.S[K.S_SKIN] = skin
        self.S[K.S_KAPPA] = kappa
        # number density as a packing fraction of mean-diameter spheres (= phi for equal
        # spheres; lower for broad distributions, whose gaps are wider): sets the shell
        self.S[K.S_PHIT] = np.pi / 6.0 * n / float(np.prod(L))
        self.S[K.S_ZMAX] = z_max
        self.S[K.S_BCAP] = 0.2499 * float(L.min())
        self.S[K.S_TSTOP] = np.inf
        self.S[K.S_WK0] = 1.5 * n
        self.C = np.zeros(K.NC, np.int64)
        self.C[K.C_WIN] = n
        self.C[K.C_COLLTARGET] = np.iinfo(np.int64).max
        self.C[K.C_MAXCOLL] = np.iinfo(np.int64).max
        self.evt = np.zeros(n)
        self.heap = np.zeros(n, np.int64)
        self.hpos = np.zeros(n, np.int64)
        self.scratch = np.zeros(max(n, 16), np.int64)
        self._grid(a, L, skin)
        self.pool = np.zeros((64 * n + 1024, 2), np.int32)
        self.order = np.arange(n)
        self.epoch = np.zeros(n, np.int32)  # neighbour-list epoch per sphere (see _rebuild)
        self._build()
        self.n_pool_grow = 0

    def _build(self):
        while True:
            r = K.build_all(
                self.F,
                self.I,
                self.S,
                self.C,
                self.pool,
                self.epoch,
                self.gcnt,
                self.grid,
                self.lvcount,
                self.L,
                self.cs,
                self.ncell,
                self.width,
                self.offs,
                self.scratch,
            )
            if r == 0:
                return
            if r == 1:
                self.pool = np.zeros((2 * self.pool.shape[0], 2), np.int32)
            else:
                self._grow_cells()

    def _grow_cells(self):
        """Double the capacity of the grid cells (their entries are rebuilt by build_all)."""
        self.grid = np.zeros((self.grid.shape[0], 2 * self.grid.shape[1], 5))

    def sort_spatially(self):
        """Renumber the spheres along a Morton (Z-order) curve of level-0 cells so that
        spatial neighbours sit close in memory, then rebuild the lists (a full rebuild, so it
        is done once per stage, not per event); ``self.order`` maps new to original indices."""
        K.advance_all(self.F, self.S, self.L)
        c = np.floor(self.F[:, K.PX : K.PZ + 1] / self.width[0]).astype(np.int64)
        key = np.zeros(self.n, np.int64)
        for b in range(20):
            for k in range(3):
                key |= ((c[:, k] >> b) & 1) << (3 * b + 2 - k)
        perm = np.argsort(key, kind="stable")
        self.F = np.ascontiguousarray(self.F[perm])
        self.order = self.order[perm]
        self.I[:] = 0
        self.I[:, K.PARTNER] = -1
        self._build()

    def _grid(self, a, L, skin):
        """Hierarchical grid: level-0 cells fit the smallest dense bounding sphere (but at most
        4 cells per sphere), each level doubles; the top level holds spheres up to L_min/4."""
        n = a.shape[0]
        V = float(np.prod(L))
        c0 = max(2.0 * float(a.min()) + skin, fm.cbrt_scalar(V / (4.0 * n)))
        top = 0.5 * float(L.min())
        cs = [c0]
        while cs[-1] < top:
            cs.append(cs[-1] * 2.0)
        cs[-1] = max(cs[-1], top)
        cs = np.array(cs)
        ncell = np.maximum(1, np.floor(L[None, :] / cs[:, None])).astype(np.int64)
        width = L[None, :] / ncell
        cnt = np.prod(ncell, axis=1)
        offs = np.concatenate([[0], np.cumsum(cnt)[:-1]]).astype(np.int64)
        self.cs, self.ncell, self.width, self.offs = cs, ncell, width, offs
        self.C[K.C_NLEV] = cs.shape[0]
        # per cell: count and up to `cap` entries (X0, X1, X2, B, id) stored contiguously, so a
        # grid search streams through memory instead of chasing a linked list
        self.gcnt = np.zeros(int(cnt.sum()), np.int64)
        self.grid = np.zeros((int(cnt.sum()), 8, 5))
        self.lvcount = np.zeros(cs.shape[0], np.int64)

    # -- phases ---------------------------------------------------------------------------
    def sigma(self) -> float:
        S = self.S
        return float(S[K.S_SIGB] + S[K.S_GAMMA] * (S[K.S_NOW] - S[K.S_TB]))

    def set_phase(
        self,
        gamma: float,
        t_stop: float = np.inf,
        coll_target: int | None = None,
        max_coll: int | None = None,
    ) -> None:
        S, C = self.S, self.C
        S[K.S_SIGB] = self.sigma()
        S[K.S_TB] = S[K.S_NOW]
        S[K.S_GAMMA] = gamma
        S[K.S_TSTOP] = t_stop
        big = np.iinfo(np.int64).max
        C[K.C_COLLTARGET] = big if coll_target is None else coll_target
        C[K.C_MAXCOLL] = big if max_coll is None else max_coll
        C[K.C_NEXTTH] = C[K.C_COLL] + C[K.C_WIN]
        K.advance_all(self.F, S, self.L)
        S[K.S_VIR] = 0.0
        S[K.S_WT0] = S[K.S_NOW]
        S[K.S_WK0] = K.kinetic_energy(self.F)
        K.predict_all(
            self.F, self.I, S, self.pool, self.epoch, self.evt, self.heap, self.hpos, self.L
        )

    def run(self, chunk: int, tick: Callable[[], None]) -> int:
        while True:
            rc = K.run(
                self.F,
                self.I,
                self.S,
                self.C,
                self.pool,
                self.epoch,
                self.gcnt,
                self.grid,
                self.lvcount,
                self.evt,
                self.heap,
                self.hpos,
                self.L,
                self.cs,
                self.ncell,
                self.width,
                self.offs,
                self.scratch,
                chunk,
            )
            if rc == K.RC_POOL:
                used = int(np.sum(self.I[:, K.NBC]))
                self.pool, top = K.compact_pool(
                    self.I, self.pool, self.epoch, max(2 * used, self.pool.shape[0])
                )
                self.C[K.C_POOLTOP] = top
                self.n_pool_grow += 1
                continue
            if rc == K.RC_CELL:
                self._grow_cells()
                self.I[:, K.PARTNER] = -1
                self._build()
                K.predict_all(
                    self.F,
                    self.I,
                    self.S,
                    self.pool,
                    self.epoch,
                    self.evt,
                    self.heap,
                    self.hpos,
                    self.L,
                )
                continue
            if rc == K.RC_CHUNK:
                tick()
                continue
            return rc

    # -- read-out and exact stops ------------------------------------------------------------
    @property
    def now(self) -> float:
        """Current time (reduced units)."""
        return float(self.S[K.S_NOW])

    @property
    def collisions(self) -> int:
        return int(self.C[K.C_COLL])

    @property
    def events(self) -> int:
        return int(self.C[K.C_EVENTS])

    @property
    def reduced_pressure(self) -> float:
        """``Z = PV / (N k_B T)`` of the current phase (collision virial)."""
        return float(self.S[K.S_Z])

    @property
    def rebuilds(self) -> int:
        return int(self.C[K.C_REBUILD])

    @property
    def stale_predictions(self) -> int:
        return int(self.C[K.C_INVALID])

    def hold(self, sigma: float, stop_growth: bool = False) -> None:
        """Pin the scale to exactly ``sigma`` at the current time (a phase has just ended at the
        stop time computed from ``sigma``), optionally ending the growth."""
        self.S[K.S_SIGB] = sigma
        self.S[K.S_TB] = self.S[K.S_NOW]
        if stop_growth:
            self.S[K.S_GAMMA] = 0.0

    def centres(self, unit: float, box: np.ndarray) -> np.ndarray:
        """Sphere centres in m, shape (N, 3), wrapped into ``[0, box)`` (``unit``: m per
        reduced length)."""
        c = np.mod(self.F[:, K.PX : K.PZ + 1] * unit, box)
        return np.where(c >= box, 0.0, c)

    def momentum_relative(self) -> float:
        """Largest component of the total momentum over the sum of the absolute velocities
        (equal masses; 0 up to round-off)."""
        v = self.F[:, K.VX : K.VZ + 1]
        return float(np.abs(v.sum(axis=0)).max() / np.abs(v).sum())

    def min_gap(self, sigma: float) -> float:
        """Smallest surface gap between neighbours relative to their radii, at scale ``sigma``."""
        return float(K.min_gap(self.F, self.I, self.pool, self.epoch, self.L, sigma))

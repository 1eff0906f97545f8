"""Public packing function: event-driven MD with Lubachevsky–Stillinger compression.

The three stages of the paper (Buchele et al., "Model geometries of porous materials", §2):

1. **Lattice start.** N sphere centres on a rectangular lattice of the periodic cuboid box
   (sites chosen at random when the lattice has more sites than spheres), radii drawn from the
   pore size distribution, Maxwell–Boltzmann velocities with zero total momentum.
2. **Equilibration** with elastic collisions for ``equilibration_collisions`` collisions per
   sphere at the packing fraction ``phi_eq = min(0.3, target / 2)``. A wide size distribution
   forces a very dilute lattice (the largest sphere must fit into one lattice cell); such a
   start is first grown at ``growth_rate`` up to ``phi_eq``, so equilibration does not spend
   its collisions in an almost empty box.
3. **Compression** (Lubachevsky & Stillinger, J. Stat. Phys. 60, 561 (1990)): every radius grows
   in proportion to its own size, ``r_i(t) = a_i sigma(t)``, ``d sigma / dt = growth_rate``
   (in reduced units: a sphere of the number-mean final diameter grows its diameter at
   ``growth_rate`` times the thermal speed ``sqrt(k_B T / m)``), which keeps the shape of the
   drawn distribution. Collisions add the growth speed to the separation; the injected heat is
   removed by rescaling the velocities to ``k_B T = 1`` every N collisions. The run stops
   exactly at ``sigma = 1``, where the packing fraction equals the target, and every sphere is
   advanced to that instant.

Jamming: beyond the jamming density of the size distribution (≈ 0.64 for equal spheres, more
for broad ones) no packing without overlap exists. The reduced pressure
``Z = PV / (N k_B T) = 1 + sum(Δp · r_ij) / (3 N k_B T Δt)`` (collision virial) diverges as the
packing approaches jamming; when ``Z`` exceeds ``z_max`` (or the collision budget per sphere is
spent) ``pack`` raises :class:`~optiporous.errors.JammingError` with the fraction reached.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from optiporous.errors import JammingError, OptiporousError
from optiporous.packing import _edmd as K

#: Default thin shell of the bounding spheres (fraction of the radius) in dense packings.
DEFAULT_SKIN = 0.15
#: Low-density shell factor (fraction of the mean gap).
DEFAULT_KAPPA = 1.0
#: Packing fraction of the equilibration stage (at most half the target).
PHI_EQUILIBRATION = 0.3


@dataclass(frozen=True)
class Packing:
    """A packing of non-overlapping spheres in a periodic cuboid box.

    Attributes
    ----------
    box : ndarray, shape (3,)
        Edge lengths of the periodic box in m.
    centres : ndarray, shape (N, 3)
        Sphere centres in m, inside ``[0, box)``.
    radii : ndarray, shape (N,)
        Sphere radii in m, proportional to the drawn radii.
    seed : int
        Seed of the random numbers that made it.
    stats : dict
        Counts and timings: collisions, events, rebuilds, invalid predictions,
        events_per_s, wall_s, reduced_pressure, packing fractions of the stages, min_gap.
    """

    box: np.ndarray
    centres: np.ndarray
    radii: np.ndarray
    seed: int
    stats: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(self.radii.shape[0])

    @property
    def packing_fraction(self) -> float:
        """Sum of the sphere volumes over the box volume."""
        return float(np.sum(4.0 / 3.0 * np.pi * self.radii**3) / np.prod(self.box))


def number_of_spheres(box: np.ndarray, mean_volume: float, packing_fraction: float) -> int:
    """Number of spheres whose expected total volume fills ``packing_fraction`` of the box.

    ``N = round(phi * V_box / E[v])`` with ``E[v]`` the number-mean sphere volume.
    """
    return max(2, int(round(packing_fraction * float(np.prod(box)) / mean_volume)))


def _lattice(n: int, L: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """``n`` sites of a rectangular lattice filling the box; returns sites and the smallest
    lattice spacing."""
    s0 = (float(np.prod(L)) / n) ** (1.0 / 3.0)
    nk = np.maximum(1, np.floor(L / s0)).astype(np.int64)
    while int(np.prod(nk)) < n:
        k = int(np.argmax(L / nk))
        nk[k] += 1
    w = L / nk
    grid = np.stack(np.meshgrid(*[(np.arange(m) + 0.5) * w[k] for k, m in enumerate(nk)],
                                indexing="ij"), axis=-1).reshape(-1, 3)
    pick = np.sort(rng.permutation(grid.shape[0])[:n])
    return grid[pick], float(w.min())


class _Engine:
    """State arrays of one EDMD run (reduced units) and the phase driver."""

    def __init__(self, pos, a, L, sigma0, phi_target, rng, skin, kappa, z_max):
        n = a.shape[0]
        self.n = n
        self.L = L
        self.F = np.zeros((n, K.NF))
        self.F[:, K.PX:K.PZ + 1] = pos
        v = rng.standard_normal((n, 3))
        v -= v.mean(axis=0)
        v *= math.sqrt(1.5 * n / (0.5 * float(np.sum(v * v))))
        self.F[:, K.VX:K.VZ + 1] = v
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
            r = K.build_all(self.F, self.I, self.S, self.C, self.pool, self.epoch, self.gcnt,
                            self.grid, self.lvcount, self.L, self.cs, self.ncell, self.width,
                            self.offs, self.scratch)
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
        spatial neighbours sit close in memory, then rebuild the lists (a full rebuild costs
        about as much as 3 events per sphere); ``self.order`` maps new to original indices."""
        K.advance_all(self.F, self.S, self.L)
        c = np.floor(self.F[:, K.PX:K.PZ + 1] / self.width[0]).astype(np.int64)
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
        c0 = max(2.0 * float(a.min()) + skin, (V / (4.0 * n)) ** (1.0 / 3.0))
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

    def set_phase(self, gamma: float, t_stop: float = np.inf, coll_target: int | None = None,
                  max_coll: int | None = None) -> None:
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
        K.predict_all(self.F, self.I, S, self.pool, self.epoch, self.evt, self.heap, self.hpos, self.L)

    def run(self, chunk: int, tick: Callable[[], None]) -> int:
        while True:
            rc = K.run(self.F, self.I, self.S, self.C, self.pool, self.epoch, self.gcnt, self.grid,
                       self.lvcount, self.evt,
                       self.heap, self.hpos, self.L, self.cs, self.ncell, self.width, self.offs,
                       self.scratch, chunk)
            if rc == K.RC_POOL:
                used = int(np.sum(self.I[:, K.NBC]))
                self.pool, top = K.compact_pool(self.I, self.pool, self.epoch, max(2 * used, self.pool.shape[0]))
                self.C[K.C_POOLTOP] = top
                self.n_pool_grow += 1
                continue
            if rc == K.RC_CELL:
                self._grow_cells()
                self.I[:, K.PARTNER] = -1
                self._build()
                K.predict_all(self.F, self.I, self.S, self.pool, self.epoch, self.evt, self.heap,
                              self.hpos, self.L)
                continue
            if rc == K.RC_CHUNK:
                tick()
                continue
            return rc


def _snapshot(eng: _Engine, R: np.ndarray, unit: float, box: np.ndarray, sig: float,
              seed: int) -> Packing:
    """The packing at the current stop (all spheres advanced), radii R * sigma."""
    c = np.mod(eng.F[:, K.PX:K.PZ + 1] * unit, box)
    c = np.where(c >= box, 0.0, c)
    return Packing(box=box.copy(), centres=c, radii=R[eng.order] * sig, seed=int(seed),
                   stats={"collisions": int(eng.C[K.C_COLL]), "events": int(eng.C[K.C_EVENTS])})


def pack(
    box,
    psd=None,
    packing_fraction: float = 0.5,
    *,
    seed: int = 0,
    n_spheres: int | None = None,
    diameters: np.ndarray | None = None,
    equilibration_collisions: int = 50,
    growth_rate: float = 0.01,
    progress: Callable[[dict], None] | None = None,
    z_max: float = 1.0e4,
    max_collisions_per_sphere: int = 20000,
    skin: float = DEFAULT_SKIN,
    kappa: float = DEFAULT_KAPPA,
    snapshots: Callable[[float | None, Packing | None], float | None] | None = None,
    phi_equilibration: float | None = None,
) -> Packing:
    """Pack spheres without overlap in a periodic box up to a target packing fraction.

    Parameters
    ----------
    box : array_like, shape (3,)
        Edge lengths of the periodic cuboid in m.
    psd : object, optional
        Pore size distribution with ``sample(n, rng)`` (diameters in m, by number) and
        ``mean_volume_number()``; see :mod:`optiporous.packing.psd`.
    packing_fraction : float
        Target ``phi = sum(4/3 pi r^3) / V_box``, ``0 < phi < 1``; reached exactly.
    seed : int
        Seed of all random numbers (lattice sites, radii, velocities).
    n_spheres : int, optional
        Number of spheres; default ``round(phi V / E[v])`` from the PSD's mean volume. When
        given, the drawn diameters are rescaled to fill ``phi`` (their shape is kept).
    diameters : ndarray, optional
        Relative diameters to use instead of drawing from ``psd`` (rescaled to fill ``phi``).
    equilibration_collisions : int
        Elastic collisions per sphere before compression (paper: 50).
    growth_rate : float
        Dimensionless LS growth rate (see module docstring); smaller is slower but reaches
        denser, better relaxed packings.
    progress : callable, optional
        Called with a dict of counters every few million events.
    z_max, max_collisions_per_sphere : float, int
        Jamming criteria: reduced pressure and collision budget of the compression.
    skin, kappa : float
        Bounding-sphere shell (tuning; results do not depend on them beyond round-off).
    snapshots : callable, optional
        Exact intermediate stops of the compression (used by the porosity calibration):
        called as ``snapshots(None, None)`` for the first packing fraction at which to stop,
        then ``snapshots(phi_k, packing_k)`` at each stop (``packing_k`` is an exact,
        non-overlapping packing at ``phi_k``); it returns the next fraction (increasing,
        below the target), ``None`` to go on to the target, or ``0.0`` to end the run and
        return ``packing_k`` (with full stats). A fraction at or below the current one is
        taken at once.
    phi_equilibration : float, optional
        Packing fraction of the equilibration stage; default ``min(0.3, target / 2)``.

    Returns
    -------
    Packing

    Raises
    ------
    OptiporousError
        Invalid arguments or a box too small for the largest sphere.
    JammingError
        The target lies beyond what the size distribution can reach without overlap.
    """
    t_start = time.perf_counter()
    box = np.asarray(box, dtype=float)
    if box.shape != (3,) or not np.all(np.isfinite(box)) or np.any(box <= 0):
        raise OptiporousError(f"box must be three positive lengths, but got {box.tolist()}")
    phi = float(packing_fraction)
    if not 0.0 < phi < 1.0:
        raise OptiporousError(f"packing fraction must satisfy 0 < phi < 1, but got {phi}")
    if not 0.0 < growth_rate <= 1.0:
        raise OptiporousError(f"growth_rate must satisfy 0 < growth_rate <= 1, but got {growth_rate}")
    if equilibration_collisions < 0:
        raise OptiporousError(
            f"equilibration_collisions must be >= 0, but got {equilibration_collisions}")
    rng = np.random.default_rng(seed)
    if diameters is None:
        if psd is None:
            raise OptiporousError("pack() needs a size distribution (psd) or diameters")
        n = n_spheres if n_spheres is not None else number_of_spheres(
            box, float(psd.mean_volume_number()), phi)
        if n > 20_000_000:
            raise OptiporousError(
                f"the box holds about {n} spheres of this size distribution; more than "
                "20,000,000 does not fit this machine: use a smaller box or larger pores")
        d = np.asarray(psd.sample(int(n), rng), dtype=float)
    else:
        d = np.asarray(diameters, dtype=float).ravel()
    n = d.shape[0]
    if n < 2:
        raise OptiporousError(f"a packing needs at least 2 spheres, but got {n}")
    if not np.all(np.isfinite(d)) or np.any(d <= 0):
        raise OptiporousError("sphere diameters must be positive and finite")

    # final radii in m (exact target fraction) and reduced units (mean final diameter = 1)
    V = float(np.prod(box))
    scale = (phi * V / float(np.sum(np.pi / 6.0 * d**3))) ** (1.0 / 3.0)
    R = 0.5 * scale * d
    unit = float(np.mean(2.0 * R))
    a = R / unit
    L = box / unit
    if 4.0 * float(a.max()) + 2.0 * skin >= float(L.min()):
        need = (4.0 * float(a.max()) + 2.0 * skin) * unit
        raise OptiporousError(
            f"the box is too small for the largest sphere: its smallest edge "
            f"{float(box.min()):.4g} m must exceed {need:.4g} m (a little more than twice the "
            f"largest final diameter, {2 * float(R.max()):.4g} m); enlarge geometry.box or "
            "lower max_diameter")

    pos, wmin = _lattice(n, L, rng)
    order = rng.permutation(n)
    a_run = a[order]
    R = R[order]
    phi_eq = min(PHI_EQUILIBRATION, 0.5 * phi) if phi_equilibration is None else float(
        phi_equilibration)
    if not 0.0 < phi_eq < phi:
        raise OptiporousError(
            f"phi_equilibration must satisfy 0 < phi_equilibration < target {phi}, but got {phi_eq}")
    sigma_eq = (phi_eq / phi) ** (1.0 / 3.0)
    sigma0 = min(sigma_eq, 0.98 * wmin / (2.0 * float(a_run.max())))
    eng = _Engine(pos, a_run, L, sigma0, phi, rng, skin, kappa, z_max)

    wall = {}

    def tick(stage: str):
        def f():
            if progress is not None:
                now = time.perf_counter()
                progress({"stage": stage, "phi": phi * eng.sigma() ** 3,
                          "collisions": int(eng.C[K.C_COLL]), "events": int(eng.C[K.C_EVENTS]),
                          "wall_s": now - t_start, "reduced_pressure": float(eng.S[K.S_Z])})
        return f

    chunk = 2_000_000
    # 1. grow a too dilute lattice start up to phi_eq
    t0 = time.perf_counter()
    eng.sort_spatially()
    if sigma0 < sigma_eq:
        eng.set_phase(growth_rate, t_stop=(sigma_eq - sigma0) / growth_rate)
        eng.run(chunk, tick("pre-growth"))  # ends at the stop time: far below jamming
        eng.S[K.S_SIGB] = sigma_eq  # exact: the stop time was computed from it
        eng.S[K.S_TB] = eng.S[K.S_NOW]
        eng.S[K.S_GAMMA] = 0.0
    wall["pregrowth_s"] = time.perf_counter() - t0
    c_pre = int(eng.C[K.C_COLL])
    # 2. equilibrate
    t0 = time.perf_counter()
    if equilibration_collisions > 0:
        if sigma0 < sigma_eq:
            eng.sort_spatially()
        eng.set_phase(0.0, coll_target=int(eng.C[K.C_COLL]) + equilibration_collisions * n)
        eng.run(chunk, tick("equilibration"))
    wall["equilibration_s"] = time.perf_counter() - t0
    c_eq = int(eng.C[K.C_COLL]) - c_pre
    # 3. compress to sigma = 1, stopping exactly at the snapshot fractions on the way
    t0 = time.perf_counter()
    eng.sort_spatially()
    max_coll = int(eng.C[K.C_COLL]) + max_collisions_per_sphere * n
    next_phi = snapshots(None, None) if snapshots is not None else None
    stop_here = False
    while True:
        sig = eng.sigma()
        sig_stop = 1.0
        if next_phi is not None and next_phi <= phi * sig**3 * (1 + 1e-12):
            # already there: the current state is an exact packing at phi sigma^3
            next_phi = snapshots(phi * sig**3, _snapshot(eng, R, unit, box, sig, seed))
            if next_phi == 0.0:
                stop_here = True
                rc = K.RC_STOP
                break
            continue
        if next_phi is not None:
            if not phi * sig**3 < next_phi < phi:
                raise OptiporousError(
                    f"snapshot packing fractions must increase and stay below the target {phi}, "
                    f"but got {next_phi} at {phi * sig**3:.6g}")
            sig_stop = (next_phi / phi) ** (1.0 / 3.0)
        eng.set_phase(growth_rate, t_stop=float(eng.S[K.S_NOW]) + (sig_stop - sig) / growth_rate,
                      max_coll=max_coll)
        rc = eng.run(chunk, tick("compression"))
        if rc != K.RC_STOP or sig_stop == 1.0:
            break
        eng.S[K.S_SIGB] = sig_stop  # exact: the stop time was computed from it
        eng.S[K.S_TB] = eng.S[K.S_NOW]
        snap = _snapshot(eng, R, unit, box, sig_stop, seed)
        next_phi = snapshots(next_phi, snap)
        if next_phi == 0.0:  # the caller keeps this snapshot as the result
            stop_here = True
            break
    wall["compression_s"] = time.perf_counter() - t0
    if rc in (K.RC_JAMMED, K.RC_STALLED):
        reached = phi * eng.sigma() ** 3
        why = (f"reduced pressure PV/NkT = {eng.S[K.S_Z]:.3g} exceeded {z_max:.3g}"
               if rc == K.RC_JAMMED else
               f"{max_collisions_per_sphere} collisions per sphere did not reach it")
        raise JammingError(
            f"target packing fraction {phi:.6g} is not reachable without overlap for this size "
            f"distribution: the packing jammed at {reached:.4f} ({why}). A closed-cell packing "
            "cannot exceed its jamming density (about 0.64 for equal spheres, more for broad "
            "size distributions); for a higher porosity let the pores overlap with "
            "geometry.pores.expansion > 1, or pack to a lower fraction.", reached=reached,
            target=phi)
    assert rc == K.RC_STOP, rc
    sig_end = float(eng.S[K.S_SIGB]) if stop_here else 1.0
    if not stop_here:  # exactly at sigma = 1
        eng.S[K.S_SIGB] = 1.0
        eng.S[K.S_TB] = eng.S[K.S_NOW]
    gap = float(K.min_gap(eng.F, eng.I, eng.pool, eng.epoch, L, sig_end))
    v = eng.F[:, K.VX:K.VZ + 1]
    momentum = float(np.abs(v.sum(axis=0)).max() / np.abs(v).sum())  # equal masses
    R = R[eng.order] * (sig_end if stop_here else 1.0)
    centres = np.mod(eng.F[:, K.PX:K.PZ + 1] * unit, box)
    centres = np.where(centres >= box, 0.0, centres)
    wall_s = time.perf_counter() - t_start
    ev = int(eng.C[K.C_EVENTS])
    stats: dict[str, Any] = {
        "n_spheres": n,
        "collisions": int(eng.C[K.C_COLL]),
        "collisions_pregrowth": c_pre,
        "collisions_equilibration": c_eq,
        "events": ev,
        "other_events": ev - int(eng.C[K.C_COLL]),
        "neighbour_rebuilds": int(eng.C[K.C_REBUILD]),
        "stale_predictions": int(eng.C[K.C_INVALID]),
        "pool_compactions": eng.n_pool_grow,
        "events_per_s": ev / max(wall_s, 1e-12),
        "reduced_pressure": float(eng.S[K.S_Z]),
        "phi_lattice": phi * sigma0**3,
        "phi_equilibration": phi * max(sigma0, sigma_eq) ** 3,
        "min_gap_relative": gap,
        "momentum_relative": momentum,
        "wall_s": wall_s,
        **wall,
    }
    return Packing(box=box.copy(), centres=centres, radii=R.copy(), seed=int(seed), stats=stats)

"""Public packing function: event-driven MD with Lubachevsky–Stillinger compression.

The three stages of the paper (Buchele et al., "Model geometries of porous materials", §2):

1. **Lattice start.** N sphere centres on a rectangular lattice of the periodic cuboid box
   (sites chosen at random when the lattice has more sites than spheres), radii drawn from the
   pore size distribution, Maxwell–Boltzmann velocities with zero total momentum.
2. **Equilibration** with elastic collisions for ``equilibration_collisions`` collisions per
   sphere at the packing fraction ``phi_eq = min(PHI_EQUILIBRATION, target / 2)``. A wide size distribution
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
   advanced to that instant; :meth:`Compression.stops` stops it exactly at packing fractions
   on the way as well.

:class:`Compression` is the run as a stage object (stages 1 and 2 on construction, then exact
stops and :meth:`~Compression.finish`); :func:`pack` is the run straight to the target.
:class:`PackingSettings` groups the settings: those of a configuration file
(:class:`~optiporous.config.schema.PackingConfig`, its defaults and, through
:func:`~optiporous.config.job.check_packing`, its rules) and the engine's tuning.

Jamming: beyond the jamming density of the size distribution (≈ 0.64 for equal spheres, more
for broad ones) no packing without overlap exists. The reduced pressure
``Z = PV / (N k_B T) = 1 + sum(Δp · r_ij) / (3 N k_B T Δt)`` (collision virial) diverges as the
packing approaches jamming; when ``Z`` exceeds ``z_max`` (or the collision budget per sphere is
spent) ``pack`` raises :class:`~optiporous.errors.JammingError` with the fraction reached.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from optiporous import fixedmath as fm
from optiporous.errors import JammingError, OptiporousError
from optiporous.packing.engine import RC_JAMMED, RC_STALLED, RC_STOP, Engine, lattice
from optiporous.packing.settings import (
    PHI_EQUILIBRATION,
    PackingSettings,
    check_box,
    initial_diameters,
)

#: Events per call of the kernel between two progress reports.
CHUNK = 2_000_000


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
        return float(np.sum(4.0 / 3.0 * np.pi * fm.power_int(self.radii, 3)) / np.prod(self.box))


class Compression:
    """One LS packing run as a stage object: the lattice start and the equilibration run on
    construction, then the compression stops exactly where it is asked to.

    Parameters
    ----------
    box : array_like, shape (3,)
        Edge lengths of the periodic cuboid in m.
    psd : object, optional
        Pore size distribution with ``sample(n, rng)`` (diameters in m, by number) and
        ``mean_volume_number()``; see :mod:`optiporous.packing.psd`.
    packing_fraction : float
        Target ``phi = sum(4/3 pi r^3) / V_box``, ``0 < phi < 1``: where :meth:`finish` ends.
    seed : int
        Seed of all random numbers (lattice sites, radii, velocities).
    diameters : ndarray, optional
        Relative diameters to use instead of drawing from ``psd`` (rescaled to fill ``phi``).
    settings : PackingSettings, optional
        Default: ``PackingSettings()``.
    progress : callable, optional
        Called with a dict of counters every few million events.

    Raises
    ------
    OptiporousError
        Invalid arguments or a box too small for the largest sphere.
    """

    def __init__(
        self,
        box: Any,
        psd: Any = None,
        packing_fraction: float = 0.5,
        *,
        seed: int = 0,
        diameters: np.ndarray | None = None,
        settings: PackingSettings | None = None,
        progress: Callable[[dict], None] | None = None,
    ):
        self._t_start = time.perf_counter()
        self.settings = settings if settings is not None else PackingSettings()
        self.box = check_box(box)
        self.phi = float(packing_fraction)
        if not 0.0 < self.phi < 1.0:
            raise OptiporousError(f"packing fraction must satisfy 0 < phi < 1, but got {self.phi}")
        self.seed = int(seed)
        self._progress = progress
        rng = np.random.default_rng(seed)
        d = initial_diameters(psd, diameters, self.box, self.phi, self.settings.n_spheres, rng)
        self._start(d, rng)
        self._wall: dict[str, float] = {}
        self._equilibrate()
        self._t_compression = time.perf_counter()
        self.engine.sort_spatially()
        self._max_coll = self.engine.collisions + self.settings.max_collisions_per_sphere * self.n

    def _start(self, d: np.ndarray, rng: np.random.Generator) -> None:
        """Final radii (m, exact target fraction), reduced units (mean final diameter = 1),
        lattice sites, radii order and the engine at the lattice start."""
        box, phi, skin = self.box, self.phi, self.settings.skin
        V = float(np.prod(box))
        scale = fm.cbrt_scalar(phi * V / float(np.sum(np.pi / 6.0 * fm.power_int(d, 3))))
        R = 0.5 * scale * d
        self.unit = unit = float(np.mean(2.0 * R))
        a = R / unit
        L = box / unit
        if 4.0 * float(a.max()) + 2.0 * skin >= float(L.min()):
            need = (4.0 * float(a.max()) + 2.0 * skin) * unit
            raise OptiporousError(
                f"the box is too small for the largest sphere: its smallest edge "
                f"{float(box.min()):.4g} m must exceed {need:.4g} m (a little more than twice "
                f"the largest final diameter, {2 * float(R.max()):.4g} m); enlarge geometry.box "
                "or lower max_diameter"
            )
        self.n = n = d.shape[0]
        pos, wmin = lattice(n, L, rng)
        order = rng.permutation(n)
        a_run = a[order]
        self._R = R[order]
        phi_eq = self.settings.phi_equilibration
        phi_eq = min(PHI_EQUILIBRATION, 0.5 * phi) if phi_eq is None else float(phi_eq)
        if not 0.0 < phi_eq < phi:
            raise OptiporousError(
                f"phi_equilibration must satisfy 0 < phi_equilibration < "
                f"target {phi}, but got {phi_eq}"
            )
        self._sigma_eq = fm.cbrt_scalar(phi_eq / phi)
        self._sigma0 = min(self._sigma_eq, 0.98 * wmin / (2.0 * float(a_run.max())))
        s = self.settings
        self.engine = Engine(pos, a_run, L, self._sigma0, phi, rng, skin, s.kappa, s.z_max)

    def _equilibrate(self) -> None:
        """Grow a too dilute lattice start up to ``phi_eq``, then equilibrate there."""
        eng, gr, sigma0, sigma_eq = (
            self.engine,
            self.settings.growth_rate,
            self._sigma0,
            self._sigma_eq,
        )
        t0 = time.perf_counter()
        eng.sort_spatially()
        if sigma0 < sigma_eq:
            eng.set_phase(gr, t_stop=(sigma_eq - sigma0) / gr)
            eng.run(CHUNK, self._tick("pre-growth"))  # ends at the stop time: far below jamming
            eng.hold(sigma_eq, stop_growth=True)  # exact: the stop time was computed from it
        self._wall["pregrowth_s"] = time.perf_counter() - t0
        self._c_pre = eng.collisions
        t0 = time.perf_counter()
        per_sphere = self.settings.equilibration_collisions
        if per_sphere > 0:
            if sigma0 < sigma_eq:
                eng.sort_spatially()
            eng.set_phase(0.0, coll_target=eng.collisions + per_sphere * self.n)
            eng.run(CHUNK, self._tick("equilibration"))
        self._wall["equilibration_s"] = time.perf_counter() - t0
        self._c_eq = eng.collisions - self._c_pre

    def _tick(self, stage: str) -> Callable[[], None]:
        return functools.partial(self._report, stage)

    def _report(self, stage: str) -> None:
        if self._progress is not None:
            eng = self.engine
            self._progress(
                {
                    "stage": stage,
                    "phi": self.phi * fm.power_int(eng.sigma(), 3),
                    "target": self.phi,
                    "collisions": eng.collisions,
                    "events": eng.events,
                    "wall_s": time.perf_counter() - self._t_start,
                    "reduced_pressure": eng.reduced_pressure,
                }
            )

    def _compress_to(self, sig: float, sig_stop: float) -> None:
        """Grow from scale ``sig`` (the current one) to exactly ``sig_stop``."""
        eng, gr = self.engine, self.settings.growth_rate
        eng.set_phase(gr, t_stop=eng.now + (sig_stop - sig) / gr, max_coll=self._max_coll)
        rc = eng.run(CHUNK, self._tick("compression"))
        if rc in (RC_JAMMED, RC_STALLED):
            raise self._jammed(rc)
        assert rc == RC_STOP, rc
        eng.hold(sig_stop)  # exact: the stop time was computed from it

    def _jammed(self, rc: int) -> JammingError:
        s, phi = self.settings, self.phi
        reached = phi * fm.power_int(self.engine.sigma(), 3)
        why = (
            f"reduced pressure PV/NkT = {self.engine.reduced_pressure:.3g} exceeded {s.z_max:.3g}"
            if rc == RC_JAMMED
            else f"{s.max_collisions_per_sphere} collisions per sphere did not reach it"
        )
        return JammingError(
            f"target packing fraction {phi:.6g} is not reachable without overlap for this size "
            f"distribution: the packing jammed at {reached:.4f} ({why}). A closed-cell packing "
            "cannot exceed its jamming density (about 0.64 for equal spheres, more for broad "
            "size distributions); for a higher porosity let the pores overlap with "
            "geometry.pores.expansion > 1, or pack to a lower fraction.",
            reached=reached,
            target=phi,
        )

    def _snapshot(self, sig: float) -> Packing:
        """The packing at the current stop (all spheres advanced), radii R * sigma."""
        eng = self.engine
        return Packing(
            box=self.box.copy(),
            centres=eng.centres(self.unit, self.box),
            radii=self._R[eng.order] * sig,
            seed=self.seed,
            stats={"collisions": eng.collisions, "events": eng.events},
        )

    def stops(self, fractions: Iterable[float]) -> Iterator[tuple[float, Packing]]:
        """Compress on, stopping exactly at each packing fraction of ``fractions`` in turn.

        Parameters
        ----------
        fractions : iterable of float
            Increasing packing fractions below the target, read one at a time: the next one
            is taken only after the caller has had the packing at the previous one (so a
            generator may choose it from what it saw). A fraction at or below the current one
            is taken at once, at the current fraction.

        Yields
        ------
        (float, Packing)
            The packing fraction stopped at and the exact, non-overlapping packing there
            (its stats hold only ``collisions`` and ``events``).

        Raises
        ------
        OptiporousError
            A fraction at or above the target.
        JammingError
            The packing jammed before a fraction was reached.
        """
        phi = self.phi
        for target in fractions:
            sig = self.engine.sigma()
            if target <= phi * fm.power_int(sig, 3) * (1 + 1e-12):
                # already there: the current state is an exact packing at phi sigma^3
                yield phi * fm.power_int(sig, 3), self._snapshot(sig)
                continue
            if not target < phi:
                raise OptiporousError(
                    f"stop packing fractions must increase and stay below the target {phi}, "
                    f"but got {target} at {phi * fm.power_int(sig, 3):.6g}"
                )
            sig_stop = fm.cbrt_scalar(target / phi)
            self._compress_to(sig, sig_stop)
            yield target, self._snapshot(sig_stop)

    def finish(self) -> Packing:
        """Compress to the target packing fraction and return the packing there.

        Returns
        -------
        Packing
            With the full stats (counters, timings, reduced pressure, packing fractions of the
            stages, smallest gap).

        Raises
        ------
        JammingError
            The target lies beyond what the size distribution can reach without overlap.
        """
        eng = self.engine
        self._compress_to(eng.sigma(), 1.0)
        self._wall["compression_s"] = time.perf_counter() - self._t_compression
        gap = eng.min_gap(1.0)
        momentum = eng.momentum_relative()
        wall_s = time.perf_counter() - self._t_start
        ev = eng.events
        stats: dict[str, Any] = {
            "n_spheres": self.n,
            "collisions": eng.collisions,
            "collisions_pregrowth": self._c_pre,
            "collisions_equilibration": self._c_eq,
            "events": ev,
            "other_events": ev - eng.collisions,
            "neighbour_rebuilds": eng.rebuilds,
            "stale_predictions": eng.stale_predictions,
            "pool_compactions": eng.n_pool_grow,
            "events_per_s": ev / max(wall_s, 1e-12),
            "reduced_pressure": eng.reduced_pressure,
            "phi_lattice": self.phi * fm.power_int(self._sigma0, 3),
            "phi_equilibration": self.phi * fm.power_int(max(self._sigma0, self._sigma_eq), 3),
            "min_gap_relative": gap,
            "momentum_relative": momentum,
            "wall_s": wall_s,
            **self._wall,
        }
        return Packing(
            box=self.box.copy(),
            centres=eng.centres(self.unit, self.box),
            radii=self._R[eng.order],
            seed=self.seed,
            stats=stats,
        )


def pack(
    box: Any,
    psd: Any = None,
    packing_fraction: float = 0.5,
    *,
    seed: int = 0,
    diameters: np.ndarray | None = None,
    settings: PackingSettings | None = None,
    progress: Callable[[dict], None] | None = None,
    **overrides: Any,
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
    diameters : ndarray, optional
        Relative diameters to use instead of drawing from ``psd`` (rescaled to fill ``phi``).
    settings : PackingSettings, optional
        Default: ``PackingSettings()``.
    progress : callable, optional
        Called with a dict of counters every few million events.
    **overrides
        Fields of :class:`PackingSettings` (``n_spheres``, ``growth_rate``, ...) replacing
        those of ``settings``.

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
    settings = settings if settings is not None else PackingSettings()
    if overrides:
        settings = dataclasses.replace(settings, **overrides)
    return Compression(
        box,
        psd,
        packing_fraction,
        seed=seed,
        diameters=diameters,
        settings=settings,
        progress=progress,
    ).finish()

"""Fixed porosity: choose the packing fraction so that the union of the modified pores fills
the target fraction of the sample.

The porosity of a geometry is the volume fraction of the **union** of its pores in the sample
box (overlaps counted once), estimated by :func:`optiporous.geometry.implicit.union_porosity`.
With ``expansion = 1``, spheres (no asphericity or shape), no texture and no scaling the pores are the packed
spheres themselves, so the packing fraction *is* the porosity and the packing stops exactly
there. Otherwise overlaps make the porosity a monotone function ``P(phi)`` of the packing
fraction that has no closed form. One LS compression passes through every ``phi`` on its way
up, so the calibration stops the compression *exactly* at a sequence of packing fractions
(each stop is a valid packing), measures ``P`` there and chooses the next stop from the
measured slope, approaching the target from below, and ends the run once ``P`` is within
the tolerance. The number of spheres is fixed within a run, so the pore sizes match the size
distribution only at the fraction that fixed it; further runs with ``N = round(phi* V / E[v])``
at the fraction ``phi*`` found follow until N is within 1.5 % of that (usually one more run).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from optiporous import fixedmath as fm
from optiporous.errors import JammingError, OptiporousError
from optiporous.geometry.implicit import union_porosity
from optiporous.geometry.modify import make_poreset
from optiporous.geometry.pores import PoreSet
from optiporous.packing import Compression, Packing, PackingSettings, pack, psd_from_config
from optiporous.packing.settings import PHI_EQUILIBRATION

#: Highest packing fraction tried (monodisperse spheres jam at ~0.64; broad PSDs later).
PHI_CAP = 0.60
#: Accept |P - target| below this (absolute); with the Monte Carlo error <= 0.001 the result
#: is within the +-0.005 the studies require.
TOLERANCE = 0.003


def model_porosity(phi: float, e: float) -> float:
    """Union porosity of hard-core spheres (packing fraction ``phi``) expanded by ``e``, by a
    Boolean model in the free volume: each pore's extra volume ``(e^3 - 1) v`` lands
    Poisson-like in the space left by the packing, so
    ``P = 1 - (1 - phi) exp(-phi (e^3 - 1) / (1 - phi))``; exact for e = 1 and phi -> 0.
    Used only for the first guess of the calibration and, refitted to each measurement, for the
    next step (its accuracy against measured porosities: benchmarks/README.md)."""
    return 1.0 - (1.0 - phi) * fm.exp_scalar(-phi * (fm.power_int(e, 3) - 1.0) / (1.0 - phi))


def _solve_increasing(f: Callable[[float], float], value: float, lo: float, hi: float) -> float:
    """x in [lo, hi] with f(x) = value for an increasing f (bisection; clipped to the ends)."""
    if f(hi) <= value:
        return hi
    if f(lo) >= value:
        return lo
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if f(mid) < value:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _fit_expansion(phi: float, porosity: float, e0: float) -> float:
    """Expansion for which :func:`model_porosity` passes through (phi, porosity)."""
    return _solve_increasing(lambda x: model_porosity(phi, x), porosity, 1.0, max(4.0 * e0, 4.0))


def model_packing_fraction(target: float, e: float) -> float:
    """Inverse of :func:`model_porosity` in phi (monotone), clipped to PHI_CAP."""
    return _solve_increasing(lambda x: model_porosity(x, e), target, 1e-6, PHI_CAP)


class _ScaledPSD:
    """A PSD whose diameters are divided by ``e`` (packing spheres of expanded pores)."""

    def __init__(self, psd, e: float):
        self.psd, self.e = psd, float(e)

    def sample(self, n, rng):
        return self.psd.sample(n, rng) / self.e

    def mean_volume_number(self):
        return self.psd.mean_volume_number() / fm.power_int(self.e, 3)


@dataclass(frozen=True)
class CalibratedGeometry:
    """Result of :func:`generate_pores`. ``porosity`` is the void fraction of the sample (the
    pore union for a foam, one minus it for a packed bed); ``iterations`` lists
    (packing fraction, pore-union fraction) of every evaluated snapshot."""

    pores: PoreSet
    packing: Packing
    porosity: float
    porosity_error: float
    packing_fraction: float
    iterations: list


def generate_pores(
    geometry, heat_axis: str = "z", progress: Callable[[str], None] | None = None
) -> CalibratedGeometry:
    """Pack, modify and calibrate: the PoreSet of a ``GeometryConfig`` at its porosity.

    Parameters
    ----------
    geometry : GeometryConfig
        With ``pores`` (size distribution, porosity, modifications) and ``packing``.
    heat_axis : {"x", "y", "z"}
        Axis of the heat flow (the pores' orientation is relative to it).
    progress : callable, optional
        Called with a line of text after each measured packing.

    Returns
    -------
    CalibratedGeometry

    Raises
    ------
    OptiporousError
        If the target porosity cannot be reached with these modifications (the message says
        what was reached and what to change).
    """
    cal = _Calibration(geometry, heat_axis, progress or (lambda msg: None))
    pc = geometry.pores
    if (
        pc.expansion == 1.0
        and pc.aspect_ratios == (1.0, 1.0)
        and pc.texture is None
        and geometry.scale == 1.0
    ):
        return cal.exact()  # the pores are the packed spheres: pack straight to the target
    phi_expect = model_packing_fraction(cal.target, cal.e)
    for _ in range(4):
        n = geometry.packing.n_spheres or max(2, int(round(phi_expect * cal.V / cal.m3)))
        seen = cal.one_pass(n, phi_expect)
        phi_star = cal.check_pass(seen)
        size_ok = (
            geometry.packing.n_spheres is not None
            or abs(n * cal.m3 / cal.V / phi_star - 1.0) < 0.015
        )
        if abs(seen[-1][1] - cal.target) <= TOLERANCE and size_ok:
            break
        phi_expect = phi_star
    return cal.result(n)


class _Calibration:
    """The calibration of one geometry's packing fraction: the target, the packing's size
    distribution, and every packing measured so far.

    ``hist`` lists (packing fraction, pore-union fraction) of every measured packing, ``best``
    (|P - target|, packing, poreset, P, error, packing fraction, number of spheres).
    """

    def __init__(self, geometry, heat_axis: str, say: Callable[[str], None]):
        self.geometry, self.heat_axis, self.say = geometry, heat_axis, say
        pc = self.pores = geometry.pores
        # the pores are the void of a foam but the solid of a packed bed: the union of the
        # pores must fill `porosity` of the sample (void) or `1 - porosity` (solid)
        self.solid = pc.phase == "solid"
        self.target = 1.0 - float(pc.porosity) if self.solid else float(pc.porosity)
        self.what = (
            f"{pc.porosity} (pores filling {self.target:.4g} of the sample)"
            if self.solid
            else f"{self.target}"
        )
        self.e = float(pc.expansion)
        self.psd = _ScaledPSD(psd_from_config(pc.size_distribution), self.e)
        self.seed = int(geometry.seed)
        self.hist: list = []
        self.best: list = []

    @functools.cached_property
    def m3(self) -> float:
        """Mean volume of a packed sphere (m³)."""
        return float(self.psd.mean_volume_number())

    @property
    def V(self) -> float:
        """Volume of the box (m³)."""
        return float(np.prod(self.geometry.box))

    def modify(self, p: Packing) -> PoreSet:
        pc, g = self.pores, self.geometry
        return make_poreset(
            p.centres,
            p.radii,
            p.box,
            expansion=self.e,
            shape=pc.aspect_ratios,
            orientation=pc.orientation,
            heat_axis=self.heat_axis,
            texture=pc.texture,
            scale=g.scale,
            phase=pc.phase,
            seed=self.seed,
        )

    def exact(self) -> CalibratedGeometry:
        """Pack straight to the target (the packing fraction is the porosity)."""
        settings = PackingSettings.from_config(self.geometry.packing)
        try:
            p = pack(self.geometry.box, self.psd, self.target, seed=self.seed, settings=settings)
        except JammingError as err:
            raise OptiporousError(
                f"geometry.pores.porosity: {self.what} is above the jamming density of "
                f"non-overlapping pores of this size distribution (the packing jammed at "
                f"{err.reached:.4f}); set geometry.pores.expansion > 1 so that pores overlap "
                "(open cells), or lower the porosity"
            ) from None
        phi = p.packing_fraction
        return CalibratedGeometry(
            self.modify(p), p, 1.0 - phi if self.solid else phi, 0.0, phi, [(phi, phi)]
        )

    def evaluate(self, phi_k: float, pk: Packing, n_spheres: int) -> float:
        """The pore-union fraction of the modified packing ``pk`` (at ``phi_k``), recorded."""
        ps = self.modify(pk)
        por, err, _ = union_porosity(ps, target_error=1e-3, rng=self.seed)
        self.hist.append((phi_k, por))
        self.best.append((abs(por - self.target), pk, ps, por, err, phi_k, n_spheres))
        self.say(
            f"calibration: packing fraction {phi_k:.5f} -> pores fill {por:.4f} "
            f"(target {self.target:.4f}, {n_spheres:,} spheres)"
        )
        return por

    def next_fraction(self, phi_k: float, por: float) -> float | None:
        """Where to stop next after measuring ``por`` at ``phi_k``; ``None``: end the pass (at
        or past the target, or at the densest packing tried)."""
        if por >= self.target - TOLERANCE:
            return None
        # fit the model's effective expansion to this measurement, predict where the
        # target lies, and step 80 % of the way (approach from below)
        e_eff = _fit_expansion(phi_k, por, self.e)
        phi_pred = model_packing_fraction(self.target, e_eff)
        step = min(max(0.8 * (phi_pred - phi_k), 0.001), 0.05)
        nxt = phi_k + step
        if nxt >= PHI_CAP:
            return PHI_CAP * (1 - 1e-9) if phi_k < PHI_CAP * (1 - 1e-6) else None
        return nxt

    def fractions(self, first: float, seen: list[tuple[float, float]]) -> Iterator[float]:
        """The stops of one pass: ``first``, then each next one chosen from the last
        measurement in ``seen`` (appended by the caller before it asks for the next)."""
        phi: float | None = first
        while phi is not None:
            yield phi
            phi = self.next_fraction(*seen[-1])

    def one_pass(self, n_spheres: int, phi_expect: float) -> list[tuple[float, float]]:
        """Compress once towards PHI_CAP, stopping exactly at fractions chosen from the
        porosity measured so far; returns the (phi, P) of this pass."""
        first = max(0.02, phi_expect - 0.05)
        settings = PackingSettings.from_config(
            self.geometry.packing,
            n_spheres=n_spheres,
            phi_equilibration=min(PHI_EQUILIBRATION, first),
        )
        seen: list[tuple[float, float]] = []
        try:
            comp = Compression(
                self.geometry.box, self.psd, PHI_CAP, seed=self.seed, settings=settings
            )
            for phi_k, pk in comp.stops(self.fractions(first, seen)):
                seen.append((phi_k, self.evaluate(phi_k, pk, n_spheres)))
        except JammingError as err:
            raise OptiporousError(
                f"geometry.pores.porosity: {self.what} is not reachable with expansion "
                f"{self.e:g}: the packing jammed at {err.reached:.4f} before the pores filled "
                "it; raise geometry.pores.expansion or lower the porosity"
            ) from None
        return seen

    def check_pass(self, seen: list[tuple[float, float]]) -> float:
        """The packing fraction at the target from one pass (interpolated between its last two
        packings); raises where the pass shows the target cannot be reached."""
        phi_k, por = seen[-1]
        what, e, target = self.what, self.e, self.target
        if por < target - TOLERANCE:
            raise OptiporousError(
                f"geometry.pores.porosity: {what} is not reachable with expansion {e:g}: at "
                f"the densest packing tried (packing fraction {phi_k:.3f}) the pores fill only "
                f"{por:.4f} of the sample; raise geometry.pores.expansion or lower the porosity"
            )
        if len(seen) == 1 and por > target + TOLERANCE and phi_k <= 0.0201:
            raise OptiporousError(
                f"geometry.pores.porosity: {what} is not reachable with expansion {e:g}: even "
                f"at packing fraction {phi_k:.4f} the pores fill {por:.4f}; lower "
                "geometry.pores.expansion"
            )
        if len(seen) >= 2 and por > target:
            (p0, q0), (p1, q1) = seen[-2], seen[-1]
            return p0 + (target - q0) * (p1 - p0) / max(q1 - q0, 1e-12)
        return phi_k

    def result(self, n: int) -> CalibratedGeometry:
        """The closest packing of the last run (its sizes match the PSD), else the closest."""
        last = [b for b in self.best if b[6] == n and b[0] <= TOLERANCE]
        _, p, ps, por, err, phi, _ = min(last or self.best, key=lambda b: b[0])
        if abs(por - self.target) > 0.005:
            raise OptiporousError(
                f"geometry.pores.porosity: calibration did not reach {self.what} within 0.005 "
                f"(closest {por:.4f} at packing fraction {phi:.4f}); tried {len(self.hist)} "
                "packings"
            )
        return CalibratedGeometry(ps, p, 1.0 - por if self.solid else por, err, phi, self.hist)

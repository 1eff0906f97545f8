"""Fixed porosity: choose the packing fraction so that the union of the modified pores fills
the target fraction of the sample.

The porosity of a geometry is the volume fraction of the **union** of its pores in the sample
box (overlaps counted once), estimated by :func:`optiporous.geometry.implicit.union_porosity`.
With ``expansion = asphericity = 1``, no texture and no scaling the pores are the packed
spheres themselves, so the packing fraction *is* the porosity and the packing stops exactly
there. Otherwise overlaps make the porosity a monotone function ``P(phi)`` of the packing
fraction that has no closed form. One LS compression passes through every ``phi`` on its way
up, so the calibration stops the compression *exactly* at a sequence of packing fractions
(each stop is a valid packing), measures ``P`` there and chooses the next stop from the
measured slope, approaching the target from below, and ends the run once ``P`` is within
the tolerance. The number of spheres is fixed within a run, so the pore sizes match the size
distribution only at the fraction that fixed it; a second run with
``N = round(phi* V / E[v])`` (usually the last) makes them match to ~0.5 %.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from optiporous.errors import JammingError, OptiporousError
from optiporous.geometry.implicit import union_porosity
from optiporous.geometry.modify import make_poreset
from optiporous.geometry.pores import PoreSet
from optiporous.packing import Packing, pack, psd_from_config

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
    Used only for the first guess of the calibration (it matched measured porosities of
    e = 1.3 packings within 0.005 from phi = 0.05 to 0.42)."""
    return 1.0 - (1.0 - phi) * math.exp(-phi * (e**3 - 1.0) / (1.0 - phi))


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
        return self.psd.mean_volume_number() / self.e**3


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


def generate_pores(geometry, heat_axis: str = "z",
                   progress: Callable[[str], None] | None = None) -> CalibratedGeometry:
    """Pack, modify and calibrate: the PoreSet of a ``GeometryConfig`` at its porosity.

    Raises
    ------
    OptiporousError
        If the target porosity cannot be reached with these modifications (the message says
        what was reached and what to change).
    """
    pc = geometry.pores
    # the pores are the void of a foam but the solid of a packed bed: the union of the pores
    # must fill `porosity` of the sample (void) or `1 - porosity` (solid)
    solid = pc.phase == "solid"
    target = 1.0 - float(pc.porosity) if solid else float(pc.porosity)
    what = f"{pc.porosity} (pores filling {target:.4g} of the sample)" if solid else f"{target}"
    e = float(pc.expansion)
    psd = _ScaledPSD(psd_from_config(pc.size_distribution), e)
    say = progress or (lambda msg: None)
    seed = int(geometry.seed)

    def modify(p):
        return make_poreset(p.centres, p.radii, p.box, expansion=e, asphericity=pc.asphericity,
                            orientation=pc.orientation, heat_axis=heat_axis, texture=pc.texture,
                            scale=geometry.scale, phase=pc.phase, seed=seed)

    def build(phi):
        p = pack(geometry.box, psd, phi, seed=seed, n_spheres=geometry.packing.n_spheres,
                 equilibration_collisions=geometry.packing.equilibration_collisions,
                 growth_rate=geometry.packing.growth_rate)
        return p, modify(p)

    exact = (e == 1.0 and pc.asphericity == 1.0 and pc.texture is None and geometry.scale == 1.0)
    if exact:
        try:
            p, ps = build(target)
        except JammingError as err:
            raise OptiporousError(
                f"geometry.pores.porosity: {what} is above the jamming density of "
                f"non-overlapping pores of this size distribution (the packing jammed at "
                f"{err.reached:.4f}); set geometry.pores.expansion > 1 so that pores overlap "
                "(open cells), or lower the porosity") from None
        return CalibratedGeometry(ps, p, 1.0 - p.packing_fraction if solid else p.packing_fraction,
                                  0.0, p.packing_fraction,
                                  [(p.packing_fraction, p.packing_fraction)])

    hist: list = []
    best: list = []  # [(|P - target|, packing, poreset, P, err, phi)]
    m3 = float(psd.mean_volume_number())
    V = float(np.prod(geometry.box))

    def one_pass(n_spheres, phi_expect):
        """Compress once towards PHI_CAP, stopping exactly at snapshot fractions chosen from
        the porosity measured so far; returns (phi_below, phi_above) around the target."""
        seen = []  # (phi, P) of this pass

        def evaluate(phi_k, pk):
            ps = modify(pk)
            por, err, _ = union_porosity(ps, target_error=1e-3, rng=seed)
            hist.append((phi_k, por))
            seen.append((phi_k, por))
            best.append((abs(por - target), pk, ps, por, err, phi_k, n_spheres))
            say(f"calibration: packing fraction {phi_k:.5f} -> pores fill {por:.4f} "
                f"(target {target:.4f}, {n_spheres:,} spheres)")
            return por

        def snap(phi_k, pk):
            if pk is None:
                return first
            por = evaluate(phi_k, pk)
            if por >= target - TOLERANCE:
                return 0.0  # at or past the target: end this pass
            # fit the model's effective expansion to this measurement, predict where the
            # target lies, and step 80 % of the way (approach from below)
            e_eff = _fit_expansion(phi_k, por, e)
            phi_pred = model_packing_fraction(target, e_eff)
            step = min(max(0.8 * (phi_pred - phi_k), 0.001), 0.05)
            nxt = phi_k + step
            if nxt >= PHI_CAP:
                return PHI_CAP * (1 - 1e-9) if phi_k < PHI_CAP * (1 - 1e-6) else 0.0
            return nxt

        first = max(0.02, phi_expect - 0.05)
        p = pack(geometry.box, psd, PHI_CAP, seed=seed, n_spheres=n_spheres,
                 equilibration_collisions=geometry.packing.equilibration_collisions,
                 growth_rate=geometry.packing.growth_rate, snapshots=snap,
                 phi_equilibration=min(0.3, first))
        if not seen or seen[-1][0] < p.packing_fraction * (1 - 1e-9):
            evaluate(p.packing_fraction, p)
        return seen

    n_spheres = geometry.packing.n_spheres
    phi_expect = model_packing_fraction(target, e)
    for _ in range(4):
        n = n_spheres or max(2, int(round(phi_expect * V / m3)))
        try:
            seen = one_pass(n, phi_expect)
        except JammingError as err:
            raise OptiporousError(
                f"geometry.pores.porosity: {what} is not reachable with expansion {e:g}: the "
                f"packing jammed at {err.reached:.4f} before the pores filled it; raise "
                "geometry.pores.expansion or lower the porosity") from None
        phi_k, por = seen[-1]
        if por < target - TOLERANCE:
            raise OptiporousError(
                f"geometry.pores.porosity: {what} is not reachable with expansion {e:g}: at "
                f"the densest packing tried (packing fraction {phi_k:.3f}) the pores fill only "
                f"{por:.4f} of the sample; raise geometry.pores.expansion or lower the porosity")
        if len(seen) == 1 and por > target + TOLERANCE and phi_k <= 0.0201:
            raise OptiporousError(
                f"geometry.pores.porosity: {what} is not reachable with expansion {e:g}: even "
                f"at packing fraction {phi_k:.4f} the pores fill {por:.4f}; lower "
                "geometry.pores.expansion")
        # packing fraction at the target: interpolate between the last two snapshots
        if len(seen) >= 2 and por > target:
            (p0, q0), (p1, q1) = seen[-2], seen[-1]
            phi_star = p0 + (target - q0) * (p1 - p0) / max(q1 - q0, 1e-12)
        else:
            phi_star = phi_k
        size_ok = n_spheres is not None or abs(n * m3 / V / phi_star - 1.0) < 0.015
        if abs(por - target) <= TOLERANCE and size_ok:
            break
        phi_expect = phi_star
    # the closest snapshot of the last run (its sizes match the PSD), else the closest overall
    last = [b for b in best if b[6] == n and b[0] <= TOLERANCE]
    _, p, ps, por, err, phi, _ = min(last or best, key=lambda b: b[0])
    if abs(por - target) > 0.005:
        raise OptiporousError(
            f"geometry.pores.porosity: calibration did not reach {what} within 0.005 "
            f"(closest {por:.4f} at packing fraction {phi:.4f}); tried {len(hist)} packings")
    return CalibratedGeometry(ps, p, 1.0 - por if solid else por, err, phi, hist)

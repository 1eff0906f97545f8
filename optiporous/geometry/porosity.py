"""Fixed porosity: choose the packing fraction so that the union of the modified pores fills
the target fraction of the sample.

The porosity of a geometry is the volume fraction of the **union** of its pores in the sample
box (overlaps counted once), estimated by :func:`optiporous.geometry.implicit.union_porosity`.
With ``expansion = asphericity = 1``, no texture and no scaling the pores are the packed
spheres themselves, so the packing fraction *is* the porosity and the packing stops exactly
there. Otherwise overlaps make the porosity a monotone function ``P(phi)`` of the packing
fraction that has no closed form; it is solved by a safeguarded secant iteration on
``phi`` (every evaluation packs with the same seed: common random numbers make ``P(phi)``
smooth), starting from the Boolean-model guess ``phi_0 = -ln(1 - P) / e^3`` (Poisson
spheres of total volume fraction ``phi e^3`` cover ``1 - exp(-phi e^3)``).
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
    target = float(pc.porosity)
    e = float(pc.expansion)
    psd = _ScaledPSD(psd_from_config(pc.size_distribution), e)
    say = progress or (lambda msg: None)
    seed = int(geometry.seed)

    def build(phi):
        p = pack(geometry.box, psd, phi, seed=seed, n_spheres=geometry.packing.n_spheres,
                 equilibration_collisions=geometry.packing.equilibration_collisions,
                 growth_rate=geometry.packing.growth_rate)
        ps = make_poreset(p.centres, p.radii, p.box, expansion=e, asphericity=pc.asphericity,
                          orientation=pc.orientation, heat_axis=heat_axis, texture=pc.texture,
                          scale=geometry.scale, phase=pc.phase, seed=seed)
        return p, ps

    exact = (e == 1.0 and pc.asphericity == 1.0 and pc.texture is None and geometry.scale == 1.0)
    if exact:
        try:
            p, ps = build(target)
        except JammingError as err:
            raise OptiporousError(
                f"geometry.pores.porosity: {target} is above the jamming density of "
                f"non-overlapping pores of this size distribution (the packing jammed at "
                f"{err.reached:.4f}); set geometry.pores.expansion > 1 so that pores overlap "
                "(open cells), or lower the porosity") from None
        return CalibratedGeometry(ps, p, p.packing_fraction, 0.0, p.packing_fraction,
                                  [(p.packing_fraction, p.packing_fraction)])

    hist = []
    best = None

    def evaluate(phi):
        nonlocal best
        p, ps = build(phi)
        por, err, _ = union_porosity(ps, target_error=1e-3, rng=seed)
        hist.append((phi, por))
        say(f"calibration: packing fraction {phi:.5f} -> porosity {por:.4f} "
            f"(target {target:.4f})")
        if best is None or abs(por - target) < abs(best[2] - target):
            best = (p, ps, por, err, phi)
        return por

    lo, hi = 1e-4, PHI_CAP
    f_lo, f_hi = None, None
    phi = min(max(-math.log(1.0 - target) / e**3, 2e-3), PHI_CAP)
    for it in range(12):
        try:
            por = evaluate(phi)
        except JammingError as err:
            hi = min(hi, err.reached * 0.98)
            phi = 0.5 * (phi + hi) if phi > hi else hi
            continue
        if abs(por - target) <= TOLERANCE:
            break
        if por < target:
            lo, f_lo = phi, por
        else:
            hi, f_hi = phi, por
        if f_lo is not None and f_hi is not None:  # bracketed: secant inside the bracket
            phi_new = lo + (target - f_lo) * (hi - lo) / (f_hi - f_lo)
            if not (lo < phi_new < hi):
                phi_new = 0.5 * (lo + hi)
        elif por < target:  # Boolean-model step: dP/dphi = e^3 (1 - P)
            if phi >= PHI_CAP * (1 - 1e-9) or phi >= hi * (1 - 1e-9):
                raise OptiporousError(
                    f"geometry.pores.porosity: {target} is not reachable with expansion {e:g}: "
                    f"at the densest packing tried (packing fraction {phi:.3f}) the pores fill "
                    f"only {por:.4f} of the sample; raise geometry.pores.expansion or lower "
                    "the porosity")
            phi_new = min(phi + (target - por) / (e**3 * max(1.0 - por, 0.05)), hi)
        else:
            if phi <= 2e-3:
                raise OptiporousError(
                    f"geometry.pores.porosity: {target} is not reachable with expansion {e:g}: "
                    f"even at packing fraction {phi:.4f} the pores fill {por:.4f}; lower "
                    "geometry.pores.expansion")
            phi_new = max(phi - (por - target) / (e**3 * max(1.0 - por, 0.05)), 0.5 * phi)
        phi = phi_new
    p, ps, por, err, phi = best
    if abs(por - target) > 0.005:
        raise OptiporousError(
            f"geometry.pores.porosity: calibration did not reach {target} within 0.005 "
            f"(closest {por:.4f} at packing fraction {phi:.4f}); tried {len(hist)} packings")
    return CalibratedGeometry(ps, p, por, err, phi, hist)

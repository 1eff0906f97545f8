"""Composite particles: the conductivity of a particle that a phase boundary cuts.

A particle stands for the cube of edge ``dx`` around it.  Where a surface cuts the cube, with
solid fraction ``phi`` and unit normal ``n``, the particle's conductivity is that of a
laminate of the two phases (Kabel, Merkert & Schneider, "Use of composite voxels in FFT-based
homogenization", CMAME 294 (2015) 168-188):

.. math::

    K = k_\\parallel (I - n n^T) + k_\\perp n n^T, \\qquad
    k_\\parallel = \\phi k_s + (1 - \\phi) k_g, \\qquad
    \\frac{1}{k_\\perp} = \\frac{\\phi}{k_s} + \\frac{1 - \\phi}{k_g},

i.e. arithmetic along the surface and harmonic across it: exact for a plane layer in the
cube, and what a thin wall (``phi`` small, solid) conducts along itself, which a particle
whose phase is that of its centre loses entirely when the wall misses the centre.  The SPH
pair conductance (:mod:`optiporous.solver._sph`) then takes each particle's conductivity along
the pair direction ``e``, ``e^T K e = k_par - (k_par - k_perp) (n . e)^2``, in the harmonic
pair mean.  Uncut particles (``phi`` 0 or 1) are the plain phases, so homogeneous samples and
layers on lattice planes stay exact.

Rules (``solver.particles``):

* ``laminate``: the tensor above.  Only on the 6-neighbour stencil (``smoothing_length``
  < 1/sqrt(2), the default 0.6) is the pair form along ``e`` the tensor's diagonal; on wider
  stencils ``e^T K e`` per pair gives another operator (about ``(tr K I + 2 K)/5``), so the
  laminate is refused there.  On the 6-neighbour stencil the tensor's off-diagonal terms are
  dropped: a thin wall tilted to the lattice is a staircase whose in-plane heat is lost;
* ``arithmetic`` (what ``auto`` picks for foams): ``k_par`` in every direction (an upper mix:
  converges from above);
* ``centre``: the phase of the particle centre, no sub-particle geometry (the old particles;
  converges slowly from below).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RULES = ("laminate", "arithmetic", "centre")


@dataclass(frozen=True)
class Conductivity:
    """Particle conductivities on a lattice (W/m/K), axes x, y, z (or flow-aligned).

    ``k`` (n0, n1, n2): along the surface (the plain conductivity of uncut particles);
    ``drop`` (n0, n1, n2): ``k_par - k_perp`` (zero where uncut), or None (isotropic);
    ``normal`` (n0, n1, n2, 3) float32: unit surface normals, or None.
    """

    k: np.ndarray
    drop: np.ndarray | None = None
    normal: np.ndarray | None = None

    @property
    def anisotropic(self) -> bool:
        return self.drop is not None

    def along(self, axis: int) -> Conductivity:
        """The same particles with ``axis`` moved to array axis 0 (the heat-flow axis), the
        other two in their order; the normals' components follow."""

        def move(a: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(np.moveaxis(a, axis, 0))

        if not self.anisotropic:
            return Conductivity(move(self.k))
        order = [axis] + [b for b in range(3) if b != axis]
        return Conductivity(
            move(self.k),
            move(self.drop),
            np.ascontiguousarray(np.moveaxis(self.normal, axis, 0)[..., order]),
        )


def composite_conductivity(
    solid_fraction: np.ndarray,
    normal: np.ndarray | None,
    k_solid: float,
    k_gas: float,
    rule: str = "arithmetic",
) -> Conductivity:
    """Particle conductivities from solid fractions and surface normals.

    Parameters
    ----------
    solid_fraction : (n0, n1, n2) float
        Solid fraction ``phi`` of each particle's cube, in [0, 1].
    normal : (n0, n1, n2, 3) float or None
        Unit surface normal of each cut particle (needed by ``laminate``).
    k_solid, k_gas : float
        Phase conductivities, W/m/K.
    rule : {"laminate", "arithmetic", "centre"}
        See the module docstring.
    """
    if rule not in RULES:
        raise ValueError(f"rule must be one of {', '.join(RULES)}, but got {rule!r}")
    phi = np.asarray(solid_fraction, dtype=np.float64)
    ks, kg = float(k_solid), float(k_gas)
    if rule == "centre":
        return Conductivity(np.where(phi >= 0.5, ks, kg))
    k_par = phi * ks + (1.0 - phi) * kg
    # exact phases where uncut (no rounding of phi * ks + (1 - phi) * kg)
    k_par = np.where(phi <= 0.0, kg, np.where(phi >= 1.0, ks, k_par))
    if rule == "arithmetic":
        return Conductivity(k_par)
    with np.errstate(divide="ignore", invalid="ignore"):
        k_perp = np.where(
            (phi > 0.0) & (phi < 1.0), 1.0 / (phi / ks + (1.0 - phi) / kg) if kg > 0 else 0.0, k_par
        )
    drop = k_par - k_perp
    return Conductivity(k_par, drop, np.ascontiguousarray(normal, dtype=np.float32))

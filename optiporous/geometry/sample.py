"""A PoreSet as the solver sees it: the phases of lattice cells, and the surface of the rays.

The solver (:func:`optiporous.solver.job.solve_pores`) is handed a :class:`LatticeSample` and,
for radiation, the exact pore surfaces (:class:`PoreSurfaces`: the ellipsoids, textured or
smooth, and periodic images that cut the box) or a mesh's triangles
(:class:`RadiationSurface`: images, meshes); it does not reach into the geometry.  The
sample answers three questions about a cubic lattice of spacing ``dx`` filling the box:

* the pore fraction (and surface normal) of every cell, for composite particles
  (:func:`optiporous.geometry.cells.cell_fractions`);
* the phase at every particle centre with the pore surfaces offset so that the lattice holds
  the sample's pore fraction (:func:`matched_phase_grid`, for ``centre`` particles);
* that pore fraction, and the largest spacing the cell fractions accept.

Volume-matched phases
---------------------
Phases by particle centre alone make the digitised pore volume jump with the resolution (a
sphere of 10 particles' diameter gains or loses a few % of its volume depending on where the
lattice cuts it), and that noise, not the smooth O(dx) interface error, is what spoils an
extrapolation in ``dx``.  :func:`matched_phase_grid` therefore offsets the pore surfaces — all
semi-axes scaled by one factor ``1 + delta``, ``|delta|`` a fraction of ``dx / d`` — so that
the lattice holds the geometry's own pore fraction (the union fraction of the pores in the
sample, by stratified Monte Carlo to +-5e-4, :data:`PORE_FRACTION_ERROR`).  The accuracy on a
sphere array with and without matching is in ``benchmarks/README.md`` ("Solver").
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from optiporous.geometry.cells import cell_fractions, max_spacing
from optiporous.geometry.implicit import offset_factors, union_porosity
from optiporous.geometry.mesh.meshops import on_box_faces
from optiporous.geometry.pores import PoreSet
from optiporous.texture import texture_modes

__all__ = [
    "PORE_FRACTION_ERROR",
    "LatticeSample",
    "PoreSurfaces",
    "RadiationSurface",
    "matched_phase_grid",
]

#: Standard error of the pore fraction that volume-matched phases hold.
PORE_FRACTION_ERROR = 5e-4


@dataclass(frozen=True)
class RadiationSurface:
    """The pore-surface triangles the rays are traced on (a mesh: scanned images, textured
    pores).

    Attributes
    ----------
    vertices : (n, 3) float64
        Vertex positions, m.
    faces : (m, 3) int
        Triangles of the pore surfaces (normals into the void); triangles lying in a face of
        the sample box are left out (they are cuts, not surfaces).
    """

    vertices: np.ndarray
    faces: np.ndarray

    @classmethod
    def from_mesh(cls, mesh, box) -> RadiationSurface:
        """The pore surfaces of a sample mesh (a trimesh of the box, e.g. ``build_mesh``)."""
        v = np.asarray(mesh.vertices, dtype=np.float64)
        f = np.asarray(mesh.faces)
        return cls(v, f[~on_box_faces(v, f, np.asarray(box))])

    #: how the solver traces it: with Embree on the triangles
    kind = "mesh"

    @property
    def n_triangles(self) -> int:
        return len(self.faces)

    @property
    def empty(self) -> bool:
        return len(self.faces) == 0


@dataclass(frozen=True)
class PoreSurfaces:
    """The exact pore surfaces the rays are traced on: the ellipsoids (textured or smooth)
    that cut the sample box, periodic images included (no mesh;
    :mod:`optiporous.solver.rays.implicit`).

    Attributes
    ----------
    centres, semi_axes : (M, 3) float64
        Centres (m, images at ``centre + n cell``) and semi-axes (m).
    rotations : (M, 3, 3) float64
        Local-to-global rotations.
    void : bool
        Whether the pores are the gas (a foam) rather than the solid (a packed bed).
    texture_amplitude : float
        A of ``r(u) = r_0(u) (1 + A n(u))`` (0: smooth; :mod:`optiporous.texture`).
    texture_shifts : (M, 3) float64
        Each ellipsoid's shift of the texture field (its pore's).
    texture_modes : tuple of (3, Q) and (Q,) float64
        The field's wave vectors and phases (:func:`optiporous.texture.texture_modes`).
    texture_correlation : float
        The field's correlation length (relative to the radius): sets the rays' scan step.
    """

    centres: np.ndarray
    semi_axes: np.ndarray
    rotations: np.ndarray
    void: bool
    texture_amplitude: float = 0.0
    texture_shifts: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    texture_modes: tuple = field(default_factory=lambda: (np.zeros((3, 0)), np.zeros(0)))
    texture_correlation: float = 1.0

    #: how the solver traces it: ray-ellipsoid roots with union semantics
    kind = "implicit"

    @classmethod
    def from_pores(cls, pores: PoreSet) -> PoreSurfaces:
        """The ellipsoids of ``pores`` and their periodic images whose bounding sphere meets
        the box ``[0, box]``."""
        cell = np.asarray(pores.cell, dtype=np.float64)
        box = np.asarray(pores.box, dtype=np.float64)
        c = np.mod(np.asarray(pores.centres, dtype=np.float64), cell)
        r = np.asarray(pores.bounding_radii, dtype=np.float64) * (1 + 1e-9)
        shifts = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)])
        img = c[None, :, :] + (shifts * cell)[:, None, :]  # (27, N, 3)
        gap = np.maximum(np.maximum(-img, img - box), 0.0)
        keep = (gap * gap).sum(axis=2) < r[None, :] ** 2
        which, pore = np.nonzero(keep)
        order = np.lexsort((which, pore))  # by pore, then image: independent of the box
        which, pore = which[order], pore[order]
        smooth = cls(
            np.ascontiguousarray(img[which, pore]),
            np.ascontiguousarray(np.asarray(pores.semi_axes, dtype=np.float64)[pore]),
            np.ascontiguousarray(np.asarray(pores.rotations, dtype=np.float64)[pore]),
            pores.phase == "void",
        )
        if pores.texture_amplitude == 0:
            return smooth
        return replace(
            smooth,
            texture_amplitude=float(pores.texture_amplitude),
            texture_shifts=np.ascontiguousarray(
                np.asarray(pores.texture_shift, dtype=np.float64)[pore]
            ),
            texture_modes=texture_modes(pores.texture_correlation, pores.texture_seed),
            texture_correlation=float(pores.texture_correlation),
        )

    @property
    def n_ellipsoids(self) -> int:
        return len(self.centres)

    @property
    def empty(self) -> bool:
        return len(self.centres) == 0


@dataclass
class LatticeSample:
    """The pores of a sample, asked about lattices (what the solver needs of a geometry).

    Parameters
    ----------
    pores : PoreSet
    seed : int
        Seed of the Monte-Carlo pore fraction (:meth:`pore_fraction`).
    """

    pores: PoreSet
    seed: int = 0
    _fraction: list = field(default_factory=list, repr=False)

    @property
    def box(self) -> np.ndarray:
        """Sample box (m), (3,)."""
        return np.asarray(self.pores.box)

    @property
    def pores_are_solid(self) -> bool:
        """Whether the pores are the solid phase (a packed bed) rather than gas (a foam)."""
        return self.pores.phase == "solid"

    def max_spacing(self) -> float:
        """Largest lattice spacing (m) :meth:`cell_fractions` accepts."""
        return max_spacing(self.pores)

    def cell_fractions(self, shape, dx: float, subsamples: int, normals: bool):
        """Pore fraction (n0, n1, n2) and surface normal (n0, n1, n2, 3) of every cell
        (:func:`optiporous.geometry.cells.cell_fractions`)."""
        frac, normal, _ = cell_fractions(self.pores, shape, dx, subsamples, normals=normals)
        return frac, normal

    def pore_fraction(self) -> float:
        """Union fraction of the pores in the box, by stratified Monte Carlo to
        :data:`PORE_FRACTION_ERROR` (computed once)."""
        if not self._fraction:
            self._fraction.append(
                union_porosity(self.pores, target_error=PORE_FRACTION_ERROR, rng=self.seed)[0]
            )
        return self._fraction[0]

    def matched_inside(self, shape, dx: float):
        """Particle centres inside a pore, volume-matched to :meth:`pore_fraction`, and the
        relative offset of the pore surfaces (:func:`matched_phase_grid`)."""
        return matched_phase_grid(self.pores, shape, dx, self.pore_fraction())


_TIE = 1e-9  # relative difference of factors that counts as equal (one shell)


def matched_phase_grid(pores, shape, dx: float, target: float, max_offset: float = 0.25):
    """Phases (True inside a pore) at the particle centres, volume-matched to ``target``.

    Parameters
    ----------
    pores : PoreSet
    shape : tuple of 3 int
        Lattice particles per axis (spacing ``dx``).
    target : float
        Pore (union) fraction to hold, e.g. ``union_porosity(pores)``.
    max_offset : float
        Largest relative offset of the pore surfaces looked at.

    Returns
    -------
    inside : (n0, n1, n2) bool
    delta : float
        Relative offset of the pore surfaces (semi-axes scaled by ``1 + delta``).

    One pass gives every particle the factor ``f`` by which the pores must be scaled to
    contain it (:func:`~optiporous.geometry.implicit.offset_factors`); the pores scaled by
    ``1 + delta`` hold the particles with ``f < 1 + delta``.  With ``m = round(target N)`` of
    the ``N`` particles wanted inside, ``1 + delta`` is taken half-way between the ``m``-th
    and the ``(m + 1)``-th smallest ``f`` (``delta = 0`` where the unscaled pores already hold
    ``m``), so the lattice fraction is within half a particle of the target; clipped to
    ``|delta| <= max_offset`` (then the closest fraction within that range) and to pores
    below half the periodic cell.
    """
    # the scaled pores must stay below half the periodic cell (minimum-image test)
    rb = np.asarray(pores.bounding_radii, dtype=np.float64)
    grow = 0.5 * float(np.min(pores.cell)) / float(rb.max()) * (1 - 1e-6) if rb.size else 2.0
    fmax = max(min(1.0 + max_offset, grow), 1.0)
    f = offset_factors(pores, shape, dx, fmax).ravel()
    n = f.size
    want = target * n
    m = min(max(int(round(want)), 1), n)
    v = float(np.partition(f, m - 1)[m - 1])  # the m-th smallest factor
    # particles at the same factor (to round-off: symmetric lattices) move together: the
    # shell at v is either left out or taken in, whichever lands closer to the target; the
    # unscaled pores (cut 1) where they are as close
    lower, upper = f[f < v * (1 - _TIE)], f[f > v * (1 + _TIE)]
    cuts = [
        0.5 * (float(lower.max()) + v) if lower.size else 1.0 - max_offset,
        0.5 * (v + float(upper.min())) if upper.size and np.isfinite(upper.min()) else fmax,
        1.0,
    ]
    cuts = [min(max(c, 1.0 - max_offset), fmax) for c in cuts]
    miss = [abs(np.count_nonzero(f < c) - want) for c in cuts]
    # the unscaled pores only where no shell lies on their surface (it would be split)
    on_surface = bool(np.any(np.abs(f - 1.0) <= _TIE))
    best = int(np.argmin(miss[:2]))
    cut = cuts[2] if miss[2] <= miss[best] and not on_surface else cuts[best]
    return (f < cut).reshape(tuple(shape)), cut - 1.0

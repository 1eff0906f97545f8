r"""Spheres fitted to the pore space of a binarised image.

After Angelidakis, Nadimi & Utili, "CLUMP: a code library to generate universal
multi-sphere particles", SoftwareX 15 (2021) 100735 — its Euclidean-distance-transform
generator, turned inside out as in the paper (Buchele et al., demonstration A): the spheres are
fitted to the *void* of the scan.

Algorithm
---------
1. **Distance transform.** :math:`D(v)` = distance from the centre of pore voxel ``v`` to the
   nearest solid voxel centre (exact, squared, in voxel units; :func:`squared_edt`).  The ball
   :math:`\{u : |u - v| < D(v)\}` contains only pore voxels: it is the largest sphere inscribed
   in the pore space at ``v``.  The image border is not a wall (outside is unknown).
2. **Candidates.** The local maxima of :math:`D` (26-neighbourhood; on a plateau of equal
   values only the first voxel in C order) with :math:`D \ge r_\mathrm{min}` (default 2
   voxels): the centres of the pores and of the pore-space bulges.
3. **Sub-voxel refinement** of every candidate: around its centre voxel the distance is a
   cone, :math:`D(p) \approx R - |p - c|`, so the centre offset along each axis is half the
   central difference, :math:`\delta_a = (D(v + e_a) - D(v - e_a))/2` (clipped to
   :math:`\pm 1/2`), and the radius :math:`R = D(v) + |\delta|`.  On clean digitised
   spheres this recovers centres and radii to ~0.3 voxel (radii ~0.05 voxel too large).
   Binarised scans are biased inward: a Gaussian blur of :math:`\sigma` voxels moves the
   mid-grey surface of a sphere by :math:`\approx \sigma^2 / r`, and noise adds misclassified
   voxels just inside the surface, the nearest of which limits :math:`D` (blur 1 voxel, noise
   1/15 of the contrast: radii ~0.4 voxel small); denoise the scan before binarising to
   reduce it.
4. **Greedy coverage — the criterion.** Candidates are taken by decreasing :math:`R` (ties by
   position).  A candidate sphere is **accepted** when at least ``min_gain`` (default 0.1) of
   its in-image pore voxels are *new*, i.e. farther than :data:`SHELL` (one voxel) from every
   sphere accepted before; a sphere inside an accepted one is skipped uncounted.  **Stop**
   when the accepted spheres contain ``coverage`` (default 0.95) of all pore voxels, when
   ``max_spheres`` spheres are accepted, or when the candidates run out; the coverage reached
   and the reason are reported.

   ``min_gain`` removes the duplicates of a pore (a neighbour voxel of an accepted centre adds
   only a thin shell) but keeps overlapping pores: a sphere of radius ``r`` whose centre lies
   outside a sphere of radius ``2r`` adds more than half of its volume; only pores whose centre
   lies deep inside a larger one (overlap :math:`o \gtrsim 0.85`) merge into it (and with
   their centre inside :math:`\sqrt{R^2 - r^2}` of the larger one's they have no maximum of
   their own at all: the fit under-counts very deep overlaps).  The shell keeps the surface
   layer that every digitised sphere leaves uncovered from attracting small spheres.
   ``coverage`` stops the fit before it fills the wall roughness and crevices of a real scan
   with small spheres that are not pores; since the candidates come largest first, it also
   drops the smallest pores once the larger ones cover the target (on clean images of sphere
   packings the spheres cover only 85-97 % of the voxels, so it rarely acts there).  For
   number statistics of the smallest pores of a rough scan set ``coverage: 1``.

Costs are linear in the number of voxels for steps 1-3 and proportional to the summed volume
of the counted spheres in step 4 (measured times and memory: ``benchmarks/README.md``, from
``benchmarks/analysis.py``); memory is one float32 array of the image's size (the distance
transform, reused for the coverage) besides the boolean pore image.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from optiporous.analysis import _spheres
from optiporous.errors import OptiporousError
from optiporous.geometry.pores import PoreSet

__all__ = ["NoSphereError", "SphereFit", "edt", "fit_spheres", "squared_edt", "write_spheres_csv"]


class NoSphereError(OptiporousError):
    """No local maximum of the distance transform reaches the minimum radius."""


#: Voxels within this distance (voxel units) of an accepted sphere count as taken when the gain
#: of a later candidate is counted: the position of a binarised surface is uncertain by about a
#: voxel, and without it the uncovered surface layer of every pore attracts small spheres.
SHELL = 1.0

STOP_REASONS = {0: "candidates exhausted", 1: "coverage reached", 2: "max_spheres reached"}


def _check_pore(pore: np.ndarray) -> np.ndarray:
    p = np.asarray(pore)
    if p.ndim != 3:
        raise OptiporousError(f"the pore image must be 3-D (nx, ny, nz), but got shape {p.shape}")
    if p.dtype != np.bool_:
        raise OptiporousError(f"the pore image must be boolean, but got dtype {p.dtype}")
    return np.ascontiguousarray(p)


def squared_edt(pore: np.ndarray) -> np.ndarray:
    """Squared distance (voxel units) from each voxel to the nearest solid voxel centre.

    Parameters
    ----------
    pore : ndarray of bool, shape (nx, ny, nz)
        True = pore.

    Returns
    -------
    ndarray of float32, shape (nx, ny, nz)
        0 on solid voxels; ``inf`` everywhere if there is no solid voxel.  Equals
        ``scipy.ndimage.distance_transform_edt(pore) ** 2`` at a fraction of its memory (scipy
        keeps an int32 feature transform, 3 x 4 bytes per voxel, and a float64 result).
    """
    return _spheres.squared_edt(_check_pore(pore))


def edt(pore: np.ndarray, voxel_size: float = 1.0) -> np.ndarray:
    """Euclidean distance transform (float32, in units of ``voxel_size``) of the pore space."""
    d = squared_edt(pore)
    np.sqrt(d, out=d)
    d *= np.float32(voxel_size)
    return d


@dataclass
class SphereFit:
    """Result of :func:`fit_spheres` (SI units; axes x, y, z of the pore image).

    Attributes
    ----------
    centres : ndarray, shape (N, 3)
        Refined sphere centres (m); voxel ``[i, j, k]`` has its centre at
        ``((i + 1/2) s, (j + 1/2) s, (k + 1/2) s)``.
    radii : ndarray, shape (N,)
        Refined radii (m).
    voxels : ndarray of int64, shape (N, 3)
        Centre voxel of each sphere.
    inscribed_radii : ndarray, shape (N,)
        Unrefined radii ``D(v) s`` (m): the largest ball about the centre voxel inside the pore
        space (the refined spheres were the ones counted and painted).
    voxel_size : float
    shape : tuple of int
        ``(nx, ny, nz)`` of the image.
    coverage : float
        Fraction of the pore voxels inside the accepted (refined) spheres.
    n_pore_voxels, n_candidates, n_evaluated : int
    stop : str
        Why the greedy coverage stopped (:data:`STOP_REASONS`).
    parameters : dict
        coverage target, min_gain, min_radius_m, max_spheres.
    timings : dict
        ``edt_s``, ``maxima_s``, ``cover_s``.
    """

    centres: np.ndarray
    radii: np.ndarray
    voxels: np.ndarray
    inscribed_radii: np.ndarray
    voxel_size: float
    shape: tuple[int, int, int]
    coverage: float
    n_pore_voxels: int
    n_candidates: int
    n_evaluated: int
    stop: str
    parameters: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(self.radii.shape[0])

    @property
    def box(self) -> np.ndarray:
        """Extent of the image (m)."""
        return np.asarray(self.shape, dtype=np.float64) * self.voxel_size

    @property
    def diameters(self) -> np.ndarray:
        return 2.0 * self.radii

    def to_poreset(self) -> PoreSet:
        """Spheres as a :class:`PoreSet` (semi-axes all ``r``) in the image's box.

        The image is not periodic: the cell is the image box, and centres on its faces are
        wrapped to ``[0, box)`` as a PoreSet requires.
        """
        box = self.box
        c = np.mod(self.centres, box)
        c[c >= box] = 0.0
        n = self.n
        return PoreSet(
            cell=box.copy(),
            box=box.copy(),
            centres=c,
            semi_axes=np.repeat(self.radii[:, None], 3, axis=1),
            rotations=np.repeat(np.eye(3)[None], n, axis=0),
            meta={"source": "sphere fit"},
        )

    def summary(self) -> dict:
        """JSON-ready description (without the per-sphere arrays)."""
        return {
            "n_spheres": self.n,
            "coverage": self.coverage,
            "coverage_target": self.parameters.get("coverage"),
            "stop": self.stop,
            "n_pore_voxels": self.n_pore_voxels,
            "n_candidates": self.n_candidates,
            "n_evaluated": self.n_evaluated,
            **{k: v for k, v in self.parameters.items() if k != "coverage"},
            **self.timings,
        }


def fit_spheres(
    pore: np.ndarray,
    voxel_size: float,
    *,
    coverage: float = 0.95,
    min_gain: float = 0.1,
    min_radius: float | None = None,
    max_spheres: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> SphereFit:
    """Fit spheres to the pore space by greedy coverage (see the module docstring).

    Parameters
    ----------
    pore : ndarray of bool, shape (nx, ny, nz)
        True = pore; axes x, y, z (:attr:`optiporous.analysis.image.PoreImage.pore`).
    voxel_size : float
        Voxel edge (m), > 0.
    coverage : float
        Target fraction of the pore voxels, in (0, 1].
    min_gain : float
        Smallest accepted fraction of new voxels of a ball, in (0, 1].
    min_radius : float, optional
        Smallest sphere radius (m); default 2 voxels.
    max_spheres : int, optional
        Largest number of spheres.
    progress : callable(str), optional

    Returns
    -------
    SphereFit

    Raises
    ------
    OptiporousError
        On invalid parameters, an image without pore or without solid voxels;
        :class:`NoSphereError` when no local maximum reaches ``min_radius`` (the pores are too
        small for this voxel size).
    """
    say = progress or (lambda m: None)
    pore = _check_pore(pore)
    s, r_min, max_acc = _checked_parameters(voxel_size, coverage, min_gain, min_radius, max_spheres)
    n_pore = int(np.count_nonzero(pore))
    if n_pore == 0 or n_pore == pore.size:
        raise OptiporousError(
            "the sphere fit needs pore and solid voxels, but the image has "
            f"{n_pore} pore voxels of {pore.size}"
        )
    t0 = time.perf_counter()
    sq = _spheres.squared_edt(pore)
    t1 = time.perf_counter()
    cand, d0, ijk, delta, radius = _candidates(sq, s, r_min)
    t2 = time.perf_counter()
    say(
        f"sphere fit: {cand.size:,} candidate centres (distance transform "
        f"{t1 - t0:.1f} s, maxima {t2 - t1:.1f} s)"
    )
    reach = sq  # reuse the memory: from here on sq holds the coverage depth
    reach.fill(-1e30)
    target = int(np.ceil(coverage * n_pore))
    centres_v = np.ascontiguousarray(ijk + delta)
    skip = radius + np.linalg.norm(delta, axis=1)
    acc, covered, n_eval, stop = _spheres.greedy_cover(
        reach, pore, centres_v, radius, skip, target, float(min_gain), max_acc, float(SHELL)
    )
    t3 = time.perf_counter()
    del reach, sq
    centres = (centres_v[acc] + 0.5) * s
    radii = radius[acc] * s
    ijk, d0 = ijk[acc], d0[acc]
    fit = SphereFit(
        centres=centres,
        radii=radii,
        voxels=ijk,
        inscribed_radii=d0 * s,
        voxel_size=s,
        shape=tuple(int(n) for n in pore.shape),
        coverage=covered / n_pore,
        n_pore_voxels=n_pore,
        n_candidates=int(cand.size),
        n_evaluated=int(n_eval),
        stop=STOP_REASONS[int(stop)],
        parameters={
            "coverage": float(coverage),
            "min_gain": float(min_gain),
            "min_radius_m": r_min,
            "max_spheres": max_spheres,
        },
        timings={"edt_s": t1 - t0, "maxima_s": t2 - t1, "cover_s": t3 - t2},
    )
    say(
        f"sphere fit: {fit.n:,} spheres cover {fit.coverage:.3f} of the pore space "
        f"({fit.stop}; {n_eval:,} candidates counted, {t3 - t2:.1f} s)"
    )
    return fit


def _checked_parameters(
    voxel_size: float,
    coverage: float,
    min_gain: float,
    min_radius: float | None,
    max_spheres: int | None,
) -> tuple[float, float, int]:
    """The voxel size (m), the smallest radius (m) and the largest number of spheres of
    :func:`fit_spheres`' parameters; OptiporousError where one is invalid."""
    s = float(voxel_size)
    if not (np.isfinite(s) and s > 0):
        raise OptiporousError(f"voxel_size must be a positive length (m), but got {voxel_size!r}")
    if not 0.0 < coverage <= 1.0:
        raise OptiporousError(f"coverage must satisfy 0 < coverage <= 1, but got {coverage!r}")
    if not 0.0 < min_gain <= 1.0:
        raise OptiporousError(f"min_gain must satisfy 0 < min_gain <= 1, but got {min_gain!r}")
    r_min = 2.0 * s if min_radius is None else float(min_radius)
    if not r_min > 0:
        raise OptiporousError(f"min_radius must be > 0 m, but got {min_radius!r}")
    max_acc = int(max_spheres) if max_spheres is not None else np.iinfo(np.int64).max
    if max_acc < 1:
        raise OptiporousError(f"max_spheres must be >= 1, but got {max_spheres!r}")
    return s, r_min, max_acc


def _candidates(sq: np.ndarray, s: float, r_min: float):
    """The candidate spheres (steps 2 and 3 of the module docstring) of the squared distance
    transform ``sq`` (voxel size ``s``, smallest radius ``r_min`` in m), largest first (ties by
    position): flat index (M,), inscribed radius (M,), centre voxel (M, 3), sub-voxel offset
    (M, 3) and refined radius (M,), in voxel units. NoSphereError where there is none."""
    r2min = np.float32((r_min / s) ** 2)
    cand = _spheres.local_maxima(sq, r2min, _spheres.NEIGHBOURS, _spheres.BEFORE)
    if cand.size == 0:
        dmax = float(np.sqrt(sq.max())) * s
        raise NoSphereError(
            f"no pore is large enough for a sphere of at least spheres.min_radius = {r_min:.4g} m "
            f"({r_min / s:.3g} voxels): the largest inscribed radius is {dmax:.4g} m; lower "
            "spheres.min_radius or use a finer image"
        )
    d0 = np.sqrt(sq.ravel()[cand].astype(np.float64))
    ijk = np.stack(np.unravel_index(cand, sq.shape), axis=1).astype(np.int64)
    delta = _refine(sq, cand)
    radius = d0 + np.linalg.norm(delta, axis=1)
    order = np.lexsort((cand, -radius))
    return cand[order], d0[order], ijk[order], delta[order], radius[order]


def _refine(sq: np.ndarray, cand: np.ndarray) -> np.ndarray:
    """Sub-voxel centre offsets (voxel units, (M, 3)) from the distance at the 6 face
    neighbours: half the central difference of D along each axis, clipped to +-1/2 (0 at the
    image border)."""
    shape = np.asarray(sq.shape, dtype=np.int64)
    ijk = np.stack(np.unravel_index(cand, sq.shape), axis=1)
    flat = sq.ravel()
    strides = np.array([sq.shape[1] * sq.shape[2], sq.shape[2], 1], dtype=np.int64)
    out = np.zeros((cand.size, 3))
    for a in range(3):
        inside = (ijk[:, a] > 0) & (ijk[:, a] < shape[a] - 1)
        c = cand[inside]
        plus = np.sqrt(flat[c + strides[a]].astype(np.float64))
        minus = np.sqrt(flat[c - strides[a]].astype(np.float64))
        out[inside, a] = np.clip(0.5 * (plus - minus), -0.5, 0.5)
    return out


def write_spheres_csv(fit: SphereFit, path: str | Path) -> None:
    """``pores.csv`` of the fitted spheres (x_m, y_m, z_m, a_m, b_m, c_m, axis-aligned)."""
    from optiporous.geometry.pores_io import write_pores_csv

    write_pores_csv(fit.to_poreset(), path)

"""Implicit representation of a PoreSet: point-in-pore test, union porosity, voxelisation.

Definition of "inside pore i" for a point p (global coordinates, m):

* ``d`` = minimum image of ``p - centre_i`` in the periodic ``cell`` (per axis
  ``d -= cell * round(d / cell)``);
* ``q = R_i^T d`` (local coordinates; ``R_i = rotations[i]``, columns = local axes);
* ``rho = sqrt((q0 / a)^2 + (q1 / b)^2 + (q2 / c)^2)`` with ``(a, b, c) = semi_axes[i]``;
* textured (``texture_amplitude = A > 0``): with ``u = q / |q|``, ``s = texture_shift[i]`` and
  ``(k, ph) = texture_modes(texture_correlation, texture_seed)``, p is inside iff
  ``rho < 1 + A * texture_value(u, s, k, ph)``
  (see :mod:`optiporous.texture`); smooth (``A = 0``): inside iff ``rho < 1``.
  The centre itself (``|q| = 0``) is inside.

Pores larger than half the periodic cell (``bounding_radii >= cell / 2`` on any axis) are not
supported: the minimum image is then not the only image that can contain a point.

The test runs over a spatial hash (CSR, see :mod:`optiporous.geometry._implicit`): every pore is
stored in every hash cell its bounding sphere overlaps, periodically, and a point query tests
only the pores of its own hash cell.
"""

from __future__ import annotations

import warnings

import numpy as np

from optiporous import fixedmath as fm
from optiporous.errors import OptiporousError
from optiporous.geometry import _implicit
from optiporous.geometry.pores import PoreSet
from optiporous.texture import texture_modes

__all__ = ["PoreIndex", "offset_factors", "union_porosity", "sum_volume_fraction", "voxelize"]

#: relative and absolute (times max(cell)) inflation of the bounding radii in the hash and in
#: the bounding-sphere rejection, so that round-off never drops a pore that contains a point
_R_REL = 1e-9
_R_ABS = 1e-12
_BATCH = 1 << 20


def _hash_grid(cell: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Hash cells per axis: edge about the median bounding *radius* (never smaller), at least 1
    per axis, and at most about ``8 N + 1000`` cells in all.

    Half the median bounding diameter rather than the full diameter: a point query tests every
    pore whose bounding sphere touches its hash cell, about ``density * (h + 2 r)^3`` of them,
    and halving h cut the query time 1.15-1.5x (100k overlapping ellipsoids, smooth and
    textured) for about 3x the entries (~21 per pore instead of ~7). The cap keeps the hash
    near ``8 N`` cells for dense packings.
    """
    n = radii.shape[0]
    if n == 0:
        return np.ones(3, np.int64)
    cap = 8 * n + 1000
    h = max(float(np.median(radii)), fm.cbrt_scalar(float(np.prod(cell) / cap)))
    while True:
        g = np.maximum(1, np.floor(cell / h)).astype(np.int64)
        if int(np.prod(g)) <= cap:
            return g
        h *= 1.05


class PoreIndex:
    """Point-in-pore test for a :class:`~optiporous.geometry.pores.PoreSet`.

    Builds a spatial hash of the pores' bounding spheres over the periodic cell (hash-cell edge
    about the median bounding radius, i.e. half the median bounding diameter, at most about
    ``8 N + 1000`` hash cells, at least one per axis). See the module docstring for the
    definition of "inside".

    Parameters
    ----------
    pores : PoreSet
        The pores. Every bounding radius must be smaller than half of every cell edge.

    Raises
    ------
    OptiporousError
        If ``pores`` is not a PoreSet, the cell is not positive and finite, or a pore is not
        smaller than half the periodic cell.
    """

    def __init__(self, pores: PoreSet):
        if not isinstance(pores, PoreSet):
            raise OptiporousError(f"PoreIndex needs a PoreSet, but got {type(pores).__name__}")
        cell = np.ascontiguousarray(pores.cell, dtype=np.float64).reshape(-1)
        if cell.shape != (3,) or not np.all(np.isfinite(cell)) or np.any(cell <= 0):
            raise OptiporousError(
                f"PoreSet.cell must be 3 positive finite lengths, but got {pores.cell!r}"
            )
        centres = np.asarray(pores.centres, dtype=np.float64)
        if not np.all(np.isfinite(centres)):
            raise OptiporousError("PoreSet.centres must be finite")
        rb = np.asarray(pores.bounding_radii, dtype=np.float64)
        if rb.size:
            i = int(np.argmax(rb))
            if rb[i] >= 0.5 * cell.min():
                raise OptiporousError(
                    f"pores must be smaller than half the periodic cell (bounding radius < "
                    f"min(cell)/2 = {0.5 * cell.min():.6g} m), but pore {i} has bounding radius "
                    f"{rb[i]:.6g} m; the implicit test uses the minimum image only"
                )
        self.pores = pores
        self.cell = cell
        self.centres = np.ascontiguousarray(np.mod(centres, cell))
        self.centres[self.centres >= cell] = 0.0  # np.mod round-off (-tiny -> cell)
        self.semi_axes = np.ascontiguousarray(pores.semi_axes, dtype=np.float64)
        self.rotations = np.ascontiguousarray(pores.rotations, dtype=np.float64)
        self.amplitude = float(pores.texture_amplitude)
        self.shifts = np.ascontiguousarray(pores.texture_shift, dtype=np.float64)
        if self.amplitude > 0.0:
            k, ph = texture_modes(pores.texture_correlation, pores.texture_seed)
        else:
            k, ph = np.zeros((0, 3)), np.zeros(0)
        self._k = np.ascontiguousarray(k, dtype=np.float64)
        self._ph = np.ascontiguousarray(ph, dtype=np.float64)
        r_inf = rb * (1.0 + _R_REL) + _R_ABS * cell.max()
        #: bounding radii inflated against round-off (what the hash and the rejection use)
        self.inflated_radii = np.ascontiguousarray(r_inf)
        self._rb2 = np.ascontiguousarray(r_inf * r_inf)
        #: hash cells per axis and their size (m)
        self.ngrid = _hash_grid(cell, rb)
        self.hash_cell = cell / self.ngrid
        self._offsets, self._items = _implicit.build_hash(
            self.centres, np.ascontiguousarray(r_inf), self.hash_cell, self.ngrid
        )

    @property
    def n_entries(self) -> int:
        """Number of (hash cell, pore) entries of the hash."""
        return int(self._items.shape[0])

    def kernel_args(self):
        """The arrays the numba kernels of :mod:`._implicit` take, in their order: cell, hash
        cell size, hash grid, hash offsets and items, centres, semi-axes, rotations, squared
        inflated bounding radii, texture amplitude, shifts, wave vectors and phases."""
        return (
            self.cell,
            self.hash_cell,
            self.ngrid,
            self._offsets,
            self._items,
            self.centres,
            self.semi_axes,
            self.rotations,
            self._rb2,
            self.amplitude,
            self.shifts,
            self._k,
            self._ph,
        )

    @staticmethod
    def _points(points) -> np.ndarray:
        p = np.asarray(points)
        if p.ndim != 2 or p.shape[1] != 3:
            raise OptiporousError(
                f"points must be an array of shape (P, 3), but got shape {p.shape}"
            )
        if not np.issubdtype(p.dtype, np.number) or np.iscomplexobj(p):
            raise OptiporousError(f"points must be real numbers, but got dtype {p.dtype}")
        p = np.ascontiguousarray(p, dtype=np.float64)
        if not np.all(np.isfinite(p)):
            raise OptiporousError("points must be finite, but got NaN or inf")
        return p

    def label(self, points) -> np.ndarray:
        """Index of the pore that contains each point.

        Parameters
        ----------
        points : array_like, shape (P, 3)
            Points in m, at any position (wrapped into the periodic cell).

        Returns
        -------
        ndarray of int64, shape (P,)
            The lowest index of a pore containing the point, or -1 outside all pores.
        """
        return _implicit.label_points(self._points(points), *self.kernel_args())

    def inside(self, points) -> np.ndarray:
        """Whether each point is inside any pore.

        Parameters
        ----------
        points : array_like, shape (P, 3)
            Points in m, at any position (wrapped into the periodic cell).

        Returns
        -------
        ndarray of bool, shape (P,)
            True inside the union of the pores.
        """
        return _implicit.inside_points(self._points(points), *self.kernel_args())

    def voxels(self, nvox, voxel_size: float) -> np.ndarray:
        """Boolean image of voxel centres ``((i + 0.5) voxel_size, ...)``, no validation."""
        return _implicit.inside_voxels(
            np.asarray(nvox, np.int64), float(voxel_size), *self.kernel_args()
        )


def offset_factors(pores: PoreSet, nvox, voxel_size: float, max_factor: float = 1.25) -> np.ndarray:
    """The surface offset that puts each voxel centre inside a pore.

    For voxel centre ``x`` (at ``((i + 0.5) s, ...)``, ``s = voxel_size``), the smallest
    factor ``f`` such that ``x`` lies inside a pore whose semi-axes are scaled by ``f``
    (texture unchanged): ``f(x) = min_i rho_i(x) / (1 + A n_i(x))``, with ``rho_i`` the
    ellipsoidal radius of ``x`` in pore ``i`` (see :mod:`._implicit`). The image of the pores
    scaled by ``f0`` is then ``f < f0`` for any ``f0 <= max_factor`` — one pass gives the
    image of every offset, so the offset that holds a given pore fraction is a quantile.

    Parameters
    ----------
    pores : PoreSet
    nvox : 3 ints
        Voxels per axis.
    voxel_size : float
        Voxel edge, m.
    max_factor : float
        Largest factor looked for (>= 1; pores scaled by it must stay below half the cell).

    Returns
    -------
    ndarray of float64, shape ``nvox``
        ``f``, ``inf`` where ``f >= max_factor``.
    """
    from dataclasses import replace

    if not max_factor >= 1.0:
        raise OptiporousError(f"max_factor >= 1 must hold, but got {max_factor!r}")
    semi0 = np.ascontiguousarray(pores.semi_axes, dtype=np.float64)
    scaled = PoreIndex(replace(pores, semi_axes=semi0 * max_factor))
    out = np.empty(tuple(int(n) for n in nvox))
    _implicit.offset_grid(
        0.5, np.full(3, float(voxel_size)), out, float(max_factor), semi0, *scaled.kernel_args()
    )
    out[out >= max_factor] = np.inf
    return out


def _index(pores) -> PoreIndex:
    return pores if isinstance(pores, PoreIndex) else PoreIndex(pores)


def _box(pores: PoreSet) -> np.ndarray:
    box = np.asarray(pores.box, dtype=np.float64).reshape(-1)
    if box.shape != (3,) or not np.all(np.isfinite(box)) or np.any(box <= 0):
        raise OptiporousError(
            f"PoreSet.box must be 3 positive finite lengths, but got {pores.box!r}"
        )
    return box


def _strata(box: np.ndarray, n_want: int, n_max: int) -> np.ndarray:
    """Strata per axis (near-cubic strata), at least ``n_want`` in all unless that exceeds
    ``n_max``; never more than ``n_max``."""
    h = fm.cbrt_scalar(float(np.prod(box)) / max(n_want, 1))
    while True:
        m = np.maximum(1, np.ceil(box / h - 1e-9)).astype(np.int64)
        if int(np.prod(m)) <= n_max:
            return m
        h *= 1.01


def _stratified_fraction(index: PoreIndex, box: np.ndarray, m: np.ndarray, rng) -> float:
    n = int(np.prod(m))
    size = box / m
    hits = 0
    for start in range(0, n, _BATCH):
        idx = np.arange(start, min(start + _BATCH, n))
        ijk = np.stack(np.unravel_index(idx, tuple(m)), axis=1).astype(np.float64)
        pts = (ijk + rng.random((idx.shape[0], 3))) * size
        hits += int(np.count_nonzero(index.inside(pts)))
    return hits / n


def union_porosity(
    pores: PoreSet, *, target_error: float = 1e-3, rng=None, max_points: int = 4_000_000
):
    """Fraction of the sample box ``[0, box)`` covered by the union of the pores.

    This is the pore-phase fraction: the porosity for ``phase == "void"`` (foam) and the solid
    fraction for ``phase == "solid"`` (packed bed); the function returns the union fraction
    either way. Overlaps count once, and only the sample box counts (a cropped sample of a
    larger periodic cell is handled).

    Monte Carlo with stratified sampling: one uniform point in each cell of a regular grid of
    (near-cubic) strata over the box, which has a lower variance than plain Monte Carlo. The
    number of strata is planned from a pilot run so that the conservative (plain Monte Carlo)
    standard error ``sqrt(p (1 - p) / n)`` is at most ``target_error``; points are evaluated in
    batches.

    Parameters
    ----------
    pores : PoreSet or PoreIndex
        The pores (a prebuilt :class:`PoreIndex` is reused).
    target_error : float, optional
        Target standard error (absolute), > 0.
    rng : None, int, SeedSequence or Generator, optional
        Random source, normalised with :func:`numpy.random.default_rng`.
    max_points : int, optional
        Upper bound on the number of points of one estimate (>= 1). If it stops the estimate
        short of ``target_error`` a :class:`RuntimeWarning` is issued.

    Returns
    -------
    porosity : float
        Estimated union fraction of the sample box.
    std_error : float
        ``sqrt(p (1 - p) / n)``: an upper bound of the standard error of the stratified estimate.
    n_points : int
        Number of points of the estimate.

    Raises
    ------
    OptiporousError
        On a bad ``target_error`` or ``max_points``, or a PoreSet that :class:`PoreIndex`
        rejects.
    """
    try:
        t = float(target_error)
    except (TypeError, ValueError):
        raise OptiporousError(
            f"target_error must be a positive number, but got {target_error!r}"
        ) from None
    if not (np.isfinite(t) and t > 0):
        raise OptiporousError(f"target_error must be a positive number, but got {target_error!r}")
    if (
        isinstance(max_points, bool)
        or not isinstance(max_points, (int, np.integer))
        or max_points < 1
    ):
        raise OptiporousError(f"max_points must be an integer >= 1, but got {max_points!r}")
    max_points = int(max_points)
    index = _index(pores)
    box = _box(index.pores)
    rng = np.random.default_rng(rng)

    m = _strata(box, min(max_points, 16_384), max_points)
    n = int(np.prod(m))
    p = _stratified_fraction(index, box, m, rng)
    var = max(p * (1.0 - p), 1.0 / n)
    for _ in range(8):
        se = np.sqrt(p * (1.0 - p) / n)
        n_need = int(np.ceil(var / (t * t)))
        if se <= t and n_need <= n:
            break
        if n >= max_points:
            break
        m = _strata(box, max(int(1.05 * n_need) + 1, n + 1), max_points)
        n = int(np.prod(m))
        p = _stratified_fraction(index, box, m, rng)
        var = max(p * (1.0 - p), 1.0 / n)
    se = float(np.sqrt(p * (1.0 - p) / n))
    if se > t:
        warnings.warn(
            f"union_porosity: standard error {se:.3g} > target_error {t:.3g} with max_points = "
            f"{max_points}; raise max_points",
            RuntimeWarning,
            stacklevel=2,
        )
    return float(p), se, n


def sum_volume_fraction(pores: PoreSet) -> float:
    """Sum of the smooth ellipsoid volumes divided by the sample volume.

    ``sum_i 4/3 pi a_i b_i c_i / prod(box)``: overlaps count several times and texture is
    ignored, so it is an upper bound of the union porosity of smooth pores. Only meaningful
    without crop (``box == cell``): with a cropped sample the pores are those of the whole cell.

    Parameters
    ----------
    pores : PoreSet

    Returns
    -------
    float
    """
    if isinstance(pores, PoreIndex):
        pores = pores.pores
    if not isinstance(pores, PoreSet):
        raise OptiporousError(
            f"sum_volume_fraction needs a PoreSet, but got {type(pores).__name__}"
        )
    return float(np.sum(pores.volumes) / np.prod(_box(pores)))


def voxelize(pores: PoreSet, voxel_size: float) -> np.ndarray:
    """Boolean voxel image of the pores in the sample box.

    Voxel ``[i, j, k]`` has its centre at ``((i + 0.5) s, (j + 0.5) s, (k + 0.5) s)``,
    ``s = voxel_size``: the first index runs along x, the second along y, the third along z.
    ``nx = round(box_x / s)`` (same for y, z).

    Parameters
    ----------
    pores : PoreSet or PoreIndex
    voxel_size : float
        Voxel edge in m, ``0 < voxel_size <= min(box)``.

    Returns
    -------
    ndarray of bool, shape (nx, ny, nz)
        True inside a pore.

    Raises
    ------
    OptiporousError
        If ``voxel_size`` is not a finite number in ``(0, min(box)]``.
    """
    index = _index(pores)
    box = _box(index.pores)
    try:
        s = float(voxel_size)
    except (TypeError, ValueError):
        raise OptiporousError(
            f"voxel_size must be a number with 0 < voxel_size <= min(box), but got {voxel_size!r}"
        ) from None
    if not (np.isfinite(s) and 0 < s <= box.min()):
        raise OptiporousError(
            f"voxel_size must satisfy 0 < voxel_size <= min(box) = {box.min():.6g} m, but got "
            f"{voxel_size!r}"
        )
    nvox = np.rint(box / s).astype(np.int64)
    if np.any(nvox < 1):  # unreachable with s <= min(box); kept as a guard
        raise OptiporousError(f"voxel_size {s:.6g} m gives no voxel along an axis of {box}")
    return index.voxels(nvox, s)

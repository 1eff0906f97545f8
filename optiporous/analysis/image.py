r"""Reading and binarising 3-D images (µ-CT scans) into a pore / solid voxel grid.

Axes
----
Image files store a volume as an array ``[z, y, x]``: a TIFF stack is a sequence of pages
(z), each page has rows (y) and columns (x); ``.npy`` and ``.raw`` volumes follow the same
order (C order, x fastest).  The solver and the geometry work in ``(x, y, z)``: a voxel
``[i, j, k]`` of :attr:`PoreImage.pore` has its centre at
``((i + 1/2) s, (j + 1/2) s, (k + 1/2) s)``, ``s`` the voxel size.  The mapping is

=================  ==============================  ==========================
direction          array axis of the file            axis of ``PoreImage.pore``
=================  ==============================  ==========================
x                  2 (columns, fastest in memory)   0
y                  1 (rows)                         1
z                  0 (slices / TIFF pages)          2
=================  ==============================  ==========================

and the binarised grid is transposed **once**, slab by slab while it is being binarised
(:func:`binarise`), into a C-contiguous ``(nx, ny, nz)`` boolean array.  ``solver.direction:
z`` therefore means heat flow along the stacking direction of the slices.

Binarisation
------------
* **binary images** (``bool``, or only two distinct values) need no threshold: ``pore: dark``
  takes the lower value as pore, ``bright`` the higher one;
* ``pore: {value: v}``: the voxels equal to ``v`` are pore (labelled images), no threshold;
* **grey-level images** need ``threshold``: a grey value ``t`` (``dark``: pore where
  ``value <= t``; ``bright``: pore where ``value > t``) or ``otsu``: Otsu's threshold (N. Otsu,
  IEEE Trans. SMC 9 (1979) 62), the ``t`` that maximises the between-class variance of the
  grey histogram,

  .. math:: \sigma_B^2(t) = \frac{(\mu_T\,\omega_0(t) - \mu_0(t))^2}
                               {\omega_0(t)\,(1 - \omega_0(t))},

  with :math:`\omega_0(t)` the fraction of voxels with value ``<= t``, :math:`\mu_0(t)` their
  first moment and :math:`\mu_T` the mean (a flat maximum, an empty gap in the histogram, is
  resolved to the middle of the gap).  The histogram is exact (one bin per value) for integer
  images whose range spans at most 65,536 values and has 1,024 equal bins over ``[min, max]``
  otherwise (then ``t`` is a bin's upper edge).

Large images are never copied whole: ``.npy`` files are memory-mapped (``mmap_mode='r'``),
``.raw`` volumes are ``numpy.memmap``-ed, uncompressed TIFF stacks are memory-mapped by
tifffile (compressed ones are read into memory); min/max, the histogram and the binarisation
each stream over slabs of about 16 M voxels.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from optiporous.analysis.config import ImageConfig, PoreValue
from optiporous.errors import OptiporousError
from optiporous.solver.lattice import coarsen_solid  # noqa: F401 (public here too)

__all__ = [
    "PoreImage",
    "binarise",
    "coarsen_solid",
    "grey_slice",
    "open_image",
    "otsu_threshold",
    "read_image",
]

#: Voxels per slab when streaming over an image.
SLAB_VOXELS = 1 << 24
#: Histogram bins for float images and integer images with a range wider than 65,536.
FLOAT_BINS = 1024
_EXACT_RANGE = 1 << 16


@dataclass
class PoreImage:
    """A binarised image on the solver's axes.

    Attributes
    ----------
    pore : ndarray of bool, shape (nx, ny, nz)
        C-contiguous; True = pore.  Axis 0 is x (file axis 2), 1 is y (file axis 1), 2 is z
        (file axis 0).
    voxel_size : float
        Voxel edge (m).
    file_shape : tuple of int
        Shape of the array in the file, ``(nz, ny, nx)``.
    dtype : str
        Element type in the file.
    grey_min, grey_max : float
        Smallest and largest grey value.
    binary : bool
        Whether the image had at most two distinct values.
    threshold : float or None
        The grey threshold used (None for binary images and ``pore: {value}``).
    rule : str
        Which voxels are pore, in words (e.g. ``"value <= 117 (otsu)"``).
    """

    pore: np.ndarray
    voxel_size: float
    file_shape: tuple[int, int, int]
    dtype: str
    grey_min: float
    grey_max: float
    binary: bool
    threshold: float | None
    rule: str

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(nx, ny, nz)``."""
        return tuple(int(n) for n in self.pore.shape)  # type: ignore[return-value]

    @property
    def box(self) -> np.ndarray:
        """Physical extent ``(nx, ny, nz) * voxel_size`` (m)."""
        return np.asarray(self.shape, dtype=np.float64) * self.voxel_size

    @property
    def n_pore(self) -> int:
        """Number of pore voxels."""
        return int(np.count_nonzero(self.pore))

    @property
    def porosity(self) -> float:
        """Pore voxel fraction."""
        return self.n_pore / self.pore.size

    def axes(self) -> dict[str, str]:
        """Which file axis is which direction (for metrics.json)."""
        return {
            "x": "file array axis 2 (columns)",
            "y": "file array axis 1 (rows)",
            "z": "file array axis 0 (slices / TIFF pages)",
        }


# ---------------------------------------------------------------- reading
def _tiff():
    try:
        import tifffile
    except ImportError:  # pragma: no cover - a declared dependency
        raise OptiporousError("reading TIFF images needs tifffile: pip install tifffile") from None
    return tifffile


def open_image(cfg: ImageConfig) -> np.ndarray:
    """The image volume as an array ``[z, y, x]``, memory-mapped where the format allows.

    Parameters
    ----------
    cfg : ImageConfig

    Returns
    -------
    ndarray, shape (nz, ny, nx)
        A read-only memory map or an in-memory array (compressed TIFF).

    Raises
    ------
    ConfigError
        Unreadable file, a raw file whose size does not match ``shape`` and ``dtype``, or an
        array that is not 3-D or not of a real number type; located at the key's line.
    """
    src = cfg.image
    kind = src.kind
    try:
        if kind == "npy":
            vol = np.load(src.path, mmap_mode="r", allow_pickle=False)
        elif kind == "raw":
            vol = _open_raw(cfg)
        elif kind == "tiff":
            vol = _open_tiff(src.path)
        else:
            tifffile = _tiff()
            files = sorted(p for p in src.path.iterdir() if p.suffix.lower() in (".tif", ".tiff"))
            vol = tifffile.imread([str(p) for p in files])
    except (OSError, ValueError) as exc:
        if isinstance(exc, OptiporousError):
            raise
        raise cfg.problem(
            ("image", "path"), f"cannot read the image ({exc})", str(src.path)
        ) from None
    vol = _squeeze(vol)
    if vol.ndim != 3:
        raise cfg.problem(
            ("image", "path"),
            "must be a 3-D image [z, y, x] (a stack of "
            f"slices), but the file holds an array of shape {tuple(vol.shape)}",
            str(src.path),
        )
    if not (
        vol.dtype == np.bool_
        or np.issubdtype(vol.dtype, np.integer)
        or np.issubdtype(vol.dtype, np.floating)
    ):
        raise cfg.problem(
            ("image", "path"),
            "must hold real grey values (bool, integer or "
            f"float), but the array has dtype {vol.dtype}",
            str(src.path),
        )
    return vol


def _squeeze(vol: np.ndarray) -> np.ndarray:
    while vol.ndim > 3 and vol.shape[0] == 1:
        vol = vol[0]
    return vol


def _open_tiff(path: Path) -> np.ndarray:
    tifffile = _tiff()
    try:
        return tifffile.memmap(str(path), mode="r")
    except (ValueError, OSError, TypeError, IndexError, KeyError):  # compressed / tiled
        return tifffile.imread(str(path))


def _open_raw(cfg: ImageConfig) -> np.ndarray:
    src = cfg.image
    dtype = np.dtype(src.dtype).newbyteorder("<" if src.byte_order == "little" else ">")
    shape = tuple(int(n) for n in src.shape)  # (z, y, x)
    need = src.header_bytes + int(np.prod(shape)) * dtype.itemsize
    size = src.path.stat().st_size
    if size != need:
        voxels = (size - src.header_bytes) / dtype.itemsize
        raise cfg.problem(
            ("image", "shape"),
            (
                f"with dtype {src.dtype} and header_bytes {src.header_bytes} this shape [z, y, x] "
                f"needs {need:,} bytes, but the file has {size:,} bytes ({voxels:,.6g} voxels of "
                f"{dtype.itemsize} byte(s)); correct image.shape, image.dtype or "
                "image.header_bytes"
            ),
            list(src.shape),
        )
    return np.memmap(src.path, dtype=dtype, mode="r", offset=src.header_bytes, shape=shape)


def grey_slice(cfg: ImageConfig, z: int) -> np.ndarray:
    """Slice ``z`` of the image file as a float array ``[y, x]`` (for pictures)."""
    vol = open_image(cfg)
    z = int(np.clip(z, 0, vol.shape[0] - 1))
    return np.asarray(vol[z], dtype=np.float32)


# ---------------------------------------------------------------- statistics of the grey values
def _slabs(n0: int, plane: int):
    step = max(1, SLAB_VOXELS // max(plane, 1))
    for a in range(0, n0, step):
        yield a, min(n0, a + step)


def _range(vol: np.ndarray) -> tuple[float, float, bool]:
    """(min, max, all finite) over the volume, slab by slab."""
    lo, hi, finite = np.inf, -np.inf, True
    plane = vol.shape[1] * vol.shape[2]
    for a, b in _slabs(vol.shape[0], plane):
        block = np.asarray(vol[a:b])
        if np.issubdtype(block.dtype, np.floating):
            ok = np.isfinite(block)
            if not ok.all():
                finite = False
                block = block[ok]
                if block.size == 0:
                    continue
        lo = min(lo, float(block.min()))
        hi = max(hi, float(block.max()))
    return lo, hi, finite


def _histogram(vol: np.ndarray, lo: float, hi: float):
    """Grey histogram: ``(counts, values, upper_edges, n_distinct_at_most_2)``.

    Integer images with ``hi - lo < 65536``: one bin per value (``values`` the grey values);
    otherwise :data:`FLOAT_BINS` equal bins over ``[lo, hi]`` (``values`` the bin centres).
    """
    plane = vol.shape[1] * vol.shape[2]
    exact = np.issubdtype(vol.dtype, np.integer) and hi - lo < _EXACT_RANGE
    if exact:
        n = int(hi - lo) + 1
        counts = np.zeros(n, np.int64)
        for a, b in _slabs(vol.shape[0], plane):
            block = np.asarray(vol[a:b]).astype(np.int64, copy=False).ravel()
            counts += np.bincount(block - int(lo), minlength=n)
        values = lo + np.arange(n, dtype=np.float64)
        return counts, values, values, int(np.count_nonzero(counts)) <= 2
    edges = np.linspace(lo, hi, FLOAT_BINS + 1)
    counts = np.zeros(FLOAT_BINS, np.int64)
    two = True
    for a, b in _slabs(vol.shape[0], plane):
        block = np.asarray(vol[a:b], dtype=np.float64)
        counts += np.histogram(block, bins=edges)[0]
        if two:
            two = not np.any((block != lo) & (block != hi))
    return counts, 0.5 * (edges[:-1] + edges[1:]), edges[1:], two


def otsu_threshold(
    counts: np.ndarray, values: np.ndarray, upper: np.ndarray | None = None
) -> float:
    r"""Otsu's threshold of a histogram.

    Parameters
    ----------
    counts : array_like of int, shape (n,)
        Voxels per bin.
    values : array_like of float, shape (n,)
        Grey value of each bin (its centre).
    upper : array_like of float, shape (n,), optional
        Upper edge of each bin (default ``values``): the threshold returned is ``upper[k]``
        for the bin ``k`` that ends class 0 (values ``<= t``).

    Returns
    -------
    float
        ``t`` maximising :math:`\sigma_B^2(t) = (\mu_T \omega_0 - \mu_0)^2 / (\omega_0 (1 -
        \omega_0))`; a flat maximum (an empty gap between two modes) gives the middle of the
        gap.

    Raises
    ------
    OptiporousError
        If the histogram has fewer than two occupied bins.
    """
    c = np.asarray(counts, dtype=np.float64)
    x = np.asarray(values, dtype=np.float64)
    up = x if upper is None else np.asarray(upper, dtype=np.float64)
    total = c.sum()
    if np.count_nonzero(c) < 2:
        raise OptiporousError("Otsu's threshold needs at least two different grey values")
    p = c / total
    w0 = np.cumsum(p)
    mu = np.cumsum(p * x)
    mu_t = mu[-1]
    w1 = 1.0 - w0
    valid = (w0 > 1e-15) & (w1 > 1e-15)
    sb = np.full_like(w0, -1.0)
    sb[valid] = (mu_t * w0[valid] - mu[valid]) ** 2 / (w0[valid] * w1[valid])
    best = sb.max()
    top = np.flatnonzero(sb >= best * (1.0 - 1e-12))
    ka, kb = int(top[0]), int(top[-1])
    if kb == ka:
        return float(up[ka])
    # a flat maximum is an empty gap between the classes: its middle, between the last value
    # of class 0 and the first value of class 1
    return float(0.5 * (up[ka] + x[min(kb + 1, len(x) - 1)]))


# ---------------------------------------------------------------- binarisation
def binarise(
    vol: np.ndarray,
    rule: str,
    lo: float,
    hi: float,
    value: float | None = None,
    threshold: float | None = None,
) -> np.ndarray:
    """Pore grid on the solver's axes from a ``[z, y, x]`` volume, slab by slab.

    Parameters
    ----------
    vol : ndarray, shape (nz, ny, nx)
    rule : {"dark", "bright", "value"}
        ``dark``: pore where ``v <= threshold`` (without threshold: ``v == lo``); ``bright``:
        ``v > threshold`` (without: ``v == hi``); ``value``: ``v == value``.
    lo, hi : float
        Smallest and largest grey value (binary images).
    value, threshold : float, optional

    Returns
    -------
    ndarray of bool, shape (nx, ny, nz)
        C-contiguous, True = pore; ``out[i, j, k] = pore(vol[k, j, i])``.
    """
    nz, ny, nx = vol.shape
    out = np.empty((nx, ny, nz), dtype=np.bool_)
    for a, b in _slabs(nz, ny * nx):
        block = np.asarray(vol[a:b])
        if rule == "value":
            m = block == value
        elif threshold is None:
            m = block == (lo if rule == "dark" else hi)
        elif rule == "dark":
            m = block <= threshold
        else:
            m = block > threshold
        out[:, :, a:b] = m.transpose(2, 1, 0)
    return out


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def read_image(cfg: ImageConfig, progress=None) -> PoreImage:
    """Read the image of ``cfg`` and binarise it (see the module docstring).

    Parameters
    ----------
    cfg : ImageConfig
    progress : callable(str), optional

    Returns
    -------
    PoreImage

    Raises
    ------
    ConfigError
        A grey-level image without ``image.threshold``, an empty pore phase or no solid voxel,
        non-finite grey values, and every problem of :func:`open_image`; each at its key's line.
    """
    say = progress or (lambda m: None)
    src = cfg.image
    vol = open_image(cfg)
    say(
        f"image {src.path.name}: {vol.shape[2]} x {vol.shape[1]} x {vol.shape[0]} voxels "
        f"(x, y, z), {vol.dtype}"
    )
    lo, hi, finite = _range(vol)
    if not finite:
        raise cfg.problem(
            ("image", "path"),
            "must hold finite grey values, but the image contains NaN or inf",
            str(src.path),
        )
    pore, binary, threshold, rule, where = _pore_phase(cfg, vol, lo, hi)
    _check_phases(cfg, pore, rule, where, lo, hi)
    img = PoreImage(
        pore=pore,
        voxel_size=float(src.voxel_size),
        file_shape=tuple(int(n) for n in vol.shape),
        dtype=str(vol.dtype),
        grey_min=lo,
        grey_max=hi,
        binary=bool(binary),
        threshold=threshold,
        rule=rule,
    )
    say(f"pore = {rule}: porosity {img.porosity:.4f}")
    return img


def _pore_phase(
    cfg: ImageConfig, vol: np.ndarray, lo: float, hi: float
) -> tuple[np.ndarray, bool, float | None, str, tuple[Any, ...]]:
    """Binarise ``vol`` by the pore rule of ``cfg``: (pore, binary, threshold, rule, key)."""
    src = cfg.image
    threshold = None
    if isinstance(src.pore, PoreValue):
        v = src.pore.value
        pore = binarise(vol, "value", lo, hi, value=v)
        binary = False  # not examined: the value rule needs no threshold
        rule = f"value == {_fmt(v)}"
        where: tuple[Any, ...] = ("image", "pore", "value")
    elif vol.dtype == np.bool_:
        pore = binarise(vol, src.pore, lo, hi)
        binary, rule, where = (
            True,
            f"{'False' if src.pore == 'dark' else 'True'} voxels (binary image)",
            ("image", "pore"),
        )
    else:
        counts, values, upper, binary = _histogram(vol, lo, hi)
        if binary:
            pore = binarise(vol, src.pore, lo, hi)
            rule = (
                f"value == {_fmt(lo if src.pore == 'dark' else hi)} (binary image, "
                f"{src.pore} phase)"
            )
            where = ("image", "pore")
        else:
            threshold, how = _grey_threshold(cfg, counts, values, upper, lo, hi)
            pore = binarise(vol, src.pore, lo, hi, threshold=threshold)
            rule = f"value {'<=' if src.pore == 'dark' else '>'} {_fmt(threshold)} ({how})"
            where = ("image", "threshold")
    return pore, binary, threshold, rule, where


def _grey_threshold(
    cfg: ImageConfig,
    counts: np.ndarray,
    values: np.ndarray,
    upper: np.ndarray | None,
    lo: float,
    hi: float,
) -> tuple[float, str]:
    """The threshold of a grey-level image and how it was chosen ("otsu" or "given")."""
    src = cfg.image
    if src.threshold is None:
        raise cfg.problem(
            ("image", "threshold"),
            (
                f"required for a grey-level image (it has more than two grey values, from "
                f"{_fmt(lo)} to {_fmt(hi)}); set threshold: otsu or a grey value"
            ),
            None,
        )
    if src.threshold == "otsu":
        return otsu_threshold(counts, values, upper), "otsu"
    return float(src.threshold), "given"


def _check_phases(
    cfg: ImageConfig, pore: np.ndarray, rule: str, where: tuple[Any, ...], lo: float, hi: float
) -> None:
    """Raise at the key ``where`` when the pore or the solid phase is empty."""
    n_pore = int(np.count_nonzero(pore))
    if n_pore == 0:
        raise cfg.problem(
            where,
            (
                f"the pore phase is empty (no voxel has {rule}; grey values {_fmt(lo)} to "
                f"{_fmt(hi)}); check image.pore and image.threshold"
            ),
            _raw_value(cfg, where),
        )
    if n_pore == pore.size:
        raise cfg.problem(
            where,
            (
                f"the solid phase is empty (every voxel has {rule}; grey values {_fmt(lo)} to "
                f"{_fmt(hi)}); check image.pore and image.threshold"
            ),
            _raw_value(cfg, where),
        )


def _raw_value(cfg: ImageConfig, where: tuple[Any, ...]) -> Any:
    obj: Any = cfg.image
    for key in where[1:]:
        obj = getattr(obj, key, None)
    return obj.value if isinstance(obj, PoreValue) else obj

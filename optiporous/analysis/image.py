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

The grey statistics, Otsu's threshold and the binarisation live in
:mod:`optiporous.analysis.threshold`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from optiporous.analysis.config import ImageConfig
from optiporous.analysis.threshold import (  # noqa: F401 (public here too)
    FLOAT_BINS,
    SLAB_VOXELS,
    binarise,
    check_phases,
    grey_range,
    otsu_threshold,
    pore_phase,
)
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
    lo, hi, finite = grey_range(vol)
    if not finite:
        raise cfg.problem(
            ("image", "path"),
            "must hold finite grey values, but the image contains NaN or inf",
            str(src.path),
        )
    pore, binary, threshold, rule, where = pore_phase(cfg, vol, lo, hi)
    check_phases(cfg, pore, rule, where, lo, hi)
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

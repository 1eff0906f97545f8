"""The pore phase of a grey image: its grey range and histogram, Otsu's threshold, the pore
rule of ``image.pore`` / ``image.threshold`` applied slab by slab (:func:`binarise`, onto the
solver's axes), and the check that neither phase is empty.  The rules and the formula of
Otsu's threshold are described in :mod:`optiporous.analysis.image`, which reads the files and
calls :func:`grey_range`, :func:`pore_phase` and :func:`check_phases`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from optiporous.analysis.config import ImageConfig, PoreValue
from optiporous.errors import OptiporousError

__all__ = [
    "FLOAT_BINS",
    "SLAB_VOXELS",
    "binarise",
    "check_phases",
    "grey_range",
    "otsu_threshold",
    "pore_phase",
]

#: Voxels per slab when streaming over an image.
SLAB_VOXELS = 1 << 24
#: Histogram bins for float images and integer images with a range wider than 65,536.
FLOAT_BINS = 1024
_EXACT_RANGE = 1 << 16


# ---------------------------------------------------------------- statistics of the grey values
def _slabs(n0: int, plane: int):
    step = max(1, SLAB_VOXELS // max(plane, 1))
    for a in range(0, n0, step):
        yield a, min(n0, a + step)


def grey_range(vol: np.ndarray) -> tuple[float, float, bool]:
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


def pore_phase(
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


def check_phases(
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

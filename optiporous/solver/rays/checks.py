"""Checks of the arguments of the ray tracer (:func:`optiporous.solver.rays.exchange_factors`)."""

from __future__ import annotations

import numbers

import numpy as np

__all__ = ["validate_inputs"]


def _is_int(x) -> bool:
    return isinstance(x, numbers.Integral) and not isinstance(x, (bool, np.bool_))


def _check_int(name, value, lo):
    """``value`` as an int >= ``lo``; ValueError otherwise."""
    if not _is_int(value) or value < lo:
        raise ValueError(f"exchange_factors: {name} must be an integer >= {lo}, but got {value!r}")
    return int(value)


def _check_vertices(vertices) -> np.ndarray:
    """The vertices as a finite (V, 3) float64 array; ValueError otherwise."""
    v = np.asarray(vertices)
    if v.dtype.kind not in "iuf" or v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(
            f"exchange_factors: vertices must be a real (V, 3) array in m, but got "
            f"shape {v.shape} and dtype {v.dtype}"
        )
    v = v.astype(np.float64)
    if not np.all(np.isfinite(v)):
        raise ValueError(
            "exchange_factors: vertices must be finite, but got "
            f"{int(np.sum(~np.isfinite(v).all(axis=1)))} vertices with NaN/inf"
        )
    return v


def _check_faces(faces, n_vertices: int) -> np.ndarray:
    """The faces as an (F, 3) int64 array indexing ``n_vertices`` vertices; ValueError
    otherwise."""
    f = np.asarray(faces)
    if f.size == 0 and f.dtype.kind in "iuf" and f.shape in ((0,), (0, 3)):
        f = np.zeros((0, 3), np.int64)  # also [] (which numpy makes float64)
    elif f.dtype.kind not in "iu" or f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(
            f"exchange_factors: faces must be an integer (F, 3) array, but got "
            f"shape {f.shape} and dtype {f.dtype}"
        )
    f = f.astype(np.int64)
    if f.size and (f.min() < 0 or f.max() >= n_vertices):
        raise ValueError(
            f"exchange_factors: faces must index vertices 0..{n_vertices - 1}, but got "
            f"indices from {f.min()} to {f.max()}"
        )
    return f


def _check_box(box) -> np.ndarray:
    """The box as 3 positive finite float64 edge lengths; ValueError otherwise."""
    b = np.asarray(box)
    if b.dtype.kind not in "iuf" or b.shape != (3,):
        raise ValueError(
            f"exchange_factors: box must be 3 edge lengths (Lx, Ly, Lz) in m, but got {box!r}"
        )
    b = b.astype(np.float64)
    if not np.all(np.isfinite(b)) or np.any(b <= 0.0):
        raise ValueError(
            f"exchange_factors: box edges must be positive and finite, but got {b.tolist()}"
        )
    return b


def _check_optics(axis, emissivity, model) -> None:
    """ValueError unless ``axis`` is 0, 1 or 2, ``emissivity`` in (0, 1] and ``model``
    'paper' or 'gray'."""
    if not _is_int(axis) or axis not in (0, 1, 2):
        raise ValueError(f"exchange_factors: axis must be 0, 1 or 2 (x, y, z), but got {axis!r}")
    if (
        not isinstance(emissivity, numbers.Real)
        or isinstance(emissivity, (bool, np.bool_))
        or not 0.0 < float(emissivity) <= 1.0
    ):
        raise ValueError(
            f"exchange_factors: emissivity must be a number in (0, 1], but got {emissivity!r}"
        )
    if model not in ("paper", "gray"):
        raise ValueError(f"exchange_factors: model must be 'paper' or 'gray', but got {model!r}")


def _check_rays_per_element(rays_per_element, n_faces: int):
    """``rays_per_element`` as an int >= 1 or an (F,) int64 array >= 0; ValueError
    otherwise."""
    if np.ndim(rays_per_element) == 0:
        return _check_int("rays_per_element", rays_per_element, 1)
    r = np.asarray(rays_per_element)
    if r.shape != (n_faces,) or not np.issubdtype(r.dtype, np.integer) or (r.size and r.min() < 0):
        raise ValueError(
            f"exchange_factors: rays_per_element must be an int >= 1 or one "
            f"int >= 0 per triangle (shape ({n_faces},)), but got an array "
            f"of shape {r.shape} and dtype {r.dtype}"
        )
    return np.ascontiguousarray(r, dtype=np.int64)


def _check_in_box(v: np.ndarray, f: np.ndarray, b: np.ndarray) -> None:
    """ValueError unless the vertices the triangles use lie in the box (to 1e-6 of its
    longest edge)."""
    if not len(f):
        return
    used = v[np.unique(f)]
    tol = 1e-6 * b.max()
    if np.any(used < -tol) or np.any(used > b + tol):
        lo, hi = used.min(axis=0), used.max(axis=0)
        raise ValueError(
            f"exchange_factors: the triangles must lie in the box [0, "
            f"{b.tolist()}], but their vertices span {lo.tolist()} .. "
            f"{hi.tolist()}"
        )


def validate_inputs(
    vertices, faces, box, axis, emissivity, model, rays_per_element, max_bounces, max_mirrors, batch
) -> tuple:
    """The arguments of :func:`optiporous.solver.rays.exchange_factors`, checked and converted:
    ``(v (V, 3) float64, f (F, 3) int64, box (3,) float64, axis, emissivity, model,
    rays_per_element (int or (F,) int64), max_bounces, max_mirrors, batch)``.  Raises
    ValueError naming the rule an argument breaks."""
    v = _check_vertices(vertices)
    f = _check_faces(faces, len(v))
    b = _check_box(box)
    _check_optics(axis, emissivity, model)
    rays_per_element = _check_rays_per_element(rays_per_element, len(f))
    max_bounces = _check_int("max_bounces", max_bounces, 0)
    max_mirrors = _check_int("max_mirrors", max_mirrors, 0)
    batch = _check_int("batch", batch, 1)
    _check_in_box(v, f, b)
    return (
        v,
        f,
        b,
        int(axis),
        float(emissivity),
        model,
        rays_per_element,
        max_bounces,
        max_mirrors,
        batch,
    )

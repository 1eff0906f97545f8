"""The sampler block of a study design: a space-filling sample of a box of job keys.

Holds the ``sampler`` block's settings (``kind: lhs | sobol``, ``n``, ``seed``), its
``bounds`` (``[lo, hi]`` uniform, ``[lo, hi, log]`` log-uniform, integer bounds giving
integer samples), the drawing of the sample in the unit cube (:func:`sample_unit_cube`:
Latin hypercube or scrambled Sobol) and the turning of that sample into one
:class:`~optiporous.study.axes.Axis` per key (:func:`parse_sampler`). The design grammar
that combines it with the other blocks is :mod:`optiporous.study.space`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from optiporous.config.load import Context, KeyPath, unknown_key_rule
from optiporous.study.axes import (
    MAX_AXIS_VALUES,
    Axis,
    bare_angle,
    check_key,
    parse_bounds,
    with_unit,
)

__all__ = ["SAMPLERS", "parse_sampler", "sample_unit_cube"]

SAMPLERS = ("lhs", "sobol")
_SAMPLER_KEYS = ("kind", "n", "seed", "bounds")


def parse_sampler(
    ctx: Context, path: KeyPath, spec: Any, root_seed: int
) -> tuple[list[Axis], list[tuple]] | None:
    """The axes and design points of a space-filling sampler block (None after a problem)."""
    if not isinstance(spec, dict):
        ctx.problem(
            path,
            "expected {kind: lhs | sobol, n: <samples>, seed: <int>, bounds: "
            "{dotted.key: [lo, hi], ...}}",
            spec,
        )
        return None
    kind, n, seed, ok = _sampler_settings(ctx, path, spec, root_seed)
    bounds = spec.get("bounds")
    if not isinstance(bounds, dict) or not bounds:
        ctx.problem(
            (*path, "bounds"), "expected a mapping {dotted.key: [lo, hi] or [lo, hi, log]}", bounds
        )
        return None
    dims = []
    for key, b in bounds.items():
        dim = _sampler_dim(ctx, (*path, "bounds", key), key, b)
        if dim is None:
            ok = False
        else:
            dims.append(dim)
    if not ok or not dims:
        return None
    u = sample_unit_cube(kind, len(dims), n, seed)
    axes = [_sampled_axis(dim, u[:, j], n) for j, dim in enumerate(dims)]
    return axes, [(i,) * len(axes) for i in range(n)]


def _sampler_settings(
    ctx: Context, path: KeyPath, spec: dict, root_seed: int
) -> tuple[Any, Any, Any, bool]:
    """Check a sampler's keys, kind, n and seed: (kind, n, seed, whether all are valid)."""
    ok = True
    for k in spec:
        if k not in _SAMPLER_KEYS:
            ctx.problem((*path, k), unknown_key_rule(k, _SAMPLER_KEYS), k, key=True)
            ok = False
    kind = spec.get("kind")
    if kind not in SAMPLERS:
        ctx.problem((*path, "kind"), f"must be one of {', '.join(SAMPLERS)}", kind)
        ok = False
    n = spec.get("n")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_AXIS_VALUES:
        ctx.problem(
            (*path, "n"),
            f"the number of samples must be an integer in [1, {MAX_AXIS_VALUES:,}]",
            n,
        )
        ok = False
    elif kind == "sobol" and n & (n - 1):
        lo = 1 << (n.bit_length() - 1)
        ctx.problem(
            (*path, "n"),
            f"a Sobol sample needs a power of two (e.g. {lo} or {2 * lo}) to stay balanced",
            n,
        )
        ok = False
    seed = spec.get("seed", root_seed)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        ctx.problem((*path, "seed"), "must be an integer >= 0", seed)
        ok = False
    return kind, n, seed, ok


def _sampler_dim(ctx: Context, p: KeyPath, key: Any, b: Any) -> tuple | None:
    """Check one ``bounds`` entry: (key, lo, hi, unit, log, ints, path), or None after a problem."""
    if not check_key(ctx, p, key):
        return None
    log = isinstance(b, list) and len(b) == 3 and b[2] == "log"
    if not (isinstance(b, list) and (len(b) == 2 or log)):
        ctx.problem(p, "expected [lo, hi] or [lo, hi, log]", b)
        return None
    if bare_angle(ctx, p, str(key), b[:2]):
        return None
    r = parse_bounds(ctx, p, b[:2], "[lo, hi]")
    if r is None:
        return None
    (lo, hi), unit = r
    if not lo < hi:
        ctx.problem(p, "needs lo < hi", b)
        return None
    if log and not lo > 0:
        ctx.problem(p, "log bounds must be > 0", b)
        return None
    ints = unit is None and all(isinstance(x, int) and not isinstance(x, bool) for x in b[:2])
    return (key, lo, hi, unit, log, ints, p)


def _sampled_axis(dim: tuple, x: np.ndarray, n: int) -> Axis:
    """The axis of one sampled key: unit-cube coordinates ``x`` mapped onto its bounds."""
    key, lo, hi, unit, log, ints, p = dim
    if ints:
        if log:
            v = np.floor(np.exp(np.log(lo) + x * (np.log(hi + 1) - np.log(lo))))
        else:
            v = np.floor(lo + x * (hi - lo + 1))
        vals = [int(min(max(t, lo), hi)) for t in v]
    else:
        v = np.exp(np.log(lo) + x * (np.log(hi) - np.log(lo))) if log else lo + x * (hi - lo)
        vals = [with_unit(float(t), unit) for t in v]
    ends = (int(lo), int(hi)) if ints else (with_unit(lo, unit), with_unit(hi, unit))
    return Axis(key, vals, [p] * n, p, ends)


def sample_unit_cube(kind: str, d: int, n: int, seed: int) -> np.ndarray:
    """``n`` points in ``[0, 1)^d``: Latin hypercube (numpy) or scrambled Sobol
    (``scipy.stats.qmc``).

    Parameters
    ----------
    kind
        ``"lhs"`` or ``"sobol"`` (``n`` a power of two).
    d, n
        Dimension and number of points.
    seed
        Seed of the randomisation (the same seed gives the same sample).

    Returns
    -------
    numpy.ndarray
        Shape ``(n, d)``.
    """
    rng = np.random.default_rng(seed)
    if kind == "sobol":
        from scipy.stats import qmc  # slow to import: only where a Sobol sample is asked for

        return qmc.Sobol(d, scramble=True, rng=rng).random_base2(int(n).bit_length() - 1)
    # Latin hypercube (McKay, Beckman & Conover 1979): in each dimension the n strata
    # [k/n, (k+1)/n) are visited once, in a random order, at a uniform random place.
    strata = np.argsort(rng.random((d, n)), axis=1).T
    return (strata + rng.random((n, d))) / n

"""Design grammar of a study: which values each swept job key takes, and their combinations.

A study's ``design`` is a mapping of *blocks*; the design points are the Cartesian product of
the blocks, the first block varying slowest::

    design:
      product:                                  # every combination of its axes
        geometry.pores.porosity: {linspace: [0.30, 0.85, 12]}
        solver.radiation.enabled: {values: [true, false]}
      zip:                                      # coupled axes of equal length (one tuple each)
        geometry.pores.size_distribution.diameter: {values: [50 um, 100 um]}
        solver.resolution: {values: [5 um, 10 um]}
      sampler:                                  # a space-filling sample of a box
        kind: lhs                               # lhs | sobol (n a power of two)
        n: 16
        seed: 3                                 # default: the study's root seed
        bounds: {geometry.pores.expansion: [1.0, 1.4], geometry.pores.asphericity: [1, 3, log]}

An *axis* is one of ``{values: [...]}``, ``{linspace: [start, stop, n]}``,
``{logspace: [start, stop, n]}`` (geometric, bounds > 0) or ``{range: [start, stop, step]}``
(``stop`` included when hit). Bounds may be plain numbers or quantities with one unit,
``{linspace: [20 um, 100 um, 5]}``; generated values then carry that unit. Sampler bounds are
``[lo, hi]`` (uniform), ``[lo, hi, log]`` (log-uniform, bounds > 0); integer bounds give
integer samples (uniform over ``lo..hi``).

Only the grammar lives here: the values are checked against the job schema by
:mod:`optiporous.study.jobs`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from optiporous.config.load import Context, KeyPath, Parser, unknown_key_rule
from optiporous.study.axes import AXIS_KINDS, Axis, check_key, parse_axes, parse_bounds, with_unit

__all__ = [
    "AXIS_KINDS",
    "BLOCKS",
    "Axis",
    "DesignSpace",
    "design",
    "expand_product",
    "get_dotted",
    "parse_design",
    "set_dotted",
    "with_dotted",
]

BLOCKS = ("product", "zip", "sampler")
SAMPLERS = ("lhs", "sobol")
_SAMPLER_KEYS = ("kind", "n", "seed", "bounds")


@dataclass
class DesignSpace:
    """Design points: ``points[i][j]`` is the value of ``keys[j]`` at point ``i``.

    Attributes
    ----------
    keys
        Dotted job keys in the order of the study file.
    axes
        One :class:`Axis` per key (its distinct values are what the job schema checks).
    points
        Index tuples into each axis' values, one tuple per design point.
    """

    keys: list[str] = field(default_factory=list)
    axes: list[Axis] = field(default_factory=list)
    points: list[tuple[int, ...]] = field(default_factory=lambda: [()])

    def __len__(self) -> int:
        return len(self.points)

    def values(self, i: int) -> tuple[Any, ...]:
        """Raw values of design point ``i`` (in the order of :attr:`keys`)."""
        return tuple(a.values[j] for a, j in zip(self.axes, self.points[i]))


# ---------------------------------------------------------------- blocks
def _zip(ctx: Context, path: KeyPath, block: Any) -> tuple[list[Axis], list[tuple]] | None:
    axes = parse_axes(ctx, path, block, "coupled lists of equal length")
    if not axes:
        return None
    n = {len(a.values) for a in axes}
    if len(n) > 1:
        lengths = ", ".join(f"{a.key}: {len(a.values)}" for a in axes)
        ctx.problem(
            path,
            f"zip needs axes of equal length ({lengths}); use product for every combination",
            {a.key: len(a.values) for a in axes},
        )
        return None
    m = n.pop()
    listed = [a for a in axes if a.ends is None]
    for a in listed:
        a.partners = tuple(b for b in listed if b is not a)
    return axes, [(i,) * len(axes) for i in range(m)]


def _sampler(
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
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        ctx.problem((*path, "n"), "the number of samples must be an integer >= 1", n)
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


def parse_design(ctx: Context, path: KeyPath, design: Any, root_seed: int = 0) -> DesignSpace:
    """Parse a study's ``design`` mapping into a :class:`DesignSpace`.

    Parameters
    ----------
    ctx
        Collects the problems (file:line, dotted key, rule, value).
    path
        Key path of ``design`` in the document, usually ``("design",)``.
    design
        The mapping as read (``None`` or ``{}``: one design point, the base itself).
    root_seed
        Default seed of a sampler.

    Returns
    -------
    DesignSpace
        Empty (one point, no keys) where the design has problems.
    """
    if design is None or design == {}:
        return DesignSpace()
    if not isinstance(design, dict):
        ctx.problem(path, f"expected a mapping with blocks {', '.join(BLOCKS)}", design)
        return DesignSpace()
    blocks: list[tuple[list[Axis], list[tuple]]] = []
    for name, block in design.items():
        p = (*path, name)
        if name not in BLOCKS:
            ctx.problem(p, unknown_key_rule(name, BLOCKS), name, key=True)
            continue
        if name == "product":
            axes = parse_axes(ctx, p, block, "every combination")
            if axes:
                idx = itertools.product(*(range(len(a.values)) for a in axes))
                blocks.append((axes, list(idx)))
        elif name == "zip":
            got = _zip(ctx, p, block)
            if got:
                blocks.append(got)
        else:
            got = _sampler(ctx, p, block, root_seed)
            if got:
                blocks.append(got)
    space = DesignSpace(keys=[], axes=[], points=[()])
    seen: dict[str, KeyPath] = {}
    for axes, _ in blocks:
        for a in axes:
            for other, where in seen.items():
                if a.key == other or a.key.startswith(other + ".") or other.startswith(a.key + "."):
                    ctx.problem(
                        a.at,
                        f"overlaps the design key {other} (line "
                        f"{ctx.line_of(where, key=True)}; each job key may be set by "
                        "one axis only)",
                        a.key,
                        key=True,
                    )
            seen[a.key] = a.at
            space.keys.append(a.key)
            space.axes.append(a)
    n = math.prod(len(pts) for _, pts in blocks) if blocks else 1
    if n > 5_000_000:
        ctx.problem(path, f"the design has {n:,} points (at most 5,000,000)", n)
        return DesignSpace()
    space.points = [
        tuple(itertools.chain.from_iterable(combo))
        for combo in itertools.product(*(pts for _, pts in blocks))
    ]
    return space


def design(root_seed: int = 0) -> Parser:
    """:func:`parse_design` as a field parser (for the study file's ``design`` key).

    Parameters
    ----------
    root_seed
        Seed of a sampler that gives none (the study's root seed).

    Returns
    -------
    Parser
        Gives the :class:`DesignSpace` (empty where the design has problems; the problems go
        to the context, so the study's other keys are still checked against it).
    """

    def parse(ctx: Context, path: KeyPath, value: Any) -> DesignSpace:
        return parse_design(ctx, path, value, root_seed=root_seed)

    return parse


def expand_product(ctx: Context, path: KeyPath, product: Any) -> tuple[list[str], list[tuple]]:
    """Dotted keys and the list of their value combinations of one ``product`` block.

    Kept for callers of the first runner; :func:`parse_design` handles whole designs.
    """
    axes = parse_axes(ctx, path, product, "every combination") or []
    return ([a.key for a in axes], list(itertools.product(*(a.values for a in axes))))


# ---------------------------------------------------------------- dotted keys
def set_dotted(data: dict, key: str, value: Any) -> None:
    """``data["a"]["b"]["c"] = value`` for ``key = "a.b.c"`` (creating mappings in place)."""
    parts = key.split(".")
    for p in parts[:-1]:
        nxt = data.get(p)
        if not isinstance(nxt, dict):
            nxt = {}
            data[p] = nxt
        data = nxt
    data[parts[-1]] = value


def with_dotted(data: dict, key: str, value: Any) -> dict:
    """A copy of ``data`` with ``key`` set; only the mappings along the key are copied."""
    parts = key.split(".")
    top = dict(data)
    cur = top
    for p in parts[:-1]:
        nxt = cur.get(p)
        nxt = dict(nxt) if isinstance(nxt, dict) else {}
        cur[p] = nxt
        cur = nxt
    cur[parts[-1]] = value
    return top


_ABSENT = object()


def get_dotted(data: Any, key: str, default: Any = _ABSENT) -> Any:
    """``data["a"]["b"]["c"]`` for ``key = "a.b.c"``; ``default`` (or KeyError) if absent."""
    cur = data
    for p in key.split("."):
        if not isinstance(cur, dict) or p not in cur:
            if default is _ABSENT:
                raise KeyError(key)
            return default
        cur = cur[p]
    return cur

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
:mod:`optiporous.study.jobs`. One axis (its kinds, numbers with units) is parsed by
:mod:`optiporous.study.axes`, the ``sampler`` block drawn by :mod:`optiporous.study.samplers`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

from optiporous.config.load import Context, KeyPath, Parser, unknown_key_rule
from optiporous.study.axes import AXIS_KINDS, Axis, parse_axes
from optiporous.study.samplers import SAMPLERS, parse_sampler, sample_unit_cube

__all__ = [
    "AXIS_KINDS",
    "BLOCKS",
    "SAMPLERS",
    "Axis",
    "DesignSpace",
    "design",
    "expand_product",
    "get_dotted",
    "parse_design",
    "sample_unit_cube",
    "set_dotted",
    "with_dotted",
]

BLOCKS = ("product", "zip", "sampler")
#: Most design points a study may have (before replicates).
MAX_POINTS = 5_000_000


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
            size = math.prod(len(a.values) for a in axes) if axes else 0
            if size > MAX_POINTS:  # refused before the combinations are listed
                ctx.problem(p, f"the product has {size:,} points (at most {MAX_POINTS:,})", size)
            elif axes:
                idx = itertools.product(*(range(len(a.values)) for a in axes))
                blocks.append((axes, list(idx)))
        elif name == "zip":
            got = _zip(ctx, p, block)
            if got:
                blocks.append(got)
        else:
            got = parse_sampler(ctx, p, block, root_seed)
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
    if n > MAX_POINTS:
        ctx.problem(path, f"the design has {n:,} points (at most {MAX_POINTS:,})", n)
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

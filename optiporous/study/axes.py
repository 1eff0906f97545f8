"""One axis of a study design: a dotted job key and the values it takes.

An axis is written ``{values: [...]}``, ``{linspace: [start, stop, n]}``,
``{logspace: [start, stop, n]}`` or ``{range: [start, stop, step]}`` (see
:mod:`optiporous.study.space` for the whole design grammar). This module holds the
:class:`Axis` record, the parsing of those four kinds, the numbers-with-units of their bounds
(shared with the samplers of :mod:`optiporous.study.samplers`) and the check of a design key.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from optiporous.config.fields import ANGLE_RULE
from optiporous.config.job import JOB
from optiporous.config.load import Context, KeyPath
from optiporous.config.reference import key_dimension
from optiporous.config.units import is_number

__all__ = [
    "AXIS_KINDS",
    "Axis",
    "check_key",
    "parse_axes",
    "parse_bounds",
    "with_unit",
]

AXIS_KINDS = ("values", "linspace", "logspace", "range")
#: Most values one generated axis (linspace, logspace, range, sampler) may have.
MAX_AXIS_VALUES = 1_000_000
_QUANTITY = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(\S.*?)?\s*$")


@dataclass
class Axis:
    """The values of one dotted job key, with where each was written.

    Attributes
    ----------
    key
        Dotted job key, e.g. ``"geometry.pores.porosity"``.
    values
        Raw values as a job config would hold them (numbers, strings with units, mappings).
    paths
        Key path in the study document of each value (for file:line messages).
    at
        Key path of the key itself.
    ends
        For a generated axis (linspace, logspace, range, sampler), its first and last value
        or its bounds ``(lo, hi)`` as job values: the job schema checks these on their own
        and every design point as a whole, not every value on its own.
    partners
        For a listed axis of a ``zip``: the other listed axes of that zip, whose value of the
        same index goes with each of this axis' values (coupled keys such as ``T_hot`` and
        ``T_cold`` are checked together, not each against the base).
    """

    key: str
    values: list[Any]
    paths: list[KeyPath]
    at: KeyPath = ()
    ends: tuple[Any, Any] | None = None
    partners: tuple[Axis, ...] = ()


# ---------------------------------------------------------------- numbers with units
def _number_unit(x: Any) -> tuple[float, str | None] | None:
    """``2`` -> ``(2.0, None)``, ``"20 um"`` -> ``(20.0, "um")``; None if neither."""
    if isinstance(x, (int, float)) and not isinstance(x, bool):
        return float(x), None
    if isinstance(x, str):
        m = _QUANTITY.match(x)
        if m:
            return float(m.group(1)), m.group(2)
    return None


def parse_bounds(
    ctx: Context, path: KeyPath, items: list[Any], what: str
) -> tuple[list[float], str | None] | None:
    parsed = [_number_unit(x) for x in items]
    if any(p is None for p in parsed):
        ctx.problem(
            path, f"expected {what} (numbers, or quantities with one unit such as '20 um')", items
        )
        return None
    units = {u for _, u in parsed}
    if len(units) > 1:
        ctx.problem(path, "the bounds must share one unit (or all be plain numbers)", items)
        return None
    return [v for v, _ in parsed], units.pop()


def with_unit(x: float, unit: str | None) -> Any:
    return x if unit is None else f"{x!r} {unit}"


def _tidy(x: float) -> float:
    """``0.30000000000000004`` -> ``0.3``: generated grid values as a user would write them
    (12 significant digits), so that equal jobs of different studies share one id."""
    return float(f"{float(x):.12g}")


def _bare(key: str, value: Any) -> Iterator[Any]:
    """The bare nonzero numbers at angle keys in ``value`` of the dotted ``key``, nested
    mappings included (``orientation: {polar: 0.5}``)."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _bare(f"{key}.{k}", v)
    elif is_number(value) and value != 0 and key_dimension(JOB, key) == "angle":
        yield value


def bare_angle(ctx: Context, path: KeyPath, key: str, items: list[Any]) -> bool:
    """Report (and return True for) a bare nonzero number among the values of an angle key
    (or nested in a mapping value): written in a file, an angle needs its unit (a bare number
    would be radians)."""
    bad = [b for x in items for b in _bare(key, x)]
    if bad:
        ctx.problem(path, ANGLE_RULE, bad[0])
    return bool(bad)


# ---------------------------------------------------------------- axes
def _axis(ctx: Context, path: KeyPath, key: str, spec: Any) -> Axis | None:
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in AXIS_KINDS:
        ctx.problem(
            path,
            f"expected one of {{{', '.join(AXIS_KINDS)}: ...}} (e.g. "
            "{values: [0.5, 0.6]} or {linspace: [0.3, 0.8, 6]})",
            spec,
        )
        return None
    kind, arg = next(iter(spec.items()))
    p = (*path, kind)
    if kind == "values":
        if not isinstance(arg, list) or not arg:
            ctx.problem(p, "expected a non-empty list of values", arg)
            return None
        if bare_angle(ctx, p, key, arg):
            return None
        return Axis(key, list(arg), [(*p, i) for i in range(len(arg))], path)
    third = "count" if kind in ("linspace", "logspace") else "step"
    if not (isinstance(arg, list) and len(arg) == 3):
        ctx.problem(p, f"expected three numbers [start, stop, {third}]", arg)
        return None
    if bare_angle(ctx, p, key, arg[:2]):
        return None
    b = parse_bounds(ctx, p, arg[:2], "start and stop")
    if b is None:
        return None
    (a, z), unit = b
    c = arg[2]
    if kind in ("linspace", "logspace"):
        if isinstance(c, bool) or not isinstance(c, int) or not 1 <= c <= MAX_AXIS_VALUES:
            ctx.problem(
                p, f"the count (third number) must be an integer in [1, {MAX_AXIS_VALUES:,}]", c
            )
            return None
        if kind == "logspace":
            if not (a > 0 and z > 0):
                ctx.problem(
                    p,
                    "logspace bounds must be > 0 (a geometric sequence; use "
                    "linspace to include 0 or negative values)",
                    arg,
                )
                return None
            xs = np.geomspace(a, z, c)
        else:
            xs = np.linspace(a, z, c)
        vals = [with_unit(_tidy(x), unit) for x in xs]
        return Axis(key, vals, [p] * len(vals), path, (vals[0], vals[-1]))
    s = _number_unit(c)
    if s is None or s[1] not in (None, unit) or not s[0] > 0 or not z >= a:
        ctx.problem(
            p,
            "range needs [start, stop, step] with start <= stop and step > 0 "
            "(in the unit of start and stop)",
            arg,
        )
        return None
    step = s[0]
    n = int(math.floor((z - a) / step + 1e-9)) + 1
    if n > MAX_AXIS_VALUES:
        ctx.problem(
            p, f"range gives {n:,} values (at most {MAX_AXIS_VALUES:,}); use a larger step", arg
        )
        return None
    if all(isinstance(x, int) and not isinstance(x, bool) for x in arg):
        vals: list[Any] = [arg[0] + k * arg[2] for k in range(n)]  # integers stay integers
    else:
        vals = [with_unit(_tidy(a + k * step), unit) for k in range(n)]
    return Axis(key, vals, [p] * len(vals), path, (vals[0], vals[-1]))


def parse_axes(ctx: Context, path: KeyPath, block: Any, what: str) -> list[Axis] | None:
    if not isinstance(block, dict) or not block:
        ctx.problem(path, f"expected a mapping of dotted job keys to value specs ({what})", block)
        return None
    out = []
    for k, spec in block.items():
        if not check_key(ctx, (*path, k), k):
            continue
        a = _axis(ctx, (*path, k), k, spec)
        if a is not None:
            out.append(a)
    return out


def check_key(ctx: Context, path: KeyPath, key: Any) -> bool:
    if not isinstance(key, str) or not key or any(not p for p in key.split(".")):
        ctx.problem(
            path,
            "a design key must be a dotted job key such as geometry.pores.porosity",
            key,
            key=True,
        )
        return False
    if key == "geometry.seed":
        ctx.problem(
            path,
            "the job seed is derived from the study's `seed` for each replicate; "
            "set `seed` and `replicates` instead of sweeping geometry.seed",
            key,
            key=True,
        )
        return False
    return True

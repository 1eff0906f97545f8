"""Design grammar (first part): ``product`` of dotted job keys with ``values``, ``linspace``,
``logspace`` or ``range``; every combination is one design point."""
from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from optiporous.config.load import Context

KINDS = ("values", "linspace", "logspace", "range")


def _axis(ctx: Context, path, spec: Any) -> list | None:
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in KINDS:
        ctx.problem(path, f"expected one of {{{', '.join(KINDS)}: ...}}", spec)
        return None
    kind, arg = next(iter(spec.items()))
    p = (*path, kind)
    if kind == "values":
        if not isinstance(arg, list) or not arg:
            ctx.problem(p, "expected a non-empty list", arg)
            return None
        return list(arg)
    if not (isinstance(arg, list) and len(arg) == 3 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in arg)):
        ctx.problem(p, "expected three numbers [start, stop, count or step]", arg)
        return None
    a, b, c = arg
    if kind in ("linspace", "logspace"):
        if not (isinstance(c, int) and c >= 1):
            ctx.problem(p, "the count must be an integer >= 1", c)
            return None
        if kind == "logspace":
            if a <= 0 or b <= 0:
                ctx.problem(p, "logspace bounds must be > 0", arg)
                return None
            return [float(x) for x in np.geomspace(a, b, c)]
        return [float(x) for x in np.linspace(a, b, c)]
    if c <= 0 or b < a:  # range
        ctx.problem(p, "range needs start <= stop and step > 0", arg)
        return None
    n = int(np.floor((b - a) / c + 1e-9)) + 1
    return [a + k * c for k in range(n)]


def expand_product(ctx: Context, path, product: Any) -> tuple[list[str], list[tuple]]:
    """Dotted keys and the list of their value combinations (problems go to ``ctx``)."""
    if not isinstance(product, dict) or not product:
        ctx.problem(path, "expected a mapping of dotted job keys to value specs", product)
        return [], []
    keys, axes = [], []
    for k, spec in product.items():
        vals = _axis(ctx, (*path, k), spec)
        if vals is not None:
            keys.append(str(k))
            axes.append(vals)
    return keys, list(itertools.product(*axes))


def set_dotted(data: dict, key: str, value: Any) -> None:
    """``data["a"]["b"]["c"] = value`` for ``key = "a.b.c"`` (creating mappings)."""
    parts = key.split(".")
    for p in parts[:-1]:
        nxt = data.get(p)
        if not isinstance(nxt, dict):
            nxt = {} if nxt is None or isinstance(nxt, str) else nxt
            data[p] = nxt
        data = nxt
    data[parts[-1]] = value

"""Reusable value parsers for :class:`~optiporous.config.load.Section` specs.

Each factory returns a :data:`~optiporous.config.load.Parser`.  Range rules read like
``must satisfy 0 < porosity < 1`` and name the key they apply to.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from optiporous.config.load import (
    FAILED,
    MISSING,
    Context,
    Invalid,
    KeyPath,
    Parser,
    Section,
    Value,
    accepted,
    accepts,
)
from optiporous.config.units import format_quantity, is_number, parse_quantity

__all__ = [
    "boolean",
    "bounds_rule",
    "choice",
    "existing_file",
    "integer",
    "key_name",
    "one_of_names",
    "quantity",
    "section",
    "sequence",
    "tagged",
]


def key_name(path: KeyPath) -> str:
    """The last named key of ``path`` (list indices skipped)."""
    for key in reversed(path):
        if isinstance(key, str):
            return key
    return "value"


def bounds_rule(
    name: str,
    dimension: str,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> str:
    """``must satisfy 0 < name <= 1`` (bounds shown in display units)."""

    def show(x: float) -> str:
        return format_quantity(x, dimension)

    upper = f" < {show(lt)}" if lt is not None else (f" <= {show(le)}" if le is not None else "")
    if gt is not None:
        return (
            f"must satisfy {show(gt)} < {name}{upper}"
            if upper
            else f"must satisfy {name} > {show(gt)}"
        )
    if ge is not None:
        return (
            f"must satisfy {show(ge)} <= {name}{upper}"
            if upper
            else f"must satisfy {name} >= {show(ge)}"
        )
    return f"must satisfy {name}{upper}"


def _in_bounds(
    x: float, gt: float | None, ge: float | None, lt: float | None, le: float | None
) -> bool:
    return not (
        (gt is not None and not x > gt)
        or (ge is not None and not x >= ge)
        or (lt is not None and not x < lt)
        or (le is not None and not x <= le)
    )


#: The rule for an angle written as a bare number in a file.
ANGLE_RULE = "write the angle with its unit, e.g. '45 deg' (a bare number would be SI: radians)"


def quantity(
    dimension: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    rule: str | None = None,
) -> Parser:
    """A number or ``"<value> <unit>"`` of ``dimension``, in SI, within the given bounds.

    Parameters
    ----------
    dimension
        See :func:`~optiporous.config.units.parse_quantity`; ``"dimensionless"`` accepts only
        plain numbers.
    gt, ge, lt, le
        Bounds on the SI value.
    rule
        Rule text for a value out of bounds (default: generated from the bounds).
    """

    def parse(ctx: Context, path: KeyPath, value: Any) -> float:
        if dimension == "angle" and ctx.written and is_number(value) and value != 0:
            raise Invalid(ANGLE_RULE)
        x = parse_quantity(value, dimension)
        if not _in_bounds(x, gt, ge, lt, le):
            raise Invalid(rule or bounds_rule(key_name(path), dimension, gt, ge, lt, le))
        return x

    kind = "number" if dimension == "dimensionless" else dimension
    return accepts(Value(kind, dimension, bounds=(gt, ge, lt, le)))(parse)


def integer(*, ge: int | None = None, le: int | None = None) -> Parser:
    """A whole number (``int``; no floats, strings or booleans) within bounds."""

    def parse(ctx: Context, path: KeyPath, value: Any) -> int:
        if not (is_number(value) and isinstance(value, int)):
            raise Invalid("expected an integer" + (f" >= {ge}" if ge is not None else ""))
        if not _in_bounds(value, None, ge, None, le):
            raise Invalid(bounds_rule(key_name(path), "dimensionless", ge=ge, le=le))
        return int(value)

    return accepts(Value("integer", bounds=(None, ge, None, le)))(parse)


def boolean() -> Parser:
    """``true`` or ``false``."""

    def parse(ctx: Context, path: KeyPath, value: Any) -> bool:
        if not isinstance(value, bool):
            raise Invalid("expected true or false")
        return value

    return accepts(Value("boolean"))(parse)


def choice(*options: str) -> Parser:
    """One of the given names."""

    def parse(ctx: Context, path: KeyPath, value: Any) -> str:
        if not isinstance(value, str) or value not in options:
            raise Invalid(f"must be one of {', '.join(options)}")
        return value

    return accepts(Value("string", choices=options))(parse)


def sequence(
    item: Parser, *, length: int | None = None, min_length: int = 0, what: str = "values"
) -> Parser:
    """A list whose items each pass ``item``; returned as a tuple.

    Parameters
    ----------
    item
        Parser of each item (problems are reported at ``key[i]``).
    length, min_length
        Exact or minimal number of items.
    what
        Words for the items in the rule text, e.g. ``"lengths (x, y, z)"``.
    """

    n = f"{length} " if length is not None else (f"at least {min_length} " if min_length else "")

    def parse(ctx: Context, path: KeyPath, value: Any) -> tuple[Any, ...] | Any:
        if (
            not isinstance(value, list)
            or (length is not None and len(value) != length)
            or len(value) < min_length
        ):
            raise Invalid(f"expected a list of {n}{what}")
        out = [ctx.run(item, (*path, i), v) for i, v in enumerate(value)]
        return FAILED if any(v is FAILED for v in out) else tuple(out)

    of = accepted(item) or Value("value")
    return accepts(
        Value(f"list of {n}{what}", of.dimension, of.bounds, of.allowed, of.choices, each=True)
    )(parse)


def section(spec: Section) -> Parser:
    """A nested mapping parsed with ``spec``."""

    def parse(ctx: Context, path: KeyPath, value: Any) -> Any:
        return ctx.section(path, value, spec)

    return accepts(Value("mapping", section=spec))(parse)


def tagged(variants: dict[str, Section], tag: str = "kind") -> Parser:
    """A mapping whose ``tag`` key selects the spec of the other keys.

    Each variant spec must list ``tag`` itself as a field (usually with ``store=False``).
    """
    kinds = ", ".join(variants)

    def parse(ctx: Context, path: KeyPath, value: Any) -> Any:
        if not isinstance(value, dict):
            raise Invalid(f"expected a mapping with '{tag}' ({kinds}) and its keys")
        if tag not in value:
            ctx.problem((*path, tag), f"required key is missing (one of {kinds})", MISSING)
            return FAILED
        kind = value[tag]
        if not isinstance(kind, str) or kind not in variants:
            ctx.problem((*path, tag), f"unknown {tag} (allowed: {kinds})", kind)
            return FAILED
        return ctx.section(path, value, variants[kind])

    return accepts(Value("mapping", variants=variants, tag=tag))(parse)


def existing_file() -> Parser:
    """A path string, resolved against ``ctx.base_dir``, that names an existing file."""

    def parse(ctx: Context, path: KeyPath, value: Any) -> Path:
        if not isinstance(value, str) or not value.strip():
            raise Invalid("expected a file path")
        p = Path(value).expanduser()
        if not p.is_absolute():
            p = (ctx.base_dir or Path.cwd()) / p
        p = p.resolve()
        if not p.is_file():
            raise Invalid(f"file not found (looked for '{p}')")
        return p

    return accepts(Value("path", allowed="an existing file"))(parse)


def one_of_names(names: Sequence[str]) -> str:
    """``"a, b or c"``."""
    return ", ".join(names[:-1]) + f" or {names[-1]}" if len(names) > 1 else names[0]

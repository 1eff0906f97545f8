"""The spec of ``geometry.pores.size_distribution``: one section per kind, its rules stated
once (the job spec :mod:`.job` tags them by ``kind``)."""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from typing import Any

from optiporous.config import schema as s
from optiporous.config.fields import (
    choice,
    quantity,
    sequence,
)
from optiporous.config.load import (
    FAILED,
    Check,
    Context,
    Field,
    Invalid,
    KeyPath,
    Section,
)
from optiporous.config.units import format_quantity

__all__ = ["SIZE_DISTRIBUTIONS"]


_LENGTH_POS = quantity("length", gt=0.0)
_LENGTH_NONNEG = quantity("length", ge=0.0)


def _m(x: float) -> str:
    return format_quantity(x, "length")


# ---------------------------------------------------------------- size distributions
def _exponential_order(v: dict[str, Any], given: Mapping[str, Any]) -> Iterator[tuple[str, str]]:
    lo, mean, hi = v["min_diameter"], v["mean_diameter"], v["max_diameter"]
    if not lo < hi:
        yield "max_diameter", f"must satisfy min_diameter < max_diameter (min_diameter = {_m(lo)})"
    elif not lo < mean < hi:
        yield (
            "mean_diameter",
            (
                "must satisfy min_diameter < mean_diameter < max_diameter "
                f"({_m(lo)} < mean_diameter < {_m(hi)})"
            ),
        )


def _truncation(central: str) -> Check:
    def rule(v: dict[str, Any], given: Mapping[str, Any]) -> Iterator[tuple[str, str]]:
        lo, mid, hi = v["min_diameter"], v[central], v["max_diameter"]
        if lo is not None and hi is not None and not lo < hi:
            yield (
                "max_diameter",
                f"must satisfy min_diameter < max_diameter (min_diameter = {_m(lo)})",
            )
            return
        if lo is not None and not lo < mid:
            yield "min_diameter", f"must satisfy min_diameter < {central} ({central} = {_m(mid)})"
        if hi is not None and not mid < hi:
            yield "max_diameter", f"must satisfy {central} < max_diameter ({central} = {_m(mid)})"

    return Check((central, "min_diameter", "max_diameter"), rule)


def _increasing_lengths(ctx: Context, path: KeyPath, value: Any) -> Any:
    out = sequence(_LENGTH_POS, min_length=1, what="lengths")(ctx, path, value)
    if out is FAILED:
        return FAILED
    bad = [i for i in range(1, len(out)) if not out[i] > out[i - 1]]
    for i in bad:
        ctx.problem(
            (*path, i),
            f"diameters must be strictly increasing (previous = {_m(out[i - 1])})",
            value[i],
        )
    return FAILED if bad else out


def _fractions(ctx: Context, path: KeyPath, value: Any) -> Any:
    out = sequence(
        quantity("dimensionless", ge=0.0, rule="must be >= 0"), min_length=1, what="numbers"
    )(ctx, path, value)
    if out is not FAILED and not math.fsum(out) > 0:
        raise Invalid("must have a positive sum")
    return out


def _table_lengths(v: dict[str, Any], given: Mapping[str, Any]) -> Iterator[tuple[str, str]]:
    if len(v["volume_fractions"]) != len(v["diameters"]):
        yield "volume_fractions", f"must have as many entries as diameters ({len(v['diameters'])})"


_KIND = Field("kind", lambda ctx, path, value: value, required=True, store=False)
_BASIS = Field("basis", choice(*s.BASES))
_TRUNC = (
    Field("min_diameter", _LENGTH_NONNEG, nullable=True),
    Field("max_diameter", _LENGTH_POS, nullable=True),
)

SIZE_DISTRIBUTIONS: dict[str, Section] = {
    "exponential": Section(
        s.ExponentialPSD,
        (
            _KIND,
            Field("mean_diameter", _LENGTH_POS, required=True),
            Field("min_diameter", _LENGTH_POS, required=True),
            Field("max_diameter", _LENGTH_POS, required=True),
            _BASIS,
        ),
        checks=(Check(("mean_diameter", "min_diameter", "max_diameter"), _exponential_order),),
    ),
    "lognormal": Section(
        s.LognormalPSD,
        (
            _KIND,
            Field("median_diameter", _LENGTH_POS, required=True),
            Field("sigma", quantity("dimensionless", gt=0.0), required=True),
            *_TRUNC,
            _BASIS,
        ),
        checks=(_truncation("median_diameter"),),
    ),
    "normal": Section(
        s.NormalPSD,
        (
            _KIND,
            Field("mean_diameter", _LENGTH_POS, required=True),
            Field("std_diameter", _LENGTH_POS, required=True),
            *_TRUNC,
            _BASIS,
        ),
        checks=(_truncation("mean_diameter"),),
    ),
    "monodisperse": Section(
        s.MonodispersePSD, (_KIND, Field("diameter", _LENGTH_POS, required=True))
    ),
    "table": Section(
        s.TablePSD,
        (
            _KIND,
            Field("diameters", _increasing_lengths, required=True),
            Field("volume_fractions", _fractions, required=True),
        ),
        checks=(Check(("diameters", "volume_fractions"), _table_lengths),),
    ),
}

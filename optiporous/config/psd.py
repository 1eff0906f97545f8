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
    Value,
    accepts,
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

    doc = f"`min_diameter` < `{central}` < `max_diameter`, each bound where it is given."
    return Check((central, "min_diameter", "max_diameter"), rule, doc)


@accepts(
    Value("list of lengths", "length", (0.0, None, None, None), "strictly increasing", each=True)
)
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


@accepts(
    Value("list of numbers", bounds=(None, 0.0, None, None), allowed="a positive sum", each=True)
)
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


_KIND = Field(
    "kind",
    lambda ctx, path, value: value,
    required=True,
    store=False,
    doc="The family of the distribution, which selects its keys.",
)
_BASIS = Field(
    "basis",
    choice(*s.BASES),
    doc="What the density counts: the `number` of pores per diameter, or the pore `volume` "
    "per diameter (number density then f_V(d)/d^3).",
)
_TRUNC = (
    Field(
        "min_diameter",
        _LENGTH_NONNEG,
        nullable=True,
        doc="Lower truncation of the diameters; `null`: none (d > 0).",
    ),
    Field(
        "max_diameter",
        _LENGTH_POS,
        nullable=True,
        doc="Upper truncation of the diameters; `null`: none.",
    ),
)

SIZE_DISTRIBUTIONS: dict[str, Section] = {
    "exponential": Section(
        s.ExponentialPSD,
        (
            _KIND,
            Field(
                "mean_diameter",
                _LENGTH_POS,
                required=True,
                doc="Mean diameter of the truncated distribution (its scale is solved for it).",
            ),
            Field("min_diameter", _LENGTH_POS, required=True, doc="Smallest diameter."),
            Field("max_diameter", _LENGTH_POS, required=True, doc="Largest diameter."),
            _BASIS,
        ),
        checks=(
            Check(
                ("mean_diameter", "min_diameter", "max_diameter"),
                _exponential_order,
                doc="`min_diameter` < `mean_diameter` < `max_diameter`.",
            ),
        ),
        doc="Density proportional to exp(-d/beta) on [min_diameter, max_diameter], beta such "
        "that the mean is `mean_diameter`.",
    ),
    "lognormal": Section(
        s.LognormalPSD,
        (
            _KIND,
            Field(
                "median_diameter",
                _LENGTH_POS,
                required=True,
                doc="Median diameter exp(mu) of the untruncated distribution.",
            ),
            Field(
                "sigma",
                quantity("dimensionless", gt=0.0),
                required=True,
                doc="Standard deviation of ln d.",
            ),
            *_TRUNC,
            _BASIS,
        ),
        checks=(_truncation("median_diameter"),),
        doc="ln d normally distributed around ln `median_diameter`, optionally truncated.",
    ),
    "normal": Section(
        s.NormalPSD,
        (
            _KIND,
            Field(
                "mean_diameter",
                _LENGTH_POS,
                required=True,
                doc="Mean of the untruncated normal distribution.",
            ),
            Field(
                "std_diameter",
                _LENGTH_POS,
                required=True,
                doc="Standard deviation of the untruncated normal distribution.",
            ),
            *_TRUNC,
            _BASIS,
        ),
        checks=(_truncation("mean_diameter"),),
        doc="A normal distribution truncated to d > 0 (and to [min_diameter, max_diameter]).",
    ),
    "monodisperse": Section(
        s.MonodispersePSD,
        (_KIND, Field("diameter", _LENGTH_POS, required=True, doc="The diameter of every pore.")),
        doc="All pores of one diameter.",
    ),
    "table": Section(
        s.TablePSD,
        (
            _KIND,
            Field(
                "diameters",
                _increasing_lengths,
                required=True,
                doc="The discrete pore diameters.",
            ),
            Field(
                "volume_fractions",
                _fractions,
                required=True,
                doc="Pore volume fraction of each diameter (normalised to sum 1), e.g. from CT.",
            ),
        ),
        checks=(
            Check(
                ("diameters", "volume_fractions"),
                _table_lengths,
                doc="As many `volume_fractions` as `diameters`.",
            ),
        ),
        doc="Discrete diameters with their pore volume fractions.",
    ),
}

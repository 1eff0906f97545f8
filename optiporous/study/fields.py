"""The plain field parsers of a study file (numbers, names, ``on_error``, ``keep``)."""

from __future__ import annotations

from typing import Any

from optiporous.config.load import Context, Invalid, KeyPath, Parser, Value, accepts

__all__ = ["KEEP", "ON_ERROR", "parse_keep", "parse_on_error", "text", "whole"]

#: What a study job may keep besides its config and result (``keep``): the files of each.
KEEP = {
    "geometry": ("pores.csv", "metrics.json"),
    "pictures": ("slices.png", "mesh.png", "temperature.png"),
    "fields": ("fields.vti",),
}
ON_ERROR = ("continue", "stop")


def whole(ge: int, rule: str, default: int | None) -> Parser:
    """A whole number >= ``ge`` (no bools); ``null`` gives ``default``."""

    def parse(ctx: Context, path: KeyPath, value: Any) -> int | None:
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, int) or value < ge:
            raise Invalid(rule)
        return value

    return accepts(Value("integer", bounds=(None, ge, None, None)))(parse)


def text(rule: str, kind: str = "string") -> Parser:
    """A non-empty string (``kind``: what it is, for the reference)."""

    def parse(ctx: Context, path: KeyPath, value: Any) -> str:
        if not isinstance(value, str) or not value.strip():
            raise Invalid(rule)
        return value

    return accepts(Value(kind, allowed="not empty"))(parse)


@accepts(Value("list of strings", choices=tuple(KEEP)))
def parse_keep(ctx: Context, path: KeyPath, value: Any) -> tuple[str, ...]:
    if not (isinstance(value, list) and all(isinstance(v, str) and v in KEEP for v in value)):
        raise Invalid(f"must be a list of {', '.join(KEEP)} (e.g. [pictures, fields])")
    return tuple(dict.fromkeys(value))


@accepts(Value("string", choices=ON_ERROR))
def parse_on_error(ctx: Context, path: KeyPath, value: Any) -> str:
    if not isinstance(value, str) or value not in ON_ERROR:
        raise Invalid(
            "must be continue (record the failure, run the other jobs) or stop "
            "(cancel the pending jobs)"
        )
    return value

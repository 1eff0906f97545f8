"""The configuration reference: Markdown generated from the declarative specs.

``optiporous config --reference > docs/config.md`` writes it, and a test fails when the
committed file differs.  Every key, its type, unit, default, allowed values and meaning come
from the spec objects: the :class:`~optiporous.config.load.Section` trees and the ``doc`` of
their fields and checks, the :class:`~optiporous.config.load.Value` that each parser declares,
and the defaults of the dataclasses the sections build.  So the reference states what the
loaders check, and cannot drift from it.

The job config's spec is in this layer; the study file's, the ``optimize`` block's and the
image config's live in higher layers, which config does not import: each of them is a
:class:`ConfigKind` next to its spec, and the command line hands them all to
:func:`reference_markdown`.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from optiporous.config.fields import bounds_rule
from optiporous.config.job import JOB
from optiporous.config.load import Field, Section, Value, accepted
from optiporous.config.units import DIMENSIONS, format_quantity, parse_quantity, unit_info

__all__ = ["JOB_REFERENCE", "ConfigKind", "reference_markdown"]

#: The command that writes the reference.
COMMAND = "optiporous config --reference > docs/config.md"


@dataclass(frozen=True)
class ConfigKind:
    """One kind of config file (or block of one) in the reference.

    Parameters
    ----------
    title
        Its heading.
    section
        The spec of its top level; its ``doc`` (which commands read it) goes under the heading.
    prefix
        Where the block sits in its file (``("optimize",)`` for a study's ``optimize`` block).
    """

    title: str
    section: Section
    prefix: tuple[str, ...] = ()


JOB_REFERENCE = ConfigKind("Job config", JOB)


def reference_markdown(kinds: Sequence[ConfigKind] = (JOB_REFERENCE,)) -> str:
    """The Markdown reference of ``kinds``: a header on units and paths, then one section
    per kind with one table per mapping (every key, its type, unit, default, allowed values
    and meaning) and the rules across its keys.

    A mapping met again with the same defaults (the image config's ``solver``) is not
    repeated: its row points to the first table of its keys.
    """
    writer = _Writer()
    for kind in kinds:
        writer.lines += ["", f"## {kind.title}"]
        if kind.section.doc:
            writer.lines += ["", kind.section.doc]
        spec = dataclasses.replace(kind.section, doc="")  # said under the heading
        writer.mapping(kind.title, kind.prefix, spec, _defaults(spec, None))
    return "\n".join([*_header(), *writer.lines]) + "\n"


def _header() -> list[str]:
    """Title, provenance, and how units, defaults and relative paths read."""
    dims = ", ".join(
        f"{d} in {unit_info(d)[0]} ({unit_info(d)[1]})" for d in DIMENSIONS if d != "dimensionless"
    )
    hot = format_quantity(parse_quantity("15 degC", "temperature"), "temperature")
    return [
        "# Configuration reference",
        "",
        f"Generated from the declarative specs by `{COMMAND}`; do not edit it by hand "
        "(`tests/config/test_reference.py` fails when it is stale).",
        "",
        "Every key of every config file: its type, unit, default, allowed values and meaning. "
        "Unknown and duplicate keys, wrong types, wrong units and values out of range are "
        "errors; the loaders report every problem at once as "
        "`file:line: dotted.key: rule, but got value` (exit code 2). *required*: the key must "
        "be given; `null` is accepted where the type says *or `null`*; a default of — means "
        "none (the meaning says what leaving the key out does).",
        "",
        f"**Units.** A bare number is in SI units: {dims}. A quantity may also be written as a "
        f"string with a unit, e.g. `75 um`, `45 deg`, `15 degC` (= {hot}) or `26.2 mW/m/K` "
        "(the space is optional, `µm` is `um`). Keys of type *number* take plain numbers only. "
        "**An angle in a file needs its unit** (`45 deg`; a bare number other than 0 is "
        "refused, as it would silently be radians); the stored configs of jobs (a `.json` "
        "config, as `jobs/<id>/config.json`, which `solve` reads) and dicts built in Python "
        "hold SI numbers (radians). Ranges and defaults are shown in SI units, "
        "angles in degrees; the tables, `plan` and the progress lines show angles in degrees "
        "(a table column `<key>_deg`).",
        "",
        "**Relative paths.** `geometry.pores_file` is relative to the folder of the file it is "
        "written in (the job config, or the study file for a study's `base`); `image.path` is "
        "relative to the folder of the image config; a study's `output` is relative to the "
        "working directory `optiporous` runs in, not to the study file; `mesh.export` is "
        "relative to the output folder `--out`. Configs built from Python dicts "
        "(`job_config_from_dict`, `image_config_from_dict`) resolve paths against their "
        "`base_dir` argument, by default the working directory.",
    ]


def _defaults(spec: Section, given: Any) -> dict[str, Any]:
    """The defaults of ``spec``'s keys: the fields of the parent's default object ``given``
    where it is one (``replicate.packing`` has its own), else those of the section's class
    (a dataclass, or the keyword defaults of a function)."""
    if dataclasses.is_dataclass(given) and not isinstance(given, type):
        return {f.name: getattr(given, f.name) for f in dataclasses.fields(given)}
    if dataclasses.is_dataclass(spec.cls):
        return spec.defaults()
    try:
        params = inspect.signature(spec.cls).parameters.values()
    except (TypeError, ValueError):  # a callable without a signature: no defaults known
        return {}
    return {p.name: p.default for p in params if p.default is not inspect.Parameter.empty}


def _show(x: Any, dimension: str) -> str:
    """A value as it would be written in YAML, quantities in display units."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if x is None:
        return "null"
    if isinstance(x, float):
        return format_quantity(x, dimension)
    if isinstance(x, (tuple, list)):
        return "[" + ", ".join(_show(v, dimension) for v in x) + "]"
    return str(x)


def _sentence(text: str) -> str:
    return text[:1].upper() + text[1:] + ("" if text.endswith(".") else ".")


def _cell(text: str) -> str:
    return text.replace("|", "\\|") if text else "—"


def _key(path: Sequence[str]) -> str:
    return ".".join(path)


@dataclass
class _Nested:
    """A mapping below a key: its path, spec, defaults and tag (``(tag, kind)`` of a variant
    of a tagged mapping)."""

    path: tuple[str, ...]
    spec: Section
    defaults: dict[str, Any]
    tag: tuple[str, str] | None = None


@dataclass
class _Writer:
    """The tables so far, and where each mapping was first written (by spec, with defaults)."""

    lines: list[str] = field(default_factory=list)
    seen: dict[int, tuple[str, str, dict[str, Any]]] = field(default_factory=dict)

    def mapping(
        self,
        kind: str,
        path: tuple[str, ...],
        spec: Section,
        defaults: Mapping[str, Any],
        tag: tuple[str, str] | None = None,
    ) -> None:
        """The table of ``spec`` at ``path``, its rules, then the tables below it."""
        title = f"`{_key(path)}`" if path else "Top level"
        self.lines += ["", f"### {title}" + (f" (`{tag[0]}: {tag[1]}`)" if tag else "")]
        if spec.doc:
            self.lines += ["", spec.doc]
        self.lines += [
            "",
            "| Key | Type | Unit | Default | Allowed | Meaning |",
            "|---|---|---|---|---|---|",
        ]
        below: list[_Nested] = []
        for f in spec.fields:
            value = _value_of(f, tag)
            where = self._below(kind, (*path, f.name), f, value, defaults, below)
            self.lines.append(_row((*path, f.name), f, value, defaults, where))
        rules = [
            "exactly one of " + ", ".join(f"`{k}`" for k in group) + " must be given"
            for group in spec.exactly_one
        ] + [c.doc for c in spec.checks if c.doc]
        if rules:
            self.lines += ["", "Rules across keys:", "", *(f"- {_sentence(r)}" for r in rules)]
        for n in below:
            self.mapping(kind, n.path, n.spec, n.defaults, n.tag)

    def _below(
        self,
        kind: str,
        path: tuple[str, ...],
        f: Field,
        value: Value,
        defaults: Mapping[str, Any],
        below: list[_Nested],
    ) -> str:
        """Where the keys of the mapping at ``path`` are listed (queued in ``below`` unless a
        table of the same spec and defaults exists); "" for a value that is no mapping."""
        if value.variants is not None:
            below += [
                _Nested(path, v, _defaults(v, None), (value.tag, name))
                for name, v in value.variants.items()
            ]
            kinds = ", ".join(f"`{name}`" for name in value.variants)
            return f"`{value.tag}`: {kinds}; the keys of each in the tables below"
        if value.section is None:
            return ""
        sub = _defaults(value.section, defaults.get(f.name))
        first = self.seen.get(id(value.section))
        if first is not None and first[2] == sub:
            return f"the keys of `{first[1]}.*` in the {first[0]}"
        self.seen.setdefault(id(value.section), (kind, _key(path), sub))
        below.append(_Nested(path, value.section, sub))
        return f"keys `{_key(path)}.*` below"


def _value_of(f: Field, tag: tuple[str, str] | None) -> Value:
    """What ``f``'s parser accepts (the tag of a variant: its kind)."""
    if tag is not None and f.name == tag[0]:
        return Value("string", choices=(tag[1],))
    return accepted(f.parse) or Value("")


def _row(
    path: tuple[str, ...], f: Field, value: Value, defaults: Mapping[str, Any], where: str
) -> str:
    """One table row: key, type, unit, default, allowed values, meaning."""
    si, listed, example = unit_info(value.dimension)
    unit = f"{si} ({listed}; e.g. `{example}`)" if si else ""
    kind = value.type + (" or `null`" if f.nullable else "")
    cells = [f"`{_key(path)}`", kind, unit, _default(f, value, defaults)]
    return "| " + " | ".join(_cell(c) for c in [*cells, _allowed(f, value, where), f.doc]) + " |"


def _default(f: Field, value: Value, defaults: Mapping[str, Any]) -> str:
    if f.required:
        return "*required*"
    x = defaults.get(f.name)
    if x is None:  # absent, or null: only shown where null may be written
        return "`null`" if f.nullable and f.name in defaults else ""
    if dataclasses.is_dataclass(x):
        return ""  # a mapping: the defaults of its keys are in its table
    return f"`{_show(x, value.dimension)}`"


def _allowed(f: Field, value: Value, where: str) -> str:
    parts = []
    if value.choices:
        parts.append(", ".join(f"`{c}`" for c in value.choices))
    if value.bounds is not None and any(b is not None for b in value.bounds):
        name = "each" if value.each else f.name
        parts.append(
            bounds_rule(name, value.dimension, *value.bounds).removeprefix("must satisfy ")
        )
    if value.allowed:
        parts.append(value.allowed)
    if where:
        parts.append(where)
    return "; ".join(parts)


def key_dimension(spec: Section, key: str) -> str | None:
    """The dimension (:data:`optiporous.config.units.DIMENSIONS`) of the dotted ``key`` of a
    config of ``spec``, e.g. ``"angle"`` for ``geometry.pores.orientation.polar``; None where
    ``spec`` has no such key or its value is no quantity."""
    parts = key.split(".")
    for i, name in enumerate(parts):
        f = next((f for f in spec.fields if f.name == name), None)
        if f is None:
            return None
        value = accepted(f.parse)
        if value is None:
            return None
        if i == len(parts) - 1:
            return value.dimension if value.section is None and not value.variants else None
        below = [value.section] if value.section is not None else []
        below += list((value.variants or {}).values())
        rest = ".".join(parts[i + 1 :])
        for sub in below:
            found = key_dimension(sub, rest)
            if found is not None:
                return found
        return None
    return None

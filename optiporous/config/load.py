"""Strict YAML loading with line numbers and a declarative, problem-collecting validator.

Reading (:func:`read_yaml`) turns a file into plain Python data (dicts, lists, scalars) plus
two maps from key paths to line numbers; duplicate keys and syntax errors become problems.
Validation walks that data against :class:`Section` specs (a tuple of :class:`Field`, each
with a parser) through a :class:`Context`, which collects *every* problem before
:meth:`Context.raise_if_problems` raises one :class:`~optiporous.errors.ConfigError`.

Every problem line reads ``<file>:<line>: <dotted.key.path>: <rule>, but got <value!r>``;
without line information (data built in Python) it reads ``<file>: <path>: ...``.

A parser is any callable ``parser(ctx, path, value) -> parsed`` that either returns the
parsed value, raises :class:`Invalid` (or :class:`~optiporous.config.units.UnitError`)
with the rule text, or records its own problems through ``ctx`` and returns :data:`FAILED`.
"""

from __future__ import annotations

import contextvars
import dataclasses
import difflib
import functools
import weakref
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from optiporous.config.units import UnitError
from optiporous.config.yamldoc import (
    Document,
    KeyPath,
    format_path,
    line_prefix,
    read_yaml,
    show_value,
)
from optiporous.errors import ConfigError

__all__ = [
    "Check",
    "Context",
    "Document",
    "FAILED",
    "Field",
    "Invalid",
    "KeyPath",
    "MISSING",
    "Parser",
    "Section",
    "Value",
    "accepted",
    "accepts",
    "check_with",
    "checked",
    "format_path",
    "read_yaml",
]


class _Sentinel:
    def __init__(self, name: str, text: str):
        self._name, self._text = name, text

    def __repr__(self) -> str:
        return self._text

    def __reduce__(self) -> str:
        return self._name


#: A key that is absent (shown as ``but got nothing``).
MISSING: Any = _Sentinel("MISSING", "nothing")
#: Returned by a parser that has already recorded its problems.
FAILED: Any = _Sentinel("FAILED", "<failed>")

Parser = Callable[["Context", KeyPath, Any], Any]


class Invalid(Exception):
    """Raised by a parser: the value breaks ``rule`` (text before ``", but got ..."``)."""

    def __init__(self, rule: str):
        self.rule = rule
        super().__init__(rule)


# ----------------------------------------------------------------------------------------
# YAML with line numbers
# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Field:
    """One key of a mapping.

    Parameters
    ----------
    name
        The YAML key, also the keyword of the section's ``cls``.
    parse
        The :data:`Parser` for the value.
    required
        Whether the key must be present.
    nullable
        Whether an explicit ``null`` is accepted (passed on as ``None``).
    store
        Whether the parsed value is passed to ``cls`` (``False`` for a tag such as ``kind``).
    doc
        One line on what the key means, units stated (the config reference,
        :mod:`optiporous.config.reference`).
    """

    name: str
    parse: Parser
    required: bool = False
    nullable: bool = False
    store: bool = True
    doc: str = ""


@dataclass(frozen=True)
class Check:
    """A rule across several keys of one mapping, run when all of ``keys`` parsed.

    ``rule(values, given)`` gets the parsed values (defaults filled in) and the raw mapping
    as written, and yields ``(key, rule_text)`` for each problem; ``key`` names the
    offending value (a tuple of keys names a value in a nested mapping).  ``doc`` states the
    rule in one line for the config reference.
    """

    keys: tuple[str, ...]
    rule: Callable[[dict[str, Any], Mapping[str, Any]], Iterable[tuple[str, str]]]
    doc: str = ""


@dataclass(frozen=True)
class Section:
    """A mapping with known keys, built into ``cls(**values)``.

    Parameters
    ----------
    cls
        Called with the stored values; for a dataclass, absent keys take its defaults.
    fields
        Allowed keys.
    checks
        Cross-field rules.
    exactly_one
        Groups of keys of which exactly one must be given (non-null).
    doc
        What the mapping is, for the config reference (a sentence or two).
    """

    cls: Callable[..., Any]
    fields: tuple[Field, ...]
    checks: tuple[Check, ...] = ()
    exactly_one: tuple[tuple[str, ...], ...] = ()
    doc: str = ""

    @property
    def names(self) -> list[str]:
        """Allowed keys, sorted."""
        return sorted(f.name for f in self.fields)

    @functools.cached_property
    def by_name(self) -> dict[str, Field]:
        """The fields by key (computed once: a study parses the same spec for every job)."""
        return {f.name: f for f in self.fields}

    @functools.cached_property
    def _default_makers(self) -> tuple[tuple[str, Any, Any], ...]:
        if not dataclasses.is_dataclass(self.cls):
            return ()
        return tuple(
            (f.name, f.default, f.default_factory)
            for f in dataclasses.fields(self.cls)
            if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
        )

    def defaults(self) -> dict[str, Any]:
        """Default values of ``cls`` if it is a dataclass, else ``{}`` (a fresh dict; default
        factories are called each time, unchecked: a class's defaults obey its rules)."""
        token = _BUILDING.set(True)
        try:
            return {
                name: default if default is not dataclasses.MISSING else factory()
                for name, default, factory in self._default_makers
            }
        finally:
            _BUILDING.reset(token)


@dataclass(frozen=True)
class Value:
    """What a parser accepts, as the config reference (:mod:`optiporous.config.reference`)
    shows it; the parser factories of :mod:`optiporous.config.fields` attach theirs, a
    hand-written parser declares its own with :func:`accepts`.

    Parameters
    ----------
    type
        Words for the value: ``"length"``, ``"integer"``, ``"list of 3 lengths"``, ...
    dimension
        The dimension of its numbers (:data:`optiporous.config.units.DIMENSIONS`).
    bounds
        ``(gt, ge, lt, le)`` on the SI value (of each item of a list), None where unbounded.
    allowed
        The rule in words where bounds and choices do not say it.
    choices
        The names it may be.
    section
        The spec of a nested mapping.
    variants, tag
        The specs of a mapping whose key ``tag`` selects its keys, by the tag's value.
    each
        Whether ``bounds`` apply to each item of a list.
    """

    type: str
    dimension: str = "dimensionless"
    bounds: tuple[float | None, float | None, float | None, float | None] | None = None
    allowed: str = ""
    choices: tuple[str, ...] = ()
    section: Section | None = None
    variants: Mapping[str, Section] | None = None
    tag: str = "kind"
    each: bool = False


_P = TypeVar("_P", bound=Callable[..., Any])
#: The :class:`Value` of each parser that declared one (weak: specs built per load go away).
_VALUES: weakref.WeakKeyDictionary[Any, Value] = weakref.WeakKeyDictionary()


def accepts(value: Value) -> Callable[[_P], _P]:
    """Declare what a parser accepts (a decorator; ``accepts(v)(parser)`` for a closure)."""

    def mark(parser: _P) -> _P:
        _VALUES[parser] = value
        return parser

    return mark


def accepted(parser: Parser) -> Value | None:
    """The :class:`Value` that ``parser`` declared, or None."""
    try:
        return _VALUES.get(parser)
    except TypeError:  # not weakly referable: declared nothing
        return None


#: True while a Section builds its class from values it has checked.
_BUILDING: contextvars.ContextVar[bool] = contextvars.ContextVar("section_building", default=False)
#: The spec that checks each config class built directly in Python.
_SPECS: dict[type, Callable[[Any], None]] = {}


def check_with(cls: type, check: Callable[[Any], None]) -> None:
    """Make ``check(obj)`` (raising ``ValueError``) the rules of ``cls`` objects built
    directly in Python (:func:`checked`); the declarative specs register their classes."""
    _SPECS[cls] = check


def checked(obj: Any) -> None:
    """Apply the registered spec's rules to ``obj`` (call from ``__post_init__``), unless a
    :class:`Section` is building it from values it has already checked.

    So each rule is stated once, in the declarative spec, and holds for objects from files,
    from dicts and from Python alike.
    """
    if not _BUILDING.get():
        check = _SPECS.get(type(obj))
        if check is not None:
            check(obj)


def unknown_key_rule(key: Any, allowed: Iterable[str]) -> str:
    """``unknown key, did you mean 'x'? (allowed: ...)`` for a key not in ``allowed``."""
    allowed = sorted(allowed)
    close = difflib.get_close_matches(str(key), allowed, n=1, cutoff=0.6)
    hint = f", did you mean '{close[0]}'?" if close else ""
    return f"unknown key{hint} (allowed: {', '.join(allowed)})"


class Context:
    """Collects problems while parsing one document.

    Parameters
    ----------
    source
        File name used in messages (``"<dict>"`` for data built in Python).
    lines, key_lines
        Line maps from :class:`Document` (empty: messages carry no line).
    base_dir
        Folder for relative paths (``None``: the working directory).
    problems
        Problems found before, as ``(line, text)`` (e.g. while reading the document).
    written
        Whether a person wrote the values (a file, :meth:`for_document`): then an angle needs
        its unit (``45 deg``), as a bare number would silently be radians. Data built by the
        code (stored canonical configs, design points) holds SI numbers.
    """

    def __init__(
        self,
        source: str,
        lines: Mapping[KeyPath, int] | None = None,
        key_lines: Mapping[KeyPath, int] | None = None,
        base_dir: Path | None = None,
        problems: Iterable[tuple[int | None, str]] = (),
        written: bool = False,
    ):
        self.written = written
        self.source = source
        self.lines = dict(lines or {})
        self.key_lines = dict(key_lines or {})
        self.base_dir = base_dir
        self._problems: list[tuple[int | None, str]] = list(problems)

    @classmethod
    def for_document(cls, doc: Document) -> Context:
        """A context for ``doc`` that already holds its reading problems."""
        return cls(
            doc.source, doc.lines, doc.key_lines, doc.base_dir, problems=doc.problems, written=True
        )

    @property
    def problems(self) -> list[str]:
        """Problem lines so far, ordered by line (unlocated ones last, in order found)."""
        ordered = sorted(self._problems, key=lambda p: (p[0] is None, p[0] or 0))
        return [text for _, text in ordered]

    def line_of(self, path: KeyPath, *, key: bool = False) -> int | None:
        """Line of the value (or the key) at ``path``, else of its nearest written parent."""
        if key and path in self.key_lines:
            return self.key_lines[path]
        if path in self.lines:
            return self.lines[path]
        for n in range(len(path) - 1, -1, -1):
            parent = path[:n]
            found = self.key_lines.get(parent, self.lines.get(parent))
            if found is not None:
                return found
        return None

    def problem(self, path: KeyPath, rule: str, value: Any, *, key: bool = False) -> None:
        """Record ``<file>:<line>: <path>: <rule>, but got <value!r>``."""
        line = self.line_of(path, key=key)
        self._problems.append(
            (
                line,
                f"{line_prefix(self.source, line)}: {format_path(path)}: {rule}, but got {show_value(value)}",
            )
        )

    def run(self, parser: Parser, path: KeyPath, value: Any) -> Any:
        """Apply ``parser``; turn :class:`Invalid`/``UnitError`` into a problem and FAILED."""
        try:
            return parser(self, path, value)
        except (Invalid, UnitError) as exc:
            self.problem(path, exc.rule, value)
            return FAILED

    def section(self, path: KeyPath, value: Any, spec: Section) -> Any:
        """Parse a mapping against ``spec``; return ``spec.cls(...)`` or FAILED."""
        if not isinstance(value, dict):
            self.problem(path, f"expected a mapping with keys {', '.join(spec.names)}", value)
            return FAILED
        values, failed = self.parse_fields(path, value, spec)
        return self.complete_section(path, value, spec, values, failed)

    def parse_fields(
        self, path: KeyPath, value: dict, spec: Section
    ) -> tuple[dict[str, Any], bool]:
        """The parsed value of every field of the mapping ``value`` (defaults filled in) and
        whether a problem was found (the first step of :meth:`section`; a subclass may
        call it)."""
        by_name = spec.by_name
        failed = False
        for key in value:
            if key not in by_name:
                self.problem((*path, key), unknown_key_rule(key, by_name), key, key=True)
                failed = True
        values = spec.defaults()
        for f in spec.fields:
            sub = (*path, f.name)
            if f.name not in value:
                if f.required:
                    self.problem(sub, "required key is missing", MISSING)
                    values[f.name] = FAILED
                    failed = True
                continue
            raw = value[f.name]
            parsed = None if raw is None and f.nullable else self.run(f.parse, sub, raw)
            failed |= parsed is FAILED
            if f.store:
                values[f.name] = parsed
        return values, failed

    def complete_section(
        self, path: KeyPath, value: dict, spec: Section, values: dict[str, Any], failed: bool
    ) -> Any:
        """The rules across keys of ``spec`` on the parsed ``values``, then ``spec.cls(...)``
        (FAILED where a problem was found; the second step of :meth:`section`)."""
        for group in spec.exactly_one:
            given = [k for k in group if value.get(k) is not None]
            if not given:
                self.problem(
                    (*path, group[0]),
                    f"required key is missing (give exactly one of {', '.join(group)})",
                    MISSING,
                )
                failed = True
            for k in given[1:]:
                self.problem(
                    (*path, k),
                    f"cannot be given together with {given[0]} (give "
                    f"exactly one of {', '.join(group)})",
                    value[k],
                )
                failed = True
        for check in spec.checks:
            if any(values.get(k, FAILED) is FAILED for k in check.keys):
                continue
            for key, rule in check.rule(values, value):
                keys = key if isinstance(key, tuple) else (key,)  # a tuple: a nested key
                raw: Any = value
                for k in keys:
                    raw = raw.get(k, MISSING) if isinstance(raw, Mapping) else MISSING
                self.problem((*path, *keys), rule, raw)
                failed = True
        if failed:
            return FAILED
        token = _BUILDING.set(True)  # checked above: not again in the class
        try:
            return spec.cls(
                **{f.name: values[f.name] for f in spec.fields if f.store and f.name in values}
            )
        except (TypeError, ValueError) as exc:  # a rule the spec missed: still a problem
            self.problem(path, str(exc), value)
            return FAILED
        finally:
            _BUILDING.reset(token)

    def raise_if_problems(self) -> None:
        """Raise :class:`~optiporous.errors.ConfigError` with every problem, if any."""
        if self._problems:
            raise ConfigError(self.problems)

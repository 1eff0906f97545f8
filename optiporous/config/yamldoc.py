"""A YAML file as plain data with line numbers: the reading half of :mod:`.load`.

:func:`read_yaml` turns a file into plain Python data (dicts, lists, scalars) plus two maps
from key paths to line numbers (:class:`Document`); duplicate keys, non-plain tags and syntax
errors become problems of the document instead of exceptions.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

__all__ = ["Document", "KeyPath", "format_path", "line_prefix", "read_yaml", "show_value"]

KeyPath = tuple[Any, ...]
"""Keys (str) and list indices (int) from the top of the document to a value."""


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 booleans (true/false only) and floats (``1e-5`` is a float)."""


_BOOL, _FLOAT = "tag:yaml.org,2002:bool", "tag:yaml.org,2002:float"
_Loader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag not in (_BOOL, _FLOAT)]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver(
    _BOOL, re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
)
_Loader.add_implicit_resolver(
    _FLOAT,
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)[eE][-+]?[0-9]+
        |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


@dataclass
class Document:
    """Plain data read from a file, with where each key and value was written.

    Attributes
    ----------
    source
        File name used in messages.
    data
        The parsed document (``None`` when empty or unreadable).
    lines, key_lines
        1-based line of the value, and of the key, at each key path.
    base_dir
        Folder against which relative paths in the document are resolved.
    problems
        ``(line, text)`` of syntax errors and duplicate keys found while reading.
    """

    source: str
    data: Any = None
    lines: dict[KeyPath, int] = dataclasses.field(default_factory=dict)
    key_lines: dict[KeyPath, int] = dataclasses.field(default_factory=dict)
    base_dir: Path | None = None
    problems: list[tuple[int | None, str]] = dataclasses.field(default_factory=list)


def format_path(path: KeyPath) -> str:
    """Dotted form of a key path: ``("geometry", "box", 1)`` -> ``"geometry.box[1]"``."""
    out = ""
    for key in path:
        out += f"[{key}]" if isinstance(key, int) else (f".{key}" if out else str(key))
    return out or "(top level)"


def show_value(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def line_prefix(source: str, line: int | None) -> str:
    return f"{source}:{line}" if line is not None else source


def read_yaml(path: str | Path) -> Document:
    """Read a YAML file into a :class:`Document` (never raises for bad content).

    Parameters
    ----------
    path
        The file.  Its folder becomes ``base_dir``.

    Returns
    -------
    Document
        Data, line maps and reading problems (unreadable file, syntax, duplicate keys).
    """
    path = Path(path)
    doc = Document(source=str(path), base_dir=path.resolve().parent)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        why = getattr(exc, "strerror", None) or str(exc)
        doc.problems.append(
            (
                None,
                f"{doc.source}: (file): cannot read the configuration file "
                f"({why}), but got {str(path)!r}",
            )
        )
        return doc
    doc.lines[()] = 1
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is not None:
            doc.data = _convert(loader, node, (), doc)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        src = text.splitlines()[line - 1].strip() if line and line <= len(text.splitlines()) else ""
        what = ": ".join(p for p in (exc.context, exc.problem) if p)
        what = what.replace(", but found", "; found").replace(", but got", "; found")
        doc.data = None
        doc.problems.append(
            (
                line,
                f"{line_prefix(doc.source, line)}: (yaml): invalid YAML ({what}), but got {src!r}",
            )
        )
    except (yaml.YAMLError, RecursionError) as exc:  # unmarked errors, recursive aliases
        doc.data = None
        doc.problems.append((None, f"{doc.source}: (yaml): invalid YAML ({exc}), but got ''"))
    finally:
        loader.dispose()
    return doc


_PLAIN_TAGS = ("tag:yaml.org,2002:map", "tag:yaml.org,2002:seq")


def _convert(loader: _Loader, node: yaml.Node, path: KeyPath, doc: Document) -> Any:
    doc.lines[path] = node.start_mark.line + 1
    if isinstance(node, (yaml.MappingNode, yaml.SequenceNode)) and node.tag not in _PLAIN_TAGS:
        raise yaml.MarkedYAMLError(
            problem=f"unsupported tag {node.tag!r}", problem_mark=node.start_mark
        )
    if isinstance(node, yaml.MappingNode):
        n_own = sum(k.tag != "tag:yaml.org,2002:merge" for k, _ in node.value)
        loader.flatten_mapping(node)  # '<<' merge keys: merged pairs come first
        n_merged = len(node.value) - n_own
        out: dict[Any, Any] = {}
        own: set[Any] = set()
        for i, (knode, vnode) in enumerate(node.value):
            kline = knode.start_mark.line + 1
            if not isinstance(knode, yaml.ScalarNode):
                raise yaml.MarkedYAMLError(
                    problem="keys must be plain names", problem_mark=knode.start_mark
                )
            key = loader.construct_object(knode)
            if not isinstance(key, (str, int, float, bool)) and key is not None:
                key = str(key)
            sub = (*path, key)
            if i >= n_merged and key in own:
                doc.problems.append(
                    (
                        kline,
                        f"{doc.source}:{kline}: {format_path(sub)}: duplicate "
                        f"key (first on line {doc.key_lines[sub]}, again on "
                        f"line {kline}), but got {key!r}",
                    )
                )
                continue
            if i >= n_merged:  # a key of this mapping overrides a merged one
                own.add(key)
            doc.key_lines[sub] = kline
            out[key] = _convert(loader, vnode, sub, doc)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_convert(loader, item, (*path, i), doc) for i, item in enumerate(node.value)]
    return loader.construct_object(node)


# ----------------------------------------------------------------------------------------
# Declarative specs
# ----------------------------------------------------------------------------------------

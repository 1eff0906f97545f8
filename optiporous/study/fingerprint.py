"""The code that made a stored job: a fingerprint of the stages' code, and the platform.

A job's id hashes its config (:func:`optiporous.study.jobs.config_id`), not the code, so a
stored result would look current after the code that computes it changed.  Each stored record
therefore carries ``code`` (:func:`code_record`): the package version, :func:`code_fingerprint`
of the modules that compute a job's numbers (:data:`STAGES`) and the platform it ran on.  The
runner, ``plan`` and the optimizer treat a record of another fingerprint as *stale*: they
recompute it (``--accept-stale`` keeps it, marked ``stale`` in the table's status).

The fingerprint hashes each module's syntax tree with its docstrings removed, written back as
source (:func:`ast.unparse`), so comments, docstrings and formatting do not change it; any
change of code does.  The platform is recorded, not compared: bitwise reproducibility across
machines is a property of the kernels, not of the store.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import json
import platform
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

from optiporous import __version__
from optiporous.io import atomic_write_json

__all__ = ["STAGES", "code_fingerprint", "code_record", "is_current"]

#: The package's modules and folders (relative to the package) that compute a job's numbers.
#: The config is not among them: what it makes of a file is the canonical config, which the
#: job id hashes (a parse that changes a value changes the id).
STAGES = ("fixedmath.py", "texture.py", "packing", "geometry", "solver", "job.py")
#: Numeric libraries whose versions are recorded with the platform.
_LIBRARIES = ("numpy", "numba", "scipy", "pyamg", "embreex", "manifold3d", "scikit-image")


def _strip_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if (
                body
                and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)
            ):
                node.body = body[1:] or [ast.Pass()]
    return tree


def _stage_files(root: Path) -> list[Path]:
    files: list[Path] = []
    for stage in STAGES:
        path = root / stage
        files += sorted(path.rglob("*.py")) if path.is_dir() else [path]
    return files


def fingerprint_of(root: str | Path) -> str:
    """The fingerprint of the stage modules under the package folder ``root``: 16 hex digits
    of SHA-256 over each file's relative path and its docstring-free source."""
    root = Path(root)
    h = hashlib.sha256()
    for path in _stage_files(root):
        tree = _strip_docstrings(ast.parse(path.read_text(encoding="utf-8")))
        h.update(path.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(ast.unparse(tree).encode())
        h.update(b"\0")
    return h.hexdigest()[:16]


def _raw_key(root: Path) -> str:
    """A hash of the stage files' bytes (milliseconds): the key of the cached fingerprint."""
    h = hashlib.sha256()
    for path in _stage_files(root):
        h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """The fingerprint of this installation's stage modules (once per process; the syntax
    trees are read only when the files' bytes or the Python version changed since the last
    time: ``ast.unparse`` may write the same code differently in another Python; the result
    is kept in ``optiporous/study/__pycache__`` where that is writable)."""
    root = Path(__file__).resolve().parents[1]
    key = f"{sys.version_info[0]}.{sys.version_info[1]}:{_raw_key(root)}"
    cache = Path(__file__).resolve().parent / "__pycache__" / "code-fingerprint.json"
    try:
        stored = json.loads(cache.read_text(encoding="utf-8"))
        if stored.get("files") == key:
            return str(stored["fingerprint"])
    except (OSError, ValueError, KeyError, AttributeError):
        pass
    fingerprint = fingerprint_of(root)
    try:
        atomic_write_json(cache, {"files": key, "fingerprint": fingerprint})
    except OSError:  # a read-only installation: computed again next time
        pass
    return fingerprint


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def code_record() -> dict[str, Any]:
    """What a stored job records of the code and the machine that made it."""
    return {
        "version": __version__,
        "fingerprint": code_fingerprint(),
        "platform": {
            "machine": platform.machine(),
            "system": platform.system(),
            "processor": platform.processor() or None,
            "python": sys.version.split()[0],
            **{lib: _version(lib) for lib in _LIBRARIES},
        },
    }


def is_current(record: dict[str, Any]) -> bool:
    """Whether a stored record was made by this code (same fingerprint)."""
    code = record.get("code")
    return isinstance(code, dict) and code.get("fingerprint") == code_fingerprint()

"""Crash-safe file output: every file is written to a temporary file in the same folder and
renamed over the target (``os.replace`` is atomic on POSIX), so a killed run leaves either the
old file or the new one, never a truncated one.  A file that already holds exactly the bytes
to write is left as it is (its modification time too)."""

from __future__ import annotations

import errno
import json
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from optiporous.errors import OptiporousError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _holds(path: Path, data: bytes) -> bool:
    """Whether ``path`` is a file with exactly these bytes (compared only at equal size)."""
    try:
        if path.stat().st_size != len(data):
            return False
        return path.read_bytes() == data
    except OSError:
        return False


def atomic_write_bytes(path: str | os.PathLike, data: bytes | Iterable[bytes]) -> None:
    """Write ``data`` (bytes, or an iterable of byte chunks: large files without holding them
    in memory) to ``path`` atomically (temp file + fsync + rename).

    A failure of the file system (a full disk, a read-only folder) raises
    :class:`~optiporous.errors.OptiporousError` naming the file; the temp file is removed and
    the old file, if any, is left as it was.

    A file that already holds exactly ``data`` (bytes) is left untouched, so rewriting an
    unchanged table or picture changes nothing on disk (a committed result stays clean)."""
    path = Path(path)
    if isinstance(data, (bytes, bytearray, memoryview)) and _holds(path, bytes(data)):
        return
    try:
        _replace_atomically(path, data)
    except OSError as exc:  # full disk, read-only or unwritable folder, quota, ...
        raise OptiporousError(
            f"cannot write {path}: {exc.strerror or exc} "
            f"({errno.errorcode.get(exc.errno or 0, 'OSError')}); nothing was half-written "
            "(a previous file there is unchanged): free space on that disk or choose a "
            "writable output folder, then run again"
        ) from exc


def _replace_atomically(path: Path, data: bytes | Iterable[bytes]) -> None:
    """Temp file in the same folder, fsync, ``os.replace``; the temp file is removed on any
    error."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        with os.fdopen(fd, "wb") as f:
            if isinstance(data, (bytes, bytearray, memoryview)):
                f.write(data)
            else:
                for chunk in data:
                    f.write(chunk)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as indented JSON with sorted keys (stable bytes for equal content)."""
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=True, allow_nan=False) + "\n")

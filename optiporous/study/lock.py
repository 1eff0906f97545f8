"""One run per output folder: a lock file that a second run respects and a dead run leaves.

``output/.optiporous.lock`` is created with ``O_CREAT | O_EXCL`` (atomic on POSIX) and holds the
host name and process id of the run.  A second run on the same folder finds it and refuses
with a message naming that run, unless the run is gone: a lock of this host whose process no
longer exists (a run killed with SIGKILL, a crashed machine's stale file of this host) is
taken over.  A lock of another host (a shared file system) is trusted; removing the file by
hand is the way out, and the message says so.
"""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path
from types import TracebackType

from optiporous.errors import OptiporousError

__all__ = ["LOCK_NAME", "OutputLock"]

LOCK_NAME = ".optiporous.lock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by another user
        return True
    return True


class OutputLock:
    """The lock of an output folder, as a context manager.

    Parameters
    ----------
    folder
        The output folder (created if needed).
    what
        What holds it, for the message of a refused run (``optiporous run``).
    """

    def __init__(self, folder: str | os.PathLike, what: str):
        self.path = Path(folder) / LOCK_NAME
        self.what = what
        self.held = False

    def _holder(self) -> dict | None:
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        return data if isinstance(data, dict) else None

    def _create(self) -> bool:
        try:
            fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            return False
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump({"host": platform.node(), "pid": os.getpid(), "what": self.what}, f)
        return True

    def acquire(self) -> None:
        """Take the lock, or raise :class:`OptiporousError` naming the run that holds it."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(2):
            if self._create():
                self.held = True
                return
            holder = self._holder()
            mine = holder is not None and holder.get("host") == platform.node()
            pid = holder.get("pid") if holder else None
            if mine and isinstance(pid, int) and not _alive(pid):
                self.path.unlink(missing_ok=True)  # a dead run's lock: take it over
                continue
            who = (
                f"{holder.get('what', 'a run')} (pid {pid} on {holder.get('host')})"
                if holder
                else "another run"
            )
            raise OptiporousError(
                f"{self.path.parent}: the output folder is in use by {who}; one run per "
                f"output folder must hold, so wait for it to finish, or, if that run is "
                f"gone, remove {self.path}"
            )
        raise OptiporousError(f"{self.path}: could not take the lock of the output folder")

    def release(self) -> None:
        if self.held:
            self.path.unlink(missing_ok=True)
            self.held = False

    def __enter__(self) -> OutputLock:
        self.acquire()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.release()

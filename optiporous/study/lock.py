"""One run per output folder: an exclusive lock that a second run respects and a dead run drops.

The run holds an exclusive ``flock`` on ``output/.optiporous.lock``.  The operating system
drops it when the holding process ends, however it ends (SIGKILL included), so there is no
stale lock to clean up and no race between two runs taking one over.  The file holds the
holder's host and process id for the message a refused run gets; it stays in the folder
(empty) after the run, since removing it would race with a run that is opening it.
"""

from __future__ import annotations

import fcntl
import json
import os
import platform
from pathlib import Path
from types import TracebackType

from optiporous.errors import OptiporousError

__all__ = ["LOCK_NAME", "OutputLock"]

LOCK_NAME = ".optiporous.lock"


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
        self.fd: int | None = None

    def _holder(self, fd: int) -> str:
        try:
            data = json.loads(os.pread(fd, 4096, 0).decode("utf-8") or "{}")
        except (OSError, ValueError):
            data = {}
        if not isinstance(data, dict) or not data:
            return "another run"
        return f"{data.get('what', 'a run')} (pid {data.get('pid')} on {data.get('host')})"

    def acquire(self) -> None:
        """Take the lock, or raise :class:`OptiporousError` naming the run that holds it."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            who = self._holder(fd)
            os.close(fd)
            raise OptiporousError(
                f"{self.path.parent}: the output folder is in use by {who}; one run per "
                "output folder must hold: wait for that run to finish (the lock goes with it)"
            ) from None
        me = {"host": platform.node(), "pid": os.getpid(), "what": self.what}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(me).encode("utf-8"), 0)
        self.fd = fd

    def release(self) -> None:
        if self.fd is not None:
            os.ftruncate(self.fd, 0)
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None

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

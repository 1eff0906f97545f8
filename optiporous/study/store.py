"""The job store: one folder per job under ``output/jobs/<id>/``.

* ``config.json``: the resolved job config (canonical, SI units);
* ``log.txt``: the job's progress lines, warnings and, for a failure, the traceback;
* ``result.json``: the outputs and the status (``ok`` or ``failed``), written *last*.

Every file is written atomically (temp file + rename, :mod:`optiporous.io`), so a job folder
with a ``result.json`` is a finished job, whatever happened to the run that wrote it; a run
killed mid-job leaves at most a folder without ``result.json``, which the next run recomputes.
Failed jobs are stored too (status ``failed``): a rerun shows them without recomputing them,
``--rerun-failed`` recomputes them.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from optiporous.io import atomic_write_json, atomic_write_text

__all__ = ["JobStore", "json_ready"]


def json_ready(obj: Any) -> Any:
    """``obj`` with NaN/inf as None, numpy scalars and arrays as Python numbers and lists."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if hasattr(obj, "tolist") and not isinstance(obj, (str, bytes)):  # numpy scalar/array
        return json_ready(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, (str, int, float, bool)) or obj is None:
        return obj
    return str(obj)


class JobStore:
    """Job folders of one study output folder.

    Parameters
    ----------
    output
        The study's output folder (the jobs live in ``output/jobs``).
    """

    def __init__(self, output: str | os.PathLike):
        self.root = Path(output) / "jobs"

    def folder(self, job_id: str) -> Path:
        """Folder of a job."""
        return self.root / job_id

    def load(self, job_id: str) -> dict[str, Any] | None:
        """The stored result of a job (outputs at the top level,
        :func:`~optiporous.study.worker.job_record`), or None if it has none (or an
        unreadable one)."""
        try:
            with open(self.root / job_id / "result.json", encoding="utf-8") as f:
                rec = json.load(f)
        except (OSError, ValueError):
            return None
        if not isinstance(rec, dict) or rec.get("status") not in ("ok", "failed"):
            return None
        return rec

    def records(self, ids: Iterable[str]) -> dict[str, dict[str, Any]]:
        """``{id: stored result}`` of the given jobs that are stored (one directory scan,
        then one read per stored job)."""
        try:
            present = {e.name for e in os.scandir(self.root) if e.is_dir()}
        except OSError:
            return {}
        out = {}
        for i in ids:
            if i in present:
                rec = self.load(i)
                if rec is not None:
                    out[i] = rec
        return out

    def statuses(self, ids: Iterable[str]) -> dict[str, str]:
        """``{id: "ok" | "failed"}`` of the given jobs that are stored."""
        return {i: rec["status"] for i, rec in self.records(ids).items()}

    def save(self, job_id: str, config: dict[str, Any], record: dict[str, Any], log: str) -> None:
        """Store a finished job: config, log, then the result (the marker of a finished job)."""
        d = self.root / job_id
        atomic_write_json(d / "config.json", json_ready(config))
        atomic_write_text(d / "log.txt", log if log.endswith("\n") or not log else log + "\n")
        atomic_write_json(d / "result.json", json_ready(record))

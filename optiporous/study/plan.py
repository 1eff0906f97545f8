"""``optiporous plan``: a study's jobs and what the store holds of them; runs nothing."""

from __future__ import annotations

import os
import sys
from typing import TextIO

from optiporous.study.display import format_value
from optiporous.study.fingerprint import is_current
from optiporous.study.schema import Study, load_study
from optiporous.study.store import JobStore

__all__ = ["plan_study"]


def plan_study(path: str | os.PathLike, stream: TextIO | None = None) -> Study:
    """Print every job of a study (index, id, design values, replicate, seed, whether it is
    stored) and a count line; runs nothing.

    Parameters
    ----------
    path
        The study file.
    stream
        Where to print (default stdout).

    Returns
    -------
    Study
    """
    stream = stream or sys.stdout
    study = load_study(path)
    if study.optimize is not None and not study.keys:
        _plan_optimization(study, stream)
        return study
    jobs = study.jobs
    records = JobStore(study.output).records(j.id for j in jobs)
    stored = {i: "stale" if not is_current(r) else r["status"] for i, r in records.items()}
    shown = {"ok": "yes", "failed": "failed", "stale": "stale"}
    w = len(str(len(jobs) - 1))
    lines = [f"{'#':>{w}}  {'job_id':16}  replicate  {'seed':>10}  cached  design"]
    for j in jobs:
        design = " ".join(f"{k}={format_value(k, v)}" for k, v in jobs.design(j).items())
        lines.append(
            f"{j.index:>{w}}  {j.id}  {j.replicate:>9}  {j.seed:>10}  "
            f"{shown.get(stored.get(j.id, ''), 'no'):>6}  {design}"
        )
    n = {k: sum(v == k for v in stored.values()) for k in ("ok", "failed", "stale")}
    failed = (
        f", {n['failed']} failed (stored; `run --rerun-failed` recomputes them)"
        if n["failed"]
        else ""
    )
    stale = (
        f", {n['stale']} stale (made by other code: `run` recomputes them, "
        "`run --accept-stale` keeps them)"
        if n["stale"]
        else ""
    )
    lines.append(
        f"plan: {len(jobs)} jobs ({jobs.n_points} design points x {study.replicates} "
        f"replicates): {n['ok']} cached{failed}{stale}, {len(jobs) - n['ok'] - n['failed']} "
        f"to run -> {study.output}"
    )
    stream.write("\n".join(lines) + "\n")
    stream.flush()
    return study


def _plan_optimization(study: Study, stream: TextIO) -> None:
    """``plan`` of a study whose jobs the optimizer chooses: what its store holds."""
    store = JobStore(study.output)
    try:
        ids = [e.name for e in os.scandir(store.root) if e.is_dir()]
    except OSError:
        ids = []
    records = store.records(ids)
    stale = sum(not is_current(r) for r in records.values())
    stream.write(
        f"plan: {study.name} is an optimization: `optiporous optimize` chooses its jobs "
        f"({study.replicates} replicates per evaluation); {len(records)} stored"
        + (
            f" ({stale} made by other code: recomputed when the optimizer reaches them)"
            if stale
            else ""
        )
        + f" -> {study.output}\n"
    )
    stream.flush()

"""What a study's worker runs: one job, its stored record, a job that the executor lost.

:func:`run_job` is what every executor maps over job payloads (``{"id", "config"}``): it
parses the canonical config, runs :func:`evaluate` (the whole job, :func:`optiporous.job.
run_job` without files) and never raises for the job: a failure is a record with status
``failed``, its one-line error, the log and the traceback.  :func:`compute_jobs` runs payloads
on an executor and stores each finished job (:class:`~optiporous.study.store.JobStore`) in the
one record shape of :func:`job_record`; the study runner and the optimizer both use it.

Tests replace :func:`evaluate` (a module-level function, looked up at call time) to run
studies of cheap jobs with the serial executor.
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import time
import traceback
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from optiporous import __version__
from optiporous.config.job import job_config_from_dict
from optiporous.study.fingerprint import code_record
from optiporous.study.jobs import RESULT_SCHEMA
from optiporous.study.store import JobStore
from optiporous.study.tables import OUTPUTS, TIMES

__all__ = ["WARM_UP_JOB", "compute_jobs", "evaluate", "job_record", "run_job", "warm_up"]


def evaluate(
    cfg, progress: Callable[[str], None] | None = None, keep: Sequence[str] = (), folder=None
) -> dict[str, Any]:
    """Run one job end to end (:func:`optiporous.job.run_job`) and return its study outputs.

    Parameters
    ----------
    cfg
        The job's :class:`~optiporous.config.schema.JobConfig`.
    progress
        Receives progress lines of the stages (they go to the job's log).
    keep, folder
        What to keep of the job's files (:data:`optiporous.study.schema.KEEP`) in ``folder``
        (the job's store folder); nothing by default.

    Returns
    -------
    dict
        :data:`OUTPUTS` and :data:`TIMES` (SI units, seconds).
    """
    from optiporous.job import run_job

    t0 = time.perf_counter()
    if keep:
        job = _run_keeping(cfg, progress, keep, Path(folder))
    else:
        job = run_job(cfg, progress=progress)
    res, m = job.solution.values, job.geometry.metrics
    out = {k: res[k] if k in res else m.get(k) for k in OUTPUTS}
    out.update(
        {k: res.get(k) for k in TIMES}, geometry_s=m["generate_s"], job_s=time.perf_counter() - t0
    )
    return out


def _run_keeping(cfg, progress, keep: Sequence[str], folder: Path):
    """The job with its files written to a temp folder beside ``folder``, then the kept ones
    moved into ``folder`` (each by a rename: no half file; the store's own files are not
    touched)."""
    import shutil
    import tempfile

    from optiporous.job import run_job as run_one
    from optiporous.study.fields import KEEP
    from optiporous.vtk import write_fields

    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder, prefix=".files.") as tmp:
        job = run_one(cfg, Path(tmp), progress=progress)
        if "fields" in keep:
            write_fields(tmp, job.geometry.pores, job.solution, cfg.solver, cfg.geometry.seed)
        for name in (f for k in keep for f in KEEP[k]):
            if (Path(tmp) / name).exists():
                shutil.move(str(Path(tmp) / name), str(folder / name))
    return job


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def now() -> str:
    """The UTC time, ISO 8601 to the second."""
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def run_job(payload: dict[str, Any]) -> dict[str, Any]:
    """Run one job in this process (what the executors call); never raises for the job.

    Parameters
    ----------
    payload
        ``{"id": job id, "config": canonical job config dict}``.

    Returns
    -------
    dict
        ``id``, ``status`` (ok | failed), ``error`` (one line), ``result`` (outputs),
        ``log`` (lines), ``traceback`` (or None), ``started``, ``wall_s``, ``host``, ``pid``,
        ``code`` (:func:`~optiporous.study.fingerprint.code_record`).
    """
    started, t0 = now(), time.perf_counter()
    lines: list[str] = [
        f"job {payload['id']} on {platform.node()} (pid {os.getpid()}), "
        f"optiporous {__version__}, started {started}"
    ]

    def say(msg: str) -> None:
        lines.append(f"{time.perf_counter() - t0:8.2f} s  {msg}")

    status, error, tb, result = "ok", "", None, {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        try:
            cfg = job_config_from_dict(payload["config"], source=f"job {payload['id']}")
            keep = payload.get("keep")
            files = {"keep": keep, "folder": payload.get("folder")} if keep else {}
            result = dict(evaluate(cfg, progress=say, **files))
        except Exception as exc:  # noqa: BLE001 - a failed job is a row, not the end
            status, error, tb = "failed", _one_line(exc), traceback.format_exc()
    for w in caught:
        lines.append(f"warning: {w.category.__name__}: {w.message} ({w.filename}:{w.lineno})")
    wall = time.perf_counter() - t0
    result.setdefault("job_s", wall)
    lines.append(f"{wall:8.2f} s  {status}" + (f": {error}" if error else ""))
    return {
        "id": payload["id"],
        "status": status,
        "error": error,
        "result": result,
        "log": lines,
        "traceback": tb,
        "started": started,
        "wall_s": wall,
        "host": platform.node(),
        "pid": os.getpid(),
        "code": code_record(),
    }


def _crashed(payload: dict[str, Any], exc: BaseException) -> dict[str, Any]:
    tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    err = f"the executor lost this job: {_one_line(exc)}"
    return {
        "id": payload["id"],
        "status": "failed",
        "error": err,
        "result": {},
        "log": [f"job {payload['id']}: {err}"],
        "traceback": tb,
        "started": now(),
        "wall_s": 0.0,
        "host": None,
        "pid": None,
        "code": code_record(),  # lost by this code: a failure of this code, not stale
    }


WARM_UP_JOB = {
    "geometry": {
        "box": [3e-4] * 3,
        "seed": 1,
        "pores": {"size_distribution": {"kind": "monodisperse", "diameter": 1e-4}, "porosity": 0.3},
        "packing": {"equilibration_collisions": 10, "growth_rate": 0.05},
    },
    "solver": {"resolution": 3e-5, "radiation": {"enabled": False}},
}


def warm_up() -> float:
    """Run one tiny job (no radiation) so that its numba kernels are loaded in this process;
    returns the seconds it took."""
    t0 = time.perf_counter()
    evaluate(job_config_from_dict(WARM_UP_JOB, source="warm-up job"))
    return time.perf_counter() - t0


def job_record(
    out: dict[str, Any], *, design: dict[str, Any], replicate: int, seed: int
) -> dict[str, Any]:
    """The stored record of a finished job (``result.json``, one shape for studies and the
    optimizer): the outputs at the top level, then the status, the error, the design, the
    replicate, the seed, the code's version and schema, the code that made it (``code``:
    version, fingerprint, platform; :mod:`optiporous.study.fingerprint`) and where and when
    it ran.

    Parameters
    ----------
    out
        What :func:`run_job` returned (or the executor's record of a lost job).
    design
        The job's design values by dotted key.
    """
    res = out.get("result") or {}
    return {
        **res,
        "job_id": out["id"],
        "status": out["status"],
        "error": out["error"],
        "design": design,
        "replicate": replicate,
        "seed": seed,
        "version": __version__,
        "result_schema": RESULT_SCHEMA,
        "code": out.get("code"),
        "started": out.get("started"),
        "wall_s": out.get("wall_s"),
        "host": out.get("host"),
        "pid": out.get("pid"),
    }


def compute_jobs(
    ex,
    payloads: Sequence[dict[str, Any]],
    store: JobStore,
    record_of: Callable[[int, dict[str, Any]], dict[str, Any]],
) -> Iterator[tuple[int, dict[str, Any], dict[str, Any]]]:
    """Run job payloads on an executor and store each as it finishes.

    Each payload runs through :func:`run_job` (a job the executor loses becomes a failed
    record); its config, log and ``record_of(position, output)`` are stored atomically, the
    record last.  Yields ``(position, output, record)`` in the order the jobs finish.
    """
    for pos, res in ex.map_unordered(run_job, payloads, _crashed):
        rec = record_of(pos, res)
        log = "\n".join(res["log"]) + ("\n\n" + res["traceback"] if res.get("traceback") else "")
        store.save(res["id"], payloads[pos]["config"], rec, log)
        yield pos, res, rec

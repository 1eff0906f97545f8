"""Run a study: every job not yet stored, on an executor; the tables, provenance and plots.

``run_study(path)`` loads the study (:mod:`optiporous.study.schema`), looks up which jobs are
stored (:mod:`optiporous.study.store`), runs the others with :func:`~optiporous.study.worker.run_job` on the chosen
executor (:mod:`optiporous.study.executors`) and, as each job finishes:

* stores it atomically in ``output/jobs/<id>/`` (config.json, log.txt, result.json);
* prints one progress line on stderr::

    [run] 3/12 1f0c9a4be2d87c35 ok geometry.pores.porosity=0.55 replicate=0 k_eff=41.27 mW/m/K
          (done 2, cached 1, failed 0, remaining 9, ETA 38 s)

* rewrites ``results.csv`` atomically (a killed run leaves a complete, parseable table of what
  finished; when jobs finish faster than the table can be written, rewrites are spaced so that
  writing takes at most a fifth of the time).

At the end (also after ``on_error: stop`` or Ctrl-C) it writes ``results.csv``,
``summary.csv`` and ``study.json`` (provenance of this run and counts, with the command,
executor, times and counts of the earlier runs of the same study in ``runs``), then one plot
per design key.

A job is the whole pipeline (packing, modifications, porosity calibration, mesh, conduction
+ radiation solve), run and stored by :mod:`optiporous.study.worker`.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from optiporous import __version__
from optiporous.io import atomic_write_json
from optiporous.study.fingerprint import is_current
from optiporous.study.jobs import Job, JobSet
from optiporous.study.lock import OutputLock
from optiporous.study.progress import LiveTable, Progress
from optiporous.study.schema import Study, load_study
from optiporous.study.store import JobStore, json_ready
from optiporous.study.tables import OUTPUTS, TIMES, write_results, write_summary
from optiporous.study.worker import compute_jobs, job_record, now

__all__ = ["RunReport", "run_study"]


# ---------------------------------------------------------------- the study
@dataclass
class RunReport:
    """What a run did.

    Attributes
    ----------
    n_jobs
        Jobs in the study.
    done, cached, failed
        Jobs computed now (ok), taken from the store (ok or failed) and failed (computed now
        or stored failures), so ``failed > 0`` means the table has failed rows.
    stopped
        Whether ``on_error: stop`` cancelled pending jobs.
    not_run
        Jobs without a result at the end (after a stop or an interruption).
    output
        The output folder.
    wall_s
        Seconds of the whole run.
    job_s
        Sum of the computed jobs' own times (seconds).
    status
        ``finished``, ``stopped`` (``on_error: stop``) or ``interrupted``.
    stale
        Stored jobs that another code made (recomputed, or kept with ``accept_stale``).
    """

    n_jobs: int
    done: int = 0
    cached: int = 0
    failed: int = 0
    stopped: bool = False
    not_run: int = 0
    output: Path = Path(".")
    wall_s: float = 0.0
    job_s: float = 0.0
    status: str = "finished"
    stale: int = 0


class _Payloads(Sequence):
    """Job payloads, built when the executor asks for them (with what a job keeps, and the
    folder it keeps it in, where the study keeps something)."""

    def __init__(self, jobset: JobSet, jobs: list[Job], keep: tuple[str, ...], store: JobStore):
        self._set, self._jobs, self._keep, self._store = jobset, jobs, keep, store

    def __len__(self) -> int:
        return len(self._jobs)

    def __getitem__(self, i):
        j = self._jobs[i]
        payload = {"id": j.id, "index": j.index, "config": self._set.config(j)}
        if self._keep:
            payload.update(keep=list(self._keep), folder=str(self._store.folder(j.id)))
        return payload


def _row(jobs: JobSet, job: Job, rec: dict[str, Any]) -> dict[str, Any]:
    status = rec.get("status")
    if status == "ok" and not is_current(rec):
        status = "stale"  # kept with --accept-stale: made by other code
    return {
        **jobs.design(job),
        "replicate": job.replicate,
        **{k: rec.get(k) for k in (*OUTPUTS, *TIMES)},
        "job_id": job.id,
        "seed": job.seed,
        "status": status,
        "error": rec.get("error") or "",
        "version": rec.get("version", __version__),
    }


_HISTORY = 50  # runs kept in study.json


def _raise_on_sigterm():
    """While a study runs, SIGTERM (a batch system ending the run) acts like Ctrl-C: the
    tables of what finished are written and the workers are ended."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    try:
        return signal.signal(signal.SIGTERM, handler)
    except (ValueError, OSError):
        return None


def _restore_sigterm(old) -> None:
    import signal

    if old is not None:
        signal.signal(signal.SIGTERM, old)


def _history(path: Path, study_hash: str) -> list[dict[str, Any]] | None:
    """Earlier runs of this study recorded in study.json; None where study.json is missing,
    unreadable or another study's (an edited study file in the same folder)."""
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(old, dict) or old.get("study_hash") != study_hash:
        return None
    runs = old.get("runs")
    return runs if isinstance(runs, list) else []


def _compute(
    ex,
    jobs: JobSet,
    todo: list[Job],
    store: JobStore,
    table: LiveTable,
    prog: Progress,
    report: RunReport,
    study: Study,
    stream: TextIO,
) -> None:
    """Run the jobs on the executor; store, tabulate and report each as it finishes."""
    prog.start_compute()

    def record(pos: int, res: dict[str, Any]) -> dict[str, Any]:
        job = todo[pos]
        return job_record(res, design=jobs.design(job), replicate=job.replicate, seed=job.seed)

    payloads = _Payloads(jobs, todo, study.keep, store)
    for pos, res, rec in compute_jobs(ex, payloads, store, record):
        job = todo[pos]
        report.job_s += float(res["result"].get("job_s") or 0.0)
        table.set(job.index, _row(jobs, job, rec))
        table.write()
        prog.line(job, jobs, res["status"], rec)
        if res["status"] == "failed" and study.on_error == "stop" and not report.stopped:
            report.stopped = True
            ex.stop()
            print(
                f"[run] a job failed and on_error is stop: starting no further jobs "
                f"({job.id}: {res['error']})",
                file=stream,
                flush=True,
            )


def run_study(
    path: str | os.PathLike,
    *,
    executor: str | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    rerun_failed: bool = False,
    stream: TextIO | None = None,
    command: list[str] | None = None,
    plots: bool = True,
    accept_stale: bool = False,
) -> RunReport:
    """Run every job of a study that is not stored yet; write the tables and plots.

    Parameters
    ----------
    path
        The study file.
    executor, workers, scheduler
        Override the study's ``executor`` (None keeps the file's choice).
    force
        Recompute stored jobs too.
    rerun_failed
        Recompute stored failed jobs.
    stream
        Where the progress lines go (default stderr).
    command
        The command line recorded in study.json (default ``sys.argv``).
    plots
        Write the plots at the end.
    accept_stale
        Keep stored jobs that another code made (another code fingerprint,
        :mod:`optiporous.study.fingerprint`) instead of recomputing them; their rows say
        ``stale`` in the status column.

    Returns
    -------
    RunReport

    Raises
    ------
    ConfigError, OptiporousError
        For a bad study or executor (nothing has run then).
    """
    from optiporous.study.executors import make_executor
    from optiporous.study.provenance import provenance

    stream = stream or sys.stderr
    t_start = time.perf_counter()
    study = load_study(path)
    spec = study.executor.override(executor, workers, scheduler)
    jobs, out = study.jobs, study.output
    with contextlib.ExitStack() as stack:
        stack.enter_context(OutputLock(out, f"optiporous run {study.name}"))  # one per folder
        store = JobStore(out)
        stored = {} if force else store.records(j.id for j in jobs)
        todo, cached = _split(jobs, stored, rerun_failed, accept_stale)
        report = RunReport(
            n_jobs=len(jobs), output=out, stale=sum(not is_current(r) for r in stored.values())
        )
        table = LiveTable(out / "results.csv", list(study.keys), len(jobs))
        prog = Progress(len(jobs), stream)

        ex = make_executor(spec, n_jobs=len(todo)) if todo else None
        if ex is not None:
            stack.enter_context(ex)
        info = provenance(
            study,
            command=command or list(sys.argv),
            executor=ex.describe() if ex else "none (every job stored)",
        )
        recorded = _history(out / "study.json", info["study_hash"])
        history = recorded or []
        # a run that computes nothing records nothing, unless study.json is missing or is
        # another study's (the same folder, an edited study file)
        record_run = ex is not None or recorded is None
        if record_run:
            atomic_write_json(out / "study.json", json_ready({**info, "status": "running"}))
        _header(study, len(stored), report.stale, accept_stale, len(todo), ex, stream)
        status = "finished"
        old_term = _raise_on_sigterm()
        try:
            for j, rec in cached:
                table.set(j.index, _row(jobs, j, rec))
                prog.line(j, jobs, "cached", rec)
            table.write(force=True)
            if ex is not None:
                _compute(ex, jobs, todo, store, table, prog, report, study, stream)
        except BaseException:
            status = "interrupted"
            raise
        finally:
            _restore_sigterm(old_term)
            rows = _finish(study, table, prog, report, info, history, status, t_start, record_run)
    _conclude(study, rows, report, info, plots, stream)
    return report


def _header(
    study: Study, n_stored: int, n_stale: int, accept_stale: bool, n_todo: int, ex, stream: TextIO
) -> None:
    """The first line of a run: the jobs, how many are stored (and stale), where they run."""
    stale = (
        f" ({n_stale} made by other code: "
        + ("kept, --accept-stale" if accept_stale else "recomputed")
        + ")"
        if n_stale
        else ""
    )
    print(
        f"[run] {study.name}: {len(study.jobs)} jobs ({study.jobs.n_points} design points x "
        f"{study.replicates} replicates), {n_stored} stored{stale}, {n_todo} to run"
        + (f" on {ex.describe()}" if ex else "")
        + f" -> {study.output}",
        file=stream,
        flush=True,
    )


def _split(
    jobs: JobSet, stored: dict[str, dict[str, Any]], rerun_failed: bool, accept_stale: bool
) -> tuple[list[Job], list[tuple[Job, dict[str, Any]]]]:
    """The jobs to run and the stored ones kept, with their records: a job runs where it is
    not stored, where its record is stale (another code) unless ``accept_stale``, and where
    it failed with ``rerun_failed``."""

    def runs(j: Job) -> bool:
        rec = stored.get(j.id)
        return (
            rec is None
            or (not accept_stale and not is_current(rec))
            or (rerun_failed and rec["status"] == "failed")
        )

    todo = [j for j in jobs if runs(j)]
    todo_ids = {j.id for j in todo}
    return todo, [(j, stored[j.id]) for j in jobs if j.id not in todo_ids]


def _finish(
    study: Study,
    table: LiveTable,
    prog: Progress,
    report: RunReport,
    info: dict[str, Any],
    history: list[dict[str, Any]],
    status: str,
    t_start: float,
    record_run: bool,
) -> list[dict[str, Any]]:
    """The tables and, where the run computed jobs (``record_run``), study.json at the end
    of a run (also after a stop or Ctrl-C); the report's counts; the rows.  A run that
    computed nothing leaves every file as it was (tables with the same bytes are not
    rewritten)."""
    out, n = study.output, len(study.jobs)
    rows = table.ordered()
    report.not_run = n - len(rows)
    write_results(out / "results.csv", study.keys, rows)
    write_summary(out / "summary.csv", study.keys, rows)
    report.done, report.cached, report.failed = prog.done, prog.cached, prog.failed
    report.wall_s = time.perf_counter() - t_start
    if status == "finished" and report.stopped:
        status = "stopped"
    report.status = status
    counts = {
        "jobs": n,
        "finished": len(rows),
        "done": report.done,
        "cached": report.cached,
        "failed": report.failed,
        "not_run": report.not_run,
    }
    this = {
        "command": info["command"],
        "executor": info["executor"],
        "started": info["started"],
        "finished": now(),
        "status": status,
        "counts": counts,
    }
    if record_run:
        atomic_write_json(
            out / "study.json",
            json_ready(
                {
                    **info,
                    "status": status,
                    "finished": this["finished"],
                    "wall_s": report.wall_s,
                    "counts": counts,
                    "runs": (history + [this])[-_HISTORY:],
                }
            ),
        )
    return rows


def _conclude(
    study: Study,
    rows: list[dict[str, Any]],
    report: RunReport,
    info: dict[str, Any],
    plots: bool,
    stream: TextIO,
) -> None:
    """The plots and the closing lines of a run that was not interrupted."""
    out = study.output
    pictures: list[Path] = []
    if plots and study.keys:
        from optiporous.study.plots import plot_results

        pictures = plot_results(
            rows,
            study.keys,
            out,
            title=study.name,
            k_gas=info["k_gas_W_mK"],
            k_solid=info["k_solid_W_mK"],
        )
    print(
        f"[run] {report.status}: {len(rows)} of {report.n_jobs} jobs in {report.wall_s:.1f} s"
        f" (done {report.done}, cached {report.cached}, failed {report.failed}"
        + (f", not run {report.not_run}" if report.not_run else "")
        + f") -> {out / 'results.csv'}"
        + (f", {', '.join(p.name for p in pictures)}" if pictures else ""),
        file=stream,
        flush=True,
    )
    if report.failed:
        print(
            f"[run] {report.failed} job{'s' if report.failed != 1 else ''} failed: see the "
            f"error column of results.csv and {out / 'jobs'}/<id>/log.txt; fix the cause and "
            "rerun them with --rerun-failed",
            file=stream,
            flush=True,
        )

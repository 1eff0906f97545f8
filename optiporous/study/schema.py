"""The study file and its strict loader.

::

    study: porosity_sweep                  # name (title of the plots; default output folder)
    base: {geometry: ..., solver: ...}     # a job config: what every job starts from
    design: {product: ..., zip: ..., sampler: ...}   # see optiporous.study.space
    replicates: 3                          # seeds per design point (default 1)
    seed: 7                                # root seed (default 0)
    executor: {kind: process, workers: 2}  # serial | process (default) | dask; dask takes
                                           #   workers (LocalCluster) or scheduler: tcp://...
    on_error: continue                     # continue (default) | stop
    output: results/porosity_sweep         # relative to the current folder
                                           #   (default results/<study>)
    optimize: {...}                        # read by `optiporous optimize`; plan and run ignore it

Every problem is reported at once as ``<file>:<line>: <dotted.key>: <rule>, but got <value>``:
unknown and duplicate keys, wrong types, bad design grammar, design keys that are not job keys
(with a did-you-mean), design values that give an invalid job.
"""
from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from optiporous.config.job import parse_job
from optiporous.config.load import FAILED, Context, read_yaml, unknown_key_rule
from optiporous.errors import OptiporousError
from optiporous.study.jobs import JobSet, resolve_jobs
from optiporous.study.space import DesignSpace, parse_design

__all__ = ["EXECUTORS", "TOP_KEYS", "ExecutorSpec", "Study", "load_study"]

TOP_KEYS = ("study", "base", "design", "replicates", "seed", "executor", "on_error", "output",
            "optimize")
EXECUTORS = ("serial", "process", "dask")
_EXECUTOR_KEYS = ("kind", "workers", "scheduler")


@dataclass(frozen=True)
class ExecutorSpec:
    """Where the jobs run.

    Attributes
    ----------
    kind
        ``serial`` (in this process), ``process`` (a local process pool) or ``dask``.
    workers
        Worker processes (``None``: one per CPU core; ignored by ``serial`` and by dask with
        a ``scheduler``).
    scheduler
        Address of a running Dask scheduler (``tcp://host:8786``); ``None``: a LocalCluster.
    """

    kind: str = "process"
    workers: int | None = None
    scheduler: str | None = None

    def override(self, kind: str | None = None, workers: int | None = None,
                 scheduler: str | None = None) -> ExecutorSpec:
        """This spec with the command line's choices applied (``None`` keeps the file's).

        Raises
        ------
        OptiporousError
            For a scheduler with an executor other than dask, or workers < 1.
        """
        spec = self
        if scheduler is not None and kind is None:
            kind = "dask"
        if kind is not None and kind != spec.kind:
            spec = ExecutorSpec(kind=kind, workers=spec.workers,
                                scheduler=spec.scheduler if kind == "dask" else None)
        if workers is not None:
            if workers < 1:
                raise OptiporousError(f"--workers must be >= 1, but got {workers}")
            spec = replace(spec, workers=workers)
        if scheduler is not None:
            if spec.kind != "dask":
                raise OptiporousError(f"--scheduler needs --executor dask, but got --executor "
                                      f"{spec.kind}; drop --scheduler or use --executor dask")
            spec = replace(spec, scheduler=scheduler)
        return spec

    def n_workers(self) -> int:
        """Workers to start (one per CPU core when not given)."""
        return 1 if self.kind == "serial" else (self.workers or os.cpu_count() or 1)


@dataclass
class Study:
    """A validated study.

    Attributes
    ----------
    name
        The study's name.
    source
        The study file.
    output
        Output folder.
    base
        The ``base`` job config as written.
    base_config
        ``base`` parsed (JobConfig).
    space
        Design points (grammar level).
    replicates, seed
        Replicates per design point and the root seed.
    executor
        Executor from the file (the command line may override it).
    on_error
        ``continue`` or ``stop``.
    optimize
        The ``optimize`` block as written (not used by plan and run), or None.
    jobs
        The resolved jobs.
    """

    name: str
    source: Path
    output: Path
    base: dict[str, Any]
    base_config: Any
    space: DesignSpace
    replicates: int
    seed: int
    executor: ExecutorSpec
    on_error: str
    optimize: dict[str, Any] | None
    jobs: JobSet

    @property
    def keys(self) -> list[str]:
        """Dotted design keys."""
        return self.jobs.keys

    @property
    def hash(self) -> str:
        """SHA-256 of the canonical resolved study: name, design keys and job ids in order
        (so: of the base, design values, replicates and seeds as resolved; not of comments,
        key order, number formatting, output folder or executor)."""
        text = json.dumps({"study": self.name, "keys": self.keys,
                           "jobs": [j.id for j in self.jobs]}, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


def _int(ctx: Context, path, value, default: int | None, lo: int, rule: str) -> int | None:
    if value is None:
        return default
    if isinstance(value, bool) or not isinstance(value, int) or value < lo:
        ctx.problem(path, rule, value)
        return default
    return value


def _executor(ctx: Context, value: Any) -> ExecutorSpec:
    if value is None:
        return ExecutorSpec()
    if not isinstance(value, dict):
        ctx.problem(("executor",), "expected a mapping such as {kind: process, workers: 2} "
                    f"(kind: {', '.join(EXECUTORS)})", value)
        return ExecutorSpec()
    for k in value:
        if k not in _EXECUTOR_KEYS:
            ctx.problem(("executor", k), unknown_key_rule(k, _EXECUTOR_KEYS), k, key=True)
    kind = value.get("kind", "process")
    if kind not in EXECUTORS:
        ctx.problem(("executor", "kind"), f"must be one of {', '.join(EXECUTORS)}", kind)
        kind = "process"
    workers = value.get("workers")
    if workers is not None:
        workers = _int(ctx, ("executor", "workers"), workers, None, 1,
                       "the number of worker processes must be an integer >= 1")
    sched = value.get("scheduler")
    if sched is not None:
        if not isinstance(sched, str) or not sched.strip():
            ctx.problem(("executor", "scheduler"), "expected a scheduler address such as "
                        "tcp://10.0.0.5:8786", sched)
            sched = None
        elif kind != "dask":
            ctx.problem(("executor", "scheduler"), "a scheduler address needs kind: dask "
                        f"(kind is {kind})", sched)
            sched = None
    return ExecutorSpec(kind=kind, workers=workers, scheduler=sched)


def load_study(path: str | os.PathLike, *, check_points: bool = True) -> Study:
    """Read and validate a study file and resolve its jobs.

    Parameters
    ----------
    path
        The YAML study file.
    check_points
        Validate every multi-key design point as a whole (rules across keys, such as the
        lattice spacing against the box). Each distinct value of each key and the base are
        always validated.

    Returns
    -------
    Study

    Raises
    ------
    ConfigError
        With every problem found, each as ``<file>:<line>: <key>: <rule>, but got <value>``.
    """
    doc = read_yaml(path)
    ctx = Context.for_document(doc)
    data = doc.data
    if doc.data is None and doc.problems:
        ctx.raise_if_problems()
    if not isinstance(data, dict):
        ctx.problem((), f"expected a study: a mapping with keys {', '.join(TOP_KEYS)}", data)
        ctx.raise_if_problems()
    for k in data:
        if k not in TOP_KEYS:
            ctx.problem((k,), unknown_key_rule(k, TOP_KEYS), k, key=True)
    name = data.get("study")
    if not isinstance(name, str) or not name.strip():
        ctx.problem(("study",), "expected a non-empty name such as porosity_sweep", name)
        name = "study"
    reps = _int(ctx, ("replicates",), data.get("replicates"), 1, 1,
                "must be an integer >= 1")
    seed = _int(ctx, ("seed",), data.get("seed"), 0, 0, "must be an integer >= 0")
    out = data.get("output", f"results/{name}")
    if not isinstance(out, str) or not out.strip():
        ctx.problem(("output",), "expected a folder path such as results/porosity_sweep", out)
        out = f"results/{name}"
    executor = _executor(ctx, data.get("executor"))
    on_error = data.get("on_error", "continue")
    if on_error not in ("continue", "stop"):
        ctx.problem(("on_error",), "must be continue (record the failure, run the other jobs) "
                    "or stop (cancel the pending jobs)", on_error)
    optimize = data.get("optimize")
    if optimize is not None and not isinstance(optimize, dict):
        ctx.problem(("optimize",), "expected a mapping (objective, variables, algorithm, "
                    "max_evals)", optimize)
        optimize = None
    space = parse_design(ctx, ("design",), data.get("design"), root_seed=seed)
    base = data.get("base")
    if "base" not in data:
        ctx.problem(("base",), "required key is missing (the job config every job starts "
                    "from: geometry, solver, mesh)", None)
        base_cfg = FAILED
    else:
        base_cfg = parse_job(ctx, ("base",), base)
    jobs = None
    if base_cfg is not FAILED:   # design values are checked even when other keys have problems
        clean = not ctx.problems
        jobs = resolve_jobs(ctx, base, base_cfg, space, reps, seed,
                            check_points=check_points and clean)
    ctx.raise_if_problems()
    assert jobs is not None
    return Study(name=name, source=Path(path), output=Path(out), base=base,
                 base_config=base_cfg, space=space, replicates=reps, seed=seed,
                 executor=executor, on_error=on_error, optimize=optimize, jobs=jobs)

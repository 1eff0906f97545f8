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

The top level is a declarative section (:func:`study_spec`; the ``executor`` block is
:data:`EXECUTOR`): ``base`` is parsed by the job spec, ``design`` by the design grammar
(:func:`optiporous.study.space.design`).  The jobs, and for ``optiporous optimize`` the
``optimize`` block, are then resolved against the parsed base in the same pass.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from optiporous.config.fields import choice
from optiporous.config.job import parse_job
from optiporous.config.load import (
    FAILED,
    Check,
    Context,
    Field,
    Invalid,
    KeyPath,
    Section,
    Value,
    accepts,
    read_yaml,
)
from optiporous.config.reference import ConfigKind
from optiporous.errors import OptiporousError
from optiporous.study.fields import KEEP, ON_ERROR, parse_keep, parse_on_error, text, whole
from optiporous.study.jobs import JobSet, resolve_jobs
from optiporous.study.samplers import SAMPLERS
from optiporous.study.space import AXIS_KINDS, BLOCKS, DesignSpace, design

__all__ = [
    "EXECUTOR",
    "EXECUTORS",
    "KEEP",
    "ON_ERROR",
    "STUDY_REFERENCE",
    "TOP_KEYS",
    "ExecutorSpec",
    "Study",
    "load_study",
    "study_spec",
]

TOP_KEYS = (
    "study",
    "base",
    "design",
    "replicates",
    "seed",
    "executor",
    "on_error",
    "keep",
    "output",
    "optimize",
)
EXECUTORS = ("serial", "process", "dask")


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

    def override(
        self, kind: str | None = None, workers: int | None = None, scheduler: str | None = None
    ) -> ExecutorSpec:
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
            spec = ExecutorSpec(
                kind=kind,
                workers=spec.workers,
                scheduler=spec.scheduler if kind == "dask" else None,
            )
        if workers is not None:
            if workers < 1:
                raise OptiporousError(f"--workers must be >= 1, but got {workers}")
            spec = replace(spec, workers=workers)
        if scheduler is not None:
            if spec.kind != "dask":
                raise OptiporousError(
                    f"--scheduler needs --executor dask, but got --executor "
                    f"{spec.kind}; drop --scheduler or use --executor dask"
                )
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
    keep
        What each job keeps in its folder besides config and result (:data:`KEEP`).
    optimize
        The ``optimize`` block as written (not used by plan and run), or None.
    jobs
        The resolved jobs.
    optimize_spec
        The ``optimize`` block parsed (an
        :class:`~optiporous.optimize.spec.OptimizeSpec`) where :func:`load_study` was asked
        to parse it, else None.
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
    optimize_spec: Any = None
    keep: tuple[str, ...] = ()

    @property
    def keys(self) -> list[str]:
        """Dotted design keys."""
        return self.jobs.keys

    @property
    def hash(self) -> str:
        """SHA-256 of the canonical resolved study: name, design keys and job ids in order
        (so: of the base, design values, replicates and seeds as resolved; not of comments,
        key order, number formatting, output folder or executor)."""
        text = json.dumps(
            {"study": self.name, "keys": self.keys, "jobs": [j.id for j in self.jobs]},
            separators=(",", ":"),
        )
        return hashlib.sha256(text.encode()).hexdigest()


# ---------------------------------------------------------------- field parsers
def _scheduler_needs_dask(v: dict[str, Any], given: Mapping[str, Any]) -> Iterator[tuple[str, str]]:
    if v["scheduler"] is not None and v["kind"] != "dask":
        yield "scheduler", f"a scheduler address needs kind: dask (kind is {v['kind']})"


EXECUTOR = Section(
    ExecutorSpec,
    (
        Field(
            "kind",
            choice(*EXECUTORS),
            doc="`serial`: in this process; `process`: a local process pool; `dask`: a Dask "
            "LocalCluster, or the cluster of `scheduler`.",
        ),
        Field(
            "workers",
            whole(1, "the number of worker processes must be an integer >= 1", None),
            nullable=True,
            doc="Worker processes; `null`: one per CPU core (ignored by `serial` and by dask "
            "with a `scheduler`).",
        ),
        Field(
            "scheduler",
            text("expected a scheduler address such as tcp://10.0.0.5:8786", "address"),
            nullable=True,
            doc="Address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786; `null`: a "
            "LocalCluster.",
        ),
    ),
    checks=(
        Check(
            ("kind", "scheduler"),
            _scheduler_needs_dask,
            doc="a `scheduler` needs `kind: dask`.",
        ),
    ),
    doc="Where the jobs run (`--executor`, `--workers`, `--scheduler` on the command line "
    "override it).",
)


@accepts(Value("mapping", section=EXECUTOR))
def _executor(ctx: Context, path: KeyPath, value: Any) -> Any:
    if value is None:
        return ExecutorSpec()
    if not isinstance(value, dict):
        raise Invalid(
            "expected a mapping such as {kind: process, workers: 2} "
            f"(kind: {', '.join(EXECUTORS)})"
        )
    return ctx.section(path, value, EXECUTOR)


@accepts(Value("mapping", allowed="the keys of the `optimize` block below"))
def _optimize_block(ctx: Context, path: KeyPath, value: Any) -> dict[str, Any]:
    # only its shape: `optiporous optimize` parses it (load_study's optimize), plan and run
    # ignore it
    if not isinstance(value, dict):
        raise Invalid("expected a mapping (objective, variables, algorithm, max_evals)")
    return value


@dataclass(frozen=True)
class _StudyFile:
    """The study file's keys, parsed (``output`` None: ``results/<study>``)."""

    study: str
    base: Any
    design: DesignSpace = dataclasses.field(default_factory=DesignSpace)
    replicates: int = 1
    seed: int = 0
    executor: ExecutorSpec = ExecutorSpec()
    on_error: str = "continue"
    keep: tuple[str, ...] = ()
    output: str | None = None
    optimize: dict[str, Any] | None = None


_SEED = whole(0, "must be an integer >= 0", 0)


_DESIGN = Value(
    "mapping",
    choices=BLOCKS,
    allowed=f"axes {{{' | '.join(AXIS_KINDS)}: ...}}; sampler kinds {', '.join(SAMPLERS)}",
)


def study_spec(root_seed: int = 0) -> Section:
    """The spec of a study file's top level (``root_seed``: the default seed of a sampler in
    ``design``, the study's ``seed``)."""
    return Section(
        _StudyFile,
        (
            Field(
                "study",
                text("expected a non-empty name such as porosity_sweep", "name"),
                required=True,
                doc="Name of the study: the title of its plots and the default output folder.",
            ),
            Field(
                "base",
                parse_job,
                required=True,
                doc="The job config every job starts from (see the job config); its "
                "`pores_file` is relative to the study file's folder.",
            ),
            Field(
                "design",
                accepts(_DESIGN)(design(root_seed)),
                doc="Dotted job keys to vary: a `product` and/or `zip` of axes, or a `sampler` "
                "(lhs, sobol) over bounds; the points are the product of the blocks.",
            ),
            Field(
                "replicates",
                whole(1, "must be an integer >= 1", 1),
                doc="Jobs per design point; replicate r has the same seed at every point "
                "(common random numbers).",
            ),
            Field(
                "seed",
                _SEED,
                doc="Root seed: each replicate's `geometry.seed` is derived from it (the base's "
                "is replaced); also the default seed of a `sampler`.",
            ),
            Field("executor", _executor, doc="Where the jobs run."),
            Field(
                "on_error",
                parse_on_error,
                doc="`continue`: record a failed job and run the others; `stop`: cancel the "
                "pending jobs.",
            ),
            Field(
                "keep",
                parse_keep,
                doc="What each job keeps in jobs/<id>/ besides its config and result: "
                "`geometry` (pores.csv, metrics.json), `pictures` (slices, mesh, temperature), "
                "`fields` (fields.vti for ParaView); a stored job is not rerun for it "
                "(`optiporous show` rebuilds any job); the workers write the files, so with a "
                "remote Dask scheduler they land on the workers' disks; `optimize` ignores it.",
            ),
            Field(
                "output",
                text("expected a folder path such as results/porosity_sweep", "path"),
                doc="Output folder (jobs/, results.csv, summary.csv, plots), relative to the "
                "working directory; default results/<study>.",
            ),
            Field(
                "optimize",
                _optimize_block,
                nullable=True,
                doc="The optimizer's block, read by `optiporous optimize` (`plan` and `run` "
                "ignore it).",
            ),
        ),
        doc="Read by `optiporous plan|run STUDY.yaml` and `optiporous optimize STUDY.yaml`: a "
        "`base` job config, a `design` of job keys to vary, and how the jobs run.",
    )


#: The study file in the config reference (:mod:`optiporous.config.reference`).
STUDY_REFERENCE = ConfigKind("Study file", study_spec())


def _root_seed(data: dict) -> int:
    """The study's seed as its field parses it (0 where it has a problem, which the field
    reports): the design's field needs it, and the fields of one section do not see each
    other's values."""
    seed = Context("").run(_SEED, ("seed",), data.get("seed"))
    return 0 if seed is FAILED else seed


#: Parses a study's optimize block: ``(ctx, path, block, base, seed) -> spec or FAILED``,
#: where ``base`` is the base as written (None where it has problems) and ``seed`` the
#: study's seed.
OptimizeParser = Callable[[Context, KeyPath, Any, dict[str, Any] | None, int], Any]


def load_study(
    path: str | os.PathLike, *, check_points: bool = True, optimize: OptimizeParser | None = None
) -> Study:
    """Read and validate a study file and resolve its jobs.

    Parameters
    ----------
    path
        The YAML study file.
    check_points
        Validate every multi-key design point as a whole (rules across keys, such as the
        lattice spacing against the box). Each distinct value of each key and the base are
        always validated.
    optimize
        Parser of the ``optimize`` block (:func:`optiporous.optimize.spec.parse_optimize`),
        run in the same pass, so that its problems come with the study's; None (plan, run):
        the block is only checked to be a mapping and ``Study.optimize_spec`` is None.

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
    spec = study_spec(_root_seed(data))
    values, failed = ctx.parse_fields((), data, spec)
    ok = {**spec.defaults(), **{k: v for k, v in values.items() if v is not FAILED}}
    base, base_cfg = data.get("base"), values["base"]
    jobs = opt_spec = None
    if base_cfg is not FAILED:  # design values are checked even when other keys have problems
        clean = not ctx.problems
        jobs = resolve_jobs(
            ctx,
            base,
            base_cfg,
            ok["design"],
            ok["replicates"],
            ok["seed"],
            check_points=check_points and clean,
        )
    if optimize is not None and values.get("optimize") is not FAILED:
        opt_spec = optimize(
            ctx,
            ("optimize",),
            data.get("optimize"),
            None if base_cfg is FAILED else base,
            ok["seed"],
        )
    parsed = ctx.complete_section((), data, spec, values, failed)
    ctx.raise_if_problems()
    assert jobs is not None and parsed is not FAILED
    return Study(
        name=parsed.study,
        source=Path(path),
        output=Path(parsed.output or f"results/{parsed.study}"),
        base=base,
        base_config=base_cfg,
        space=parsed.design,
        replicates=parsed.replicates,
        seed=parsed.seed,
        executor=parsed.executor,
        on_error=parsed.on_error,
        keep=parsed.keep,
        optimize=parsed.optimize,
        jobs=jobs,
        optimize_spec=opt_spec,
    )

"""Jobs of a study: fully resolved job configs, their seeds and their ids.

A job is the study's ``base`` with the values of one design point set at their dotted keys and
the seed of one replicate at ``geometry.seed``. Replicate ``r`` gets the seed
``SeedSequence(root).generate_state(replicates)[r] % 2**31`` at every design point (common
random numbers: differences between design points are not blurred by different packings).

The job id is the SHA-256 (first 16 hex digits) of the canonical JSON of the resolved config
(:func:`optiporous.config.job.job_config_to_dict`: SI numbers, sorted keys, no whitespace)
together with :data:`RESULT_SCHEMA`. Key order, units and float spelling (``0.5`` or ``5e-1``,
``500 um`` or ``0.5 mm``) do not change it; any change of the job does; the study's name,
output folder, executor and comments do not enter it.

Resolution is cheap enough for ``optiporous plan`` on 10,000 jobs: the base is validated once;
each *distinct* value of each design key is validated once (problems name its file:line); a
design point is then the canonical base with the canonical values substituted, and
(optionally) validated as a whole for rules across keys, such as the lattice spacing versus
the box. A key whose value changes the config elsewhere than at the key (a size distribution's
``kind``, say) falls back to resolving its design points one by one. These shortcuts live in
:mod:`optiporous.study._fastjobs`; ``resolve_jobs(..., fast=False)`` is the plain
implementation (every job parsed, canonicalised and hashed whole) that they must agree with.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from optiporous.config.job import job_config_from_dict, job_config_to_dict, parse_job
from optiporous.config.load import Context, KeyPath, format_path
from optiporous.study._fastjobs import (
    ABSENT,
    MAX_REPORTED,
    IdTemplate,
    MemoContext,
    PointBuilder,
    check_axis,
    display,
)
from optiporous.study.space import DesignSpace, get_dotted, with_dotted

__all__ = [
    "RESULT_SCHEMA",
    "Job",
    "JobSet",
    "config_id",
    "job_id",
    "replicate_seeds",
    "resolve_jobs",
]

#: Version of the result a job produces; part of every job id (bump it when a job's
#: results change meaning, so that stored results are recomputed).
RESULT_SCHEMA = "job-3"


def config_id(config: dict[str, Any]) -> str:
    """Job id of a canonical job config dict (see the module docstring)."""
    return _digest(
        json.dumps({"schema": RESULT_SCHEMA, "job": config}, sort_keys=True, separators=(",", ":"))
    )


def _digest(text: str) -> str:
    """The job id of a canonical id text: its SHA-256, first 16 hex digits."""
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def job_id(cfg) -> str:
    """Job id of a :class:`~optiporous.config.schema.JobConfig`."""
    return config_id(job_config_to_dict(cfg))


def replicate_seeds(root_seed: int, replicates: int) -> list[int]:
    """Seed of each replicate, derived from the root seed with ``numpy.random.SeedSequence``."""
    return [
        int(s) % (2**31)
        for s in np.random.SeedSequence(root_seed).generate_state(replicates).tolist()
    ]


@dataclass(frozen=True, slots=True)
class Job:
    """One job of a study.

    Attributes
    ----------
    index
        Position in the study (design point major, replicate minor).
    id
        Hash of the resolved config (the folder name under ``output/jobs``).
    point
        Index of the design point.
    replicate
        Replicate number (0-based).
    seed
        ``geometry.seed`` of the job.
    """

    index: int
    id: str
    point: int
    replicate: int
    seed: int


class JobSet:
    """The jobs of a study with their design values and (lazily built) configs.

    Parameters
    ----------
    keys
        Dotted design keys.
    design
        Display value of every key at every design point (SI number, bool or name; JSON text
        for a mapping).
    configs
        Canonical job config dict of every design point (seed not yet set).
    jobs
        The jobs, in study order.
    """

    def __init__(self, keys: list[str], design: list[tuple], configs: list[dict], jobs: list[Job]):
        self.keys = keys
        self._design = design
        self._configs = configs
        self.jobs = jobs

    def __len__(self) -> int:
        return len(self.jobs)

    def __iter__(self):
        return iter(self.jobs)

    def __getitem__(self, i: int) -> Job:
        return self.jobs[i]

    @property
    def n_points(self) -> int:
        """Number of design points."""
        return len(self._configs)

    def design(self, job: Job) -> dict[str, Any]:
        """``{dotted key: value}`` of the job's design point."""
        return dict(zip(self.keys, self._design[job.point]))

    def config(self, job: Job) -> dict[str, Any]:
        """Canonical config dict of the job (shares unchanged parts with other jobs: read it,
        do not modify it)."""
        return with_dotted(self._configs[job.point], "geometry.seed", job.seed)

    def job_config(self, job: Job):
        """The job's :class:`~optiporous.config.schema.JobConfig`."""
        return job_config_from_dict(self.config(job), source=f"job {job.id}")


class _Recorder(Context):
    """A context that keeps each problem as ``(path, rule, value)``."""

    def __init__(self, base_dir: Path | None):
        super().__init__("<job>", base_dir=base_dir)
        self.found: list[tuple[KeyPath, str, Any]] = []

    def problem(self, path: KeyPath, rule: str, value: Any, *, key: bool = False) -> None:
        self.found.append((tuple(path), rule, value))


def resolve_jobs(
    ctx: Context,
    base: dict,
    base_cfg,
    space: DesignSpace,
    replicates: int,
    root_seed: int,
    *,
    check_points: bool = True,
    fast: bool = True,
) -> JobSet | None:
    """Resolve and validate every job of a study; problems go to ``ctx``.

    Parameters
    ----------
    ctx
        The study's context (file:line of the design values).
    base
        The study's ``base`` as read (raw values with units).
    base_cfg
        ``base`` parsed (a valid JobConfig).
    space
        The design grammar's points.
    replicates, root_seed
        Replicates per design point and the study's root seed.
    check_points
        Validate every design point as a whole (rules across keys, such as the lattice
        spacing against the box); each distinct value of a key is validated on its own
        anyway (the bounds only, for a sampled key).
    fast
        Resolve by the fast path (:mod:`optiporous.study._fastjobs`); False: the plain
        implementation, every design point parsed and encoded whole (slow; the reference the
        fast path is tested against; it validates every point as a whole).

    Returns
    -------
    JobSet or None
        None where a problem was found.
    """
    if not fast:
        return _resolve_plain(ctx, base, space, replicates, root_seed)
    canon_base = job_config_to_dict(base_cfg)
    cap = MemoContext(ctx.base_dir)
    axes = [check_axis(ctx, cap, base, canon_base, a) for a in space.axes]
    if any(x is None for x in axes):
        return None
    build = PointBuilder(cap, base, canon_base, space, axes, check_points)
    configs: list[dict] = []
    design: list[tuple] = []
    failed: list[tuple[int, list]] = []
    for p, point in enumerate(space.points):
        slots = build.slots(point)
        d, found = build.config(point, slots)
        design.append(build.shown(d, slots))
        if found:
            failed.append((p, found))
        configs.append(d)
    if failed:
        _report_points(ctx, space, failed)
        return None
    seeds = replicate_seeds(root_seed, replicates)
    template = IdTemplate(canon_base, list(space.keys), RESULT_SCHEMA) if build.all_local else None
    return JobSet(
        list(space.keys),
        design,
        configs,
        _number_jobs(configs, seeds, space.keys, canon_base, template),
    )


def _report_points(ctx: Context, space: DesignSpace, failed: list[tuple[int, list]]) -> None:
    """Report the problems of the first invalid design points (``(point, problems)`` each),
    then how many points are invalid."""
    reported = 0
    for p, found in failed:
        if reported >= MAX_REPORTED:
            break
        at = ", ".join(f"{k} = {v!r}" for k, v in zip(space.keys, space.values(p)))
        for path, rule, value in found:
            reported += 1
            ctx.problem(
                ("design",),
                f"the design point {at} gives an invalid job: {format_path(path)}: {rule}",
                value,
                key=True,
            )
    if len(failed) > reported:
        ctx.problem(
            ("design",),
            f"{len(failed)} of {len(space.points)} design points give "
            "invalid jobs (the first ones are listed); change the design so that "
            "every combination is a valid job, or use zip for coupled keys",
            len(failed),
            key=True,
        )


def _number_jobs(
    configs: list[dict],
    seeds: list[int],
    keys: list[str],
    canon_base: dict,
    template: IdTemplate | None,
) -> list[Job]:
    """The jobs of every design point and replicate, with their ids.

    Where a point differs from the base only in its design values (``template`` given), its
    canonical text is the base's with those values and the seed filled in: the same text as
    :func:`config_id` encodes, without encoding the whole config again for every job.
    """
    jobs: list[Job] = []
    for p, d in enumerate(configs):
        geo = d["geometry"]
        leaves = (
            [get_dotted(d, k, ABSENT) for k in keys]
            if template is not None and d is not canon_base
            else None
        )
        for r, seed in enumerate(seeds):
            text = template.text(leaves + [seed]) if leaves is not None else None
            if text is None:
                jd = {**d, "geometry": {**geo, "seed": seed}}
                jobs.append(Job(len(jobs), config_id(jd), p, r, seed))
            else:
                jobs.append(Job(len(jobs), _digest(text), p, r, seed))
    return jobs


def _resolve_plain(
    ctx: Context, base: dict, space: DesignSpace, replicates: int, root_seed: int
) -> JobSet | None:
    """:func:`resolve_jobs` the plain way: each design point is the raw base with its raw
    values set, parsed, canonicalised and hashed with each replicate's seed."""
    configs: list[dict] = []
    design: list[tuple] = []
    ok = True
    for p in range(len(space.points)):
        values = space.values(p)
        doc = base
        for key, v in zip(space.keys, values):
            doc = with_dotted(doc, key, v)
        rec = _Recorder(ctx.base_dir)
        cfg = parse_job(rec, (), doc)
        if rec.found:
            ok = False
            at = ", ".join(f"{k} = {v!r}" for k, v in zip(space.keys, values))
            for path, rule, value in rec.found:
                ctx.problem(
                    ("design",),
                    f"the design point {at} gives an invalid job: {format_path(path)}: {rule}",
                    value,
                    key=True,
                )
            continue
        canon = job_config_to_dict(cfg)
        configs.append(canon)
        design.append(
            tuple(display(get_dotted(canon, k, None), v) for k, v in zip(space.keys, values))
        )
    if not ok:
        return None
    seeds = replicate_seeds(root_seed, replicates)
    jobs = [
        Job(p * len(seeds) + r, config_id(with_dotted(d, "geometry.seed", seed)), p, r, seed)
        for p, d in enumerate(configs)
        for r, seed in enumerate(seeds)
    ]
    return JobSet(list(space.keys), design, configs, jobs)

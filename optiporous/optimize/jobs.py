"""The optimizer's evaluations as stored study jobs, run in batches on the study's executor.

An evaluation at ``x`` is the replicates of ``base`` with ``x`` set (the same seeds at every
``x``: common random numbers), each a job stored like a study job (``output/jobs/<id>/``).
:meth:`Jobs.evaluate` takes a batch of points: it replays every stored current job and hands
all the others to :func:`~optiporous.study.worker.compute_jobs` in one submission, so the
executor's workers run the points of a batch (a Latin hypercube, say) in parallel.

Infeasible designs.  A job whose geometry cannot be made fails in the porosity calibration
(:mod:`optiporous.geometry.porosity`) with an ``OptiporousError`` (or, from the packing, a
``JammingError``) whose message names the key, ``geometry.pores.porosity: ... is above the
jamming density ...`` / ``... is not reachable ...`` / ``calibration did not reach ...``;
and a design whose longest pores exceed half the box (``pores must be smaller than half the
periodic cell ...``, from the pore index) cannot be made in that box either.
The worker stores the error as one line that starts with the exception's class name
(``OptiporousError: geometry.pores.porosity: ...``), so :func:`infeasible_reason` tells such
a design from a crash by the class and the key; every other failure (a solver error, a
job the executor lost, any other exception) is a crash.  An infeasible job is as
deterministic as a finished one, so a stored one is replayed, not recomputed.

With ``optimize.infeasible.penalty`` an evaluation with an infeasible replicate is that
penalty (``feasible`` False, the reason in ``note``); without it, or for a crash, the
evaluation raises :class:`EvaluationFailed` and the run stops.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from optiporous.config.job import job_config_to_dict, parse_job
from optiporous.config.load import Context
from optiporous.errors import OptiporousError
from optiporous.study.fingerprint import is_current

__all__ = ["EvaluationFailed", "Jobs", "Point", "infeasible_reason"]

#: The stored one-line error of a design whose geometry cannot be made: the exception's class
#: and the message of the porosity calibration, which names the key it cannot meet.
INFEASIBLE_ERROR = re.compile(
    r"^(?:OptiporousError|JammingError): "
    r"(geometry\.pores\.porosity: .*|pores must be smaller than half the periodic cell.*)$"
)


class EvaluationFailed(OptiporousError):
    """A job of an evaluation failed: the optimization stops (exit code 1)."""

    exit_code = 1


def infeasible_reason(record: dict[str, Any] | None) -> str | None:
    """Why the stored job ``record`` has no geometry (the calibration's message), or None
    where it is not such a failure (finished, missing, or a crash)."""
    if not record or record.get("status") != "failed":
        return None
    m = INFEASIBLE_ERROR.match(str(record.get("error") or ""))
    return m.group(1) if m else None


@dataclass
class Point:
    """One evaluation: the objective over the replicates at a design.

    ``mean`` is the penalty and ``std`` NaN where the design is infeasible (``feasible``
    False, ``note`` the reason); ``seconds`` is the compute time of its jobs as stored.
    """

    x: tuple[float, ...]
    mean: float
    std: float
    job_ids: list[str]
    seconds: float
    values: list[float] = field(default_factory=list)
    feasible: bool = True
    note: str = ""

    def result(self) -> tuple[float, float, dict]:
        """``(mean, std, info)`` as :func:`~optiporous.optimize.driver.minimize` takes it."""
        return (
            self.mean,
            self.std,
            {
                "job_ids": self.job_ids,
                "n": len(self.job_ids),
                "seconds": self.seconds,
                "feasible": self.feasible,
                "note": self.note,
            },
        )


class Jobs:
    """Evaluations as stored study jobs (cached by id), run with the study's executor.

    Parameters
    ----------
    study
        The loaded study (its ``optimize_spec``, base, seed, replicates, output).
    executor
        An open executor (:func:`optiporous.study.executors.make_executor`).
    """

    def __init__(self, study, executor):
        from optiporous.study.jobs import replicate_seeds
        from optiporous.study.store import JobStore

        self.study, self.spec, self.executor = study, study.optimize_spec, executor
        self.seeds = replicate_seeds(study.seed, study.replicates)
        self.store = JobStore(study.output)
        self.replayed = 0
        self.ran = 0
        self.stale = 0  # stored jobs of other code, recomputed
        self.job_s: dict[str, float] = {}  # the stored compute time of every job seen
        #: where set, told ``(0, total)`` as a batch of several jobs starts and ``(done,
        #: total)`` after each of its jobs
        self.on_job: Callable[[int, int], None] | None = None

    def configs(self, x: Sequence[float], seeds: Sequence[int]) -> list[dict]:
        """Canonical config dicts of the replicates (``seeds``) at ``x``."""
        from optiporous.study.space import set_dotted

        d = copy.deepcopy(self.study.base)
        for key, v in zip(self.spec.keys, x):
            set_dotted(d, key, float(v))
        out = []
        for s in seeds:
            set_dotted(d, "geometry.seed", int(s))
            ctx = Context(str(self.study.source), None, None, Path(self.study.source).parent)
            cfg = parse_job(ctx, (), copy.deepcopy(d))
            if ctx.problems:
                raise EvaluationFailed(
                    f"the point {dict(zip(self.spec.keys, x))} gives an "
                    f"invalid job: {ctx.problems[0]}"
                )
            out.append(job_config_to_dict(cfg))
        return out

    def __call__(self, x: Sequence[float]) -> tuple[float, float, dict]:
        """One evaluation, as the driver's objective."""
        return self.evaluate([x])[0].result()

    def evaluate(
        self, xs: Sequence[Sequence[float]], seeds: Sequence[int] | None = None
    ) -> list[Point]:
        """Evaluate the points ``xs`` (one batch: every job to compute is submitted at once)
        with the replicates ``seeds`` (default the study's).

        Raises
        ------
        EvaluationFailed
            At the first point (in order) with a crashed job, or with an infeasible one where
            no penalty is set; every job of the batch is computed and stored first.
        """
        from optiporous.study.jobs import config_id

        seeds = self.seeds if seeds is None else list(seeds)
        points = [tuple(float(v) for v in x) for x in xs]
        configs = [self.configs(x, seeds) for x in points]
        ids = [[config_id(c) for c in cs] for cs in configs]
        records = self._records(points, configs, ids, seeds)
        return [self._point(x, row, records) for x, row in zip(points, ids)]

    def _replayable(self, rec: dict | None) -> bool:
        return (
            rec is not None
            and is_current(rec)
            and (rec.get("status") == "ok" or infeasible_reason(rec) is not None)
        )

    def _records(self, points, configs, ids, seeds) -> dict[str, dict]:
        """The record of every job of the batch: stored ones replayed, the others computed."""
        from optiporous.study.worker import compute_jobs, job_record

        records = {i: self.store.load(i) for row in ids for i in row}
        todo: list[tuple[int, int]] = []  # (point, replicate) of the jobs to compute
        queued: set[str] = set()
        for p, row in enumerate(ids):
            for r, i in enumerate(row):
                if self._replayable(records[i]) or i in queued:
                    continue
                queued.add(i)
                todo.append((p, r))
                self.stale += records[i] is not None and not is_current(records[i])
        self.replayed += sum(len(row) for row in ids) - len(todo)

        def record(pos: int, res: dict) -> dict:
            p, r = todo[pos]
            design = dict(zip(self.spec.keys, points[p]))
            return job_record(res, design=design, replicate=r, seed=int(seeds[r]))

        payloads = [{"id": ids[p][r], "config": configs[p][r]} for p, r in todo]
        if self.on_job is not None and len(payloads) > 2:
            self.on_job(0, len(payloads))
        for done, (_, res, rec) in enumerate(
            compute_jobs(self.executor, payloads, self.store, record), 1
        ):
            records[res["id"]] = rec
            self.ran += 1
            if self.on_job is not None and len(payloads) > 2:
                self.on_job(done, len(payloads))
        return records

    def _point(self, x: tuple[float, ...], ids: list[str], records: dict[str, dict]) -> Point:
        """The evaluation at ``x`` from its jobs' records (raising for a failed one)."""
        design = dict(zip(self.spec.keys, x))
        for i in ids:
            self.job_s[i] = float(records[i].get("job_s") or 0.0)
        # the compute time of the jobs as stored: a replay reports what the run cost
        seconds = sum(self.job_s[i] for i in ids)
        bad = [i for i in ids if records[i].get("status") != "ok"]
        crashed = [i for i in bad if infeasible_reason(records[i]) is None]
        if crashed or (bad and self.spec.infeasible is None):
            first = (crashed or bad)[0]
            raise EvaluationFailed(
                f"job {first} of the evaluation at {design} failed: "
                f"{records[first].get('error')} (log: {self.store.folder(first) / 'log.txt'})"
            )
        if bad:
            why = infeasible_reason(records[bad[0]])
            note = f"infeasible ({len(bad)} of {len(ids)} replicates): {why}"
            return Point(
                x, self.spec.infeasible.penalty, float("nan"), ids, seconds, [], False, note
            )
        vals = np.array([float(records[i][self.spec.objective]) for i in ids])
        std = float(vals.std(ddof=1)) if len(vals) > 1 else 0.0
        return Point(x, float(vals.mean()), std, ids, seconds, vals.tolist())

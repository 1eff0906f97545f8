"""``optiporous optimize STUDY.yaml``: nlopt over dotted job keys, every evaluation a job.

Study file: the usual ``study``, ``base``, ``replicates``, ``seed``, ``executor``, ``output``
(no ``design``: the optimizer chooses the points) and::

    optimize:
      objective: k_eff_W_mK                 # a result column (default k_eff_W_mK), minimised
      variables:                            # dotted job keys and their bounds [low, high]
        geometry.pores.asphericity: [1.0, 2.0]
        geometry.pores.orientation.polar: [0 deg, 90 deg]
      initial: {geometry.pores.asphericity: 1.0}   # optional; default the centre
      algorithm: GN_DIRECT_L                # LN_BOBYQA LN_COBYLA LN_NELDERMEAD LN_SBPLX
                                            # GN_DIRECT_L GN_CRS2_LM GN_ISRES
      max_evals: 40
      xtol_rel: 1.0e-3
      ftol_rel: 1.0e-4
      seed: 3                               # GN_* and the Latin hypercube; default: study's
      polish: {algorithm: LN_BOBYQA, max_evals: 10}   # optional local stage (LN_* only)
      infeasible: {penalty: 1.0}            # optional: a design without geometry -> penalty
      reevaluate: {replicates: 8}           # optional: the best design with more replicates
      compare_latin_hypercube: true         # optional: the same budget as a Latin hypercube

(parsed with the study, in the same pass: :mod:`optiporous.optimize.spec`).

An evaluation at ``x`` is the mean (and standard deviation) of the objective over the
``replicates`` jobs of ``base`` with ``x`` set — the same seeds at every ``x`` (common random
numbers), so the objective is deterministic and nlopt's derivative-free methods apply.  The
porosity stays at the base value: each job calibrates its packing to it.  Each job is stored
like a study job (``output/jobs/<id>/``), so rerunning an interrupted optimization replays
the finished evaluations from the store instantly (nlopt is deterministic for a given seed).

The run (:mod:`~optiporous.optimize.stages`): the main stage (``algorithm``, ``max_evals``);
where it ends normally, the ``polish`` from its best point, with its own budget; the
evaluations keep one running index.  A design whose geometry cannot be made (the porosity
calibration jams or cannot reach the porosity; :mod:`~optiporous.optimize.jobs`) gets the
``infeasible.penalty`` (never the best); without ``infeasible`` it stops the run, as any
other failed job does.  After the stages, where they ended normally
(:mod:`~optiporous.optimize.compare`): the best design re-evaluated with
``reevaluate.replicates`` (the first ones replayed), and the Latin-hypercube comparison: as
many evaluations as the stages made, in one batch, with the same replicates.

Outputs in ``output`` (:mod:`~optiporous.optimize.outputs`):

* ``evaluations.csv`` (after every evaluation): evaluation (the running index), stage (the
  algorithm, e.g. ``GN_DIRECT_L``, or ``LN_BOBYQA (polish)``), the variables (an angle in
  degrees, as ``<key>_deg``), objective mean / std (empty where infeasible) / n, feasible,
  note (why infeasible), seconds (the compute time of its jobs, summed over the replicates,
  as stored: the same on a replay), job ids;
* ``latin_hypercube.csv`` (the comparison: the same columns, stage ``latin hypercube``);
* ``best.json``: the best design (also as a config writes it), its objective mean and std,
  the start, ``stages`` (each stage's algorithm, nlopt result code and name, evaluations),
  ``result_code`` / ``result`` of the last stage run, the evaluations and how many were
  infeasible, ``jobs`` (distinct jobs) and ``compute_s`` (their stored compute seconds),
  ``reevaluated`` (replicates, mean, std, sem = std / sqrt(replicates), job ids),
  ``latin_hypercube`` (evaluations, seed, best design, its mean and std,
  ``optimizer_beats_latin_hypercube``, the difference and the difference in units of the
  combined replicate std), the error that stopped the run, and ``best_geometry``;
* ``convergence.png``, and ``best/`` with the best design's geometry (replicate 0):
  pores.csv, metrics.json, slices.png, mesh (STL) and mesh.png, and design.json.

How many jobs ran and were replayed is in the closing line, not in a file: a rerun that
replays every job writes no file whose bytes would not change (best/ is not regenerated when
``design.json`` already names the job), so it leaves the folder as it was.  A failed
evaluation stops the run with its error; nlopt's RoundoffLimited / ForcedStop and Ctrl-C stop
it too — every stop writes what it has.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from optiporous.errors import OptiporousError
from optiporous.io import atomic_write_json
from optiporous.optimize.compare import (
    compare_record,
    latin_hypercube,
    reevaluate,
)
from optiporous.optimize.driver import Evaluation, Outcome, best_of
from optiporous.optimize.jobs import EvaluationFailed, Jobs
from optiporous.optimize.outputs import (
    evaluations_csv,
    geometry_is_current,
    geometry_record,
    plot_convergence,
    write_best_geometry,
    write_table,
)
from optiporous.optimize.spec import OptimizeSpec, check_against_study, parse_optimize
from optiporous.optimize.stages import run_stages, total_budget
from optiporous.study.display import format_value, written
from optiporous.study.lock import OutputLock

__all__ = ["EvaluationFailed", "optimize_study", "parse_optimize"]


@dataclass
class _Run:
    """What a run found: the stages' outcome, and what came after them."""

    outcome: Outcome
    stages: list[dict[str, Any]]
    jobs: Jobs
    error: BaseException | None = None
    reevaluated: dict[str, Any] | None = None
    lhs: list[Evaluation] | None = None
    lhs_record: dict[str, Any] | None = None


def _finite(v: float | None) -> float | None:
    return v if v is not None and math.isfinite(v) else None


def _best_record(study, spec: OptimizeSpec, run: _Run) -> dict:
    """The contents of ``best.json`` (deterministic: a replay writes the same bytes)."""
    outcome, jobs = run.outcome, run.jobs
    best, first = outcome.best, (outcome.evaluations[0] if outcome.evaluations else None)
    return {
        "study": study.name,
        "objective": spec.objective,
        "algorithm": spec.algorithm,
        "stages": run.stages,
        "result_code": outcome.result_code,
        "result": outcome.result,
        "design": dict(zip(spec.keys, best.x)) if best else None,
        # as a config would write it (angles with their unit, in degrees)
        "design_written": {k: written(k, float(v)) for k, v in zip(spec.keys, best.x)}
        if best
        else None,
        "objective_mean": best.value if best else None,
        "objective_std": best.std if best else None,
        "best_evaluation": best.index if best else None,
        "best_stage": best.stage if best else None,
        "evaluations": len(outcome.evaluations),
        "infeasible_evaluations": sum(not e.feasible for e in outcome.evaluations),
        "penalty": spec.infeasible.penalty if spec.infeasible else None,
        "replicates": study.replicates,
        "jobs": len(jobs.job_s),
        "compute_s": sum(jobs.job_s.values()),
        "start": dict(zip(spec.keys, first.x)) if first else None,
        "start_feasible": first.feasible if first else None,
        "start_objective_mean": first.value if first else None,
        "start_objective_std": _finite(first.std) if first else None,
        "reevaluated": run.reevaluated,
        "latin_hypercube": run.lhs_record,
        "error": None if run.error is None else f"{type(run.error).__name__}: {run.error}",
        "best_job_ids": best.info["job_ids"] if best else None,
    }


def _executor_spec(study, executor: str | None, workers: int | None, scheduler: str | None):
    """The study's executor spec with the command line's overrides (those not None)."""
    ex_spec = study.executor
    if executor is not None or workers is not None or scheduler is not None:
        from dataclasses import replace

        ex_spec = replace(
            ex_spec,
            **{
                k: v
                for k, v in (("kind", executor), ("workers", workers), ("scheduler", scheduler))
                if v is not None
            },
        )
    return ex_spec


def _line(spec: OptimizeSpec, ev: Evaluation, total: int, best: Evaluation | None) -> str:
    """The progress line of an evaluation: its place, stage, point, objective, best so far."""
    point = " ".join(
        f"{k.split('.')[-1]}={format_value(k, float(v))}" for k, v in zip(spec.keys, ev.x)
    )
    value = (
        f"{spec.objective}={ev.value:.6g} ± {ev.std:.2g}"
        if ev.feasible
        else f"{spec.objective}=penalty {ev.value:.6g}, {ev.note}"
    )
    so_far = f"best {best.value:.6g}" if best else "no feasible point yet"
    return f"[optimize] {ev.index + 1}/{total} {ev.stage}: {point} {value} ({so_far}, {ev.seconds:.1f} s)"


class _Progress:
    """Called with every evaluation: keeps ``evaluations.csv`` current and prints a line."""

    def __init__(self, spec: OptimizeSpec, out: Path, stream):
        self.spec, self.out, self.stream = spec, out, stream
        self.evals: list[Evaluation] = []

    def __call__(self, ev: Evaluation) -> None:
        self.evals.append(ev)
        self.write(final=False)
        line = _line(self.spec, ev, total_budget(self.spec), best_of(self.evals))
        print(line, file=self.stream, flush=True)

    def write(self, *, final: bool) -> None:
        text = evaluations_csv(self.spec, self.evals)
        write_table(self.out / "evaluations.csv", text, final=final)


def _after_stages(run: _Run, spec: OptimizeSpec, out: Path, stream) -> None:
    """The re-evaluation and the Latin-hypercube comparison (where asked for), into ``run``;
    a failed job or Ctrl-C is kept in ``run.error``, the rest is kept."""
    best = run.outcome.best
    try:
        if spec.reevaluate is not None and best is not None:
            n = spec.reevaluate.replicates
            print(f"[optimize] re-evaluating the best design with {n} replicates", file=stream)
            run.reevaluated = reevaluate(run.jobs, best, n)
        n_lhs = len(run.outcome.evaluations)
        if spec.compare_latin_hypercube and n_lhs:
            print(f"[optimize] latin hypercube: {n_lhs} evaluations in one batch", file=stream)
            run.lhs = latin_hypercube(run.jobs, n_lhs)
            for ev in run.lhs:
                print(_line(spec, ev, n_lhs, best_of(run.lhs[: ev.index + 1])), file=stream)
            write_table(out / "latin_hypercube.csv", evaluations_csv(spec, run.lhs), final=True)
            run.lhs_record = compare_record(spec, best, run.lhs)
    except (OptiporousError, KeyboardInterrupt) as e:
        run.error = e


def _batch_progress(stream):
    """A progress line per finished job of a batch (the re-evaluation, the Latin hypercube),
    with the time left at the pace so far."""
    start = [time.perf_counter()]

    def say(done: int, total: int) -> None:
        if done == 0:  # a batch starts
            start[0] = time.perf_counter()
            return
        pace = (time.perf_counter() - start[0]) / done
        print(
            f"[optimize] batch: {done}/{total} jobs, ~{pace * (total - done) / 60:.1f} min left",
            file=stream,
            flush=True,
        )

    return say


def _after_jobs(spec: OptimizeSpec, replicates: int, n_lhs: int) -> int:
    """The most jobs one batch after the stages holds (to size the executor's pool)."""
    again = spec.reevaluate.replicates if spec.reevaluate else 0
    return max(again, replicates * n_lhs if spec.compare_latin_hypercube else 0, 1)


def _run(study, spec: OptimizeSpec, ex_spec, stream, out: Path) -> _Run:
    """The stages with the study's executor, then what comes after them (a pool sized for
    its batches)."""
    from optiporous.study.executors import make_executor

    with make_executor(ex_spec, study.replicates) as ex:
        jobs = Jobs(study, ex)
        polish = f", then {spec.polish.algorithm} (polish)" if spec.polish else ""
        print(
            f"[optimize] {study.name}: {spec.algorithm}{polish}, {len(spec.keys)} variables, "
            f"{study.replicates} replicates per evaluation, {ex.describe()}",
            file=stream,
            flush=True,
        )
        progress = _Progress(spec, out, stream)
        outcome, stages = run_stages(jobs, spec, progress)
        progress.write(final=True)
    run = _Run(outcome, stages, jobs, error=outcome.error)
    if run.error is None and (spec.reevaluate or spec.compare_latin_hypercube):
        n = _after_jobs(spec, study.replicates, len(outcome.evaluations))
        with make_executor(ex_spec, n) as ex:
            jobs.executor = ex
            jobs.on_job = _batch_progress(stream)
            _after_stages(run, spec, out, stream)
    return run


def _summary(spec: OptimizeSpec, run: _Run, out: Path) -> str:
    """The closing line: how the run ended (each stage), the jobs run and replayed, the best
    design, its re-evaluation and the Latin-hypercube comparison."""
    outcome, jobs = run.outcome, run.jobs
    best = outcome.best
    stages = "; ".join(f"{s['stage']}: {s.get('result', 'skipped')}" for s in run.stages)
    msg = (
        f"[optimize] {outcome.result} after {len(outcome.evaluations)} evaluations "
        f"({stages}; {jobs.ran} jobs run, {jobs.replayed} replayed"
        + (f", {jobs.stale} stored by other code recomputed" if jobs.stale else "")
        + "): "
    )
    if best is not None:
        msg += (
            ", ".join(f"{k}={format_value(k, float(v))}" for k, v in zip(spec.keys, best.x))
            + f" -> {spec.objective} = {best.value:.6g} ± {best.std:.2g}"
        )
    else:
        msg += "no feasible evaluation"
    r = run.reevaluated
    if r is not None:
        msg += f"; re-evaluated with {r['replicates']} replicates: " + (
            f"{r['mean']:.6g} ± {r['std']:.2g} (sem {r['sem']:.2g})" if r["feasible"] else r["note"]
        )
    c = run.lhs_record
    if c is not None and c["optimizer_beats_latin_hypercube"] is not None:
        d = c["difference_in_std"]
        msg += (
            f"; {'beats' if c['optimizer_beats_latin_hypercube'] else 'does not beat'} the "
            f"latin hypercube of {c['evaluations']} evaluations"
            + (f" (best {c['objective_mean']:.6g})" if c["objective_mean"] is not None else "")
            + (f" by {d:.3g} std" if d is not None else "")
        )
    return msg + f" -> {out / 'best.json'}"


def _exit_code(error: BaseException | None, stream) -> int:
    """0, 130 after Ctrl-C, 1 (printing it) after a failed evaluation; other errors raise."""
    if isinstance(error, KeyboardInterrupt):
        return 130
    if error is not None:
        if isinstance(error, (EvaluationFailed, OptiporousError)):
            print(f"optiporous optimize: error: {error}", file=stream)
            return 1
        raise error
    return 0


def _write_outputs(study, run: _Run, out: Path, stream, best_geometry: bool) -> None:
    """best.json, convergence.png and best/ (each only where its bytes change)."""
    spec, best = study.optimize_spec, run.outcome.best
    why = (
        "no evaluation succeeded"
        if best is None
        else "not asked for"
        if not best_geometry
        else "the run was interrupted"
        if isinstance(run.error, KeyboardInterrupt)
        else None
    )
    result = _best_record(study, spec, run)
    if run.outcome.evaluations:
        plot_convergence(spec, run.outcome.evaluations, out / "convergence.png")
    if why is None and best is not None and not geometry_is_current(spec, best, out / "best"):
        # best.json first (a failure below keeps it), best/ current only once it is written
        result["best_geometry"] = geometry_record(out / "best", None, "being written")
        atomic_write_json(out / "best.json", result)
        write_best_geometry(study, best, out / "best", stream)
    result["best_geometry"] = geometry_record(out / "best", best, why)
    atomic_write_json(out / "best.json", result)


def optimize_study(
    path: str | Path,
    *,
    executor: str | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    stream=None,
    best_geometry: bool = True,
) -> int:
    """Run the optimization of a study file; returns the exit code (0, or 1 after a failed
    evaluation; 130 after Ctrl-C)."""
    from optiporous.study.schema import load_study

    stream = stream or sys.stderr
    study = load_study(path, optimize=parse_optimize)
    check_against_study(study)
    out = Path(study.output)
    ex_spec = _executor_spec(study, executor, workers, scheduler)
    with OutputLock(out, f"optiporous optimize {study.name}"):  # one run per output folder
        run = _run(study, study.optimize_spec, ex_spec, stream, out)
        _write_outputs(study, run, out, stream, best_geometry)
    print(_summary(study.optimize_spec, run, out), file=stream, flush=True)
    return _exit_code(run.error, stream)

"""``optiporous optimize STUDY.yaml``: nlopt over dotted job keys, every evaluation a job.

Study file: the usual ``study``, ``base``, ``replicates``, ``seed``, ``executor``, ``output``
(no ``design``: the optimizer chooses the points) and::

    optimize:
      objective: k_eff_W_mK                 # a result column (default k_eff_W_mK), minimised
      variables:                            # dotted job keys and their bounds [low, high]
        geometry.pores.asphericity: [1.0, 2.0]
        geometry.pores.orientation.polar: [0 deg, 90 deg]
      initial: {geometry.pores.asphericity: 1.0}   # optional; default the centre
      algorithm: LN_BOBYQA                  # LN_BOBYQA LN_COBYLA LN_NELDERMEAD LN_SBPLX
                                            # GN_DIRECT_L GN_CRS2_LM GN_ISRES
      max_evals: 40
      xtol_rel: 1.0e-3
      ftol_rel: 1.0e-4

(parsed with the study, in the same pass: :mod:`optiporous.optimize.spec`).

An evaluation at ``x`` is the mean (and standard deviation) of the objective over the
``replicates`` jobs of ``base`` with ``x`` set — the same seeds at every ``x`` (common random
numbers), so the objective is deterministic and nlopt's derivative-free methods apply.  The
porosity stays at the base value: each job calibrates its packing to it.  Each job is stored
like a study job (``output/jobs/<id>/``), so rerunning an interrupted optimization replays
the finished evaluations from the store instantly (nlopt is deterministic for a given seed).

Outputs in ``output``: ``evaluations.csv`` (rewritten after every evaluation: index, the
variables, an angle in degrees as `<key>_deg`, objective mean / std / n, seconds (the
compute time of its jobs, summed over the replicates, as stored: the same on a replay), job
ids), ``best.json`` (design, objective,
std, nlopt result code and name, evaluations), ``convergence.png``, and ``best/`` with the
best design's geometry (replicate 0): pores.csv, metrics.json, slices.png, mesh (STL) and
mesh.png.  A failed evaluation stops the run with its error; nlopt's RoundoffLimited /
ForcedStop and Ctrl-C stop it too — every stop writes what it has.
"""

from __future__ import annotations

import copy
import json
import sys
import time
from pathlib import Path

import numpy as np

from optiporous.config.job import job_config_to_dict, parse_job
from optiporous.config.load import Context
from optiporous.errors import OptiporousError
from optiporous.io import atomic_write_json, atomic_write_text
from optiporous.optimize.driver import Evaluation, minimize
from optiporous.optimize.spec import OptimizeSpec, parse_optimize
from optiporous.study.display import column, format_value, shown, written
from optiporous.study.fingerprint import is_current
from optiporous.study.lock import OutputLock


class EvaluationFailed(OptiporousError):
    """A job of an evaluation failed: the optimization stops (exit code 1)."""

    exit_code = 1


class _Jobs:
    """Evaluations as stored study jobs (cached by id), run with the study's executor."""

    def __init__(self, study, spec: OptimizeSpec, executor, stream):
        from optiporous.study.jobs import replicate_seeds
        from optiporous.study.store import JobStore

        self.study, self.spec, self.executor, self.stream = study, spec, executor, stream
        self.seeds = replicate_seeds(study.seed, study.replicates)
        self.store = JobStore(study.output)
        self.replayed = 0
        self.ran = 0
        self.stale = 0  # stored jobs of other code, recomputed

    def configs(self, x) -> list[dict]:
        """Canonical config dicts of the replicates at ``x``."""
        from optiporous.study.space import set_dotted

        d = copy.deepcopy(self.study.base)
        for key, v in zip(self.spec.keys, x):
            set_dotted(d, key, float(v))
        out = []
        for s in self.seeds:
            set_dotted(d, "geometry.seed", int(s))
            ctx = Context(str(self.study.source), [], {}, Path(self.study.source).parent)
            cfg = parse_job(ctx, (), copy.deepcopy(d))
            if ctx.problems:
                raise EvaluationFailed(
                    f"the point {dict(zip(self.spec.keys, x))} gives an "
                    f"invalid job: {ctx.problems[0]}"
                )
            out.append(job_config_to_dict(cfg))
        return out

    def __call__(self, x) -> tuple[float, float, dict]:
        from optiporous.study.jobs import config_id
        from optiporous.study.worker import compute_jobs, job_record

        configs = self.configs(x)
        ids = [config_id(c) for c in configs]
        records = {i: self.store.load(i) for i in ids}
        todo = [
            r
            for r, i in enumerate(ids)
            if records[i] is None or records[i].get("status") != "ok" or not is_current(records[i])
        ]
        self.replayed += len(ids) - len(todo)
        self.stale += sum(
            records[ids[r]] is not None and not is_current(records[ids[r]]) for r in todo
        )
        design = dict(zip(self.spec.keys, map(float, x)))

        def record(pos: int, res: dict) -> dict:
            r = todo[pos]
            return job_record(res, design=design, replicate=r, seed=int(self.seeds[r]))

        payloads = [{"id": ids[r], "config": configs[r]} for r in todo]
        for _, res, rec in compute_jobs(self.executor, payloads, self.store, record):
            records[res["id"]] = rec
            self.ran += 1
        bad = [i for i in ids if records[i].get("status") != "ok"]
        if bad:
            raise EvaluationFailed(
                f"job {bad[0]} of the evaluation at {design} failed: "
                f"{records[bad[0]].get('error')} (log: "
                f"{self.store.folder(bad[0]) / 'log.txt'})"
            )
        vals = np.array([float(records[i][self.spec.objective]) for i in ids])
        std = float(vals.std(ddof=1)) if len(vals) > 1 else 0.0
        # the compute time of the jobs as stored: a replay reports what the run cost
        seconds = sum(float(records[i].get("job_s") or 0.0) for i in ids)
        return float(vals.mean()), std, {"job_ids": ids, "n": len(vals), "seconds": seconds}


def _evaluations_csv(spec: OptimizeSpec, evals: list[Evaluation]) -> str:
    import pandas as pd

    rows = [
        {
            "evaluation": e.index,
            **{column(k): shown(k, float(v)) for k, v in zip(spec.keys, e.x)},
            f"{spec.objective}_mean": e.value,
            f"{spec.objective}_std": e.std,
            "n": e.info.get("n"),
            "seconds": e.seconds,
            "job_ids": " ".join(e.info.get("job_ids", [])),
        }
        for e in evals
    ]
    cols = [
        "evaluation",
        *(column(k) for k in spec.keys),
        f"{spec.objective}_mean",
        f"{spec.objective}_std",
        "n",
        "seconds",
        "job_ids",
    ]
    return pd.DataFrame(rows, columns=cols).to_csv(index=False)


def plot_convergence(spec: OptimizeSpec, evals: list[Evaluation], path: Path) -> None:
    """Objective of every evaluation (error bars: replicate std) and the best so far."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from optiporous.io import atomic_write_bytes

    i = np.array([e.index for e in evals])
    v = np.array([e.value for e in evals])
    s = np.array([e.std for e in evals])
    scale = 1e3 if spec.objective.endswith("_W_mK") else 1.0
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.errorbar(i, scale * v, yerr=scale * s, fmt="o", ms=4, capsize=2, label="evaluation")
    ax.step(i, scale * np.minimum.accumulate(v), where="post", label="best so far")
    ax.set_xlabel("evaluation")
    ax.set_ylabel(spec.objective.replace("_W_mK", " (mW/m/K)") if scale != 1 else spec.objective)
    ax.legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def _best_record(study, spec: OptimizeSpec, outcome, jobs: _Jobs, wall_s: float) -> dict:
    """The contents of ``best.json``: the best design and the start, how the run ended, the
    jobs run and replayed."""
    best = outcome.best
    return {
        "study": study.name,
        "objective": spec.objective,
        "algorithm": spec.algorithm,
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
        "evaluations": len(outcome.evaluations),
        "replicates": study.replicates,
        "jobs_run": jobs.ran,
        "jobs_replayed": jobs.replayed,
        "jobs_stale": jobs.stale,
        "start": dict(zip(spec.keys, outcome.evaluations[0].x)) if outcome.evaluations else None,
        "start_objective_mean": outcome.evaluations[0].value if outcome.evaluations else None,
        "start_objective_std": outcome.evaluations[0].std if outcome.evaluations else None,
        "error": None
        if outcome.error is None
        else f"{type(outcome.error).__name__}: {outcome.error}",
        "wall_s": wall_s,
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


class _Progress:
    """Called with every evaluation: rewrites ``evaluations.csv`` and prints a line."""

    def __init__(self, spec: OptimizeSpec, out: Path, stream):
        self.spec, self.out, self.stream = spec, out, stream
        self.evals: list[Evaluation] = []

    def __call__(self, ev: Evaluation) -> None:
        spec = self.spec
        self.evals.append(ev)
        atomic_write_text(self.out / "evaluations.csv", _evaluations_csv(spec, self.evals))
        best = min(e.value for e in self.evals)
        print(
            f"[optimize] {ev.index + 1}/{spec.max_evals} "
            + " ".join(
                f"{k.split('.')[-1]}={format_value(k, float(v))}" for k, v in zip(spec.keys, ev.x)
            )
            + f" {spec.objective}={ev.value:.6g} ± {ev.std:.2g} (best {best:.6g}, "
            f"{ev.seconds:.1f} s)",
            file=self.stream,
            flush=True,
        )


def _run_nlopt(study, spec: OptimizeSpec, ex_spec, stream, on_evaluation) -> tuple:
    """Minimise the objective with the study's executor; returns (the outcome, the jobs)."""
    from optiporous.study.executors import make_executor

    with make_executor(ex_spec, study.replicates) as ex:
        jobs = _Jobs(study, spec, ex, stream)
        print(
            f"[optimize] {study.name}: {spec.algorithm}, {len(spec.keys)} variables, "
            f"{study.replicates} replicates per evaluation, {ex.describe()}",
            file=stream,
            flush=True,
        )
        outcome = minimize(
            jobs,
            spec.lower,
            spec.upper,
            algorithm=spec.algorithm,
            max_evals=spec.max_evals,
            xtol_rel=spec.xtol_rel,
            ftol_rel=spec.ftol_rel,
            x0=spec.initial,
            seed=spec.seed,
            on_evaluation=on_evaluation,
        )
    return outcome, jobs


def _summary(spec: OptimizeSpec, outcome, jobs: _Jobs, out: Path) -> str:
    """The closing line: how the run ended, the jobs run and replayed, the best design."""
    best = outcome.best
    msg = (
        f"[optimize] {outcome.result} after {len(outcome.evaluations)} evaluations "
        f"({jobs.ran} jobs run, {jobs.replayed} replayed"
        + (f", {jobs.stale} stored by other code recomputed" if jobs.stale else "")
        + "): "
    )
    if best is not None:
        msg += (
            ", ".join(f"{k}={format_value(k, float(v))}" for k, v in zip(spec.keys, best.x))
            + f" -> {spec.objective} = {best.value:.6g} ± {best.std:.2g}"
        )
    return msg + f" -> {out / 'best.json'}"


def _exit_code(outcome, stream) -> int:
    """0, 130 after Ctrl-C, 1 (printing it) after a failed evaluation; other errors raise."""
    if isinstance(outcome.error, KeyboardInterrupt):
        return 130
    if outcome.error is not None:
        if isinstance(outcome.error, (EvaluationFailed, OptiporousError)):
            print(f"optiporous optimize: error: {outcome.error}", file=stream)
            return 1
        raise outcome.error
    return 0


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
    spec = study.optimize_spec
    out = Path(study.output)
    ex_spec = _executor_spec(study, executor, workers, scheduler)
    t0 = time.perf_counter()
    with OutputLock(out, f"optiporous optimize {study.name}"):  # one run per output folder
        outcome, jobs = _run_nlopt(study, spec, ex_spec, stream, _Progress(spec, out, stream))
        best = outcome.best
        result = _best_record(study, spec, outcome, jobs, time.perf_counter() - t0)
        interrupted = isinstance(outcome.error, KeyboardInterrupt)
        why = (
            "no evaluation succeeded"
            if best is None
            else "not asked for"
            if not best_geometry
            else "the run was interrupted"
            if interrupted
            else None
        )
        # best.json first (a failure below keeps it), best/ current only once it is written
        result["best_geometry"] = _geometry_record(out / "best", None, why or "being written")
        atomic_write_json(out / "best.json", result)
        if outcome.evaluations:
            plot_convergence(spec, outcome.evaluations, out / "convergence.png")
        if why is None:
            _best_geometry(study, best, out / "best", stream)
            result["best_geometry"] = _geometry_record(out / "best", best, None)
            atomic_write_json(out / "best.json", result)
    print(_summary(spec, outcome, jobs, out), file=stream, flush=True)
    return _exit_code(outcome, stream)


def _geometry_record(folder: Path, best: Evaluation | None, why_not: str | None) -> dict | None:
    """What ``best.json`` says of ``best/``: the job whose geometry it holds and whether that
    is this run's best design (``best``, written now), or, with the reason it is not
    (``why_not``), the earlier design ``best/design.json`` says it holds (None: nothing)."""
    if why_not is None and best is not None:
        return {"folder": folder.name, "job_id": best.info["job_ids"][0], "current": True}
    try:
        held = json.loads((folder / "design.json").read_text())
    except (OSError, ValueError):
        return None
    return {
        "folder": folder.name,
        "job_id": held.get("job_id"),
        "current": False,
        "note": f"an earlier run's best design, not this run's ({why_not})",
    }


def _best_geometry(study, best: Evaluation, folder: Path, stream) -> None:
    """Geometry files of the best design (replicate 0), with its mesh as STL, and
    ``design.json`` naming the design and the job."""
    from optiporous.config.job import job_config_from_dict
    from optiporous.job import write_geometry
    from optiporous.study.space import set_dotted
    from optiporous.study.store import JobStore

    cfg_dict = json.loads(
        (JobStore(study.output).folder(best.info["job_ids"][0]) / "config.json").read_text()
    )
    set_dotted(cfg_dict, "mesh.export", "pores.stl")
    cfg = job_config_from_dict(cfg_dict, source="best design")
    (folder / "design.json").unlink(missing_ok=True)  # written once the files are
    write_geometry(cfg, folder)
    design = dict(zip(study.optimize_spec.keys, map(float, best.x)))
    atomic_write_json(
        folder / "design.json",
        {"design": design, "objective_mean": best.value, "job_id": best.info["job_ids"][0]},
    )
    print(f"[optimize] best geometry -> {folder}", file=stream, flush=True)

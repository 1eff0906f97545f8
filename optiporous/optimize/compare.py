"""How sure the optimizer is: the best design re-evaluated, and a Latin hypercube to beat.

Re-evaluation (``optimize.reevaluate.replicates: N``).  The best design of the stages is
evaluated with ``N`` replicates, seeds ``replicate_seeds(study.seed, N)``: the first
``replicates`` of them are the optimization's (a ``SeedSequence`` state is a prefix of a
longer one), so those jobs replay from the store and only the extra ones run.  It reports
the mean, the replicate std and the standard error of the mean (``std / sqrt(N)``).

Latin hypercube (``optimize.compare_latin_hypercube: true``).  As many points as the stages
evaluated are drawn as a Latin hypercube in the variables' box
(:class:`scipy.stats.qmc.LatinHypercube`, its generator seeded by ``optimize.seed``; the
unit points are only scaled and shifted into the box, so they are the same bit for bit
everywhere), and evaluated like the optimizer's points — the same replicates and seeds
(common random numbers), infeasible points as the same penalty — in one batch, so the
workers run them in parallel.  Its best is compared with the optimizer's: the difference
(Latin hypercube minus optimizer, positive where the optimizer is better) also in units of
the combined replicate std ``sqrt(std_opt**2 + std_lhs**2)``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from optiporous.optimize.driver import Evaluation, best_of
from optiporous.optimize.jobs import Jobs
from optiporous.optimize.spec import OptimizeSpec
from optiporous.study.display import written

__all__ = [
    "LATIN_HYPERCUBE_STAGE",
    "compare_record",
    "latin_hypercube",
    "latin_hypercube_points",
    "reevaluate",
]

#: The ``stage`` of the Latin-hypercube evaluations.
LATIN_HYPERCUBE_STAGE = "latin hypercube"


def reevaluate(jobs: Jobs, best: Evaluation, replicates: int) -> dict[str, Any]:
    """The best design evaluated with ``replicates`` replicates (best.json ``reevaluated``):
    replicates, mean, std, sem, job_ids, feasible (and note where it is not: mean, std and
    sem are then None)."""
    from optiporous.study.jobs import replicate_seeds

    p = jobs.evaluate([best.x], replicate_seeds(jobs.study.seed, replicates))[0]
    out: dict[str, Any] = {"replicates": replicates, "job_ids": p.job_ids, "feasible": p.feasible}
    if not p.feasible:
        return {**out, "mean": None, "std": None, "sem": None, "note": p.note}
    return {**out, "mean": p.mean, "std": p.std, "sem": p.std / math.sqrt(replicates)}


def latin_hypercube_points(spec: OptimizeSpec, n: int) -> np.ndarray:
    """``n`` points (n, d) of a Latin hypercube in the variables' box, seeded by the spec."""
    from scipy.stats import qmc

    u = qmc.LatinHypercube(d=len(spec.keys), rng=np.random.default_rng(spec.seed)).random(n)
    lo, hi = np.asarray(spec.lower, float), np.asarray(spec.upper, float)
    return np.clip(lo + u * (hi - lo), lo, hi)


def latin_hypercube(jobs: Jobs, n: int) -> list[Evaluation]:
    """The ``n`` Latin-hypercube evaluations (one batch), indexed 0..n-1."""
    points = jobs.evaluate(latin_hypercube_points(jobs.spec, n).tolist())
    out = []
    for i, p in enumerate(points):
        value, std, info = p.result()
        seconds, feasible, note = info.pop("seconds"), info.pop("feasible"), info.pop("note")
        out.append(
            Evaluation(
                i, p.x, value, std, seconds, info, LATIN_HYPERCUBE_STAGE, bool(feasible), note
            )
        )
    return out


def _finite(v: float | None) -> float | None:
    return v if v is not None and math.isfinite(v) else None


def compare_record(
    spec: OptimizeSpec, optimizer: Evaluation | None, lhs: list[Evaluation]
) -> dict[str, Any]:
    """best.json's ``latin_hypercube``: evaluations, seed, the best design (also as written),
    its mean and std, the infeasible count, and whether the optimizer's best beats it."""
    best = best_of(lhs)
    out: dict[str, Any] = {
        "evaluations": len(lhs),
        "seed": spec.seed,
        "infeasible": sum(not e.feasible for e in lhs),
        "design": dict(zip(spec.keys, best.x)) if best else None,
        "design_written": {k: written(k, float(v)) for k, v in zip(spec.keys, best.x)}
        if best
        else None,
        "best_evaluation": best.index if best else None,
        "objective_mean": best.value if best else None,
        "objective_std": _finite(best.std) if best else None,
        "optimizer_beats_latin_hypercube": None,
        "difference": None,
        "difference_in_std": None,
    }
    if optimizer is None:
        return out
    if best is None:
        return {**out, "optimizer_beats_latin_hypercube": True}
    diff = best.value - optimizer.value
    combined = math.hypot(optimizer.std, best.std)
    return {
        **out,
        "optimizer_beats_latin_hypercube": bool(optimizer.value < best.value),
        "difference": diff,
        "difference_in_std": diff / combined if combined > 0 else None,
    }

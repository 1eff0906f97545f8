"""The optimizer's stages: the main nlopt run, then an optional local polish from its best.

The main stage runs ``optimize.algorithm`` with ``max_evals``.  Where it ends normally (not
after a failed evaluation or Ctrl-C) and ``optimize.polish`` is set, a local run
(``polish.algorithm``, an LN_* one, with ``polish.max_evals``) starts from the best feasible
point so far, with its own first step (``polish.initial_step``, by default 0.05 of each
range, smaller than a local main stage's :data:`~optiporous.optimize.driver.INITIAL_STEP`):
it refines, it does not search again.  Its first evaluation is that best point again, replayed from the store.

The evaluations keep one running index across the stages; each names its stage
(:func:`stage_name`): the main stage by its algorithm (``GN_DIRECT_L``), the polish by its
algorithm and ``(polish)`` (``LN_BOBYQA (polish)``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from optiporous.optimize.driver import Evaluation, Outcome, best_of, minimize
from optiporous.optimize.spec import OptimizeSpec

__all__ = ["run_stages", "stage_name", "total_budget"]


def stage_name(algorithm: str, polish: bool = False) -> str:
    """The ``stage`` of an evaluation: the algorithm's name, ``(polish)`` for the polish."""
    return f"{algorithm} (polish)" if polish else algorithm


def total_budget(spec: OptimizeSpec) -> int:
    """The most evaluations of all stages together."""
    return spec.max_evals + (spec.polish.max_evals if spec.polish else 0)


def _stage_record(name: str, algorithm: str, o: Outcome, first: int) -> dict[str, Any]:
    return {
        "stage": name,
        "algorithm": algorithm,
        "result_code": o.result_code,
        "result": o.result,
        "evaluations": len(o.evaluations),
        "first_evaluation": first,
    }


def run_stages(
    objective: Callable, spec: OptimizeSpec, on_evaluation: Callable[[Evaluation], None]
) -> tuple[Outcome, list[dict[str, Any]]]:
    """Run the main stage and, where it ended normally, the polish.

    Returns
    -------
    Outcome
        Every evaluation of both stages, the best feasible one, the error that stopped the
        run (if any) and the result code of the last stage run.
    list of dict
        Per stage: ``stage``, ``algorithm``, ``result_code``, ``result``, ``evaluations``,
        ``first_evaluation``; a polish that could not start has ``skipped`` (why) instead.
    """
    main = minimize(
        objective,
        spec.lower,
        spec.upper,
        algorithm=spec.algorithm,
        max_evals=spec.max_evals,
        x0=spec.initial,
        on_evaluation=on_evaluation,
        stage=stage_name(spec.algorithm),
        xtol_rel=spec.xtol_rel,
        ftol_rel=spec.ftol_rel,
        seed=spec.seed,
    )
    stages = [_stage_record(stage_name(spec.algorithm), spec.algorithm, main, 0)]
    if spec.polish is None or main.error is not None:
        return main, stages
    name = stage_name(spec.polish.algorithm, polish=True)
    start = best_of(main.evaluations)
    if start is None:
        stages.append({"stage": name, "skipped": "no feasible evaluation to start from"})
        return main, stages
    polish = minimize(
        objective,
        spec.lower,
        spec.upper,
        algorithm=spec.polish.algorithm,
        max_evals=spec.polish.max_evals,
        x0=start.x,
        on_evaluation=on_evaluation,
        first_index=len(main.evaluations),
        stage=name,
        initial_step=spec.polish.initial_step,
        xtol_rel=spec.xtol_rel,
        ftol_rel=spec.ftol_rel,
        seed=spec.seed,
    )
    stages.append(_stage_record(name, spec.polish.algorithm, polish, len(main.evaluations)))
    evals = main.evaluations + polish.evaluations
    best = best_of(evals)
    return (
        Outcome(
            x=best.x if best else None,
            value=best.value if best else float("nan"),
            std=best.std if best else float("nan"),
            result_code=polish.result_code,
            result=polish.result,
            evaluations=evals,
            error=polish.error,
        ),
        stages,
    )

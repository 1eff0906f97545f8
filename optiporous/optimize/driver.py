"""nlopt driver: bounded minimisation of an expensive, deterministic objective.

The variables are mapped to the unit cube, ``u = (x - lo) / (hi - lo)``, so that one
relative tolerance and one initial step (:data:`INITIAL_STEP` of the range) suit every
variable and the global algorithms search a well-scaled box.  The objective is deterministic
(common random numbers: every evaluation uses the same seeds), so derivative-free local
methods (BOBYQA, COBYLA, Nelder-Mead) and global ones (DIRECT-L, CRS2) apply unchanged.

Every evaluation is recorded; whatever ends the run — convergence, ``max_evals``, nlopt's
``RoundoffLimited``, a ``ForcedStop``, a failed evaluation, Ctrl-C — the best point so far is
returned with the reason (a failure or an interrupt is re-raised by the caller after the
outputs are written).

References: S. G. Johnson, *The NLopt nonlinear-optimization package*; Powell (2009) BOBYQA;
Powell (1994) COBYLA; Gablonsky & Kelley (2001) DIRECT-L; Kaelo & Ali (2006) CRS2-LM.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

#: Algorithms offered by name (nlopt constants are looked up lazily).
ALGORITHMS = (
    "LN_BOBYQA",
    "LN_COBYLA",
    "LN_NELDERMEAD",
    "LN_SBPLX",
    "GN_DIRECT_L",
    "GN_CRS2_LM",
    "GN_ISRES",
)
#: Initial step of the local algorithms, as a fraction of each variable's range.
INITIAL_STEP = 0.2

RESULT_NAMES = {
    1: "SUCCESS",
    2: "STOPVAL_REACHED",
    3: "FTOL_REACHED",
    4: "XTOL_REACHED",
    5: "MAXEVAL_REACHED",
    6: "MAXTIME_REACHED",
    -1: "FAILURE",
    -2: "INVALID_ARGS",
    -3: "OUT_OF_MEMORY",
    -4: "ROUNDOFF_LIMITED",
    -5: "FORCED_STOP",
}


@dataclass
class Evaluation:
    """One objective evaluation (physical units)."""

    index: int
    x: tuple[float, ...]
    value: float
    std: float = 0.0
    seconds: float = 0.0
    info: dict = field(default_factory=dict)
    #: The stage that made it (e.g. the algorithm's name); "" where no stage was named.
    stage: str = ""
    #: False for a point whose objective could not be computed (an infeasible design): its
    #: ``value`` is a penalty, never the best.
    feasible: bool = True
    #: Why it is infeasible (one line), else "".
    note: str = ""


@dataclass
class Outcome:
    """Result of :func:`minimize`."""

    x: tuple[float, ...] | None
    value: float
    std: float
    result_code: int
    result: str
    evaluations: list[Evaluation]
    error: BaseException | None = None

    @property
    def best(self) -> Evaluation | None:
        return best_of(self.evaluations)


def best_of(evaluations: Sequence[Evaluation]) -> Evaluation | None:
    """The feasible evaluation of least finite value (the first of equal ones), or None."""
    ok = [e for e in evaluations if e.feasible and math.isfinite(e.value)]
    return min(ok, key=lambda e: e.value) if ok else None


class _Stop(Exception):
    """Internal: carries an objective's exception through nlopt."""


def minimize(
    objective: Callable[[np.ndarray], tuple[float, float, dict]],
    lower: Sequence[float],
    upper: Sequence[float],
    *,
    algorithm: str = "LN_BOBYQA",
    max_evals: int = 40,
    xtol_rel: float = 1e-3,
    ftol_rel: float = 1e-4,
    x0: Sequence[float] | None = None,
    seed: int = 0,
    on_evaluation: Callable[[Evaluation], None] | None = None,
    first_index: int = 0,
    stage: str = "",
    initial_step: float = INITIAL_STEP,
) -> Outcome:
    """Minimise ``objective(x) -> (mean, std, info)`` over the box ``[lower, upper]``.

    Parameters
    ----------
    objective : callable
        Takes the physical point (n,) and returns the objective value, its replicate standard
        deviation and a dict of extra information.  An exception stops the run (kept in
        :attr:`Outcome.error`).
    lower, upper : sequence of float
        Finite bounds, ``lower < upper``.
    algorithm : str
        One of :data:`ALGORITHMS`.
    max_evals : int
        Evaluation budget (>= 1).
    xtol_rel, ftol_rel : float
        nlopt's relative tolerances on the (unit-cube) variables and on the objective.
    x0 : sequence of float, optional
        Initial point (default the centre of the box); clipped into the box.
    seed : int
        nlopt's random seed (stochastic global methods).
    on_evaluation : callable, optional
        Called with each :class:`Evaluation` as it finishes (for tables and progress).
    first_index : int
        Index of the first evaluation (a later stage continues the numbering).
    stage : str
        Name recorded in each :class:`Evaluation` (``stage``).
    initial_step : float
        First step of the local (LN_*) algorithms, as a fraction of each variable's range.

    Notes
    -----
    ``info`` may carry ``seconds`` (the evaluation's cost, else its wall time), ``feasible``
    (False: ``mean`` is a penalty, never the best) and ``note`` (why); they become the
    :class:`Evaluation`'s fields.
    """
    import nlopt  # noqa: F401  (imported first: a missing nlopt fails before anything else)

    lo, hi = _box(lower, upper, algorithm, max_evals)
    span = hi - lo
    u0 = np.full(lo.size, 0.5) if x0 is None else np.clip((np.asarray(x0, float) - lo) / span, 0, 1)
    f = _UnitObjective(objective, lo, span, max_evals, on_evaluation)
    f.first_index, f.stage = first_index, stage
    opt = _nlopt_problem(f, algorithm, lo.size, max_evals, xtol_rel, ftol_rel, seed)
    if algorithm.startswith("LN_"):
        opt.set_initial_step(np.full(lo.size, float(initial_step)))
    code = _optimize(opt, u0, f)
    best = best_of(f.evals)
    return Outcome(
        x=best.x if best else None,
        value=best.value if best else float("nan"),
        std=best.std if best else float("nan"),
        result_code=code,
        result=RESULT_NAMES.get(code, str(code)),
        evaluations=f.evals,
        error=f.failure[0] if f.failure else None,
    )


def _box(
    lower: Sequence[float], upper: Sequence[float], algorithm: str, max_evals: int
) -> tuple[np.ndarray, np.ndarray]:
    """The bounds as arrays, after checking the arguments of :func:`minimize`."""
    lo = np.asarray(lower, dtype=np.float64)
    hi = np.asarray(upper, dtype=np.float64)
    if lo.shape != hi.shape or lo.ndim != 1 or lo.size < 1:
        raise ValueError(f"lower and upper must be 1-D of equal length, got {lo} and {hi}")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
        raise ValueError(
            f"lower < upper must hold (finite), but got lower={lo.tolist()}, upper={hi.tolist()}"
        )
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {', '.join(ALGORITHMS)}, but got {algorithm!r}")
    if not (isinstance(max_evals, int) and max_evals >= 1):
        raise ValueError(f"max_evals >= 1 must hold, but got {max_evals!r}")
    return lo, hi


class _UnitObjective:
    """nlopt's objective on the unit cube: evaluates at ``lo + u * span``, records every
    :class:`Evaluation`, and stops nlopt (``ForcedStop``) at the budget or on an exception
    of the objective (kept in :attr:`failure`)."""

    def __init__(
        self,
        objective: Callable[[np.ndarray], tuple[float, float, dict]],
        lo: np.ndarray,
        span: np.ndarray,
        max_evals: int,
        on_evaluation: Callable[[Evaluation], None] | None,
    ):
        self.objective, self.lo, self.span = objective, lo, span
        self.max_evals, self.on_evaluation = max_evals, on_evaluation
        self.evals: list[Evaluation] = []
        self.failure: list[BaseException] = []
        self.over_budget = False
        self.first_index, self.stage = 0, ""

    def __call__(self, u: np.ndarray, grad: np.ndarray) -> float:
        import nlopt

        if len(self.evals) >= self.max_evals:  # nlopt's population methods may overshoot
            self.over_budget = True
            raise nlopt.ForcedStop("max_evals reached")
        x = self.lo + np.clip(u, 0.0, 1.0) * self.span
        t0 = time.perf_counter()
        try:
            value, std, info = self.objective(x)
        except BaseException as e:  # incl. KeyboardInterrupt: stop nlopt cleanly
            self.failure.append(e)
            raise nlopt.ForcedStop(str(e)) from e
        info = dict(info)
        seconds = info.pop("seconds", None)  # the objective's own account, where it keeps one
        feasible, note = bool(info.pop("feasible", True)), str(info.pop("note", ""))
        ev = Evaluation(
            self.first_index + len(self.evals),
            tuple(float(a) for a in x),
            float(value),
            float(std),
            time.perf_counter() - t0 if seconds is None else float(seconds),
            info,
            stage=self.stage,
            feasible=feasible,
            note=note,
        )
        self.evals.append(ev)
        if self.on_evaluation is not None:
            self.on_evaluation(ev)
        return float(value) if math.isfinite(value) else float("inf")


def _nlopt_problem(
    f: _UnitObjective,
    algorithm: str,
    n: int,
    max_evals: int,
    xtol_rel: float,
    ftol_rel: float,
    seed: int,
):
    """The ``nlopt.opt`` of ``algorithm`` on the unit cube, with the budget and tolerances."""
    import nlopt

    nlopt.srand(int(seed))
    opt = nlopt.opt(getattr(nlopt, algorithm), n)
    opt.set_lower_bounds(np.zeros(n))
    opt.set_upper_bounds(np.ones(n))
    opt.set_min_objective(f)
    opt.set_maxeval(int(max_evals))
    opt.set_xtol_rel(float(xtol_rel))
    opt.set_ftol_rel(float(ftol_rel))
    return opt


def _optimize(opt, u0: np.ndarray, f: _UnitObjective) -> int:
    """Run ``opt`` from ``u0``; nlopt's result code (an nlopt failure is kept in
    ``f.failure`` unless the objective failed first)."""
    import nlopt

    try:
        opt.optimize(u0)
        return int(opt.last_optimize_result())
    except nlopt.RoundoffLimited:
        return -4
    except nlopt.ForcedStop:
        return 5 if f.over_budget and not f.failure else -5
    except (ValueError, RuntimeError) as e:  # nlopt failure; keep what we have
        if f.failure:
            return -5
        f.failure.append(e)
        return -1

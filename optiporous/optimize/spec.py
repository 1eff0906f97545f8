"""The ``optimize`` block of a study file: its declarative spec and :class:`OptimizeSpec`.

``optiporous optimize`` loads the study with ``load_study(path, optimize=parse_optimize)``:
the block is parsed in the same pass as the rest of the study file (one list of problems,
the study file's line numbers).  ``plan`` and ``run`` only check that the block is a mapping.

The bounds and the initial point are job values as written (``[0 deg, 90 deg]``): the job
schema makes SI numbers of them, with the study's ``base`` around them, so the field parsers
of ``variables`` and ``initial`` close over the base (:func:`optimize_section`).
"""

from __future__ import annotations

import copy
import functools
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from optiporous.config.fields import boolean, choice, quantity, section
from optiporous.config.job import job_config_to_dict, parse_job
from optiporous.config.load import (
    FAILED,
    Check,
    Context,
    Field,
    Invalid,
    KeyPath,
    Parser,
    Section,
    Value,
    accepts,
)
from optiporous.config.reference import ConfigKind
from optiporous.optimize.driver import ALGORITHMS
from optiporous.study.space import get_dotted, set_dotted
from optiporous.study.tables import OUTPUTS

__all__ = [
    "LOCAL_ALGORITHMS",
    "OPTIMIZE_REFERENCE",
    "InfeasibleSpec",
    "OptimizeSpec",
    "PolishSpec",
    "ReevaluateSpec",
    "check_against_study",
    "optimize_section",
    "parse_optimize",
]

#: The algorithms a polish may use: nlopt's local derivative-free ones.
LOCAL_ALGORITHMS = tuple(a for a in ALGORITHMS if a.startswith("LN_"))


@dataclass(frozen=True)
class PolishSpec:
    """``optimize.polish``: a local run from the best point of the main stage."""

    algorithm: str = "LN_BOBYQA"
    max_evals: int = 10
    initial_step: float = 0.05


@dataclass(frozen=True)
class InfeasibleSpec:
    """``optimize.infeasible``: the objective given to a design whose geometry cannot be
    made (in the objective's units)."""

    penalty: float


@dataclass(frozen=True)
class ReevaluateSpec:
    """``optimize.reevaluate``: the best design evaluated again with more replicates."""

    replicates: int


@dataclass(frozen=True)
class OptimizeSpec:
    """A validated ``optimize`` block (bounds in SI units)."""

    objective: str
    keys: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    initial: tuple[float, ...] | None
    algorithm: str
    max_evals: int
    xtol_rel: float
    ftol_rel: float
    seed: int
    polish: PolishSpec | None = None
    infeasible: InfeasibleSpec | None = None
    reevaluate: ReevaluateSpec | None = None
    compare_latin_hypercube: bool = False


# ---------------------------------------------------------------- job values in SI
def _job_value(base: dict | None, key: str, key_depth: int = 1) -> Parser:
    """The SI number the job schema makes of a raw value at the dotted job ``key``, with
    ``base`` around it (``base`` None: the base has problems of its own; FAILED quietly).

    A key that is not a job key is reported at the key, ``key_depth`` levels above the value
    (1 for a bound ``key[0]``, 0 for an initial value)."""

    def parse(ctx: Context, path: KeyPath, raw: Any) -> Any:
        if base is None:
            return FAILED
        d = copy.deepcopy(base)
        set_dotted(d, key, raw)
        sub = Context(ctx.source, ctx.lines, ctx.key_lines, ctx.base_dir, written=ctx.written)
        cfg = parse_job(sub, (), d)
        if sub.problems:
            rule = sub.problems[0].split(": ", 2)[-1]
            if "unknown key" not in rule:
                raise Invalid(f"is not a valid value of the job key {key} ({rule})")
            ctx.problem(
                path[: len(path) - key_depth],
                f"is not a key of the job config ({rule.split(', but got')[0]})",
                key,
                key=True,
            )
            return FAILED
        try:
            v = get_dotted(job_config_to_dict(cfg), key)
        except KeyError:
            raise Invalid(
                f"{key} is not a key of the job config (every job key: docs/config.md, or optiporous config --reference)"
            ) from None
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise Invalid(f"{key} must be a continuous number to be optimized")
        return float(v)

    return parse


def _bounds(base: dict | None) -> Parser:
    """``[low, high]`` of one variable (the key is the last of the path), in SI."""

    def parse(ctx: Context, path: KeyPath, bounds: Any) -> Any:
        if not (isinstance(bounds, list) and len(bounds) == 2):
            raise Invalid("expected bounds [low, high]")
        si = _job_value(base, str(path[-1]))
        lo = ctx.run(si, (*path, 0), bounds[0])
        hi = FAILED if lo is FAILED else ctx.run(si, (*path, 1), bounds[1])
        if hi is FAILED:
            return FAILED
        if not lo < hi:
            raise Invalid(
                f"low < high must hold, but got low={lo:g}, high={hi:g} (SI); swap the bounds"
            )
        return lo, hi

    return parse


def _variables(base: dict | None) -> Parser:
    """``{dotted.job.key: [low, high]}`` -> ``{key: (low, high)}`` in SI (every variable is
    checked; FAILED if one has a problem)."""

    def parse(ctx: Context, path: KeyPath, value: Any) -> Any:
        if not isinstance(value, dict) or not value:
            raise Invalid(
                "expected a mapping {dotted.job.key: [low, high]} with at least one variable"
            )
        out = {str(k): ctx.run(_bounds(base), (*path, k), b) for k, b in value.items()}
        return FAILED if any(v is FAILED for v in out.values()) else out

    return accepts(
        Value(
            "mapping {dotted.job.key: [low, high]}",
            allowed="at least one; continuous job keys, low < high, in the key's units",
        )
    )(parse)


def _initial(base: dict | None) -> Parser:
    """``{variable: value}`` -> ``{key: value}`` in SI (checked against the variables by
    :func:`_within_bounds`)."""

    def parse(ctx: Context, path: KeyPath, value: Any) -> Any:
        if not isinstance(value, dict):
            raise Invalid("expected a mapping {variable: value}")
        out = {
            k: ctx.run(_job_value(base, str(k), key_depth=0), (*path, k), raw)
            for k, raw in value.items()
        }
        return FAILED if any(v is FAILED for v in out.values()) else out

    return accepts(Value("mapping {variable: value}", allowed="variables within their bounds"))(
        parse
    )


def _within_bounds(v: dict[str, Any], given: Mapping[str, Any]) -> Iterator[tuple[Any, str]]:
    variables, initial = v["variables"], v["initial"]
    for key, x in (initial or {}).items():
        if key not in variables:
            yield ("initial", key), f"is not one of the variables ({', '.join(variables)})"
            continue
        lo, hi = variables[key]
        if not lo <= x <= hi:
            yield ("initial", key), f"must lie within the bounds [{lo:g}, {hi:g}]"


def _positive(*, whole: bool = False) -> Parser:
    lo = 0 if whole else 0.0

    def parse(ctx: Context, path: KeyPath, v: Any) -> Any:
        if isinstance(v, bool) or not isinstance(v, int if whole else (int, float)) or not v > lo:
            raise Invalid(f"must be {'an integer' if whole else 'a number'} > {lo}")
        return int(v) if whole else float(v)

    return accepts(Value("integer" if whole else "number", bounds=(lo, None, None, None)))(parse)


@accepts(Value("string", choices=OUTPUTS))
def _objective(ctx: Context, path: KeyPath, value: Any) -> str:
    if not isinstance(value, str) or value not in OUTPUTS:
        raise Invalid(f"must be a result column: {', '.join(OUTPUTS)}")
    return value


@accepts(Value("integer", bounds=(None, 0, None, None)))
def _seed(ctx: Context, path: KeyPath, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise Invalid("must be an integer >= 0")
    return value


def _spec(
    study_seed: int,
    *,
    variables: dict[str, tuple[float, float]],
    objective: str = "k_eff_W_mK",
    initial: dict[str, float] | None = None,
    algorithm: str = "LN_BOBYQA",
    max_evals: int = 40,
    xtol_rel: float = 1e-3,
    ftol_rel: float = 1e-4,
    seed: int | None = None,
    polish: PolishSpec | None = None,
    infeasible: InfeasibleSpec | None = None,
    reevaluate: ReevaluateSpec | None = None,
    compare_latin_hypercube: bool = False,
) -> OptimizeSpec:
    """The :class:`OptimizeSpec` of the parsed keys (the defaults of the block; the initial
    point defaults to the centre of the box, the seed to the study's)."""
    keys = tuple(variables)
    lower = tuple(lo for lo, _ in variables.values())
    upper = tuple(hi for _, hi in variables.values())
    x0 = (
        None
        if initial is None
        else tuple(initial.get(k, 0.5 * (lo + hi)) for k, lo, hi in zip(keys, lower, upper))
    )
    return OptimizeSpec(
        objective,
        keys,
        lower,
        upper,
        x0,
        algorithm,
        max_evals,
        xtol_rel,
        ftol_rel,
        study_seed if seed is None else seed,
        polish,
        infeasible,
        reevaluate,
        compare_latin_hypercube,
    )


@accepts(Value("number", allowed="finite"))
def _finite(ctx: Context, path: KeyPath, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise Invalid("must be a finite number (in the objective's units)")
    return float(v)


@accepts(Value("integer", bounds=(None, 2, None, None)))
def _replicates(ctx: Context, path: KeyPath, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 2:
        raise Invalid("must be an integer >= 2 (and above the study's replicates)")
    return v


POLISH = Section(
    PolishSpec,
    (
        Field(
            "algorithm",
            choice(*LOCAL_ALGORITHMS),
            doc="The local nlopt algorithm of the polish (LN_* only).",
        ),
        Field("max_evals", _positive(whole=True), doc="Most evaluations of the polish."),
        Field(
            "initial_step",
            quantity("dimensionless", gt=0.0, le=1.0),
            doc="First step of the polish as a fraction of each variable's range: small "
            "refines, larger sees past the replicate noise of a rough objective.",
        ),
    ),
    doc="A local run from the best point of the main stage, with its own budget.",
)
INFEASIBLE = Section(
    InfeasibleSpec,
    (
        Field(
            "penalty",
            _finite,
            required=True,
            doc="The objective (in its units, e.g. W/m/K) of a design whose geometry cannot "
            "be made (the porosity calibration jams or cannot reach the porosity); choose it "
            "above every feasible value. Such a design is never the best.",
        ),
    ),
    doc="Infeasible designs as penalties instead of the end of the run.",
)
REEVALUATE = Section(
    ReevaluateSpec,
    (
        Field(
            "replicates",
            _replicates,
            required=True,
            doc="Replicates of the re-evaluation (more than the study's `replicates`; the "
            "first ones are the optimization's, replayed from the store).",
        ),
    ),
    doc="The best design evaluated again with more replicates.",
)
#: The keys of what follows the main stage: the polish, the penalty, the re-evaluation, the
#: Latin-hypercube comparison.
_AFTER_FIELDS = (
    Field(
        "polish",
        section(POLISH),
        nullable=True,
        doc="A local stage after the main one (when that ends normally), from its best "
        "point, e.g. {algorithm: LN_BOBYQA, max_evals: 10}; `null`: none.",
    ),
    Field(
        "infeasible",
        section(INFEASIBLE),
        nullable=True,
        doc="What a design whose geometry cannot be made gets, e.g. {penalty: 1.0}; "
        "`null`: such a design stops the run with its error.",
    ),
    Field(
        "reevaluate",
        section(REEVALUATE),
        nullable=True,
        doc="After the stages, the best design evaluated with more replicates, e.g. "
        "{replicates: 8} (best.json `reevaluated`); `null`: not.",
    ),
    Field(
        "compare_latin_hypercube",
        boolean(),
        doc="After the stages, as many evaluations as the optimizer made, drawn as a Latin "
        "hypercube in the variables' box (seeded by `seed`), with the same replicates "
        "(latin_hypercube.csv, best.json `latin_hypercube`).",
    ),
)


def check_against_study(study) -> None:
    """The rules of the block that need the rest of the study (its ``replicates``), stated
    as the study pass states a problem (file, line, key).

    Raises
    ------
    ConfigError
        Where ``reevaluate.replicates`` is not above the study's ``replicates``.
    """
    from optiporous.config.load import read_yaml

    again = study.optimize_spec.reevaluate
    if again is None or again.replicates > study.replicates:
        return
    ctx = Context.for_document(read_yaml(study.source))
    ctx.problem(
        ("optimize", "reevaluate", "replicates"),
        f"must be an integer > the study's replicates ({study.replicates}): the re-evaluation "
        "adds replicates to the optimization's",
        again.replicates,
    )
    ctx.raise_if_problems()


def optimize_section(base: dict | None, study_seed: int) -> Section:
    """The spec of the ``optimize`` block of a study whose ``base`` (as written; None where
    it has problems: the bounds are then not checked) and seed are given."""
    return Section(
        functools.partial(_spec, study_seed),
        (
            Field(
                "objective",
                _objective,
                doc="The result column to minimise, averaged over the replicates of each "
                "evaluation.",
            ),
            Field(
                "variables",
                _variables(base),
                required=True,
                doc="The dotted job keys to optimise with their bounds, in any unit the key "
                "accepts, e.g. geometry.pores.expansion: [1.0, 1.6].",
            ),
            Field(
                "initial",
                _initial(base),
                nullable=True,
                doc="Starting point of some or all variables; `null` or a missing variable: "
                "the centre of its bounds.",
            ),
            Field(
                "algorithm",
                choice(*ALGORITHMS),
                doc="nlopt algorithm: LN_* local derivative-free, GN_* global.",
            ),
            Field("max_evals", _positive(whole=True), doc="Most evaluations (the budget)."),
            Field(
                "xtol_rel",
                _positive(),
                doc="nlopt's relative tolerance on the variables (scaled to the unit cube of "
                "their bounds).",
            ),
            Field(
                "ftol_rel",
                _positive(),
                doc="nlopt's relative tolerance on the objective.",
            ),
            Field(
                "seed",
                _seed,
                doc="Seed of the stochastic (GN_*) algorithms and of the Latin hypercube; "
                "default: the study's `seed`.",
            ),
            *_AFTER_FIELDS,
        ),
        checks=(
            Check(
                ("variables", "initial"),
                _within_bounds,
                doc="every `initial` key is one of the `variables` and lies within its bounds.",
            ),
        ),
        doc="A study's `optimize:` block, read by `optiporous optimize STUDY.yaml` instead of "
        "its `design`: every evaluation is the mean over the study's replicates, with the same "
        "seeds at every point.",
    )


#: The study's ``optimize`` block in the config reference (:mod:`optiporous.config.reference`).
OPTIMIZE_REFERENCE = ConfigKind(
    "The `optimize` block of a study file", optimize_section(None, 0), ("optimize",)
)


def parse_optimize(
    ctx: Context, path: KeyPath, value: Any, base: dict | None, study_seed: int
) -> Any:
    """Parse a study's ``optimize`` block into ``ctx`` (an :class:`OptimizeSpec` or FAILED);
    the ``optimize`` argument of :func:`optiporous.study.schema.load_study`."""
    return ctx.section(path, value, optimize_section(base, study_seed))

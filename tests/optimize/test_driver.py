"""nlopt driver: known minima of analytic objectives, bounds, stops that keep the best."""

from __future__ import annotations

import numpy as np
import pytest

from optiporous.optimize.driver import ALGORITHMS, minimize

REQUIRED = ("LN_BOBYQA", "LN_COBYLA", "LN_NELDERMEAD", "GN_DIRECT_L", "GN_CRS2_LM")
LO, HI = [1.0, 0.0], [2.5, np.pi / 2]


def bowl(x):
    return (x[0] - 1.7) ** 2 + 3 * (x[1] - 0.4) ** 2 + 0.5, 0.0, {}


@pytest.mark.parametrize("algorithm", REQUIRED)
def test_finds_the_minimum_of_a_bowl(algorithm):
    seen = []
    o = minimize(
        bowl,
        LO,
        HI,
        algorithm=algorithm,
        max_evals=400,
        xtol_rel=1e-7,
        ftol_rel=1e-12,
        on_evaluation=seen.append,
    )
    assert o.x == pytest.approx((1.7, 0.4), abs=0.02)
    assert o.value == pytest.approx(0.5, abs=1e-3)
    assert len(seen) == len(o.evaluations) <= 400
    xs = np.array([e.x for e in o.evaluations])
    assert np.all(xs >= np.array(LO) - 1e-12) and np.all(xs <= np.array(HI) + 1e-12)
    assert o.result_code > 0


def test_minimum_on_the_bound_is_respected():
    o = minimize(
        lambda x: (float(x[0]), 0.0, {}), [2.0], [3.0], algorithm="LN_BOBYQA", max_evals=50
    )
    assert o.x[0] == pytest.approx(2.0, abs=1e-6)
    assert min(e.x[0] for e in o.evaluations) >= 2.0


def test_failed_evaluation_stops_and_keeps_the_best():
    calls = []

    def flaky(x):
        calls.append(x)
        if len(calls) == 4:
            raise RuntimeError("job 4 failed")
        return bowl(x)

    o = minimize(flaky, LO, HI, max_evals=50)
    assert o.result == "FORCED_STOP" and isinstance(o.error, RuntimeError)
    assert len(o.evaluations) == 3 and o.value == min(e.value for e in o.evaluations)


def test_keyboard_interrupt_keeps_the_best():
    def interrupted(x, n=[0]):
        n[0] += 1
        if n[0] > 5:
            raise KeyboardInterrupt
        return bowl(x)

    o = minimize(interrupted, LO, HI, max_evals=50)
    assert isinstance(o.error, KeyboardInterrupt) and len(o.evaluations) == 5
    assert o.x is not None


def test_deterministic_for_a_seed():
    a = minimize(bowl, LO, HI, algorithm="GN_CRS2_LM", max_evals=60, seed=3)
    b = minimize(bowl, LO, HI, algorithm="GN_CRS2_LM", max_evals=60, seed=3)
    assert [e.x for e in a.evaluations] == [e.x for e in b.evaluations]


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(lower=[2.0], upper=[1.0]), r"lower < upper must hold"),
        (dict(algorithm="LN_MAGIC"), r"algorithm must be one of"),
        (dict(max_evals=0), r"max_evals >= 1"),
    ],
)
def test_bad_arguments(kw, match):
    args = dict(lower=[0.0], upper=[1.0])
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        minimize(lambda x: (0.0, 0.0, {}), args.pop("lower"), args.pop("upper"), **args)


def test_all_listed_algorithms_are_in_nlopt():
    import nlopt

    for a in ALGORITHMS:
        assert hasattr(nlopt, a)

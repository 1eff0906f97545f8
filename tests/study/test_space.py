"""Design grammar: axes, product, zip, samplers."""

from __future__ import annotations

import numpy as np
import pytest

from optiporous.config.load import Context
from optiporous.study.space import expand_product, parse_design


def _design(spec, seed=0):
    ctx = Context("<t>")
    space = parse_design(ctx, ("design",), spec, root_seed=seed)
    return ctx, space


def test_axes_kinds():
    ctx = Context("<t>")
    keys, pts = expand_product(
        ctx,
        ("design", "product"),
        {
            "a": {"linspace": [0, 1, 3]},
            "b": {"logspace": [1, 100, 3]},
            "c": {"range": [1, 2, 0.5]},
            "d": {"values": ["x"]},
        },
    )
    assert not ctx.problems
    assert keys == ["a", "b", "c", "d"] and len(pts) == 3 * 3 * 3
    assert sorted({p[1] for p in pts}) == pytest.approx([1.0, 10.0, 100.0])
    assert sorted({p[2] for p in pts}) == [1.0, 1.5, 2.0]


def test_grid_values_are_tidy_and_units_carry_over():
    ctx, s = _design(
        {
            "product": {
                "a": {"linspace": [0.3, 0.85, 12]},
                "b": {"range": [1, 5, 2]},
                "c": {"linspace": [20, 100, 3]},
                "d": {"linspace": ["20 um", "100 um", 3]},
                "e": {"range": [0.1, 0.3, 0.1]},
            }
        }
    )
    assert not ctx.problems
    a, b, c, d, e = (ax.values for ax in s.axes)
    assert a[2] == 0.4 and a[-1] == 0.85  # no 0.39999999999999997
    assert b == [1, 3, 5] and all(isinstance(x, int) for x in b)
    assert c == [20.0, 60.0, 100.0]
    assert d == ["20.0 um", "60.0 um", "100.0 um"]
    assert e == [0.1, 0.2, 0.3]


def test_product_and_zip_combine():
    ctx, s = _design(
        {
            "product": {"p": {"values": [1, 2, 3]}},
            "zip": {"a": {"values": [10, 20]}, "b": {"linspace": [0.1, 0.2, 2]}},
        }
    )
    assert not ctx.problems
    assert s.keys == ["p", "a", "b"] and len(s) == 6
    assert [s.values(i) for i in range(6)] == [
        (1, 10, 0.1),
        (1, 20, 0.2),
        (2, 10, 0.1),
        (2, 20, 0.2),
        (3, 10, 0.1),
        (3, 20, 0.2),
    ]


def test_zip_needs_equal_lengths():
    ctx, _ = _design({"zip": {"a": {"values": [1, 2, 3]}, "b": {"values": [1, 2]}}})
    (msg,) = ctx.problems
    assert "zip needs axes of equal length (a: 3, b: 2)" in msg


@pytest.mark.parametrize("kind, n", [("lhs", 10), ("sobol", 16)])
def test_sampler_bounds_and_stratification(kind, n):
    ctx, s = _design(
        {
            "sampler": {
                "kind": kind,
                "n": n,
                "seed": 5,
                "bounds": {
                    "a": [0.3, 0.8],
                    "b": ["50 um", "100 um"],
                    "c": [1, 1000, "log"],
                    "d": [2, 6],
                },
            }
        }
    )
    assert not ctx.problems
    assert len(s) == n and s.keys == ["a", "b", "c", "d"]
    a = np.array(s.axes[0].values)
    assert ((0.3 <= a) & (a < 0.8)).all()
    b = np.array([float(v.split()[0]) for v in s.axes[1].values])
    assert ((50 <= b) & (b < 100)).all() and s.axes[1].values[0].endswith(" um")
    c = np.array(s.axes[2].values)
    assert ((1 <= c) & (c <= 1000)).all()
    assert all(isinstance(v, int) and 2 <= v <= 6 for v in s.axes[3].values)
    # one sample per stratum of the first variable (LHS: by construction; Sobol: 2^k points)
    counts = np.histogram(a, bins=n if kind == "lhs" else 8, range=(0.3, 0.8))[0]
    assert (counts == (1 if kind == "lhs" else 2)).all()
    # the same seed gives the same sample, another seed another one
    assert (
        _design(
            {
                "sampler": {
                    "kind": kind,
                    "n": n,
                    "seed": 5,
                    "bounds": {
                        "a": [0.3, 0.8],
                        "b": ["50 um", "100 um"],
                        "c": [1, 1000, "log"],
                        "d": [2, 6],
                    },
                }
            }
        )[1]
        .axes[0]
        .values
        == s.axes[0].values
    )
    assert (
        _design({"sampler": {"kind": kind, "n": n, "seed": 6, "bounds": {"a": [0.3, 0.8]}}})[1]
        .axes[0]
        .values
        != s.axes[0].values
    )


def test_sampler_seed_defaults_to_the_root_seed():
    spec = {"sampler": {"kind": "lhs", "n": 4, "bounds": {"a": [0.0, 1.0]}}}
    assert _design(spec, seed=3)[1].axes[0].values == _design(spec, seed=3)[1].axes[0].values
    assert _design(spec, seed=3)[1].axes[0].values != _design(spec, seed=4)[1].axes[0].values


@pytest.mark.parametrize(
    "spec, match",
    [
        (
            {"sampler": {"kind": "sobol", "n": 12, "bounds": {"a": [0.0, 1.0]}}},
            r"design\.sampler\.n: a Sobol sample needs a power of two \(e\.g\. 8 or 16\)",
        ),
        (
            {"sampler": {"kind": "lhs", "n": 4, "bounds": {"a": [0, 1, "log"]}}},
            r"log bounds must be > 0",
        ),
        ({"sampler": {"kind": "lhs", "n": 4, "bounds": {"a": [2, 1]}}}, r"needs lo < hi"),
        (
            {"sampler": {"kind": "halton", "n": 4, "bounds": {"a": [0.0, 1.0]}}},
            r"kind: must be one of lhs, sobol",
        ),
        (
            {"sampler": {"kind": "lhs", "n": 4, "sed": 1, "bounds": {"a": [0.0, 1.0]}}},
            r"sed: unknown key, did you mean 'seed'",
        ),
        (
            {"sampler": {"kind": "lhs", "n": 4, "bounds": {"a": ["1 um", "2 mm"]}}},
            r"share one unit",
        ),
        ({"product": {"a": {"logspace": [0, 2, 3]}}}, r"logspace bounds must be > 0"),
        ({"product": {"a": {"logspace": [-1, 2, 3]}}}, r"logspace bounds must be > 0"),
        ({"product": {"a": {"linspace": [1, 2]}}}, r"expected three numbers"),
        ({"product": {"a": {"linspace": [1, 2, 2.5]}}}, r"count .* must be an integer"),
        ({"product": {"a": {"range": [2, 1, 0.5]}}}, r"start <= stop and step > 0"),
        ({"product": {"a": {"values": []}}}, r"non-empty list"),
        ({"product": {"a": {"grid": [1, 2]}}}, r"expected one of \{values, linspace"),
        ({"product": {"geometry.seed": {"values": [1, 2]}}}, r"set `seed` and `replicates`"),
        (
            {"product": {"a": {"values": [1]}}, "zip": {"a.b": {"values": [1]}}},
            r"design\.zip\.a\.b: overlaps the design key a",
        ),
        ({"prodcut": {"a": {"values": [1]}}}, r"prodcut: unknown key, did you mean 'product'"),
    ],
)
def test_grammar_problems(spec, match):
    ctx, _ = _design(spec)
    assert ctx.problems
    assert any(__import__("re").search(match, p) for p in ctx.problems), ctx.problems

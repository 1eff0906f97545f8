"""optiporous.fixedmath: accuracy against the C library, special values, and bits pinned by a
golden hash (the same on every machine: no CPU-dispatched code behind them)."""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest
from numba import njit

from optiporous import fixedmath as fm

RNG = np.random.default_rng(20261217)
#: (ufunc, reference, inputs): wide ranges and the small arguments where accuracy is hardest
CASES = {
    "exp": (fm.exp, math.exp, np.r_[RNG.uniform(-745, 709.7, 20000), RNG.uniform(-1, 1, 20000)]),
    "log": (
        fm.log,
        math.log,
        np.r_[10 ** RNG.uniform(-307, 307, 20000), RNG.uniform(0.5, 2, 20000), 5e-324],
    ),
    "log1p": (
        fm.log1p,
        math.log1p,
        np.r_[RNG.uniform(-1 + 1e-12, 10, 20000), RNG.uniform(-1e-8, 1e-8, 2000)],
    ),
    "expm1": (
        fm.expm1,
        math.expm1,
        np.r_[RNG.uniform(-50, 700, 20000), RNG.uniform(-1.5, 1.5, 20000), 1e-300],
    ),
    "sin": (
        fm.sin,
        math.sin,
        np.r_[RNG.uniform(-1e5, 1e5, 20000), RNG.uniform(-7, 7, 20000), 1e-200],
    ),
    "cos": (fm.cos, math.cos, np.r_[RNG.uniform(-1e5, 1e5, 20000), RNG.uniform(-7, 7, 20000)]),
    "cbrt": (
        fm.cbrt,
        np.cbrt,
        np.r_[10 ** RNG.uniform(-300, 300, 20000), -RNG.uniform(0, 10, 2000)],
    ),
}

#: sha256 of the outputs of every function on GOLDEN_INPUTS (little-endian float64 bytes)
GOLDEN = "8fc903391247c4c77f4873c7daf68953c3a63444220ecaa2c603185750b5cf19"


def _ulps(got: np.ndarray, want: np.ndarray) -> float:
    return float(np.max(np.abs(got - want) / np.spacing(np.abs(want)).clip(min=5e-324)))


@pytest.mark.parametrize("name", sorted(CASES))
def test_within_three_ulp_of_the_c_library(name):
    f, ref, x = CASES[name]
    want = np.array([ref(v) for v in x]) if ref is not np.cbrt else np.cbrt(x)
    assert _ulps(f(x), want) <= 3.0


def test_special_values():
    inf, nan = math.inf, math.nan
    assert list(fm.exp(np.array([inf, -inf, 710.0, -746.0, 0.0]))) == [inf, 0.0, inf, 0.0, 1.0]
    assert np.isnan(fm.exp(nan)) and np.isnan(fm.log(-1.0)) and np.isnan(fm.log1p(-2.0))
    assert fm.log(0.0) == -inf and fm.log(inf) == inf and fm.log(1.0) == 0.0
    assert fm.log1p(-1.0) == -inf and fm.log1p(0.0) == 0.0 and fm.log1p(1e-300) == 1e-300
    assert fm.expm1(-inf) == -1.0 and fm.expm1(inf) == inf and fm.expm1(-1e-300) == -1e-300
    assert np.isnan(fm.sin(inf)) and np.isnan(fm.cos(-inf)) and fm.sin(-0.0) == 0.0
    assert fm.cbrt(-8.0) == -2.0 and fm.cbrt(27.0) == 3.0 and fm.cbrt(-inf) == -inf


def test_the_identities_hold_to_rounding():
    x = RNG.uniform(-20, 20, 5000)
    assert np.allclose(fm.log(fm.exp(x)), x, rtol=0, atol=1e-14 * 20)
    assert np.allclose(fm.sin(x) ** 2 + fm.cos(x) ** 2, 1.0, rtol=0, atol=1e-15)
    assert np.allclose(fm.cbrt(x) ** 3, x, rtol=3e-15, atol=0)


def _golden_bytes() -> bytes:
    rng = np.random.default_rng(7)
    x = rng.uniform(-30.0, 30.0, 4096)
    pos = 10 ** rng.uniform(-30.0, 30.0, 4096)
    parts = [fm.exp(x), fm.log(pos), fm.log1p(pos), fm.expm1(x), fm.sin(x), fm.cos(x)]
    parts += [fm.cbrt(x), fm.standard_normal(np.random.default_rng(8), (1001,))]
    parts += [fm.geomspace(1e-6, 3e-3, 257), fm.power_int(x, 3)]
    return b"".join(np.ascontiguousarray(p, "<f8").tobytes() for p in parts)


def test_the_bits_are_the_golden_ones():
    # a change here means another result on some machine: every stored job then changes too
    assert hashlib.sha256(_golden_bytes()).hexdigest() == GOLDEN


def test_standard_normal_is_standard_normal():
    z = fm.standard_normal(np.random.default_rng(3), (200_000,))
    assert abs(z.mean()) < 0.01 and abs(z.std() - 1.0) < 0.01
    assert abs(np.mean(z**4) - 3.0) < 0.05  # kurtosis of a normal
    assert fm.standard_normal(np.random.default_rng(3), (3, 5)).shape == (3, 5)


def test_geomspace_keeps_its_ends_and_ratio():
    t = fm.geomspace(2e-5, 4e-4, 101)
    assert t[0] == 2e-5 and t[-1] == 4e-4
    assert np.allclose(t[1:] / t[:-1], (20.0) ** (1 / 100), rtol=1e-13)


@njit(cache=True)
def _cos_sin_loop(x):
    c = np.empty_like(x)
    s = np.empty_like(x)
    for i in range(x.shape[0]):  # vectorised by LLVM
        c[i], s[i] = fm.cos_sin_scalar(x[i])
    return c, s


def test_cos_sin_is_accurate_and_the_same_in_a_vector_loop_as_one_by_one():
    x = np.r_[RNG.uniform(-1e3, 1e3, 4000), RNG.uniform(-7, 7, 4000), 0.0, np.pi / 4]
    c, s = _cos_sin_loop(x)
    assert np.max(np.abs(c - np.cos(x))) < 1e-15 and np.max(np.abs(s - np.sin(x))) < 1e-15
    one = np.array([fm.cos_sin_scalar(v) for v in x[:500]])
    assert np.array_equal(one[:, 0], c[:500]) and np.array_equal(one[:, 1], s[:500])


#: sha256 of cos_sin_scalar's (cos, sin) on the golden inputs (the texture field's cosines)
GOLDEN_COS_SIN = "46522565ccd92fb5cd83fba41a4ac766d1e7f8ad272666fc57e8e2d2504892cd"


def test_the_bits_of_cos_sin_are_the_golden_ones():
    c, s = _cos_sin_loop(np.random.default_rng(7).uniform(-30.0, 30.0, 4096))
    got = hashlib.sha256(np.ascontiguousarray(np.r_[c, s], "<f8").tobytes()).hexdigest()
    assert got == GOLDEN_COS_SIN

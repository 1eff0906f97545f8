"""Triaxial pore shapes, the full orientation frame (roll) and its von Mises-Fisher spread:
volumes, axes, distributions, and the conductivity tensor of aligned ellipsoids against the
dilute Maxwell-Garnett result."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import elliprd
from scipy.stats import kstest

from optiporous.config.schema import OrientationConfig, RadiationConfig, SolverConfig
from optiporous.geometry.metrics import orientation_tensors
from optiporous.geometry.modify import make_poreset, semi_axes, von_mises_fisher
from optiporous.job import conductivity

RNG = np.random.default_rng(1)
N = 3000
C = RNG.uniform(0, 1e-3, (N, 3))
R = RNG.uniform(2e-5, 6e-5, N)
BOX = np.array([1e-3, 1e-3, 1e-3])
KS, KG = 0.3952, 0.0262


def frame(polar, azimuth=0.0, roll=None, concentration=None, short_concentration=None):
    return OrientationConfig(
        polar=polar,
        azimuth=azimuth,
        roll=roll,
        concentration=concentration,
        short_concentration=short_concentration,
    )


@pytest.mark.parametrize("E, F", [(1.0, 1.0), (2.0, 1.0), (1.0, 3.0), (1.6, 2.5), (3.0, 1.2)])
def test_shape_keeps_the_volume_and_gives_the_aspect_ratios(E, F):
    p = make_poreset(C, R, BOX, expansion=1.2, shape=(E, F))
    np.testing.assert_allclose(p.volumes, 4 / 3 * np.pi * (1.2 * R) ** 3, rtol=1e-12)
    a, c, b = p.semi_axes.T  # local x long, y short, z middle
    np.testing.assert_allclose(a / b, E, rtol=1e-12)
    np.testing.assert_allclose(b / c, F, rtol=1e-12)
    assert np.all(a >= b) and np.all(b >= c)


def test_asphericity_is_the_shape_of_equal_ratios_bit_for_bit():
    o = frame(math.pi / 3, 0.4)
    p = make_poreset(C, R, BOX, asphericity=1.7, orientation=o, seed=4)
    q = make_poreset(C, R, BOX, shape=(1.7, 1.7), orientation=o, seed=4)
    assert np.array_equal(p.semi_axes, q.semi_axes)
    assert np.array_equal(p.rotations, q.rotations)
    np.testing.assert_allclose(semi_axes(np.array([2.0]), 1.5, 1.5), [[3.0, 2 / 1.5, 2.0]])


@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_roll_zero_at_polar_90_puts_the_short_axes_along_the_heat_flow(axis):
    h = np.eye(3)["xyz".index(axis)]
    flat = make_poreset(
        C, R, BOX, shape=(1.0, 3.0), heat_axis=axis, orientation=frame(math.pi / 2, 0.7, 0.0)
    )
    np.testing.assert_allclose(np.abs(flat.rotations[:, :, 1] @ h), 1.0, atol=1e-12)
    across = make_poreset(
        C,
        R,
        BOX,
        shape=(1.0, 3.0),
        heat_axis=axis,
        orientation=frame(math.pi / 2, 0.7, math.pi / 2),
    )
    np.testing.assert_allclose(across.rotations[:, :, 1] @ h, 0.0, atol=1e-12)
    np.testing.assert_allclose(across.rotations[:, :, 0] @ h, 0.0, atol=1e-12)


def test_frames_are_proper_rotations_for_every_option():
    for o in (
        frame(0.3, 1.0, 0.5),
        frame(0.0, 0.0, 1.2),  # long axis along the heat flow: the roll still has a meaning
        frame(1.0, -2.0, None, 3.0),
        frame(2.0, 0.5, 0.4, 0.5, 2.0),
        frame(1.2, 0.0, 0.0, 0.0, 0.0),
    ):
        Rm = make_poreset(C, R, BOX, shape=(1.5, 2.0), orientation=o, seed=2).rotations
        np.testing.assert_allclose(
            np.einsum("nji,njk->nik", Rm, Rm), np.broadcast_to(np.eye(3), Rm.shape), atol=1e-12
        )
        np.testing.assert_allclose(np.linalg.det(Rm), 1.0, atol=1e-12)


@pytest.mark.parametrize("kappa", [0.0, 0.5, 2.0, 10.0, 200.0])
def test_von_mises_fisher_mean_cosine(kappa):
    mu = np.array([0.6, 0.0, 0.8])
    x = von_mises_fisher(mu, kappa, 20000, np.random.default_rng(5))
    np.testing.assert_allclose(np.linalg.norm(x, axis=1), 1.0, atol=1e-12)
    w = x @ mu
    expect = 0.0 if kappa == 0 else 1 / math.tanh(kappa) - 1 / kappa
    # the variance of w: 1 - 2 E[w] / kappa - E[w]^2 (Fisher et al. 1987, §4.4)
    var = 1 / 3 if kappa == 0 else 1 - 2 * expect / kappa - expect**2
    assert abs(w.mean() - expect) < 4 * math.sqrt(var / w.size)
    if kappa == 0:  # uniform on the sphere: every component uniform on [-1, 1]
        assert kstest(w, "uniform", args=(-1, 2)).pvalue > 1e-3


def test_spread_uses_common_random_numbers():
    """The same seed at a larger concentration moves every long axis nearer the mean one."""
    cos = [
        make_poreset(
            C, R, BOX, shape=(2, 1), orientation=frame(0.0, 0.0, None, k), seed=3
        ).rotations[:, 2, 0]
        for k in (0.5, 2.0, 8.0, 50.0)
    ]
    assert all(np.all(b >= a - 1e-12) for a, b in zip(cos, cos[1:]))


def test_short_concentration_spreads_only_the_roll():
    o = frame(math.pi / 2, 0.0, 0.0, None, 4.0)
    p = make_poreset(C, R, BOX, shape=(1.0, 3.0), orientation=o, seed=1)
    np.testing.assert_allclose(
        p.rotations[:, :, 0], np.broadcast_to([1.0, 0, 0], (N, 3)), atol=1e-12
    )
    along = np.abs(p.rotations[:, 2, 1])  # |short axis . z|
    # the same law drawn by scipy's own sampler: vMF about the mean short axis (-z for roll 0
    # at polar 90), projected normal to the long axis x
    from scipy.stats import vonmises_fisher

    c = vonmises_fisher([0.0, 0.0, -1.0], 4.0).rvs(200_000, random_state=7)
    ref = np.abs(c[:, 2]) / np.hypot(c[:, 1], c[:, 2])
    assert abs(along.mean() - ref.mean()) < 4 * along.std() / math.sqrt(N)


def test_orientation_tensors():
    aligned = make_poreset(C, R, BOX, shape=(1.0, 2.0), orientation=frame(math.pi / 2, 0.0, 0.0))
    t = orientation_tensors(aligned)
    np.testing.assert_allclose(t["long_axis_tensor"], np.diag([1.0, 0, 0]), atol=1e-12)
    np.testing.assert_allclose(t["short_axis_tensor"], np.diag([0, 0, 1.0]), atol=1e-12)
    iso = orientation_tensors(make_poreset(C, R, BOX, shape=(1.0, 2.0), seed=8))
    for a in iso.values():
        assert np.trace(a) == pytest.approx(1.0, rel=1e-12)
        np.testing.assert_allclose(a, np.eye(3) / 3, atol=0.03)


def _depolarization(semi: np.ndarray) -> np.ndarray:
    """Depolarization factors of an ellipsoid, L_i = (abc/3) R_D(a_j^2, a_k^2, a_i^2)
    (Carlson's symmetric integral; Osborn 1945), summing to 1."""
    a2 = semi**2
    pre = np.prod(semi) / 3
    return np.array([pre * elliprd(a2[(i + 1) % 3], a2[(i + 2) % 3], a2[i]) for i in range(3)])


@pytest.mark.parametrize(
    "shape, o",
    [((1.0, 2.5), frame(math.pi / 2, 0.0, 0.0)), ((1.6, 2.0), frame(1.0, 0.5, 0.7))],
)
def test_aligned_ellipsoids_follow_maxwell_garnett_in_the_dilute_limit(shape, o):
    """One aligned gas ellipsoid per periodic cube at 2 % porosity: each principal
    conductivity is k_s (1 + phi (k_g - k_s) / (k_s + (1 - phi) L_i (k_g - k_s))) (Maxwell
    Garnett with the depolarization factors L_i), the lattice tensor's diagonal is
    R diag(k_i) R^T's; the first case is an oblate pore whose short axis is the heat flow."""
    L, phi = 200e-6, 0.02
    r = L * (3 * phi / (4 * math.pi)) ** (1 / 3)
    p = make_poreset(np.full((1, 3), L / 2), [r], np.full(3, L), shape=shape, orientation=o)
    solver = SolverConfig(
        direction=("x", "y", "z"), resolution=5e-6, radiation=RadiationConfig(enabled=False)
    )
    v = conductivity(p, solver).values
    k_principal = KS * (
        1 + phi * (KG - KS) / (KS + (1 - phi) * _depolarization(p.semi_axes[0]) * (KG - KS))
    )
    Rm = p.rotations[0]
    expect = (Rm**2) @ k_principal
    got = np.array([v[f"k_eff_{a}{a}_W_mK"] for a in "xyz"])
    np.testing.assert_allclose(got, expect, rtol=2e-3)
    # the anisotropy itself, (k_s - k_ii), to 3 %
    np.testing.assert_allclose(KS - got, KS - expect, rtol=0.03)

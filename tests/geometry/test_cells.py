"""Cell fractions and normals against a brute-force sub-sampling, volumes and the union porosity."""

from __future__ import annotations

import numpy as np
import pytest

from optiporous.errors import OptiporousError
from optiporous.geometry.cells import cell_fractions
from optiporous.geometry.implicit import PoreIndex, union_porosity
from optiporous.geometry.pores import PoreSet


def _pores(n, seed, amplitude=0.0, aspect=1.0):
    rng = np.random.default_rng(seed)
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    w, x, y, z = q.T
    rot = np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )
    r = rng.uniform(0.06, 0.14, n)[:, None] * np.array([aspect, 1 / aspect, 1.0]) * 1e-3
    return PoreSet(
        cell=np.full(3, 1e-3),
        box=np.full(3, 1e-3),
        centres=rng.random((n, 3)) * 1e-3,
        semi_axes=r,
        rotations=rot,
        texture_amplitude=amplitude,
        texture_shift=rng.random((n, 3)) if amplitude else None,
    )


@pytest.mark.parametrize("normals", [True, False])
@pytest.mark.parametrize("amplitude, aspect", [(0.0, 1.0), (0.0, 1.8), (0.1, 1.3)])
def test_fractions_equal_the_implicit_test_on_every_sub_point(amplitude, aspect, normals):
    """The Lipschitz shortcut never skips a cut cell, and the smooth pores' affine sub-grid
    path (fractions without normals) tests the same points: the fractions equal the implicit
    test of every sub-point of every cell, done by brute force (PoreIndex.inside)."""
    pores = _pores(25, 3, amplitude, aspect)
    n, sub = 10, 4
    dx = 1e-3 / n
    frac, normal, n_cut = cell_fractions(pores, (n, n, n), dx, sub, normals=normals)
    s = (np.arange(n * sub) + 0.5) * dx / sub
    X, Y, Z = np.meshgrid(s, s, s, indexing="ij")
    inside = PoreIndex(pores).inside(np.stack([X.ravel(), Y.ravel(), Z.ravel()], 1))
    brute = inside.reshape(n, sub, n, sub, n, sub).mean(axis=(1, 3, 5))
    assert np.abs(frac - brute).max() <= 1.0 / sub**3 + 1e-12  # a sub-point on a surface
    assert np.mean(np.abs(frac - brute) > 1e-12) < 0.01
    assert 0 < n_cut < n**3
    if normals:
        cut = (frac > 0) & (frac < 1)
        assert np.allclose(np.linalg.norm(normal[cut], axis=-1), 1.0, atol=1e-5)


def test_a_sphere_volume_and_its_radial_normals():
    r, c = 0.3e-3, np.array([0.5e-3, 0.45e-3, 0.52e-3])
    pores = PoreSet(
        cell=np.full(3, 1e-3),
        box=np.full(3, 1e-3),
        centres=c[None],
        semi_axes=np.full((1, 3), r),
        rotations=np.eye(3)[None],
    )
    n = 20
    dx = 1e-3 / n
    frac, normal, _ = cell_fractions(pores, (n, n, n), dx, 8)
    assert frac.sum() * dx**3 == pytest.approx(4 / 3 * np.pi * r**3, rel=2e-3)
    cut = (frac > 0) & (frac < 1)
    centres = (np.stack(np.nonzero(cut), 1) + 0.5) * dx - c
    radial = centres / np.linalg.norm(centres, axis=1)[:, None]
    cos = np.abs((radial * normal[cut]).sum(1))
    assert cos.min() > 0.98


def test_mean_fraction_is_the_union_porosity_of_overlapping_pores():
    pores = _pores(60, 5)
    frac, _, _ = cell_fractions(pores, (25, 25, 25), 1e-3 / 25, 6)
    p, se, _ = union_porosity(pores, target_error=3e-4, rng=1)
    assert frac.mean() == pytest.approx(p, abs=max(4 * se, 1e-3))


def test_bad_arguments_are_refused():
    pores = _pores(3, 1)
    with pytest.raises(OptiporousError, match="sub must be an integer >= 1"):
        cell_fractions(pores, (4, 4, 4), 2.5e-4, 0)
    with pytest.raises(OptiporousError, match="dx > 0"):
        cell_fractions(pores, (4, 4, 4), -1.0)


def test_a_spacing_too_coarse_for_the_largest_pore_is_refused():
    """With r_b + sqrt(3)/2 dx >= cell/2 a second periodic image of the pore could reach a
    cell that the nearest image misses: such spacings are refused, finer ones accepted."""
    from optiporous.geometry.cells import max_spacing

    pores = PoreSet(
        cell=np.full(3, 1e-3),
        box=np.full(3, 1e-3),
        centres=np.full((1, 3), 5e-4),
        semi_axes=np.full((1, 3), 0.45e-3),
        rotations=np.eye(3)[None],
    )
    limit = max_spacing(pores)
    assert limit == pytest.approx(2 * 0.05e-3 / np.sqrt(3), rel=1e-6)
    with pytest.raises(OptiporousError, match="lattice spacing must be at most"):
        cell_fractions(pores, (10, 10, 10), 1e-4)
    frac, _, _ = cell_fractions(pores, (20, 20, 20), 5e-5)
    assert frac.sum() * 5e-5**3 == pytest.approx(4 / 3 * np.pi * 0.45e-3**3, rel=5e-3)

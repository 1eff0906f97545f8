"""Implicit representation of a PoreSet: each test against an independent reference."""

import itertools

import numpy as np
import pytest

from optiporous.errors import OptiporousError
from optiporous.geometry.implicit import PoreIndex, sum_volume_fraction, union_porosity, voxelize
from optiporous.geometry.pores import PoreSet
from optiporous.texture import texture_modes, texture_values

L = 1e-3  # 1 mm cell


def random_rotations(rng, n):
    q, r = np.linalg.qr(rng.standard_normal((n, 3, 3)))
    q = q * np.sign(np.diagonal(r, axis1=1, axis2=2))[:, None, :]
    q[np.linalg.det(q) < 0, :, 0] *= -1.0
    return q


def make(centres, semi, rot=None, cell=(L, L, L), box=None, **kw):
    centres = np.atleast_2d(np.asarray(centres, float))
    semi = np.atleast_2d(np.asarray(semi, float))
    n = centres.shape[0]
    if semi.shape[1] == 1:
        semi = np.repeat(semi, 3, axis=1)
    if rot is None:
        rot = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    cell = np.asarray(cell, float)
    box = cell.copy() if box is None else np.asarray(box, float)
    return PoreSet(
        cell=cell, box=box, centres=centres, semi_axes=semi, rotations=np.asarray(rot, float), **kw
    )


def assert_close_mc(est, exact):
    p, se, n = est
    assert se <= 1e-3 + 1e-12
    assert n > 0
    assert abs(p - exact) <= 3 * se + 1e-12, (p, exact, se)


def brute_force_label(pores: PoreSet, points):
    """Lowest pore index containing each point, over all pores and the 27 periodic images."""
    cell = pores.cell
    p = np.mod(points, cell)
    shifts = np.array(list(itertools.product((-1, 0, 1), repeat=3)), float) * cell
    label = np.full(p.shape[0], -1, np.int64)
    amp = pores.texture_amplitude
    if amp > 0:
        k, ph = texture_modes(pores.texture_correlation, pores.texture_seed)
    rb = pores.semi_axes.max(axis=1) * (1 + 3 * amp)  # |q| <= rb wherever rho < 1 + 3 A
    for i in range(pores.n - 1, -1, -1):  # descending: the lowest index wins
        R = pores.rotations[i]
        a = pores.semi_axes[i]
        d = (p[:, None, :] - (pores.centres[i] + shifts)[None, :, :]).reshape(-1, 3)
        near = np.flatnonzero(np.all(np.abs(d) <= rb[i], axis=1))  # exact pre-filter
        q = d[near] @ R  # q_k = sum_j d_j R[j, k] = (R^T d)_k
        rho = np.sqrt(((q / a) ** 2).sum(axis=1))
        if amp > 0:
            cand = np.flatnonzero(rho < 1 + 3 * amp)  # n <= 3: nothing else can be inside
            qc = q[cand]
            nq = np.linalg.norm(qc, axis=1)
            hit = np.ones(cand.size, bool)  # the centre is inside
            ok = nq > 0
            u = np.ascontiguousarray(qc[ok] / nq[ok, None])
            nval = texture_values(u, np.ascontiguousarray(pores.texture_shift[i]), k, ph)
            hit[ok] = rho[cand][ok] < 1 + amp * nval
            hits = near[cand[hit]]
        else:
            hits = near[rho < 1]
        label[np.unique(hits // len(shifts))] = i
    return label


def lens_volume(r1, r2, d):
    return (
        np.pi
        * (r1 + r2 - d) ** 2
        * (d * d + 2 * d * r2 - 3 * r2 * r2 + 2 * d * r1 + 6 * r1 * r2 - 3 * r1 * r1)
        / (12 * d)
    )


def test_single_sphere_porosity():
    r = 0.3 * L
    ps = make([[0.4 * L, 0.55 * L, 0.5 * L]], [[r]])
    assert_close_mc(union_porosity(ps, rng=1), 4 / 3 * np.pi * r**3 / L**3)
    assert sum_volume_fraction(ps) == pytest.approx(4 / 3 * np.pi * r**3 / L**3, rel=1e-12)


def test_single_rotated_ellipsoid_porosity():
    rng = np.random.default_rng(2)
    abc = np.array([0.4, 0.2, 0.12]) * L
    ps = make(
        [[0.5 * L, 0.5 * L, 0.5 * L]],
        [abc],
        rot=random_rotations(rng, 1),
        cell=(1.0 * L, 0.9 * L, 1.1 * L),
    )
    exact = 4 / 3 * np.pi * abc.prod() / ps.box.prod()
    assert_close_mc(union_porosity(ps, rng=3), exact)
    # the long axis is the rotated local x: a point 0.95 a along it is inside, 1.05 a is not
    e0 = ps.rotations[0][:, 0]
    lab = PoreIndex(ps).label(ps.centres[0] + np.outer([0.95, 1.05], e0) * abc[0])
    assert lab.tolist() == [0, -1]


def test_two_overlapping_spheres_lens():
    r1, r2, d = 0.25 * L, 0.2 * L, 0.3 * L
    ps = make([[0.35 * L, 0.5 * L, 0.5 * L], [0.35 * L + d, 0.5 * L, 0.5 * L]], [[r1], [r2]])
    v1, v2 = 4 / 3 * np.pi * r1**3, 4 / 3 * np.pi * r2**3
    exact = (v1 + v2 - lens_volume(r1, r2, d)) / L**3
    est = union_porosity(ps, rng=4)
    assert_close_mc(est, exact)
    assert abs(est[0] - (v1 + v2) / L**3) > 5 * est[1]  # the lens is resolved


def test_pore_crossing_periodic_face():
    r = 0.2 * L
    ps = make([[0.05 * L, 0.5 * L, 0.5 * L]], [[r]])
    index = PoreIndex(ps)
    pts = np.array(
        [
            [0.98 * L, 0.5 * L, 0.5 * L],  # near the opposite face: inside the image
            [0.90 * L, 0.5 * L, 0.5 * L],  # 0.15 L from the image centre: inside
            [0.80 * L, 0.5 * L, 0.5 * L],  # 0.25 L: outside
            [-0.02 * L, 0.5 * L, 0.5 * L],  # outside the cell, wrapped: inside
            [2.03 * L, 0.5 * L, -0.9 * L],  # wrapped to (0.03, 0.5, 0.1) L: outside
            [2.03 * L, 0.55 * L, -1.5 * L],  # wrapped to (0.03, 0.55, 0.5) L: inside
        ]
    )
    assert index.label(pts).tolist() == [0, 0, -1, 0, -1, 0]
    assert index.inside(pts).tolist() == [True, True, False, True, False, True]
    assert_close_mc(union_porosity(index, rng=5), 4 / 3 * np.pi * r**3 / L**3)


def random_pores(rng, n, cell, **kw):
    semi = rng.uniform(0.03, 0.11, (n, 3)) * L
    centres = rng.uniform(0, 1, (n, 3)) * cell
    return make(centres, semi, rot=random_rotations(rng, n), cell=cell, **kw)


def textured_random_pores(rng, n, amplitude, texture_seed):
    """random_pores in a (1, 1.2, 0.9) L cell with a texture of correlation 0.5 (the shifts
    are drawn first, as the keyword argument of the call was)."""
    shift = rng.standard_normal((n, 3))
    return random_pores(
        rng,
        n,
        np.array([1.0, 1.2, 0.9]) * L,
        texture_amplitude=amplitude,
        texture_correlation=0.5,
        texture_seed=texture_seed,
        texture_shift=shift,
    )


def sample_points(rng, ps, n_uniform=4000, n_near=4000):
    cell = ps.cell
    uni = rng.uniform(-0.5, 1.5, (n_uniform, 3)) * cell
    i = rng.integers(0, ps.n, n_near)
    u = rng.standard_normal((n_near, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    local = u * ps.semi_axes[i] * rng.uniform(0.5, 1.5, n_near)[:, None]
    near = ps.centres[i] + np.einsum("nij,nj->ni", ps.rotations[i], local)
    return np.vstack([uni, near, ps.centres[:5]])


@pytest.mark.parametrize("amplitude", [0.0, 0.2])
def test_random_pores_agree_with_brute_force(amplitude):
    rng = np.random.default_rng(6)
    ps = textured_random_pores(rng, 200, amplitude, 11)
    index = PoreIndex(ps)
    assert np.all(index.ngrid > 1)  # the hash is really used
    pts = sample_points(rng, ps)
    ref = brute_force_label(ps, pts)
    lab = index.label(pts)
    assert lab.dtype == np.int64 and lab.shape == (pts.shape[0],)
    np.testing.assert_array_equal(lab, ref)
    inside = index.inside(pts)
    assert inside.dtype == np.bool_
    np.testing.assert_array_equal(inside, ref >= 0)
    assert 0.2 < inside.mean() < 0.8  # both outcomes well represented
    # the centres are inside (their own pore or a lower-index one)
    assert np.all(lab[-5:] >= 0) and np.all(lab[-5:] <= np.arange(5))
    if amplitude > 0:  # texture really matters: the same pores without it differ somewhere
        from dataclasses import replace

        smooth = PoreIndex(replace(ps, texture_amplitude=0.0))
        assert np.any(smooth.label(pts) != lab)


def test_crop_counts_only_the_sample_box():
    box = np.array([1.0, 1.0, 0.8]) * L
    cell = 2 * box
    r1, r2, r3 = 0.25 * L, 0.2 * L, 0.3 * L
    ps = make(
        [
            [0.5 * L, 0.5 * L, 0.4 * L],  # inside the box
            [1.0 * L, 0.5 * L, 0.4 * L],  # cut in half by the face x = box_x
            [1.5 * L, 1.5 * L, 1.2 * L],
        ],  # in the cell, outside the sample
        [[r1], [r2], [r3]],
        cell=cell,
        box=box,
    )
    exact = 4 / 3 * np.pi * (r1**3 + r2**3 / 2) / box.prod()
    assert_close_mc(union_porosity(ps, rng=7), exact)


def test_voxelize_fraction_and_orientation():
    rng = np.random.default_rng(8)
    cell = np.array([1.0, 0.8, 0.6]) * L
    ps = random_pores(rng, 30, cell)
    s = 0.005 * L
    vox = voxelize(ps, s)
    assert vox.shape == (200, 160, 120) and vox.dtype == np.bool_
    p, se, n = union_porosity(ps, rng=9)
    assert abs(vox.mean() - p) < 0.01
    # index [i, j, k] <-> centre ((i + 0.5) s, (j + 0.5) s, (k + 0.5) s)
    ijk = rng.integers(0, vox.shape, (2000, 3))
    np.testing.assert_array_equal(vox[tuple(ijk.T)], brute_force_label(ps, (ijk + 0.5) * s) >= 0)

    # one ellipsoid, long along x, off centre: its extent is largest along axis 0
    one = make([[0.3 * L, 0.5 * L, 0.4 * L]], [[0.2 * L, 0.1 * L, 0.05 * L]], cell=cell)
    v1 = voxelize(one, 0.01 * L)
    assert v1.shape == (100, 80, 60)
    i, j, k = np.nonzero(v1)
    assert (i.max() - i.min(), j.max() - j.min(), k.max() - k.min()) == (39, 19, 9)
    assert np.mean(i) == pytest.approx(29.5) and np.mean(j) == pytest.approx(49.5)
    assert np.mean(k) == pytest.approx(39.5)


def test_bad_input_messages():
    ps = make([[0.5 * L, 0.5 * L, 0.5 * L]], [[0.2 * L]])
    index = PoreIndex(ps)
    for bad in (np.zeros(3), np.zeros((4, 2)), np.zeros((2, 3, 1))):
        with pytest.raises(OptiporousError, match=r"points must be an array of shape \(P, 3\)"):
            index.label(bad)
        with pytest.raises(OptiporousError, match=r"points must be an array of shape \(P, 3\)"):
            index.inside(bad)
    with pytest.raises(OptiporousError, match="points must be finite"):
        index.inside([[0.0, np.nan, 0.0]])
    for bad in (0.0, -1e-4, 1.01 * L, np.nan, np.inf):
        with pytest.raises(OptiporousError, match=r"0 < voxel_size <= min\(box\)"):
            voxelize(ps, bad)
    for bad in (0.0, -1e-3, np.nan):
        with pytest.raises(OptiporousError, match="target_error must be a positive number"):
            union_porosity(ps, target_error=bad)
    with pytest.raises(OptiporousError, match="max_points must be an integer >= 1"):
        union_porosity(ps, max_points=0)
    big = make([[0.5 * L, 0.5 * L, 0.5 * L]], [[0.5 * L, 0.1 * L, 0.1 * L]])
    with pytest.raises(OptiporousError, match="smaller than half the periodic cell"):
        PoreIndex(big)
    with pytest.raises(OptiporousError, match="smaller than half the periodic cell"):
        union_porosity(big)


def test_empty_and_capped():
    empty = make(np.zeros((0, 3)), np.zeros((0, 3)), rot=np.zeros((0, 3, 3)))
    assert union_porosity(empty, rng=0) == (0.0, 0.0, union_porosity(empty, rng=0)[2])
    assert not voxelize(empty, 0.1 * L).any()
    ps = make([[0.5 * L, 0.5 * L, 0.5 * L]], [[0.3 * L]])
    with pytest.warns(RuntimeWarning, match="max_points"):
        p, se, n = union_porosity(ps, target_error=1e-4, max_points=1000, rng=0)
    assert n <= 1000 and se > 1e-4


@pytest.mark.parametrize("amplitude", [0.0, 0.2])
def test_offset_factors_give_the_image_of_every_scaled_pore_set(amplitude):
    # one pass gives the factor f at each voxel; f < s must be the voxel image of the pores
    # with semi-axes x s (texture unchanged), computed the direct way, for every s <= max
    from dataclasses import replace

    from optiporous.geometry.implicit import offset_factors

    rng = np.random.default_rng(3)
    ps = textured_random_pores(rng, 60, amplitude, 4)
    nvox, s = np.array([25, 30, 22]), 0.04 * L
    f = offset_factors(ps, nvox, s, max_factor=1.25)
    assert f.shape == tuple(nvox) and np.isinf(f).any() and np.isfinite(f).any()
    assert np.nanmax(f[np.isfinite(f)]) < 1.25
    for scale in (0.8, 0.97, 1.0, 1.1, 1.25):
        direct = PoreIndex(replace(ps, semi_axes=ps.semi_axes * scale)).voxels(nvox, s)
        np.testing.assert_array_equal(f < scale, direct)
    with pytest.raises(OptiporousError, match=r"max_factor >= 1 must hold, but got 0\.9"):
        offset_factors(ps, nvox, s, max_factor=0.9)

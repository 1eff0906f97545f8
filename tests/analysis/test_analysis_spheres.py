"""Sphere fit: exact distance transform, recovery of known spheres from blurred noisy scans."""

from __future__ import annotations

import numpy as np
import pytest
from analysis_scans import PORE_GREY, SOLID_GREY, grey_scan, paint, separated_spheres
from scipy import ndimage

from optiporous.analysis.spheres import edt, fit_spheres, squared_edt
from optiporous.errors import OptiporousError

VS = 2e-6  # voxel size, m


@pytest.mark.parametrize(
    "shape, p_solid", [((23, 17, 31), 0.02), ((40, 9, 12), 0.001), ((5, 30, 7), 0.3)]
)
def test_squared_edt_equals_scipy(shape, p_solid):
    rng = np.random.default_rng(sum(shape))
    pore = rng.random(shape) > p_solid
    pore[0, 0, 0] = False
    np.testing.assert_array_equal(
        squared_edt(pore), np.rint(ndimage.distance_transform_edt(pore) ** 2)
    )  # exact
    np.testing.assert_allclose(
        edt(pore, 2.0), 2.0 * ndimage.distance_transform_edt(pore), rtol=1e-6
    )


def _binarise(zyx):
    """Threshold half-way between the grey levels, back on the (x, y, z) axes."""
    return (zyx <= 0.5 * (PORE_GREY + SOLID_GREY)).transpose(2, 1, 0).copy()


def _match(fit, centres_vox, radii_vox):
    c = fit.centres / VS
    r = fit.radii / VS
    d = np.linalg.norm(c[:, None, :] - centres_vox[None], axis=2)
    j = d.argmin(axis=1)
    return j, d[np.arange(len(j)), j], r - radii_vox[j]


def test_well_separated_spheres_recovered_within_a_voxel():
    n = 72
    cs, rs = separated_spheres(n, 14, 3.5, 10.0, gap=4.0, seed=11)
    pore = _binarise(grey_scan(paint((n, n, n), cs, rs), seed=2, blur=1.0, noise=8.0))
    fit = fit_spheres(pore, VS, coverage=1.0)
    assert fit.n == len(rs)
    j, dc, dr = _match(fit, cs, rs)
    assert sorted(j) == list(range(len(rs)))  # one fitted sphere per true sphere
    assert dc.max() < 1.0 and np.abs(dr).max() < 1.0  # voxel units
    # blur (sigma^2 / r) and noise (a misclassified voxel near the surface limits the distance
    # transform) shrink the binarised spheres by ~0.4 voxel on average here
    assert -0.6 < dr.mean() < 0.1
    assert fit.stop == "candidates exhausted" and fit.coverage > 0.85


def test_default_coverage_stops_before_the_smallest_pores():
    n = 72
    cs, rs = separated_spheres(n, 14, 3.5, 10.0, gap=4.0, seed=11)
    pore = paint((n, n, n), cs, rs)
    fit = fit_spheres(pore, VS)  # coverage 0.95
    j, dc, dr = _match(fit, cs, rs)
    assert dc.max() < 1.0 and np.abs(dr).max() < 1.0
    assert fit.stop == "coverage reached" and fit.coverage >= 0.95
    missing = np.setdiff1d(np.arange(len(rs)), j)
    if missing.size:  # only the smallest are left out ...
        assert rs[missing].max() <= np.sort(rs[j]).min() + 1e-9
        # ... and together they hold less than 5 % of the pore volume
        assert np.sum(rs[missing] ** 3) < 0.06 * np.sum(rs**3)


def test_overlapping_pair_is_two_spheres_with_their_overlap():
    n = 60
    cs = np.array([[22.0, 30.0, 30.0], [38.0, 30.5, 29.5]])
    rs = np.array([10.0, 8.0])  # d = 16: overlap (18 - 16) / 16
    pore = _binarise(grey_scan(paint((n, n, n), cs, rs), seed=4))
    fit = fit_spheres(pore, VS, coverage=1.0)
    assert fit.n == 2
    j, dc, dr = _match(fit, cs, rs)
    assert sorted(j) == [0, 1] and dc.max() < 1.0 and np.abs(dr).max() < 1.0
    from optiporous.analysis.stats import pair_overlaps

    pairs, o = pair_overlaps(fit.centres, fit.radii)
    assert len(o) == 1 and o[0] == pytest.approx(2.0 / 16.0, abs=0.05)


def test_sphere_fit_validation():
    pore = np.ones((8, 8, 8), bool)
    with pytest.raises(OptiporousError, match="needs pore and solid voxels"):
        fit_spheres(pore, VS)
    pore[0] = False
    with pytest.raises(OptiporousError, match="coverage must satisfy"):
        fit_spheres(pore, VS, coverage=0.0)
    with pytest.raises(OptiporousError, match="must be 3-D"):
        fit_spheres(pore[0], VS)
    tiny = paint((12, 12, 12), [(6, 6, 6)], [1.5])
    with pytest.raises(OptiporousError, match="no pore is large enough"):
        fit_spheres(tiny, VS)


def test_spheres_csv_and_poreset(tmp_path):
    from optiporous.analysis.spheres import write_spheres_csv
    from optiporous.geometry.pores_io import read_pores_file

    n = 40
    pore = paint((n, n, n), [(12, 13, 14), (28, 27, 26)], [6.0, 7.0])
    fit = fit_spheres(pore, VS, coverage=1.0)
    write_spheres_csv(fit, tmp_path / "pores.csv")
    back = read_pores_file(tmp_path / "pores.csv", fit.box)
    np.testing.assert_allclose(back.centres, fit.centres, rtol=1e-12)
    np.testing.assert_allclose(back.semi_axes, np.repeat(fit.radii[:, None], 3, 1), rtol=1e-12)

"""Pore modifications, pores_file I/O and overlap metrics."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from optiporous.errors import OptiporousError
from optiporous.geometry.metrics import overlap_metrics
from optiporous.geometry.modify import make_poreset
from optiporous.geometry.pores_io import pores_csv, read_pores_file

RNG = np.random.default_rng(0)
C = RNG.uniform(0, 1e-3, (50, 3))
R = RNG.uniform(2e-5, 6e-5, 50)
BOX = np.array([1e-3, 1e-3, 1e-3])


@pytest.mark.parametrize("s", [1.0, 1.5, 2.5])
def test_asphericity_preserves_volume_and_expansion_scales_it(s):
    p = make_poreset(C, R, BOX, expansion=1.3, asphericity=s)
    np.testing.assert_allclose(p.volumes, 4 / 3 * np.pi * (1.3 * R) ** 3, rtol=1e-12)
    np.testing.assert_allclose(p.semi_axes[:, 0] / p.semi_axes[:, 2], s)
    np.testing.assert_allclose(p.equivalent_diameters(), 2 * 1.3 * R, rtol=1e-12)


@pytest.mark.parametrize("axis", ["x", "y", "z"])
@pytest.mark.parametrize("polar, azimuth", [(0.0, 0.0), (np.pi / 2, 0.0), (np.pi / 3, 1.0)])
def test_fixed_orientation_long_axis_angle_to_heat_flow(axis, polar, azimuth):
    p = make_poreset(
        C,
        R,
        BOX,
        asphericity=1.5,
        heat_axis=axis,
        orientation=SimpleNamespace(polar=polar, azimuth=azimuth),
    )
    h = np.eye(3)["xyz".index(axis)]
    long_axes = p.rotations[:, :, 0]
    np.testing.assert_allclose(long_axes @ h, np.cos(polar), atol=1e-12)
    # rotations are proper and orthonormal
    for Rm in p.rotations[:5]:
        np.testing.assert_allclose(Rm.T @ Rm, np.eye(3), atol=1e-12)
        assert np.linalg.det(Rm) == pytest.approx(1.0)


def test_random_orientation_is_isotropic():
    n = 4000
    p = make_poreset(np.zeros((n, 3)), np.full(n, 1e-5), BOX, asphericity=2.0, seed=3)
    cz = p.rotations[:, 2, 0]  # z component of the long axis: uniform on [-1, 1]
    from scipy.stats import kstest

    assert kstest(cz, "uniform", args=(-1, 2)).pvalue > 0.01


def test_scale_scales_cell_and_pores_keeps_box():
    p = make_poreset(C, R, BOX, scale=2.0)
    np.testing.assert_allclose(p.cell, 2 * BOX)
    np.testing.assert_allclose(p.box, BOX)
    np.testing.assert_allclose(p.semi_axes[:, 0], 2 * R)


def test_pores_csv_round_trip(tmp_path):
    p = make_poreset(C, R, BOX, asphericity=1.7, seed=5)
    f = tmp_path / "pores.csv"
    f.write_text(pores_csv(p))
    q = read_pores_file(f, BOX)
    np.testing.assert_allclose(q.centres, p.centres, rtol=1e-15)
    np.testing.assert_allclose(q.semi_axes, p.semi_axes, rtol=1e-15)
    np.testing.assert_allclose(q.rotations, p.rotations, atol=1e-12)


@pytest.mark.parametrize(
    "text, match",
    [
        ("", r"empty"),
        ("x_m,y_m,z_m,a_m,b_m\n0,0,0,1,1\n", r"missing column.*c_m"),
        (
            "x_m,y_m,z_m,a_m,b_m,c_m\n1e-4,1e-4,1e-4,-1e-5,1e-5,1e-5\n",
            r":2: a_m: semi-axis must be > 0",
        ),
        (
            "x_m,y_m,z_m,a_m,b_m,c_m\n5e-3,1e-4,1e-4,1e-5,1e-5,1e-5\n",
            r":2: x_m: centre must lie in the box",
        ),
        (
            "x_m,y_m,z_m,a_m,b_m,c_m\n1e-4,abc,1e-4,1e-5,1e-5,1e-5\n",
            r":2: y_m: must be a finite number",
        ),
        (
            "x_m,y_m,z_m,a_m,b_m,c_m,qw\n1e-4,1e-4,1e-4,1e-5,1e-5,1e-5,1\n",
            r"qw, qx, qy, qz or none",
        ),
    ],
)
def test_bad_pores_file(tmp_path, text, match):
    f = tmp_path / "pores.csv"
    f.write_text(text)
    with pytest.raises(OptiporousError, match=match):
        read_pores_file(f, BOX)


def test_unreadable_pores_file(tmp_path):
    with pytest.raises(OptiporousError, match="cannot read"):
        read_pores_file(tmp_path / "missing.csv", BOX)


def test_overlap_metric_of_a_known_pair():
    # r = 1 and 2, centres 2.5 apart across the periodic face: o = (3 - 2.5) / 2 = 0.25
    cell = np.array([10.0, 10.0, 10.0])
    c = np.array([[0.5, 5, 5], [8.0, 5, 5], [5.0, 5.0, 1.0]])  # 0.5 - 8.0 = 2.5 via the face
    r = np.array([1.0, 2.0, 0.5])
    p = make_poreset(c, r, cell)
    m = overlap_metrics(p)
    assert m["open_cell_fraction"] == pytest.approx(2 / 3)
    assert m["mean_overlap"] == pytest.approx(0.25)

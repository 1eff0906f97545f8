"""Radiation in images: the pore surface of a binary image (area, normals, bits), and an
image's k_radiation against the same spheres given as pores."""

from __future__ import annotations

import json

import numpy as np
import pytest
from analysis_scans import write_config

from optiporous.analysis.commands import analyze
from optiporous.analysis.image_surface import image_pore_surface
from optiporous.config.schema import RadiationConfig, SolverConfig
from optiporous.job import conductivity


def _ball(n: int, R: float) -> np.ndarray:
    c = np.arange(n) + 0.5
    X, Y, Z = np.meshgrid(c, c, c, indexing="ij")
    return (X - n / 2) ** 2 + (Y - n / 2) ** 2 + (Z - n / 2) ** 2 < R**2


@pytest.mark.parametrize("R", [6, 10, 15, 25])
def test_the_contour_of_a_spherical_pore_has_its_area_and_faces_into_it(R):
    h = 2e-6
    n = 2 * R + 10
    pore = _ball(n, R)
    s = image_pore_surface(pore, h)
    v, f = s.vertices, s.faces
    cross = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    area = 0.5 * np.linalg.norm(cross, axis=1).sum()
    r_eq = (3 * pore.sum() / (4 * np.pi)) ** (1 / 3) * h  # the sphere of the voxels' volume
    # the staircase of the voxel faces (3/2 of the area) is gone but for a few per cent
    assert 1.0 < area / (4 * np.pi * r_eq**2) < 1.05
    # every normal into the pore (towards the centre)
    to_centre = n / 2 * h - v[f].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", cross, to_centre) > 0)


def test_a_surface_reaching_the_faces_and_one_phase_images():
    pore = np.zeros((12, 12, 12), bool)
    pore[:, :, :5] = True  # a slab of pore along z = 0 .. 5 voxels
    s = image_pore_surface(pore, 1e-6)
    np.testing.assert_allclose(s.vertices[:, 2], 5e-6, atol=1e-12)  # the plane stays put
    assert s.vertices[:, :2].min() == 0.0 and s.vertices[:, :2].max() == pytest.approx(12e-6)
    assert image_pore_surface(np.ones((4, 4, 4), bool), 1e-6).n_triangles == 0
    assert image_pore_surface(np.zeros((4, 4, 4), bool), 1e-6).n_triangles == 0


@pytest.fixture(scope="module")
def spheres():
    from optiporous.config import job_config_from_dict
    from optiporous.geometry.porosity import generate_pores

    g = job_config_from_dict(
        {
            "geometry": {
                "box": ["0.5 mm"] * 3,
                "seed": 4,
                "pores": {
                    "size_distribution": {"kind": "monodisperse", "diameter": "200 um"},
                    "porosity": 0.6,
                    "expansion": 1.2,
                },
                "packing": {"equilibration_collisions": 10, "growth_rate": 0.05},
            }
        }
    ).geometry
    return generate_pores(g).pores


def test_image_radiation_matches_the_same_spheres_as_pores(tmp_path, spheres):
    """A scan of overlapping spheres (voxels of 5 um, pores 200 um: 20 voxels per radius) at
    1000 K: k_radiation of the image, traced on its smoothed contour, against the same pores
    traced on their boolean mesh."""
    from optiporous.geometry.implicit import voxelize

    pore = voxelize(spheres, 5e-6)
    np.save(tmp_path / "scan.npy", pore.transpose(2, 1, 0))  # file order [z, y, x]
    radiation = "{enabled: true, model: paper, emissivity: 0.9, rays_per_element: 64}"
    cfg = write_config(
        tmp_path,
        "image:\n  path: scan.npy\n  voxel_size: 5 um\n  pore: bright\n"
        "solver:\n  direction: z\n  resolution: 10 um\n  k_gas: air\n"
        f"  T_hot: 1005 K\n  T_cold: 995 K\n  radiation: {radiation}\n",
    )
    assert analyze(cfg, tmp_path / "out", quiet=True) == 0
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    c = m["conductivity"]
    assert "traced on the contour" in c["radiation"]
    solver = SolverConfig(
        resolution=10e-6,
        k_gas="air",
        T_hot=1005.0,
        T_cold=995.0,
        radiation=RadiationConfig(enabled=True, model="paper", emissivity=0.9),
    )
    ref = conductivity(spheres, solver, seed=1).values
    assert ref["k_radiation_W_mK"] > 0.05 * ref["k_eff_W_mK"]  # radiation matters at 1000 K
    assert c["k_radiation_W_mK"] == pytest.approx(ref["k_radiation_W_mK"], rel=0.05)

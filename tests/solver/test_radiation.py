"""Radiation coupled into the conduction system: a thin gap between two solid blocks.

With ``k_gas = 0`` the gap conducts only by radiation; the side faces are mirrors, so the
facing surfaces are infinite parallel plates: ``4 eps sigma T^3`` per unit area (model paper:
emission eps sigma T^4, absorbed at the first hit) and ``4 sigma T^3 / (2/eps - 1)`` (gray).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from optiporous.geometry.sample import RadiationSurface
from optiporous.solver.conduction import assemble, solve
from optiporous.solver.radiation import (
    SIGMA,
    element_rays,
    radiative_links,
    trace,
    triangle_particles,
)

NF, NS, DX, M, GAP, KS = 20, 6, 1e-4, 8, 4, 1e3
TH, TC = 288.15, 278.15


def _plane(x, l1, l2, flip):
    v = np.array([[x, 0, 0], [x, l1, 0], [x, l1, l2], [x, 0, l2]], dtype=float)
    f = np.array([[0, 2, 1], [0, 3, 2]] if flip else [[0, 1, 2], [0, 2, 3]])
    return v, f


def _gap_h(model: str, eps: float, axis: int = 0, elements: bool = False):
    """Measured gap conductance per unit area (W/m^2/K) and the heat balance error."""
    box_ff = np.array([NF * DX, NS * DX, NS * DX])
    k = np.full((NF, NS, NS), KS)
    k[M : M + GAP] = 0.0
    v1, f1 = _plane(M * DX, NS * DX, NS * DX, False)
    v2, f2 = _plane((M + GAP) * DX, NS * DX, NS * DX, True)
    V, F = np.vstack([v1, v2]), np.vstack([f1, f2 + 4])
    order = np.argsort([axis] + [a for a in range(3) if a != axis])
    V, box = V[:, order], box_ff[order]  # flow along `axis`
    kxyz = np.moveaxis(k, 0, axis)
    if np.linalg.det(np.eye(3)[order]) < 0:  # keep normals into the gap
        F = F[:, ::-1]
    if elements:  # refine: many triangles, grouped into 2x2x2-cell elements
        import trimesh

        V, F = trimesh.remesh.subdivide_to_size(V, F, DX / 1.5)
        rays, area = element_rays(V, F, DX, 400, seed=2)
        assert area.sum() == pytest.approx(2 * (NS * DX) ** 2, rel=1e-12)
    else:
        rays, area = None, None
    ex = trace(
        V,
        F,
        box,
        axis,
        SimpleNamespace(emissivity=eps, model=model, rays_per_element=20000),
        seed=1,
        rays=rays,
    )
    pid = triangle_particles(V, F, ex.normals, kxyz > 0, DX)
    links, _ = radiative_links(ex, pid, kxyz.shape, axis, eps, 0.5 * (TH + TC), area=area)
    r = solve(assemble(k, DX), links)
    r_solid = ((M - 0.5) + (NF - M - GAP - 0.5)) * DX / KS
    return 1.0 / (NF * DX / r.k_eff - r_solid), r.heat_balance_error


@pytest.mark.parametrize("eps", [0.9, 0.5])
def test_gap_paper_model(eps):
    h, balance = _gap_h("paper", eps)
    assert h == pytest.approx(4 * eps * SIGMA * (0.5 * (TH + TC)) ** 3, rel=0.03)
    assert balance <= 1e-6


@pytest.mark.parametrize("eps", [0.9, 0.5])
def test_gap_gray_model(eps):
    h, balance = _gap_h("gray", eps)
    assert h == pytest.approx(4 * SIGMA * (0.5 * (TH + TC)) ** 3 / (2 / eps - 1), rel=0.03)
    assert balance <= 1e-6


def test_gap_along_another_axis():
    h, _ = _gap_h("paper", 0.9, axis=2)
    assert h == pytest.approx(4 * 0.9 * SIGMA * (0.5 * (TH + TC)) ** 3, rel=0.03)


@pytest.mark.parametrize("model", ["paper", "gray"])
def test_gap_with_surface_elements(model):
    eps = 0.7
    h, _ = _gap_h(model, eps, elements=True)
    ref = 4 * SIGMA * (0.5 * (TH + TC)) ** 3 * (eps if model == "paper" else 1 / (2 / eps - 1))
    assert h == pytest.approx(ref, rel=0.03)


def test_the_radiation_surface_drops_box_faces():
    import trimesh

    m = trimesh.creation.box(extents=[1, 1, 1])
    m.apply_translation([0.5, 0.5, 0.5])
    assert RadiationSurface.from_mesh(m, np.ones(3)).n_triangles == 0
    s = trimesh.creation.icosphere(2, 0.2)
    s.apply_translation([0.5, 0.5, 0.5])
    assert RadiationSurface.from_mesh(s, np.ones(3)).n_triangles == len(s.faces)

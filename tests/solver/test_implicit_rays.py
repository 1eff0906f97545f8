"""The mesh-free tracer on the exact pore surfaces (:mod:`optiporous.solver.rays.implicit`).

Checked against what is known without it: the area of a spheroid and of the union of two
spheres, the uniform view factors inside a sphere, reciprocity, energy conservation, the
boolean-mesh tracer on the same foam (a second method) and, through the CLI, Rayleigh's
formula for a simple-cubic array of spherical vacuum pores, where radiation makes each pore
a conducting sphere of ``k_p = 4 eps sigma T^3 R`` (both models: inside a sphere every
diffuse view factor is ``A_j / A``, so the gray Gebhart factors are the same).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from optiporous.cli import main
from optiporous.solver.radiation import SIGMA
from optiporous.solver.rays.implicit import start_implicit_exchange

BOX = np.array([1.0, 1.0, 1.0])
DX = 0.05
LAT = np.array([20, 20, 20])


def _trace(
    centres, semi, void=True, rho=4e4, seed=1, model="paper", helpers=None, rot=None, tex=None
):
    n = len(centres)
    rot = np.broadcast_to(np.eye(3), (n, 3, 3)) if rot is None else rot
    return start_implicit_exchange(
        np.asarray(centres, float), np.asarray(semi, float), rot, void, BOX, 2, DX, LAT,
        emissivity=0.5, model=model, rays_per_area=rho, seed=seed, helpers=helpers, texture=tex,
    ).result()  # fmt: skip


def _emitted_area(surface, box, solver) -> float:
    """The pore surface in the box (m^2): of a mesh its triangles, of the exact surfaces the
    area the rays were emitted from (an estimate with the rays' Monte-Carlo noise)."""
    from optiporous.solver.radiation import start_implicit_trace

    if hasattr(surface, "faces"):
        tri = surface.vertices[surface.faces]
        return float(
            np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum() / 2
        )
    dx = float(solver.resolution)
    ex = start_implicit_trace(surface, box, 2, dx, solver.radiation, seed=3).result()
    return float(ex.areas.sum())


def _totals(ex) -> np.ndarray:
    rows = np.bincount(ex.src, weights=ex.fraction, minlength=len(ex.cells))
    return rows + ex.to_hot + ex.to_cold + ex.lost


def _z_of(ex) -> np.ndarray:
    return (ex.cells % LAT[2] + 0.5) * DX


@pytest.mark.parametrize("model", ["paper", "gray"])
def test_inside_a_sphere_every_view_factor_is_uniform(model):
    r = 0.3
    ex = _trace([[0.5, 0.5, 0.5]], [[r, r, r]], model=model)
    emits = ex.areas > 0
    # energy: every ray ends on the sphere (no plate, nothing lost)
    assert np.allclose(_totals(ex)[emits], 1.0, atol=1e-12)
    assert ex.to_hot.max() == ex.to_cold.max() == ex.lost.max() == 0.0
    # the area, from the rays themselves: floor(lam + u) rays of 1/rho each
    assert abs(ex.areas.sum() - 4 * np.pi * r * r) <= 1 / 4e4
    # F_ij = A_j / A: the upper half absorbs half of what each half emits
    upper = _z_of(ex) > 0.5
    for sources in (upper, ~upper):
        s = sources[ex.src]
        into_upper = (ex.areas[ex.src] * ex.fraction)[s & upper[ex.dst]].sum()
        emitted = ex.areas[sources].sum()
        n = emitted * 4e4
        assert into_upper / emitted == pytest.approx(0.5, abs=4 * math.sqrt(0.25 / n))


def test_a_spheroid_gets_rays_uniform_in_area():
    a, b = 0.4, 0.15  # prolate spheroid along x
    e = math.sqrt(1 - (b / a) ** 2)
    area = 2 * np.pi * b * b * (1 + a / (b * e) * math.asin(e))
    ex = _trace([[0.5, 0.5, 0.5]], [[a, b, b]], rho=2e4)
    n_prop = 2e4 * 4 * np.pi * a * b  # proposals: rho 4 pi J_max
    p = area / (4 * np.pi * a * b)
    sd = math.sqrt(n_prop * p * (1 - p)) / 2e4
    assert abs(ex.areas.sum() - area) < 4 * sd + 1 / 2e4
    # a rotated copy has the same area (the frame is applied, not ignored)
    c, s = math.cos(0.7), math.sin(0.7)
    rot = np.array([[[c, -s, 0], [s, c, 0], [0, 0, 1]]])
    assert abs(_trace([[0.5, 0.5, 0.5]], [[a, b, b]], rho=2e4, rot=rot).areas.sum() - area) < (
        4 * sd + 1 / 2e4
    )


def test_a_textured_pore_gets_rays_uniform_in_its_textured_area():
    """A textured spheroid (A 0.08, correlation 0.3): the area the rays are emitted from,
    in all and on each side of the centre, against a fine geodesic mesh of the same surface
    (655,362 vertices moved radially by ``1 + A n(u)``); the texture adds ~3 % to the
    smooth area, many times the tolerance."""
    import trimesh

    from optiporous.texture import texture_modes, texture_values

    a, b, amp, shift = 0.3, 0.2, 0.08, np.array([0.3, -0.2, 0.1])
    k, ph = texture_modes(0.3, 5)
    ico = trimesh.creation.icosphere(subdivisions=8)
    u = np.ascontiguousarray(ico.vertices / np.linalg.norm(ico.vertices, axis=1)[:, None])
    r = u * [a, b, b]  # the ellipsoid's point in the direction of ...
    q = r / np.linalg.norm(r, axis=1)[:, None]  # ... the unit vector q
    n = texture_values(np.ascontiguousarray(q), shift, k, ph)
    mesh = trimesh.Trimesh(r * (1 + amp * n)[:, None] + 0.5, ico.faces, process=False)
    smooth = trimesh.Trimesh(r + 0.5, ico.faces, process=False).area
    tex = (amp, shift[None], k, ph, 0.3)
    rho = 4e5
    ex = start_implicit_exchange(
        [[0.5, 0.5, 0.5]], [[a, b, b]], np.eye(3)[None], True, BOX, 2, DX, LAT,
        emissivity=0.5, model="paper", rays_per_area=rho, seed=2, texture=tex,
    ).result()  # fmt: skip
    assert mesh.area > 1.02 * smooth
    sd = math.sqrt(mesh.area * rho) / rho  # Poisson noise of the emitted count
    assert abs(ex.areas.sum() - mesh.area) < 4 * sd
    x_cell = (ex.cells // (LAT[1] * LAT[2]) + 0.5) * DX
    upper = ex.areas[x_cell > 0.5].sum()
    tri = mesh.triangles_center[:, 0] > 0.5
    assert abs(upper - mesh.area_faces[tri].sum()) < 4 * sd + 0.01 * upper


def test_two_overlapping_spheres_emit_from_their_union_surface_only():
    r, d = 0.2, 0.25
    ex = _trace([[0.5 - d / 2, 0.5, 0.5], [0.5 + d / 2, 0.5, 0.5]], [[r] * 3] * 2)
    union = 4 * np.pi * r * r + 2 * np.pi * r * d  # 8 pi r^2 less the two caps inside
    n_prop = 4e4 * 8 * np.pi * r * r
    p = union / (8 * np.pi * r * r)
    assert abs(ex.areas.sum() - union) < 4 * math.sqrt(n_prop * p * (1 - p)) / 4e4
    # rays cross the window between them: each sphere's cells absorb the other's rays
    left = ((ex.cells // (LAT[1] * LAT[2])) + 0.5) * DX < 0.5
    cross = (ex.areas[ex.src] * ex.fraction)[left[ex.src] & ~left[ex.dst]].sum()
    back = (ex.areas[ex.src] * ex.fraction)[~left[ex.src] & left[ex.dst]].sum()
    assert cross > 0.05 * ex.areas.sum()
    # reciprocity A_i F_ij = A_j F_ji (summed over the halves), within the ray noise
    assert cross == pytest.approx(back, rel=4 / math.sqrt(cross * 4e4 * 0.5))


def test_around_a_solid_sphere_the_rays_reach_both_plates_alike():
    ex = _trace([[0.5, 0.5, 0.5]], [[0.3] * 3], void=False, rho=2e4)
    assert np.allclose(_totals(ex)[ex.areas > 0], 1.0, atol=1e-12)
    a = ex.areas
    hot, cold = (a * ex.to_hot).sum() / a.sum(), (a * ex.to_cold).sum() / a.sum()
    n = a.sum() * 2e4
    assert hot > 0.2 and hot == pytest.approx(cold, abs=4 * math.sqrt(2 * 0.25 / n))
    assert ex.n_lost == 0 and ex.n_backface == 0


@pytest.mark.parametrize("textured", [False, True])
@pytest.mark.parametrize("void", [True, False])
def test_the_same_seed_gives_the_same_exchange_whatever_the_threads(textured, void):
    from optiporous.texture import texture_modes

    spheres = ([[0.3, 0.4, 0.5], [0.6, 0.55, 0.5], [0.5, 0.5, 0.9]], [[0.2] * 3] * 3)
    tex = (0.1, np.full((3, 3), 0.2) * [[1], [2], [3]], *texture_modes(0.5, 1), 0.5)
    kw = {"model": "gray", "void": void, "tex": tex if textured else None}
    a = _trace(*spheres, helpers=0, **kw)
    b = _trace(*spheres, helpers=1, **kw)
    for name in ("src", "dst", "fraction", "to_hot", "to_cold", "areas", "cells"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.allclose(_totals(a)[a.areas > 0], 1.0)  # every ray ends somewhere
    c = _trace(*spheres, helpers=0, seed=2, **kw)
    assert not np.array_equal(a.fraction, c.fraction)


def test_a_range_with_more_rays_than_its_room_is_traced_again_alike(monkeypatch):
    """The kernel stores the rays' keys while they fit and traces the range again with room
    for all where they did not (textured pores emit a random number of copies): the same
    exchange as with room enough at once."""
    from optiporous.solver.rays import _implicit
    from optiporous.texture import texture_modes

    spheres = ([[0.3, 0.4, 0.5], [0.6, 0.55, 0.5]], [[0.2] * 3] * 2)
    tex = (0.1, np.full((2, 3), 0.2) * [[1], [2]], *texture_modes(0.5, 1), 0.5)
    a = _trace(*spheres, helpers=0, tex=tex)
    kernel = _implicit.trace_range
    calls = []

    def cramped(*args):
        calls.append(args[-2])
        return kernel(*args[:-2], 1, args[-1])  # room for one ray

    monkeypatch.setattr(_implicit, "trace_range", cramped)
    b = _trace(*spheres, helpers=0, tex=tex)
    assert calls and a.n_rays == b.n_rays > 1000
    for name in ("src", "dst", "fraction", "to_hot", "to_cold", "areas", "cells"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


@pytest.mark.parametrize(
    "phase, porosity, expansion, texture, edge",
    [
        ("void", 0.7, 1.3, None, 40e-6),
        ("solid", 0.45, 1.0, None, 40e-6),
        # the mesh resolves the texture (correlation 0.5 of 75 um) at a finer edge
        ("void", 0.7, 1.3, {"amplitude": 0.1, "correlation": 0.5}, 20e-6),
        ("solid", 0.45, 1.0, {"amplitude": 0.1, "correlation": 0.5}, 20e-6),
    ],
)
def test_the_exact_surface_agrees_with_the_boolean_mesh(phase, porosity, expansion, texture, edge):
    """k_radiation of a small foam and of a packed bed of solid spheres at 1000 K: the
    mesh-free tracer against the boolean mesh at edge 2 dx (a second method; textured pores:
    edge 1 dx); the difference is within a few ray-noise widths and the mesh's own
    discretisation; textured, the area the rays are emitted from is the mesh's too."""
    from optiporous.config.job import job_config_from_dict
    from optiporous.geometry.mesh import build_mesh
    from optiporous.geometry.sample import LatticeSample, PoreSurfaces, RadiationSurface
    from optiporous.job import build_geometry
    from optiporous.solver.job import solve_pores

    cfg = job_config_from_dict(
        {
            "geometry": {
                "box": ["0.6 mm"] * 3,
                "seed": 4,
                "pores": {
                    "phase": phase,
                    "size_distribution": {"kind": "monodisperse", "diameter": "150 um"},
                    "porosity": porosity,
                    "expansion": expansion,
                    **({"texture": texture} if texture else {}),
                },
                "packing": {"equilibration_collisions": 20, "growth_rate": 0.05},
            },
            "solver": {
                "resolution": "20 um",
                "T_hot": "1005 K",
                "T_cold": "995 K",
                "radiation": {"enabled": True, "rays_per_element": 64},
            },
        }
    )
    pores = build_geometry(cfg).pores
    mesh = build_mesh(pores, edge_length=edge, engine="boolean")
    surfaces = {
        "implicit": PoreSurfaces.from_pores(pores),
        "mesh": RadiationSurface.from_mesh(mesh, pores.box),
    }

    def k_rad(surface, seed: int) -> float:
        return solve_pores(LatticeSample(pores), cfg.solver, surface=surface, seed=seed)[
            "k_radiation_W_mK"
        ]

    k = {name: [k_rad(s, seed) for seed in (0, 1)] for name, s in surfaces.items()}
    if texture:
        area = {name: _emitted_area(s, pores.box, cfg.solver) for name, s in surfaces.items()}
        assert area["implicit"] == pytest.approx(area["mesh"], rel=0.01), area
    mean = {name: np.mean(v) for name, v in k.items()}
    assert mean["implicit"] > 0.1 * mean["mesh"] > 0  # at 1000 K radiation is large
    assert mean["implicit"] == pytest.approx(mean["mesh"], rel=0.03), k


RAYLEIGH_CASE = """\
geometry:
  box: [1 mm, 1 mm, 1 mm]
  pores_file: pores.csv
solver:
  resolution: 25 um
  k_solid: 50 mW/m/K
  k_gas: 0 W/m/K
  T_hot: 1005 K
  T_cold: 995 K
  radiation: {{enabled: true, model: {model}, emissivity: 0.9, rays_per_element: 64}}
"""


def rayleigh(k_m: float, k1: float, k3: float, phi: float) -> float:
    """Rayleigh (1892) for a simple-cubic array of spheres, dipole and octupole terms:
    ``k/k_m = 1 + 3 phi / ((k1 + 2 k_m)/(k1 - k_m) - phi - 1.569 (k3 - k_m)/(3 k3 + 4 k_m)
    phi^(10/3))`` with the sphere's conductivity seen by the dipole (``k1``) and by the
    octupole (``k3``) field (Perrins, McKenzie & McPhedran, Proc. R. Soc. A 369 (1979) 207)."""
    octupole = 1.569 * (k3 - k_m) / (3 * k3 + 4 * k_m) * phi ** (10 / 3)
    return k_m * (1 + 3 * phi / ((k1 + 2 * k_m) / (k1 - k_m) - phi - octupole))


@pytest.mark.slow
@pytest.mark.parametrize("model", ["paper", "gray"])
def test_vacuum_pores_at_1000_K_follow_rayleigh_with_radiating_spheres(tmp_path, model):
    """One sphere (R 0.35 mm) in a 1 mm cell between the plates is the simple-cubic array
    (the cell faces are planes of symmetry).  On the wall of a sphere ``q = 4 eps sigma T^3
    (T - mean wall T)``: for the dipole field a conducting sphere of ``k_p = 4 eps sigma T^3
    R``, for the octupole ``k_p / 3``."""
    r, length, k_m = 0.35e-3, 1e-3, 0.05
    (tmp_path / "pores.csv").write_text(f"x_m,y_m,z_m,a_m,b_m,c_m\n5e-4,5e-4,5e-4,{r},{r},{r}\n")
    (tmp_path / "job.yaml").write_text(RAYLEIGH_CASE.format(model=model))
    out = tmp_path / "out"
    assert main(["solve", str(tmp_path / "job.yaml"), "--out", str(out), "--quiet"]) == 0
    res = json.loads(Path(out / "result.json").read_text())
    phi = 4 / 3 * np.pi * r**3 / length**3
    k_p = 4 * 0.9 * SIGMA * 1000.0**3 * r
    expected = rayleigh(k_m, k_p, k_p / 3, phi)
    assert res["k_eff_W_mK"] == pytest.approx(expected, rel=0.02)
    # and the radiation is what makes it: without it the pores insulate (k_p = 0)
    assert res["k_conduction_W_mK"] == pytest.approx(rayleigh(k_m, 0.0, 0.0, phi), rel=0.02)
    assert res["k_conduction_W_mK"] < 0.75 * expected


@pytest.mark.parametrize("model", ["paper", "gray"])
def test_hopping_through_the_windows_finds_the_exits_the_grid_walk_finds(model):
    """Two ways to find where a ray leaves the gas of a foam — from pore to pore through the
    windows, or testing every ellipsoid of every grid cell the ray crosses — give the same
    bits (overlapping ellipsoids of random frames, some cut by the box faces)."""
    rng = np.random.default_rng(5)
    n = 40
    centres = rng.random((n, 3))
    semi = rng.uniform(0.06, 0.16, (n, 3))
    q = rng.normal(size=(n, 4))
    from scipy.spatial.transform import Rotation

    rot = Rotation.from_quat(q / np.linalg.norm(q, axis=1)[:, None]).as_matrix()
    runs = [
        start_implicit_exchange(
            centres,
            semi,
            rot,
            True,
            BOX,
            2,
            DX,
            LAT,
            model=model,
            rays_per_area=3e3,
            seed=3,
            helpers=0,
            exit_search=how,
        ).result()  # fmt: skip
        for how in ("hops", "grid")
    ]
    assert runs[0].n_rays > 10_000
    for name in ("cells", "src", "dst", "fraction", "to_hot", "to_cold", "lost", "areas"):
        assert np.array_equal(getattr(runs[0], name), getattr(runs[1], name)), name

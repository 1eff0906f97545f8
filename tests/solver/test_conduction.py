"""Validation of the SPH conduction solver against independent references.

References: exact layered means; Rayleigh (1892) for a simple-cubic array of spheres (the
truncated formula with the phi^(10/3) term, accurate to < 0.5 % at phi <= 0.3); Maxwell-Eucken;
Hashin-Shtrikman bounds; scale invariance of conduction.
"""

from __future__ import annotations

import numpy as np
import pytest

from optiporous.config.schema import RadiationConfig, SolverConfig
from optiporous.geometry.pores import PoreSet
from optiporous.job import conductivity
from optiporous.solver.conduction import ConvergenceError, assemble, solve
from optiporous.solver.job import solve_phases
from optiporous.solver.kernel import stencil

KS, KG = 0.3952, 0.0262


def cfg(**kw) -> SolverConfig:
    kw.setdefault("radiation", RadiationConfig(enabled=False))
    return SolverConfig(**kw)


def rayleigh_sc(phi: float, alpha: float) -> float:
    """Rayleigh's formula for a simple-cubic array of spheres (conductivity ratio alpha)."""
    return 1 + 3 * phi / (
        (alpha + 2) / (alpha - 1)
        - phi
        - 0.525 * 3 * (alpha - 1) / (4 * alpha + 3) * phi ** (10 / 3)
    )


def sphere_cell(n: int, phi: float, k_in: float, k_out: float) -> np.ndarray:
    r = (3 * phi / (4 * np.pi)) ** (1 / 3)
    x = (np.arange(n) + 0.5) / n - 0.5
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    return np.where(X * X + Y * Y + Z * Z < r * r, k_in, k_out)


@pytest.mark.parametrize("h, neighbours", [(0.6, 6), (0.85, 18), (1.0, 26)])
def test_stencil_normalised_and_symmetric(h, neighbours):
    offs, w = stencil(h)
    assert len(offs) == neighbours
    for a in range(3):
        assert np.isclose((w * offs[:, a] ** 2).sum(), 2.0)
    k = np.random.default_rng(0).choice([KG, KS], size=(7, 5, 6))
    A = assemble(k, 1e-5, h).A
    assert abs(A - A.T).max() == 0.0
    assert np.all(np.linalg.eigvalsh(A.toarray()) > 0)  # SPD with the plate ghosts


@pytest.mark.parametrize("shape", [(6, 6, 6), (9, 4, 7)])
def test_homogeneous_sample_is_exact(shape):
    r = solve(assemble(np.full(shape, 0.7), 2e-5))
    assert r.k_eff == pytest.approx(0.7, rel=1e-12)
    assert r.heat_balance_error < 1e-12
    # the temperature is the linear profile between the plates
    n0 = shape[0]
    assert np.allclose(r.theta[:, 0, 0], 1 - (np.arange(n0) + 0.5) / n0)


def test_layers_series_and_parallel():
    k = np.full((20, 8, 8), KS)
    k[7:15] = KG  # a gas layer across the flow
    series = 20 / (12 / KS + 8 / KG)
    assert solve(assemble(k, 1e-5)).k_eff == pytest.approx(series, rel=1e-6)
    k = np.full((10, 40, 8), KS)
    k[:, 16:] = KG  # layers along the flow
    parallel = (16 * KS + 24 * KG) / 40
    assert solve(assemble(k, 1e-5)).k_eff == pytest.approx(parallel, rel=0.01)


def test_direction_tensor_of_a_layered_sample():
    def solid_of(shape, dx):
        x = (np.arange(shape[0]) + 0.5) * dx
        return np.broadcast_to((x < 0.5 * shape[0] * dx)[:, None, None], shape).copy()

    res = solve_phases(
        solid_of, (12, 12, 12), 1e-5, cfg(direction=("x", "y", "z"), extrapolation="none")
    )
    assert res["k_eff_xx_W_mK"] == pytest.approx(2 / (1 / KS + 1 / KG), rel=1e-6)
    assert res["k_eff_yy_W_mK"] == pytest.approx(0.5 * (KS + KG), rel=0.01)
    assert res["k_eff_zz_W_mK"] == pytest.approx(res["k_eff_yy_W_mK"], rel=1e-12)


@pytest.mark.parametrize("h", [0.6, 0.85])
def test_explicit_and_implicit_agree(h):
    k = sphere_cell(10, 0.3, KG, KS)
    s = assemble(k, 1e-5, h)
    a = solve(s, tol=1e-10)
    b = solve(s, method="explicit", tol=1e-10)
    assert b.k_eff == pytest.approx(a.k_eff, rel=1e-3)
    assert b.iterations > 20 * a.iterations
    assert a.heat_balance_error <= 1e-6 and b.heat_balance_error <= 1e-6


@pytest.mark.parametrize("phi", [0.1, 0.3])
@pytest.mark.parametrize("alpha", [KG / KS, 15.0])
@pytest.mark.parametrize("h", [0.6, 0.85])
def test_simple_cubic_array_after_extrapolation(phi, alpha, h):
    """One sphere in a unit cell between mirror plates is the exact symmetry cell."""
    fine = solve(assemble(sphere_cell(48, phi, alpha, 1.0), 1 / 48, h), tol=1e-9).k_eff
    coarse = solve(assemble(sphere_cell(24, phi, alpha, 1.0), 1 / 24, h), tol=1e-9).k_eff
    assert 2 * fine - coarse == pytest.approx(rayleigh_sc(phi, alpha), rel=0.01)


def test_error_decreases_with_resolution():
    ref = rayleigh_sc(0.3, KG / KS)
    err = [
        abs(solve(assemble(sphere_cell(n, 0.3, KG / KS, 1.0), 1 / n)).k_eff / ref - 1)
        for n in (12, 24, 48)
    ]
    assert err[0] > err[1] > err[2]


def _random_spheres(n, phi, box, rng, overlap=False):
    """Non-overlapping (random sequential addition) spheres of one size at fraction phi."""
    r = (3 * phi * box**3 / (4 * np.pi * n)) ** (1 / 3)
    c = []
    while len(c) < n:
        p = rng.random(3) * box
        if overlap or all(np.linalg.norm((p - q + box / 2) % box - box / 2) > 2.05 * r for q in c):
            c.append(p)
    return PoreSet(
        cell=np.full(3, box),
        box=np.full(3, box),
        centres=np.array(c),
        semi_axes=np.full((n, 3), r),
        rotations=np.tile(np.eye(3), (n, 1, 1)),
    )


def test_dilute_pores_approach_maxwell_eucken():
    pores = _random_spheres(40, 0.08, 1e-3, np.random.default_rng(4))
    res = conductivity(pores, cfg(resolution=1e-3 / 48))
    phi = 1 - res["solid_fraction"]
    me = KS * (2 * KS + KG - 2 * phi * (KS - KG)) / (2 * KS + KG + phi * (KS - KG))
    assert res["k_conduction_W_mK"] == pytest.approx(me, rel=0.02)


def test_random_foam_inside_hashin_shtrikman_bounds():
    pores = _random_spheres(60, 0.75, 1e-3, np.random.default_rng(5), overlap=True)
    res = conductivity(pores, cfg(resolution=1e-3 / 32))
    phi = 1 - res["solid_fraction"]
    upper = KS + phi / (1 / (KG - KS) + (1 - phi) / (3 * KS))
    lower = KG + (1 - phi) / (1 / (KS - KG) + phi / (3 * KG))
    assert lower < res["k_conduction_W_mK"] < upper
    assert lower < res["k_conduction_raw_W_mK"] < upper


def test_conduction_has_no_length_scale():
    p = _random_spheres(30, 0.3, 1e-3, np.random.default_rng(6))
    big = PoreSet(
        cell=3 * p.cell,
        box=3 * p.box,
        centres=3 * p.centres,
        semi_axes=3 * p.semi_axes,
        rotations=p.rotations,
    )
    a = conductivity(p, cfg(resolution=1e-3 / 20))
    b = conductivity(big, cfg(resolution=3e-3 / 20))
    assert b["k_conduction_W_mK"] == pytest.approx(a["k_conduction_W_mK"], rel=1e-9)


def test_closed_pores_with_zero_gas_conductivity():
    k = sphere_cell(16, 0.2, 0.0, KS)
    r = solve(assemble(k, 1e-5))
    assert np.isnan(r.theta[8, 8, 8]) and r.n_unknowns < k.size
    assert 0 < r.k_eff < KS and r.heat_balance_error < 1e-6


def test_blocked_sample_conducts_nothing():
    k = np.full((6, 4, 4), KS)
    k[2:4] = 0.0
    r = solve(assemble(k, 1e-5))
    assert r.k_eff == pytest.approx(0.0, abs=1e-14)  # zero to rounding
    with pytest.raises(ConvergenceError, match="no heat path"):
        solve(assemble(np.zeros((4, 4, 4)), 1e-5))
    with pytest.raises(ConvergenceError, match="did not converge"):
        solve(assemble(sphere_cell(12, 0.3, KG, KS), 1e-5), method="explicit", maxiter=200)


def test_assemble_rejects_bad_conductivity():
    with pytest.raises(ValueError, match=r"k must be finite and >= 0"):
        assemble(np.full((4, 4, 4), -1.0), 1e-5)


def test_voxel_image_gives_the_same_lattice_as_the_pores():
    from optiporous.geometry.implicit import union_porosity, voxelize
    from optiporous.geometry.sample import matched_phase_grid
    from optiporous.solver.job import solve_image

    pores = _random_spheres(30, 0.4, 1e-3, np.random.default_rng(8), overlap=True)
    # the image holds the particles' centre phases: compare with the pores' centre particles
    c = cfg(resolution=1e-3 / 24, extrapolation="none", direction=("x", "z"), particles="centre")
    a = conductivity(pores, c)
    target = union_porosity(pores, target_error=5e-4, rng=0)[0]
    inside, _ = matched_phase_grid(pores, (24, 24, 24), 1e-3 / 24, target)
    b = solve_image(~inside, 1e-3 / 24, c)
    # the plain voxelisation differs from the volume-matched lattice by a few particles only
    plain = solve_image(~voxelize(pores, 1e-3 / 24), 1e-3 / 24, c)
    assert plain["k_eff_W_mK"] == pytest.approx(a["k_eff_W_mK"], rel=0.02)
    for axis in "xz":
        assert b["directions"][axis]["k_eff_W_mK"] == pytest.approx(
            a["directions"][axis]["k_eff_W_mK"], rel=1e-7
        )
    # extrapolated: the image's coarse level (volume-kept 2x2x2 blocks) against the pores'
    # own coarse lattice, two independent routes to the same k
    r = solve_image(~voxelize(pores, 1e-3 / 24), 1e-3 / 24, cfg(resolution=1e-3 / 24))
    ref = conductivity(pores, cfg(resolution=1e-3 / 24, particles="centre"))
    assert r["extrapolation"] == "richardson"
    assert r["k_conduction_W_mK"] == pytest.approx(ref["k_conduction_W_mK"], rel=0.02)


@pytest.mark.parametrize("phi", [0.1, 0.3])
@pytest.mark.parametrize("alpha", [KG / KS, 15.0])
def test_simple_cubic_array_at_40_particles_with_matched_volume(phi, alpha):
    """The solver's own route: a sphere PoreSet, volume-matched phases, Richardson 40/20."""
    r = (3 * phi / (4 * np.pi)) ** (1 / 3) * 1e-3
    cell = PoreSet(
        cell=np.full(3, 1e-3),
        box=np.full(3, 1e-3),
        centres=np.full((1, 3), 5e-4),
        semi_axes=np.full((1, 3), r),
        rotations=np.eye(3)[None],
    )
    res = conductivity(cell, cfg(resolution=1e-3 / 40, k_solid=1.0, k_gas=alpha, tolerance=1e-9))
    assert res["pore_fraction"] == pytest.approx(phi, abs=1.5e-3)
    assert res["k_conduction_W_mK"] == pytest.approx(rayleigh_sc(phi, alpha), rel=0.01)


def test_matched_phase_grid_holds_the_target_fraction():
    from optiporous.geometry.sample import matched_phase_grid

    pores = _random_spheres(20, 0.25, 1e-3, np.random.default_rng(9))
    for target in (0.22, 0.25, 0.28):
        g, delta = matched_phase_grid(pores, (30, 30, 30), 1e-3 / 30, target)
        assert abs(g.mean() - target) <= 1.0 / 30**3
        assert np.sign(delta) == np.sign(target - 0.25) or abs(delta) < 0.02


def test_matched_phase_grid_moves_symmetric_shells_as_a_whole():
    # a centred sphere on a 20^3 lattice: particles come in shells of equal distance, so the
    # count nearest the target may need the unscaled sphere (delta = 0) rather than a cut
    # inside a shell; the count must be the closest reachable one, checked by brute force
    from optiporous.geometry.sample import matched_phase_grid

    r = 0.41e-3
    cell = PoreSet(
        cell=np.full(3, 1e-3),
        box=np.full(3, 1e-3),
        centres=np.full((1, 3), 5e-4),
        semi_axes=np.full((1, 3), r),
        rotations=np.eye(3)[None],
    )
    c = (np.indices((20, 20, 20)).reshape(3, -1).T + 0.5) * 5e-5 - 5e-4
    dist = np.sort(np.linalg.norm(c, axis=1) / r)
    shells = np.unique(np.round(dist, 9))  # equal up to round-off
    counts = np.searchsorted(dist, shells - 1e-9)  # whole shells inside
    counts = counts[(shells > 0.75) & (shells <= 1.2)]
    for target in (0.28, 0.2895, 0.30, 0.31):
        g, delta = matched_phase_grid(cell, (20, 20, 20), 5e-5, target)
        assert g.sum() in counts  # no shell is split
        assert abs(g.sum() - target * 8000) == np.min(np.abs(counts - target * 8000))
        assert g.sum() == np.count_nonzero(dist < 1 + delta)
        assert g.sum() == np.count_nonzero(g & g[::-1, ::-1, ::-1])  # still symmetric


def test_lattice_blocks_equal_the_unique_rows():
    from optiporous.solver.multigrid import lattice_blocks

    rng = np.random.default_rng(4)
    c = np.indices((9, 12, 7)).reshape(3, -1).T
    c = c[rng.random(len(c)) < 0.55]  # unknowns taken out leave holes
    blocks, agg = lattice_blocks(c)
    ref, inv = np.unique(c // 2, axis=0, return_inverse=True)
    np.testing.assert_array_equal(blocks, ref)
    np.testing.assert_array_equal(agg, inv.ravel())


def test_a_shell_on_the_pore_surface_is_never_split():
    # r = h |(2.5, 3.5, 4.5)|: the 48 particles at (+-2.5, +-3.5, +-4.5) h (and permutations)
    # lie on the sphere; f < 1 must be the implicit test itself for any search range, and the
    # matched grid must stay symmetric whatever the target
    from dataclasses import replace

    from optiporous.geometry.implicit import PoreIndex, offset_factors
    from optiporous.geometry.sample import matched_phase_grid

    h = 1e-3 / 20
    r = h * np.sqrt(2.5**2 + 3.5**2 + 4.5**2)
    cell = PoreSet(
        cell=np.full(3, 1e-3),
        box=np.full(3, 1e-3),
        centres=np.full((1, 3), 5e-4),
        semi_axes=np.full((1, 3), r),
        rotations=np.eye(3)[None],
    )
    direct = PoreIndex(cell).voxels(np.array([20, 20, 20]), h)
    for fmax in (1.0, 1.05, 1.1, 1.2):
        np.testing.assert_array_equal(offset_factors(cell, (20, 20, 20), h, fmax) < 1.0, direct)
    for target in (4 / 3 * np.pi * r**3 / 1e-9, 0.1, 0.12):
        g, _ = matched_phase_grid(replace(cell), (20, 20, 20), h, target)
        sym = g & g[::-1] & g[:, ::-1] & g[:, :, ::-1] & g.transpose(1, 0, 2) & g.transpose(2, 1, 0)
        assert np.array_equal(sym, g)


def test_links_operator_equals_the_formed_matrix(monkeypatch):
    """The radiative solve multiplies by A x + (L + diag) x without forming the matrix (no
    empty particles); the formed matrix (scipy, used where particles are empty) is the
    reference: equal products, and the same k from both routes."""
    from optiporous.solver import conduction as C

    rng = np.random.default_rng(5)
    k = rng.uniform(0.5, 2.0, (8, 7, 6))
    system = assemble(k, 1e-4)
    n = k.size
    p, q = rng.integers(0, n, 300), rng.integers(0, n, 300)
    links = C.Links(
        p=p,
        q=q,
        g=rng.uniform(0, 1e-4, 300),
        hot=rng.uniform(0, 1e-5, n),
        cold=rng.uniform(0, 1e-5, n),
    )
    op = C._with_links(system, links, operator=True)[0]
    mat = C._with_links(system, links, operator=False)[0]
    x = rng.standard_normal(n)
    np.testing.assert_allclose(op @ x, mat @ x, rtol=1e-12, atol=1e-15 * abs(mat @ x).max())
    a = solve(system, links)  # operator (k > 0 everywhere)
    assert a.k_eff > solve(system).k_eff  # extra conductances raise k
    formed = C._with_links
    monkeypatch.setattr(C, "_with_links", lambda s, lk, operator=False: formed(s, lk, False))
    assert solve(system, links).k_eff == pytest.approx(a.k_eff, rel=1e-9)


def test_rays_traced_alongside_the_conduction_solve_change_nothing(monkeypatch):
    # with two or more usable cores the rays of each direction are traced by a helper thread
    # while the conduction solve runs; with one, all of it runs in order: the numbers must be
    # identical, for every direction
    pores = _random_spheres(30, 0.5, 1e-3, np.random.default_rng(8), overlap=True)
    c = cfg(
        resolution=1e-3 / 20,
        direction=["x", "z"],
        T_hot=1100.0,
        T_cold=1000.0,
        radiation=RadiationConfig(enabled=True, rays_per_element=16),
    )
    from optiporous.solver.rays import pool

    monkeypatch.setattr(pool, "usable_threads", lambda: 2)  # a helper even on one core
    ahead = conductivity(pores, c, seed=3)
    monkeypatch.setattr(pool, "usable_threads", lambda: 1)  # everything in order
    serial = conductivity(pores, c, seed=3)
    assert ahead["k_radiation_W_mK"] > 0.05 * ahead["k_eff_W_mK"]  # radiation matters here
    for key in ("k_eff_xx_W_mK", "k_eff_zz_W_mK", "k_conduction_zz_W_mK", "k_radiation_W_mK"):
        assert ahead[key] == serial[key]
    for name in "xz":
        assert ahead["directions"][name]["radiation"]["n_rays"] > 0


def test_the_directions_of_a_mesh_share_one_embree_scene(monkeypatch):
    """A mesh surface (as an image's) traced for two heat-flow directions: one Embree scene
    is built, and each direction gets the exchange a trace of its own would give."""
    from embreex import rtcore_scene

    from optiporous.geometry.mesh import build_mesh
    from optiporous.geometry.sample import LatticeSample, RadiationSurface
    from optiporous.solver.job import solve_pores

    pores = _random_spheres(30, 0.5, 1e-3, np.random.default_rng(8), overlap=True)
    surface = RadiationSurface.from_mesh(build_mesh(pores, 1e-4, engine="boolean"), pores.box)
    c = cfg(
        resolution=1e-3 / 20,
        direction=["x", "z"],
        T_hot=1100.0,
        T_cold=1000.0,
        radiation=RadiationConfig(enabled=True, rays_per_element=16),
    )
    built = []
    scene = rtcore_scene.EmbreeScene
    monkeypatch.setattr(rtcore_scene, "EmbreeScene", lambda **kw: built.append(1) or scene(**kw))
    both = solve_pores(LatticeSample(pores), c, surface=surface, seed=3)
    assert len(built) == 1
    alone = solve_pores(LatticeSample(pores), cfg(**{**c.__dict__, "direction": ["z"]}),
                        surface=surface, seed=3)  # fmt: skip
    assert both["directions"]["z"]["k_radiation_W_mK"] == alone["k_radiation_W_mK"] > 0


def test_a_failing_solve_leaves_no_ray_tracing_behind(monkeypatch):
    import threading

    import optiporous.solver.job as job
    from optiporous.solver.rays import pool

    def fail(*args, **kwargs):
        raise RuntimeError("conduction failed")

    pores = _random_spheres(30, 0.5, 1e-3, np.random.default_rng(8), overlap=True)
    c = cfg(
        resolution=1e-3 / 20,
        direction=["x", "z"],
        radiation=RadiationConfig(enabled=True, rays_per_element=16),
    )
    monkeypatch.setattr(pool, "usable_threads", lambda: 2)  # traces start ahead
    monkeypatch.setattr(job, "_conduct", fail)
    before = threading.active_count()
    with pytest.raises(RuntimeError, match="conduction failed"):
        conductivity(pores, c)
    assert threading.active_count() <= before  # helpers cancelled and joined


def test_a_lattice_larger_than_the_machine_is_refused_before_anything_runs(monkeypatch):
    """A 5 mm box at 10 um is 125 M particles (~35 GiB): refused with the figures and the next
    step before the phases or the mesh are made, not killed for memory after minutes."""
    from optiporous import machine
    from optiporous.errors import OptiporousError
    from optiporous.solver import lattice

    for module in (machine, lattice):
        monkeypatch.setattr(module, "available_memory", lambda: 24 * 2**30)
    pores = PoreSet(
        cell=np.full(3, 5e-3),
        box=np.full(3, 5e-3),
        centres=np.full((1, 3), 2.5e-3),
        semi_axes=np.full((1, 3), 5e-4),
        rotations=np.eye(3)[None],
    )
    with pytest.raises(
        OptiporousError,
        match=r"solver.resolution 1e-05 m gives about 125,000,000 "
        r"particles, about 34.9 GiB .* more than the 24.0 GiB this machine has available; "
        r"choose a solver.resolution of at least 1.17e-05 m .*--force-size",
    ):
        conductivity(pores, cfg(resolution=1e-5))
    lattice.check_memory((250, 250, 250), 2e-5)  # 15.6 M particles fit
    monkeypatch.setenv(machine.FORCE_SIZE_ENV, "1")
    lattice.check_memory((500, 500, 500), 1e-5)  # --force-size: started anyway

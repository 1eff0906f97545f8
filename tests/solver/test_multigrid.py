"""The lattice multigrid's set-up against the same operators formed with scipy."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from optiporous.solver import _amg
from optiporous.solver.conduction import assemble, solve
from optiporous.solver.multigrid import galerkin, lattice_blocks, lattice_hierarchy


def _foam_matrix(shape, seed=0):
    rng = np.random.default_rng(seed)
    return assemble(np.where(rng.random(shape) < 0.3, 0.3952, 0.0262), 1e-5).A


def _scipy_prolongator(A, agg, nc, omega, smooth):
    n = A.shape[0]
    T = sp.csr_matrix((np.ones(n), (np.arange(n), agg)), shape=(n, nc))
    return (T - sp.diags(omega / A.diagonal()) @ (A @ T)).tocsr() if smooth else T


@pytest.mark.parametrize("shape", [(6, 7, 5), (8, 8, 8)])
@pytest.mark.parametrize("smooth", [True, False])
def test_prolongator_and_galerkin_equal_scipy(shape, smooth):
    A = _foam_matrix(shape)
    agg, *cshape = _amg.lattice_aggregates(*shape)
    blocks, agg_ref = lattice_blocks(np.indices(shape).reshape(3, -1).T)
    assert np.array_equal(agg, agg_ref) and int(np.prod(cshape)) == len(blocks)
    nc = len(blocks)
    indptr = np.empty(A.shape[0] + 1, np.int64)
    cols, vals = _amg.prolongator(A.indptr, A.indices, A.data, agg, nc, 0.8, smooth, indptr)
    P = sp.csr_matrix((vals, cols, indptr), shape=(A.shape[0], nc))
    ref = _scipy_prolongator(A, agg, nc, 0.8, smooth)
    assert abs(P - ref).max() <= 1e-15
    Ac = galerkin(A, P, chunks=3)
    assert abs(Ac - (ref.T @ A @ ref)).max() <= 1e-12 * abs(A).max()


def test_full_lattice_and_coordinate_hierarchies_agree():
    shape = (12, 10, 14)
    A = _foam_matrix(shape, 2)
    by_shape = lattice_hierarchy(A, shape=shape, max_coarse=50)
    by_coords = lattice_hierarchy(A, np.indices(shape).reshape(3, -1).T, max_coarse=50)
    assert len(by_shape.levels) == len(by_coords.levels) >= 3
    for a, b in zip(by_shape.levels, by_coords.levels):
        assert abs(a.A - b.A).max() <= 1e-12 * abs(A).max()
    # and the preconditioned solve reaches the same k as a direct solve of the same system
    k = np.where(np.random.default_rng(3).random(shape) < 0.3, 0.3952, 0.0262)
    s = assemble(k, 1e-5)
    theta = spla.spsolve(s.A.tocsc(), 2.0 * s.hot)
    r = solve(s, tol=1e-10)
    assert np.allclose(r.theta.ravel(), theta, rtol=1e-7, atol=1e-9)


def _reference_csr(system):
    """The CSR matrix of the general assembly kernel (any stencil), for the same particles."""
    from optiporous.solver import _sph

    counts = _sph.row_counts(*system.ops)
    indptr = np.zeros(counts.size + 1, np.int64)
    np.cumsum(counts, out=indptr[1:])
    indices, data = np.empty(indptr[-1], np.int64), np.empty(indptr[-1])
    hot, cold = np.empty(counts.size), np.empty(counts.size)
    _sph.fill(*system.ops, indptr, indices, data, hot, cold)
    return sp.csr_matrix((data, indices, indptr), shape=(counts.size,) * 2), hot, cold


@pytest.mark.parametrize("laminate", [False, True])
def test_the_matrix_free_stencil_is_the_assembled_matrix(laminate):
    """Face conductances, plate ghosts, products and Gauss-Seidel sweeps of the matrix-free
    6-neighbour operator against the general CSR assembly and pyamg's sweeps."""
    from pyamg.relaxation.relaxation import gauss_seidel

    from optiporous.solver import _stencil
    from optiporous.solver.composite import composite_conductivity

    rng = np.random.default_rng(5)
    shape = (7, 6, 5)
    phi = np.clip(rng.random(shape) * 1.4 - 0.2, 0, 1)
    normal = rng.standard_normal(shape + (3,))
    normal /= np.linalg.norm(normal, axis=-1)[..., None]
    c = composite_conductivity(
        phi, normal, 0.3952, 0.0262, "laminate" if laminate else "arithmetic"
    )
    s = assemble(c, 1e-5)
    assert s.stencil is not None and s.csr is None
    ref, hot, cold = _reference_csr(s)
    assert abs(s.A - ref).max() <= 1e-15 * abs(ref).max()
    assert np.array_equal(s.hot, hot) and np.array_equal(s.cold, cold)
    x, b = rng.random(ref.shape[0]), rng.random(ref.shape[0])
    scale = abs(ref).max()  # products cancel: compare absolutely
    assert np.allclose(s.operator @ x, ref @ x, rtol=0, atol=1e-13 * scale)
    for forward in (True, False):
        mine, theirs = x.copy(), x.copy()
        _stencil.gauss_seidel(*s.stencil, mine, b, forward)
        gauss_seidel(ref, theirs, b, sweep="forward" if forward else "backward")
        assert np.allclose(mine, theirs, rtol=1e-12, atol=0)


def test_the_matrix_free_first_level_equals_the_csr_one():
    """Prolongation and restriction applied from the stencil equal the CSR prolongator of the
    assembled matrix, and the coarse operators of both hierarchies agree."""
    from optiporous.solver.multigrid import Transfer

    rng = np.random.default_rng(7)
    shape = (12, 10, 14)
    s = assemble(np.where(rng.random(shape) < 0.3, 0.3952, 0.0262), 1e-5)
    A = s.A
    agg, *cshape = _amg.lattice_aggregates(*shape)
    nc = int(np.prod(cshape))
    indptr = np.empty(A.shape[0] + 1, np.int64)
    cols, vals = _amg.prolongator(A.indptr, A.indices, A.data, agg, nc, 0.8, True, indptr)
    P = sp.csr_matrix((vals, cols, indptr), shape=(A.shape[0], nc))
    xc, xf = rng.random(nc), rng.random(A.shape[0])
    assert np.allclose(Transfer(s.operator, 0.8, cshape, False) @ xc, P @ xc, rtol=1e-13)
    assert np.allclose(Transfer(s.operator, 0.8, cshape, True) @ xf, P.T @ xf, rtol=1e-13)
    free = lattice_hierarchy(s.operator, shape=shape, max_coarse=50)
    formed = lattice_hierarchy(A, shape=shape, max_coarse=50)
    assert len(free.levels) == len(formed.levels) >= 3
    for a, b in zip(free.levels[1:], formed.levels[1:]):
        assert abs(a.A - b.A).max() <= 1e-12 * abs(A).max()


def test_a_particle_cut_off_by_laminates_is_taken_out_not_nan():
    """A conducting particle whose neighbours all face it with zero conductance (laminates
    across k_gas = 0) carries no heat: it leaves the system like an empty particle (nan
    temperature), the rest is solved as without it (before: NaN from a zero diagonal)."""
    from optiporous.solver.composite import Conductivity

    shape = (3, 12, 30)
    k, drop = np.full(shape, 1.0), np.zeros(shape)
    nrm = np.zeros(shape + (3,), np.float32)
    nrm[..., 2] = 1
    for i, n in (
        ((1, 5, 7), (1, 0, 0)),
        ((1, 4, 7), (0, 1, 0)),
        ((1, 6, 7), (0, 1, 0)),
        ((1, 5, 6), (0, 0, 1)),
        ((1, 5, 8), (0, 0, 1)),
    ):
        drop[i], nrm[i] = 1.0, n
    s = assemble(Conductivity(k, drop, nrm), 1e-5)
    assert s.diagonal().min() == 0.0
    r = solve(s, tol=1e-9)
    assert np.isnan(r.theta[1, 5, 7]) and np.isfinite(r.theta).sum() == r.theta.size - 1
    assert r.heat_balance_error < 1e-6
    # the same temperatures as a direct solve of the system without that row and column
    A = s.A.tocsr()
    keep = np.ones(A.shape[0], bool)
    keep[np.ravel_multi_index((1, 5, 7), shape)] = False
    theta = spla.spsolve(A[keep][:, keep].tocsc(), 2.0 * s.hot[keep])
    assert np.allclose(r.theta.ravel()[keep], theta, rtol=1e-7, atol=1e-9)


def test_empty_particles_get_the_matrix_not_the_stencil():
    k = np.where(np.random.default_rng(1).random((6, 6, 6)) < 0.3, 0.0, 1.0)
    k[0], k[-1] = 1.0, 1.0
    s = assemble(k, 1e-5)
    assert s.stencil is None and s.csr is not None

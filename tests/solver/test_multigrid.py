"""The lattice multigrid's set-up against the same operators formed with scipy."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from optiporous.solver import _amg
from optiporous.solver.conduction import _blocks, _galerkin, assemble, lattice_hierarchy, solve


def _foam_matrix(shape, seed=0):
    rng = np.random.default_rng(seed)
    return assemble(np.where(rng.random(shape) < 0.3, 0.3952, 0.0262), 1e-5).A


def _scipy_prolongator(A, agg, nc, omega, smooth):
    n = A.shape[0]
    T = sp.csr_matrix((np.ones(n), (np.arange(n), agg)), shape=(n, nc))
    return ((T - sp.diags(omega / A.diagonal()) @ (A @ T)).tocsr() if smooth else T)


@pytest.mark.parametrize("shape", [(6, 7, 5), (8, 8, 8)])
@pytest.mark.parametrize("smooth", [True, False])
def test_prolongator_and_galerkin_equal_scipy(shape, smooth):
    A = _foam_matrix(shape)
    agg, *cshape = _amg.lattice_aggregates(*shape)
    blocks, agg_ref = _blocks(np.indices(shape).reshape(3, -1).T)
    assert np.array_equal(agg, agg_ref) and int(np.prod(cshape)) == len(blocks)
    nc = len(blocks)
    indptr = np.empty(A.shape[0] + 1, np.int64)
    cols, vals = _amg.prolongator(A.indptr, A.indices, A.data, agg, nc, 0.8, smooth, indptr)
    P = sp.csr_matrix((vals, cols, indptr), shape=(A.shape[0], nc))
    ref = _scipy_prolongator(A, agg, nc, 0.8, smooth)
    assert abs(P - ref).max() <= 1e-15
    Ac = _galerkin(A, P, chunks=3)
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

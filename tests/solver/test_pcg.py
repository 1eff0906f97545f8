"""optiporous.solver.pcg: the fixed-order CG solves what a direct solver solves, its dot
products are sums, and the coarse Cholesky factor is the matrix's."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from optiporous.solver.pcg import CoarseCholesky, dot, norm, pcg


def _poisson(n: int) -> sp.csr_matrix:
    """7-point Laplacian on an n^3 lattice with Dirichlet ends (SPD)."""
    t = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(n, n))
    eye = sp.identity(n)
    return (
        sp.kron(sp.kron(t, eye), eye)
        + sp.kron(sp.kron(eye, t), eye)
        + sp.kron(sp.kron(eye, eye), t)
    ).tocsr()


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 1001])
def test_dot_is_the_exact_sum_to_rounding(n):
    rng = np.random.default_rng(n)
    a, b = rng.normal(size=n), rng.normal(size=n)
    exact = math.fsum(a * b)
    assert dot(a, b) == pytest.approx(exact, rel=1e-13, abs=1e-13)
    assert norm(a) == pytest.approx(math.sqrt(math.fsum(a * a)), rel=1e-14)


def test_pcg_reaches_the_direct_solution():
    A = _poisson(12)
    b = np.random.default_rng(1).normal(size=A.shape[0])
    jacobi = sp.diags(1.0 / A.diagonal())
    x, res = pcg(A, b, np.zeros_like(b), 1e-10, 1000, jacobi)
    assert res[-1] < 1e-10 * np.linalg.norm(b) <= res[-2]  # stops at the first step below tol
    assert np.allclose(x, spla.spsolve(A.tocsc(), b), rtol=0, atol=1e-8 * np.abs(x).max())
    assert np.linalg.norm(b - A @ x) < 1e-9 * np.linalg.norm(b)


def test_pcg_respects_maxiter_and_a_solved_start():
    A = _poisson(6)
    b = np.ones(A.shape[0])
    _, res = pcg(A, b, np.zeros_like(b), 1e-14, 3, sp.identity(A.shape[0]))
    assert len(res) == 4
    x = spla.spsolve(A.tocsc(), b)
    _, res = pcg(A, b, x, 1e-6, 100, sp.identity(A.shape[0]))
    assert len(res) == 1  # already converged: no iteration


def test_coarse_cholesky_solves_and_factors_once():
    A = _poisson(5)
    b = np.arange(A.shape[0], dtype=float)
    solve = CoarseCholesky()
    x = solve(A, b)
    assert np.allclose(A @ x, b, atol=1e-10)
    factor = solve._factor
    solve(A, 2 * b)
    assert solve._factor is factor  # same matrix: factor reused


def test_coarse_cholesky_falls_back_where_not_positive_definite():
    A = sp.csr_matrix(np.array([[1.0, 2.0], [2.0, 1.0]]))  # indefinite
    x = CoarseCholesky()(A, np.array([3.0, 3.0]))
    assert np.allclose(x, [1.0, 1.0])

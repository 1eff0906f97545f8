r"""Preconditioned conjugate gradients with dot products of a fixed order.

BLAS (``np.inner``, ``np.dot``, ``np.linalg.norm`` of a vector) picks its kernels from the CPU
(another unrolling, another summation order on an AVX-512 machine than on an AVX2 one), so a
CG on BLAS dot products rounds differently on another machine and k changes in its last
digits. Here every dot product is a numba loop in one fixed order (eight interleaved partial
sums combined pairwise), compiled without fast-math: the same bits on every x86-64 target.

The iteration is pyamg's ``krylov.cg`` with its default ``'rr'`` criterion (Saad, *Iterative
Methods for Sparse Linear Systems*, 2nd ed., SIAM 2003, algorithm 9.1):

.. math::
   \alpha = (r, z) / (A p, p),\quad x \mathrel{+}= \alpha p,\quad
   r \mathrel{-}= \alpha A p\ (\text{every 8th step } r = b - A x),\quad z = M r,\quad
   p = z + \frac{(r, z)_{new}}{(r, z)_{old}} p,

stopping when :math:`\lVert r \rVert_2 < \mathrm{tol} \lVert b \rVert_2`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: How often the recursive residual is replaced by b - A x (pyamg's value).
RECOMPUTE_R = 8


@njit(cache=True)
def _dot(a: np.ndarray, b: np.ndarray) -> float:
    n = a.shape[0]
    acc = np.zeros(8)
    m = n - n % 8
    for i in range(0, m, 8):
        for j in range(8):
            acc[j] += a[i + j] * b[i + j]
    for i in range(m, n):
        acc[i - m] += a[i] * b[i]
    return ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """:math:`\\sum_i a_i b_i` of two float64 vectors of one length, in a fixed order."""
    return float(_dot(np.ascontiguousarray(a, np.float64), np.ascontiguousarray(b, np.float64)))


def norm(a: np.ndarray) -> float:
    """The 2-norm :math:`\\sqrt{(a, a)}` of a vector, in a fixed order."""
    return float(np.sqrt(dot(a, a)))


def pcg(A, b: np.ndarray, x0: np.ndarray, tol: float, maxiter: int, M) -> tuple[np.ndarray, list]:
    """Solve the SPD system ``A x = b`` from ``x0`` with the SPD preconditioner ``M``.

    Parameters
    ----------
    A, M : objects with ``@`` (matrices or linear operators), (n, n)
    b, x0 : (n,) float64
    tol : float
        Relative residual :math:`\\lVert r \\rVert / \\lVert b \\rVert` to go below.
    maxiter : int
        Most iterations.

    Returns
    -------
    x : (n,) float64
    residuals : list of float
        :math:`\\lVert r \\rVert` at the start and after every iteration (as pyamg's).
    """
    x = np.array(x0, dtype=np.float64)
    r = b - A @ x
    z = M @ r
    p = z.copy()
    rz = dot(r, z)
    residuals = [norm(r)]
    normb = norm(b) or 1.0
    rtol = tol * normb
    it = 0
    while residuals[-1] >= rtol and it < maxiter:
        Ap = A @ p
        pAp = dot(Ap, p)
        if pAp <= 0.0:  # A not positive definite on p (or p = 0): no further progress
            break
        alpha = rz / pAp
        x += alpha * p
        if it % RECOMPUTE_R and it > 0:
            r -= alpha * Ap
        else:
            r = b - A @ x
        z = M @ r
        rz_old, rz = rz, dot(r, z)
        if rz < 0.0:  # indefinite preconditioner
            break
        p *= rz / rz_old
        p += z
        it += 1
        residuals.append(norm(r))
    return x, residuals


@njit(cache=True)
def _cholesky(a: np.ndarray) -> bool:
    """In place: the lower triangle of ``a`` becomes L of ``a = L L^T`` (row order fixed);
    False where a pivot is not positive (``a`` not positive definite)."""
    n = a.shape[0]
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= a[j, k] * a[j, k]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        a[j, j] = d
        for i in range(j + 1, n):
            t = a[i, j]
            for k in range(j):
                t -= a[i, k] * a[j, k]
            a[i, j] = t / d
    return True


@njit(cache=True)
def _cholesky_solve(L: np.ndarray, b: np.ndarray) -> np.ndarray:
    n = L.shape[0]
    y = np.empty(n)
    for i in range(n):
        t = b[i]
        for k in range(i):
            t -= L[i, k] * y[k]
        y[i] = t / L[i, i]
    for i in range(n - 1, -1, -1):
        t = y[i]
        for k in range(i + 1, n):
            t -= L[k, i] * y[k]
        y[i] = t / L[i, i]
    return y


class CoarseCholesky:
    """pyamg's coarse solver ``(A, b) -> x`` by a dense Cholesky factor of fixed operation
    order (LAPACK's and SuperLU's BLAS kernels differ between CPUs), factored once per
    matrix; a matrix that is not numerically positive definite is solved by SuperLU."""

    def __init__(self):
        self._key: object = None
        self._factor = None

    def name(self) -> str:
        return "cholesky"

    def __call__(self, A, b):
        if self._key is not A:
            import scipy.sparse.linalg as spla

            dense = np.ascontiguousarray(A.toarray(), dtype=np.float64)
            self._factor = dense if _cholesky(dense) else spla.splu(A.tocsc())
            self._key = A
        if isinstance(self._factor, np.ndarray):
            return _cholesky_solve(self._factor, np.ascontiguousarray(b, np.float64))
        return self._factor.solve(np.asarray(b, np.float64))

"""Multigrid for the lattice conduction operator: the matrix-free 6-neighbour operator,
aggregation on the lattice's own 2x2x2 blocks, and the AMG-preconditioned CG of
:func:`optiporous.solver.conduction.solve`.

:class:`StencilOperator` applies the 6-neighbour operator from three face conductances per
particle (:mod:`._stencil`); :func:`stencil_rows` forms rows of it as CSR where a matrix is
needed.  :func:`lattice_hierarchy` builds the multigrid hierarchy (smoothed aggregation on the
first level, plain below), from a CSR matrix or from the stencil (then the first level's
prolongation, restriction and sweeps are matrix-free: :class:`Transfer`), with the Galerkin
products by slabs (:func:`galerkin`).  :class:`AMG` is the preconditioned CG run that reuses
one hierarchy for every solve of a system.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from optiporous.solver import _stencil
from optiporous.solver.pcg import CoarseCholesky, pcg

__all__ = [
    "AMG",
    "StencilOperator",
    "Transfer",
    "galerkin",
    "lattice_blocks",
    "lattice_hierarchy",
    "stencil_rows",
]


class StencilOperator(spla.LinearOperator):
    """``A x`` of the 6-neighbour operator from its face conductances (numba, no matrix)."""

    def __init__(self, g, diag):
        super().__init__(dtype=np.float64, shape=(diag.shape[0], diag.shape[0]))
        self.g, self.diag = g, diag

    def _matvec(self, x):
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
        y = np.empty_like(x)
        _stencil.matvec(self.g, self.diag, x, y)
        return y

    def _rmatvec(self, x):  # symmetric
        return self._matvec(x)

    def diagonal(self):
        return self.diag

    @property
    def nnz(self) -> int:
        """Entries of the matrix it stands for (pyamg's complexity figures)."""
        return int(self.diag.shape[0] + 2 * np.count_nonzero(self.g))


def stencil_rows(g, diag, lo: int, hi: int) -> sp.csr_matrix:
    """Rows ``lo:hi`` of the stencil's operator as a CSR matrix (all columns)."""
    n = diag.shape[0]
    idx_t = np.int32 if 7 * n < 2**31 else np.int64
    indptr = np.empty(hi - lo + 1, dtype=np.int64)
    indices = np.empty(7 * (hi - lo), dtype=idx_t)
    data = np.empty(7 * (hi - lo))
    m = _stencil.csr_rows(g, diag, lo, hi, indptr, indices, data)
    A = sp.csr_matrix(
        (data[:m].copy(), indices[:m].copy(), indptr.astype(idx_t)), shape=(hi - lo, n)
    )
    A.has_sorted_indices = True
    return A


def lattice_hierarchy(
    A: sp.csr_matrix,
    coords: np.ndarray | None = None,
    shape: tuple[int, int, int] | None = None,
    max_coarse: int = 1000,
    omega: float = 0.8,
    smoothed_levels: int = 1,
):
    """Aggregation multigrid with the lattice's own 2x2x2 blocks as aggregates.

    Vanek, Mandel & Brezina (1996) with geometric aggregates: the tentative prolongator
    ``T`` maps every unknown to its 2x2x2 block (``coords // 2``); on the first
    ``smoothed_levels`` levels it is smoothed, ``P = (I - omega D^-1 A) T``, below that
    ``P = T`` (plain aggregation); ``A_c = P^T A P`` (Galerkin, so the preconditioner is SPD
    for any conductivity field), repeated on the block lattice.  Unknowns taken out of the
    system (no heat path) simply leave their blocks smaller.  Against pyamg's algebraic
    aggregation this skips the strength graph, the aggregation and the spectral-radius
    estimate (``omega = 0.8`` is safe: ``rho(D^-1 A) <= 2`` by Gershgorin).

    ``P`` is formed from ``A`` by a numba kernel (:mod:`._amg`, no ``T`` or ``A T``), ``A_c``
    by slabs of coarse rows (:func:`galerkin`, no whole ``A P``), and each level keeps ``R``
    as the transposed view of ``P`` (no copy).  ``A`` may be the matrix-free
    :class:`StencilOperator` of the 6-neighbour lattice (with ``shape``): then the first level
    is built from the stencil (:func:`_stencil_level`) and applies ``P``, ``P^T`` and its
    sweeps from it.

    Why one smoothed level: smoothing widens the stencil at every level, and the Galerkin
    products of the wide coarse operators dominate the set-up; plain aggregation of a
    27-point operator stays 27-point (the non-zeros per row level by level are in
    ``benchmarks/README.md``).  The weaker coarse correction is made up by W-cycles
    (:class:`AMG`).

    Parameters
    ----------
    A : (N, N) csr_matrix
        SPD system matrix.
    coords : (N, 3) int, optional
        Lattice index of each unknown (a lattice with unknowns taken out).
    shape : 3 ints, optional
        Instead of ``coords``: every particle of a full lattice of this shape is an unknown,
        in C order (no coordinate array is formed).
    """
    levels = []
    if coords is not None:
        coords = np.asarray(coords, dtype=np.int64)
    if isinstance(A, StencilOperator) and shape is None:
        raise ValueError("a matrix-free operator needs the lattice shape (shape=...)")
    if isinstance(A, StencilOperator):
        if A.shape[0] <= max_coarse:  # too small for a hierarchy: the matrix
            A = stencil_rows(A.g, A.diag, 0, A.shape[0])
        else:
            level, A, shape = _stencil_level(A, shape, omega)
            levels.append(level)
    while A.shape[0] > max_coarse:
        got = _aggregation_level(A, coords, shape, omega, len(levels) < smoothed_levels)
        if got is None:
            break
        level, A, coarse = got
        levels.append(level)
        if coords is None:
            shape = coarse
        else:
            coords = coarse
    return _solver(levels, A)


def _aggregation_level(
    A: sp.csr_matrix, coords: np.ndarray | None, shape, omega: float, smooth: bool
):
    """One level of :func:`lattice_hierarchy` on a CSR matrix ``A``: the level (``A``, the
    prolongator ``P`` from :func:`._amg.prolongator`, smoothed where ``smooth``, and ``R``
    its transposed view), the coarse matrix ``P^T A P`` and the coarse lattice (the block
    coordinates where ``coords`` is given, else the coarse shape); None where the blocks
    would not coarsen."""
    from pyamg.multilevel import MultilevelSolver

    from optiporous.solver import _amg

    if coords is None:
        agg, *cshape = _amg.lattice_aggregates(*shape)
        nc = int(np.prod(cshape))
        coarse = tuple(cshape)
    else:
        coarse, agg = lattice_blocks(coords)
        nc = len(coarse)
    if nc == A.shape[0]:
        return None
    n = A.shape[0]
    indptr = np.empty(n + 1, dtype=np.int64)
    cols, vals = _amg.prolongator(A.indptr, A.indices, A.data, agg, nc, omega, smooth, indptr)
    del agg
    P = sp.csr_matrix((vals, cols, indptr.astype(cols.dtype)), shape=(n, nc))
    P.has_sorted_indices = True
    level = MultilevelSolver.Level()
    level.A, level.P, level.R = A, P, P.T
    return level, galerkin(A, P), coarse


def _solver(levels: list, coarsest: sp.csr_matrix):
    """The pyamg solver of the ``levels`` and the ``coarsest`` matrix (a dense Cholesky there,
    :class:`optiporous.solver.pcg.CoarseCholesky`):
    one forward Gauss-Seidel sweep before and one backward sweep after each coarse
    correction, matrix-free where the first level is a :class:`StencilOperator`."""
    from pyamg.multilevel import MultilevelSolver
    from pyamg.relaxation.smoothing import change_smoothers

    level = MultilevelSolver.Level()
    level.A = coarsest
    levels.append(level)
    ml = MultilevelSolver(levels, coarse_solver=CoarseCholesky())
    change_smoothers(
        ml, ("gauss_seidel", {"sweep": "forward"}), ("gauss_seidel", {"sweep": "backward"})
    )
    top = ml.levels[0].A
    if isinstance(top, StencilOperator):  # the same sweeps, matrix-free
        g, diag = top.g, top.diag
        ml.levels[0].presmoother = lambda A, x, b: _stencil.gauss_seidel(g, diag, x, b, True)
        ml.levels[0].postsmoother = lambda A, x, b: _stencil.gauss_seidel(g, diag, x, b, False)
    return ml


def _stencil_level(op: StencilOperator, shape, omega: float, chunks: int = 16):
    """The first level of :func:`lattice_hierarchy` from the matrix-free operator: the
    smoothed prolongator from the face conductances (:func:`._stencil.prolongator`) and the
    Galerkin product by slabs of coarse planes, each from the CSR rows of its fine slab
    alone (:func:`stencil_rows`), so the fine matrix is never formed whole."""
    from pyamg.multilevel import MultilevelSolver

    from optiporous.solver import _amg

    n = op.shape[0]
    agg, *cshape = _amg.lattice_aggregates(*shape)
    nc = int(np.prod(cshape))
    indptr = np.empty(n + 1, dtype=np.int64)
    _stencil.prolongator(
        op.g, op.diag, agg, omega, indptr, np.empty(0, np.int32), np.empty(0), False
    )
    nnz = int(indptr[-1])
    cols = np.empty(nnz, dtype=np.int32 if max(nnz, nc) < 2**31 else np.int64)
    vals = np.empty(nnz)
    _stencil.prolongator(op.g, op.diag, agg, omega, indptr, cols, vals, True)
    del agg
    P = sp.csr_matrix((vals, cols, indptr.astype(cols.dtype)), shape=(n, nc))
    P.has_sorted_indices = True
    plane, cplane = shape[1] * shape[2], cshape[1] * cshape[2]

    def part(a, b):
        lo, hi = max(0, 2 * a - 1) * plane, min(shape[0], 2 * b + 1) * plane
        rows = stencil_rows(op.g, op.diag, lo, hi)
        return (P[lo:hi, a * cplane : b * cplane].T.tocsr() @ rows) @ P

    slabs = _slabs(cshape[0], chunks)
    Ac = _stack_slabs(
        [part(a, b) for a, b in slabs], [(a * cplane, b * cplane) for a, b in slabs], nc, sort=True
    )
    P = None  # freed: the solve applies P and P^T from the stencil
    level = MultilevelSolver.Level()
    level.A = op
    level.P = Transfer(op, omega, cshape, restrict=False)
    level.R = Transfer(op, omega, cshape, restrict=True)
    return level, Ac, tuple(cshape)


class Transfer(spla.LinearOperator):
    """The first level's prolongation ``P`` (or restriction ``P^T``) applied from the
    stencil (:func:`._stencil.transfer`), so ``P`` is not held in CSR."""

    def __init__(self, op: StencilOperator, omega: float, cshape, restrict: bool):
        n, nc = op.shape[0], int(np.prod(cshape))
        super().__init__(dtype=np.float64, shape=(nc, n) if restrict else (n, nc))
        self.op, self.omega, self.m = op, float(omega), (int(cshape[1]), int(cshape[2]))
        self.restrict = restrict

    def _matvec(self, x):
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
        y = np.empty(self.shape[0])
        _stencil.transfer(self.op.g, self.op.diag, self.omega, *self.m, x, y, self.restrict)
        return y


def _slabs(n: int, chunks: int) -> list[tuple[int, int]]:
    """``chunks`` (or ``n``) consecutive non-empty ranges ``(lo, hi)`` covering ``0..n``."""
    bounds = np.linspace(0, n, min(chunks, n) + 1).astype(np.int64)
    return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


def _stack_slabs(parts: list, rows: list, n: int, sort: bool) -> sp.csr_matrix:
    """The (n, n) CSR matrix whose rows ``rows[t] = (lo, hi)`` are ``parts[t]`` (consecutive
    slabs covering all rows).  The parts are copied into the final arrays one by one, each
    freed once copied, and the final arrays' pages are touched only as they fill
    (``np.empty``): the matrix is held about once, not twice as by ``sp.vstack``.  With
    ``sort`` each row's columns are sorted, else kept in the parts' order (as ``sp.vstack``
    keeps them: the coarse operators' summation order, hence the results' bits, unchanged).
    ``parts`` is emptied."""
    total = int(sum(c.nnz for c in parts))
    idx_t = np.int32 if max(total, n) < 2**31 else np.int64
    indptr, indices, data = np.zeros(n + 1, idx_t), np.empty(total, idx_t), np.empty(total)
    at = 0
    for t, (lo, hi) in enumerate(rows):
        c, parts[t] = parts[t].tocsr(), None
        if sort:
            c.sort_indices()
        m = c.nnz
        np.add(c.indptr[1:], at, out=indptr[lo + 1 : hi + 1], dtype=idx_t)
        indices[at : at + m], data[at : at + m] = c.indices, c.data
        at += m
        del c
    out = sp.csr_matrix((data, indices, indptr), shape=(n, n))
    out.has_sorted_indices = sort
    return out


def galerkin(A: sp.csr_matrix, P: sp.csr_matrix, chunks: int = 16) -> sp.csr_matrix:
    """``P^T A P`` by slabs of coarse rows, ``(P[:, a:b]^T A) P`` each: scipy's products
    without the whole ``A P`` (10 entries per fine row) or ``P^T`` as a second matrix."""
    slabs = _slabs(P.shape[1], chunks)
    return _stack_slabs(
        [(P[:, a:b].T.tocsr() @ A) @ P for a, b in slabs], slabs, P.shape[1], sort=False
    )


def lattice_blocks(coords: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 2x2x2 blocks of lattice points ``coords`` (N, 3) that hold at least one of them, in
    lexicographic order, and the block of each point: like ``np.unique(coords // 2, axis=0,
    return_inverse=True)`` (which sorts rows, slow at 10^6 points) by counting flat block
    keys."""
    b = coords // 2
    ext = b.max(axis=0) + 1
    key = (b[:, 0] * ext[1] + b[:, 1]) * ext[2] + b[:, 2]
    used = np.zeros(int(np.prod(ext)), dtype=bool)
    used[key] = True
    present = np.flatnonzero(used)
    slot = np.cumsum(used) - 1
    blocks = np.stack(np.unravel_index(present, tuple(ext)), axis=1).astype(np.int64)
    return blocks, slot[key]


class AMG:
    """AMG-preconditioned CG (:func:`optiporous.solver.pcg.pcg`, fixed-order dot products); the
    hierarchy is built once and reused by every call.

    ``matrix`` may differ from the matrix of the hierarchy: radiation adds conductances that
    are small against conduction's, so the conduction hierarchy stays a good preconditioner
    (and its set-up on the long-range radiation links would cost far more than the solve).
    W-cycles: the coarse levels are plain aggregates (:func:`lattice_hierarchy`).
    """

    cycle = "W"

    def __init__(self, A, coords=None, shape=None):
        from threadpoolctl import threadpool_limits

        t0 = time.perf_counter()
        with threadpool_limits(1):
            self.ml = lattice_hierarchy(A, coords, shape)
        self.A = A
        self.setup_s = time.perf_counter() - t0
        self.solve_s = 0.0
        self.iterations = 0

    def __call__(self, A, b, x0, tol, maxiter):
        from threadpoolctl import threadpool_limits

        t0 = time.perf_counter()
        with threadpool_limits(1):
            M = self.ml.aspreconditioner(cycle=self.cycle)
            x, res = pcg(A, b, x0, tol, maxiter, M)
        self.iterations += max(len(res) - 1, 0)
        self.solve_s += time.perf_counter() - t0
        return x

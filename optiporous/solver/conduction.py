"""Steady-state heat flow through a particle lattice: assembly, solve, heat balance.

The sample is a lattice of ``n0 x n1 x n2`` particles of spacing ``dx`` (cell centres
``(i + 1/2) dx``) with a conductivity per particle; heat flows along array axis 0 from the hot
plate at ``x0 = 0`` to the cold plate at ``x0 = n0 dx``; the side faces are adiabatic.  The SPH
operator (:mod:`optiporous.solver.kernel`, :mod:`optiporous.solver._sph`) gives the sparse SPD
system ``A theta = b`` for the dimensionless temperature ``theta = (T - T_cold)/(T_hot -
T_cold)``; radiation adds pair conductances and conductances to the plates
(:class:`Links`).

Steady state
------------
Solved directly with conjugate gradients preconditioned by aggregation multigrid on the
lattice's own 2x2x2 blocks (:func:`lattice_hierarchy`; W-cycles by pyamg: one forward
Gauss-Seidel sweep before and one backward sweep after each coarse correction, so the cycle
stays symmetric), from the linear profile, until
``||b - A theta|| <= tol ||b||``.  On the default 6-neighbour stencil the first level is
matrix-free (:mod:`._stencil`: products, Gauss-Seidel sweeps, prolongation and restriction
from three face conductances per particle; its Galerkin product by slabs), so a solve holds
about 230 B per particle (13.8 M particles: 3.3 GB); ``System.A`` forms the CSR matrix only
where it is needed (particles without heat path, explicit stepping).  BLAS is pinned to one
thread during the solve (OpenBLAS
thread wake-ups per CG iteration cost ~6x on two cores).  ``method="explicit"`` integrates the
same operator in time, ``C dtheta/dt = b - A theta`` with forward Euler at the stability limit
``dt = C / max_i A_ii`` (Gershgorin: ``lambda_max <= 2 max A_ii``) and a uniform heat capacity
(the steady state does not depend on it) — the route of the paper, kept as the reference.

Effective conductivity
----------------------
``Q_hot`` = heat entering from the hot plate (ghost pairs plus radiation to the plate),
``Q_cold`` = heat leaving into the cold plate; ``k_eff = Q L / (A (T_hot - T_cold))`` with
``Q = (Q_hot + Q_cold)/2``, ``L = n0 dx``, ``A = n1 n2 dx^2``, and the heat balance error
``|Q_hot - Q_cold| / Q``.  Particles with ``k = 0`` and clusters not connected to a plate
(closed pores when ``k_gas = 0``) carry no heat and are taken out of the system
(``theta = nan``).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from optiporous.errors import OptiporousError
from optiporous.solver import _links, _sph, _stencil
from optiporous.solver.composite import Conductivity
from optiporous.solver.kernel import H_RATIO, stencil


class ConvergenceError(OptiporousError):
    """The linear solve did not reach its tolerance (never a silent number)."""

    exit_code = 1


@dataclass(frozen=True)
class Links:
    """Extra conductances (W/K) added to the lattice system, e.g. radiative exchange.

    ``p, q, g``: symmetric pair conductances between particles (flat indices); ``hot, cold``:
    (N,) conductance of each particle to the hot / cold plate.
    """

    p: np.ndarray
    q: np.ndarray
    g: np.ndarray
    hot: np.ndarray | None = None
    cold: np.ndarray | None = None


@dataclass
class HeatFlow:
    """Solution of one steady-state problem (SI units; heat per kelvin of plate difference)."""

    k_eff: float
    q_hot: float
    q_cold: float
    heat_balance_error: float
    residual: float
    iterations: int
    theta: np.ndarray                      # (n0, n1, n2), nan where no heat flows
    n_particles: int
    n_unknowns: int
    method: str
    assembly_s: float = 0.0
    setup_s: float = 0.0
    solve_s: float = 0.0
    extra: dict = field(default_factory=dict)


@dataclass
class System:
    """The assembled lattice operator (conduction only).

    On the 6-neighbour stencil the operator is held matrix-free (``stencil`` = the face
    conductances (3, n0, n1, n2) and the diagonal, :mod:`._stencil`); :attr:`A` forms the
    CSR matrix only where one is needed (empty particles, explicit stepping, tests) and
    :attr:`operator` is what the CG multiplies by.
    """

    csr: sp.csr_matrix | None
    hot: np.ndarray
    cold: np.ndarray
    k: np.ndarray
    dx: float
    offsets: np.ndarray
    weights: np.ndarray
    assembly_s: float
    ops: tuple = ()                             # the kernels' particle arguments
    stencil: tuple | None = None                # (faces g, diagonal) of the 6-point operator
    cache: dict = field(default_factory=dict)   # the AMG hierarchy of the conduction solve

    @property
    def A(self) -> sp.csr_matrix:
        """The operator as a CSR matrix (formed from the stencil on first use)."""
        if self.csr is None:
            g, diag = self.stencil
            self.csr = _stencil_rows(g, diag, 0, diag.shape[0])
        return self.csr

    def diagonal(self) -> np.ndarray:
        """The operator's diagonal (N,)."""
        return self.A.diagonal() if self.stencil is None else self.stencil[1]

    @property
    def operator(self):
        """The operator to multiply by: the stencil's, or the CSR matrix."""
        if self.stencil is None:
            return self.A
        if "operator" not in self.cache:
            self.cache["operator"] = StencilOperator(*self.stencil)
        return self.cache["operator"]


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

    def _rmatvec(self, x):                          # symmetric
        return self._matvec(x)

    def diagonal(self):
        return self.diag

    @property
    def nnz(self) -> int:
        """Entries of the matrix it stands for (pyamg's complexity figures)."""
        return int(self.diag.shape[0] + 2 * np.count_nonzero(self.g))


def _stencil_rows(g, diag, lo: int, hi: int) -> sp.csr_matrix:
    """Rows ``lo:hi`` of the stencil's operator as a CSR matrix (all columns)."""
    n = diag.shape[0]
    idx_t = np.int32 if 7 * n < 2**31 else np.int64
    indptr = np.empty(hi - lo + 1, dtype=np.int64)
    indices = np.empty(7 * (hi - lo), dtype=idx_t)
    data = np.empty(7 * (hi - lo))
    m = _stencil.csr_rows(g, diag, lo, hi, indptr, indices, data)
    A = sp.csr_matrix((data[:m].copy(), indices[:m].copy(), indptr.astype(idx_t)),
                      shape=(hi - lo, n))
    A.has_sorted_indices = True
    return A


def assemble(k, dx: float, h_ratio: float = H_RATIO) -> System:
    """Assemble the SPH conduction operator of a conductivity grid (flow along axis 0).

    Parameters
    ----------
    k : (n0, n1, n2) float array or Conductivity
        Particle conductivities, W/m/K, >= 0 (0 = carries no heat), or composite particles
        (:class:`~optiporous.solver.composite.Conductivity`, laminate tensors), flow-aligned.
    dx : float
        Lattice spacing, m.
    h_ratio : float
        Smoothing length over spacing.
    """
    cond = k if isinstance(k, Conductivity) else Conductivity(k)
    k = np.ascontiguousarray(cond.k, dtype=np.float64)
    if k.ndim != 3 or min(k.shape) < 1:
        raise ValueError(f"k must be a 3-D array, but got shape {k.shape}")
    if not np.all(np.isfinite(k)) or k.min() < 0:
        raise ValueError("k must be finite and >= 0 everywhere, "
                         f"but got min {np.nanmin(k)!r}")
    if not dx > 0:
        raise ValueError(f"dx > 0 must hold, but got dx={dx!r}")
    if cond.anisotropic:
        kd = np.ascontiguousarray(cond.drop, dtype=np.float64)
        nrm = np.ascontiguousarray(cond.normal, dtype=np.float32)
        if kd.shape != k.shape or nrm.shape != k.shape + (3,):
            raise ValueError(f"drop {kd.shape} and normal {nrm.shape} must match k {k.shape}")
    else:
        kd, nrm = np.zeros((1, 1, 1)), np.zeros((1, 1, 1, 3), dtype=np.float32)
    offs, w = stencil(h_ratio)
    unit = offs / np.sqrt((offs.astype(np.float64) ** 2).sum(1))[:, None]
    reach = int(np.abs(offs).max())
    if min(k.shape) < reach:          # a mirror ghost must be the image of a sample particle
        raise ValueError(f"need at least {reach} particles along every axis for "
                         f"h/dx = {h_ratio:g}, got {k.shape}")
    t0 = time.perf_counter()
    ops = (k, kd, nrm, cond.anisotropic, offs, unit, w, dx)
    if len(offs) == 6 and k.min() > 0.0:   # six face neighbours, every particle conducts
        n = k.size
        g = np.empty((3,) + k.shape)
        hot, cold, diag = np.empty(n), np.empty(n), np.zeros(n)
        _stencil.faces(k, kd, nrm, cond.anisotropic, float(w[0]), float(dx), g, hot, cold,
                       diag)
        _stencil.add_lower_faces(g, diag)
        return System(csr=None, hot=hot, cold=cold, k=k, dx=float(dx), offsets=offs,
                      weights=w, assembly_s=time.perf_counter() - t0, ops=ops,
                      stencil=(g, diag))
    counts = _sph.row_counts(*ops)
    n = counts.size
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    idx_t = np.int32 if indptr[-1] < 2**31 and n < 2**31 else np.int64
    indices = np.empty(indptr[-1], dtype=idx_t)          # written in place: no int64 copy
    data = np.empty(indptr[-1], dtype=np.float64)
    hot = np.empty(n)
    cold = np.empty(n)
    _sph.fill(*ops, indptr, indices, data, hot, cold)
    A = sp.csr_matrix((data, indices, indptr.astype(idx_t)), shape=(n, n))
    A.has_sorted_indices = True
    return System(csr=A, hot=hot, cold=cold, k=k, dx=float(dx), offsets=offs, weights=w,
                  assembly_s=time.perf_counter() - t0, ops=ops)


class _LinkedOperator(spla.LinearOperator):
    """``A + L + diag(d)`` applied without forming it: the lattice matrix times ``x`` plus the
    links' Laplacian in a numba loop (forming the matrix with scipy cost ~2 s at 10^6
    particles and 4 M links, about ten of these products)."""

    def __init__(self, A, p, q, g, d):
        super().__init__(dtype=np.float64, shape=A.shape)
        self.A, self.p, self.q, self.g, self.d = A, p, q, g, d

    def _matvec(self, x):
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
        y = self.A @ x
        _links.links_matvec(x, self.p, self.q, self.g, self.d, y)
        return y

    def _rmatvec(self, x):                          # symmetric
        return self._matvec(x)


def _with_links(system: System, links: Links | None, operator: bool = False):
    """The system matrix with the links (a CSR matrix, or with ``operator`` an operator: the
    stencil's, or a :class:`_LinkedOperator`), the plate vectors and the links' plate
    conductances."""
    A = system.operator if operator else system.A
    hot, cold = system.hot, system.cold
    if links is None:
        return A, hot, cold, 0.0, 0.0            # no links: no plate conductances (scalars)
    n = A.shape[0]
    p, q, g = (np.asarray(a) for a in (links.p, links.q, links.g))
    keep = (p != q) & (g > 0)
    p, q, g = p[keep], q[keep], g[keep]
    rh = np.zeros(n) if links.hot is None else np.asarray(links.hot, dtype=np.float64)
    rc = np.zeros(n) if links.cold is None else np.asarray(links.cold, dtype=np.float64)
    if operator:
        return (_LinkedOperator(A, p.astype(np.int64), q.astype(np.int64),
                                g.astype(np.float64), rh + rc), hot, cold, rh, rc)
    # the formed matrix (only where particles are empty: connectivity and sub-matrix)
    L = sp.coo_matrix((np.concatenate([g, g, -g, -g]),
                       (np.concatenate([p, q, p, q]), np.concatenate([p, q, q, p]))),
                      shape=(n, n)).tocsr()
    A = (A + L + sp.diags(rh + rc)).tocsr()
    A.sort_indices()
    return A, hot, cold, rh, rc


def _anchored(A: sp.csr_matrix, anchor: np.ndarray) -> np.ndarray:
    """Rows that carry heat: non-zero diagonal and connected to a plate."""
    from scipy.sparse.csgraph import connected_components

    ncomp, lab = connected_components(A, directed=False)
    good = np.zeros(ncomp, dtype=bool)
    good[lab[anchor]] = True
    return good[lab] & (A.diagonal() > 0)


def lattice_hierarchy(A: sp.csr_matrix, coords: np.ndarray | None = None,
                      shape: tuple[int, int, int] | None = None, max_coarse: int = 1000,
                      omega: float = 0.8, smoothed_levels: int = 1):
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
    by slabs of coarse rows (:func:`_galerkin`, no whole ``A P``), and each level keeps ``R``
    as the transposed view of ``P`` (no copy).  ``A`` may be the matrix-free
    :class:`StencilOperator` of the 6-neighbour lattice (with ``shape``): then the first level
    is built from the stencil (:func:`_stencil_level`) and applies ``P``, ``P^T`` and its
    sweeps from it.

    Why one smoothed level: smoothing widens the stencil at every level (7 -> 32 -> 153 ->
    454 non-zeros per row on a 10^6 foam), and the Galerkin products of the wide coarse
    operators were most of the set-up; plain aggregation of a 27-point operator stays
    27-point.  The weaker coarse correction is made up by W-cycles (:class:`_AMG`).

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
    from pyamg.multilevel import MultilevelSolver
    from pyamg.relaxation.smoothing import change_smoothers

    from optiporous.solver import _amg

    levels = []
    if coords is not None:
        coords = np.asarray(coords, dtype=np.int64)
    if isinstance(A, StencilOperator) and shape is None:
        raise ValueError("a matrix-free operator needs the lattice shape (shape=...)")
    if isinstance(A, StencilOperator):
        if A.shape[0] <= max_coarse:               # too small for a hierarchy: the matrix
            A = _stencil_rows(A.g, A.diag, 0, A.shape[0])
        else:
            level, A, shape = _stencil_level(A, shape, omega)
            levels.append(level)
    while A.shape[0] > max_coarse:
        if coords is None:
            agg, *cshape = _amg.lattice_aggregates(*shape)
            nc = int(np.prod(cshape))
        else:
            blocks, agg = _blocks(coords)
            nc = len(blocks)
        if nc == A.shape[0]:
            break
        n = A.shape[0]
        indptr = np.empty(n + 1, dtype=np.int64)
        cols, vals = _amg.prolongator(A.indptr, A.indices, A.data, agg, nc, omega,
                                      len(levels) < smoothed_levels, indptr)
        del agg
        P = sp.csr_matrix((vals, cols, indptr.astype(cols.dtype)), shape=(n, nc))
        P.has_sorted_indices = True
        level = MultilevelSolver.Level()
        level.A, level.P, level.R = A, P, P.T
        levels.append(level)
        A = _galerkin(A, P)
        if coords is None:
            shape = tuple(cshape)
        else:
            coords = blocks
    level = MultilevelSolver.Level()
    level.A = A
    levels.append(level)
    ml = MultilevelSolver(levels, coarse_solver="splu")
    change_smoothers(ml, ("gauss_seidel", {"sweep": "forward"}),
                     ("gauss_seidel", {"sweep": "backward"}))
    top = ml.levels[0].A
    if isinstance(top, StencilOperator):          # the same sweeps, matrix-free
        g, diag = top.g, top.diag
        ml.levels[0].presmoother = lambda A, x, b: _stencil.gauss_seidel(g, diag, x, b, True)
        ml.levels[0].postsmoother = lambda A, x, b: _stencil.gauss_seidel(g, diag, x, b,
                                                                           False)
    return ml


def _stencil_level(op: "StencilOperator", shape, omega: float, chunks: int = 16):
    """The first level of :func:`lattice_hierarchy` from the matrix-free operator: the
    smoothed prolongator from the face conductances (:func:`._stencil.prolongator`) and the
    Galerkin product by slabs of coarse planes, each from the CSR rows of its fine slab
    alone (:func:`_stencil_rows`), so the fine matrix is never formed whole."""
    from pyamg.multilevel import MultilevelSolver

    from optiporous.solver import _amg

    n = op.shape[0]
    agg, *cshape = _amg.lattice_aggregates(*shape)
    nc = int(np.prod(cshape))
    indptr = np.empty(n + 1, dtype=np.int64)
    _stencil.prolongator(op.g, op.diag, agg, omega, indptr, np.empty(0, np.int32),
                         np.empty(0), False)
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
        rows = _stencil_rows(op.g, op.diag, lo, hi)
        return (P[lo:hi, a * cplane:b * cplane].T.tocsr() @ rows) @ P

    slabs = _slabs(cshape[0], chunks)
    Ac = _stack_slabs([part(a, b) for a, b in slabs],
                      [(a * cplane, b * cplane) for a, b in slabs], nc, sort=True)
    del P                             # the solve applies P and P^T from the stencil
    level = MultilevelSolver.Level()
    level.A = op
    level.P = _Transfer(op, omega, cshape, restrict=False)
    level.R = _Transfer(op, omega, cshape, restrict=True)
    return level, Ac, tuple(cshape)


class _Transfer(spla.LinearOperator):
    """The first level's prolongation ``P`` (or restriction ``P^T``) applied from the
    stencil (:func:`._stencil.transfer`): 52 B per particle less than P in CSR."""

    def __init__(self, op: "StencilOperator", omega: float, cshape, restrict: bool):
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
        np.add(c.indptr[1:], at, out=indptr[lo + 1:hi + 1], dtype=idx_t)
        indices[at:at + m], data[at:at + m] = c.indices, c.data
        at += m
        del c
    out = sp.csr_matrix((data, indices, indptr), shape=(n, n))
    out.has_sorted_indices = sort
    return out


def _galerkin(A: sp.csr_matrix, P: sp.csr_matrix, chunks: int = 16) -> sp.csr_matrix:
    """``P^T A P`` by slabs of coarse rows, ``(P[:, a:b]^T A) P`` each: scipy's products
    without the whole ``A P`` (10 entries per fine row) or ``P^T`` as a second matrix."""
    slabs = _slabs(P.shape[1], chunks)
    return _stack_slabs([(P[:, a:b].T.tocsr() @ A) @ P for a, b in slabs], slabs,
                        P.shape[1], sort=False)


def _blocks(coords: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 2x2x2 blocks of lattice points ``coords`` (N, 3) that hold at least one of them, in
    lexicographic order, and the block of each point: like ``np.unique(coords // 2, axis=0,
    return_inverse=True)`` (which sorts rows: ~2.7 s at 10^6) by counting flat block keys."""
    b = coords // 2
    ext = b.max(axis=0) + 1
    key = (b[:, 0] * ext[1] + b[:, 1]) * ext[2] + b[:, 2]
    used = np.zeros(int(np.prod(ext)), dtype=bool)
    used[key] = True
    present = np.flatnonzero(used)
    slot = np.cumsum(used) - 1
    blocks = np.stack(np.unravel_index(present, tuple(ext)), axis=1).astype(np.int64)
    return blocks, slot[key]


class _AMG:
    """AMG-preconditioned CG; the hierarchy is built once and reused by every call.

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
        from pyamg.krylov import cg
        from threadpoolctl import threadpool_limits

        t0 = time.perf_counter()
        res: list[float] = []
        with threadpool_limits(1):
            if A is self.A:
                x = self.ml.solve(b, x0=x0, tol=tol, accel="cg", maxiter=maxiter,
                                  cycle=self.cycle, residuals=res)
            else:
                x, _ = cg(A, b, x0=x0, tol=tol, maxiter=maxiter, residuals=res,
                          M=self.ml.aspreconditioner(cycle=self.cycle))
        self.iterations += max(len(res) - 1, 0)
        self.solve_s += time.perf_counter() - t0
        return x


class _Explicit:
    """Forward-Euler time stepping of ``C dtheta/dt = b - A theta`` (uniform C)."""

    setup_s = 0.0

    def __init__(self, A, check_every: int = 200):
        self.dt = 1.0 / float(A.diagonal().max())
        self.indptr, self.indices = A.indptr.astype(np.int64), A.indices.astype(np.int64)
        self.check_every = check_every
        self.solve_s = 0.0
        self.iterations = 0

    def __call__(self, A, b, x0, tol, maxiter):
        t0 = time.perf_counter()
        x = x0.copy()
        nb = float(np.linalg.norm(b)) or 1.0
        steps = 0
        while steps < maxiter:
            _sph.explicit(self.indptr, self.indices, A.data, b, x, self.dt, self.check_every)
            steps += self.check_every
            if np.linalg.norm(b - A @ x) <= tol * nb:
                break
        self.iterations += steps
        self.solve_s += time.perf_counter() - t0
        return x


def solve(system: System, links: Links | None = None, *, tol: float = 1e-7,
          method: str = "amg", maxiter: int | None = None,
          heat_balance: float = 1e-6, x0: np.ndarray | None = None) -> HeatFlow:
    """Steady-state temperatures, heat flows and the effective conductivity.

    Parameters
    ----------
    system : System
        From :func:`assemble`.
    links : Links, optional
        Extra conductances (radiation).
    tol : float
        Relative residual ``||b - A theta|| / ||b||`` to reach.
    method : {"amg", "explicit"}
        AMG-preconditioned CG, or explicit time stepping of the same operator.
    maxiter : int, optional
        CG iterations (default 500) or explicit steps (default 10^7) per pass.
    heat_balance : float
        Largest accepted ``|Q_hot - Q_cold| / Q``: where the residual tolerance leaves a larger
        imbalance (heat flows tiny against the matrix entries, e.g. radiation across a gap),
        the solve continues with a 100x smaller tolerance.  The default is the validation
        criterion of the solver (1e-6); 1e-7 cost the 10^6-particle foam 3 more CG iterations
        in the conduction solve and 4 in the radiative one, for k changed by 3e-7.
    x0 : (n0, n1, n2) array, optional
        Initial temperatures (theta; nan allowed where no heat flows), e.g. the conduction
        solution when radiation is added; default the linear profile.

    Raises
    ------
    ConvergenceError
        The tolerance was not reached.
    """
    if method not in ("amg", "explicit"):
        raise ValueError(f"method must be 'amg' or 'explicit', but got {method!r}")
    k = system.k
    n0, n1, n2 = k.shape
    # CG needs only products: an operator (matrix-free stencil, links), not a matrix, unless
    # a particle may carry no heat (k = 0, or a laminate across k_gas = 0 with zero
    # conductance to every neighbour): then connectivity and a sub-system, on the matrix
    cut_off = k.min() <= 0.0 or float(system.diagonal().min()) <= 0.0
    A, hot, cold, rh, rc = _with_links(system, links,
                                       operator=method == "amg" and not cut_off)
    b_full = 2.0 * hot + rh
    anchor = (hot > 0) | (cold > 0) | (rh > 0) | (rc > 0)
    if not anchor.any():
        raise ConvergenceError("no heat path: no particle with k > 0 touches a plate")
    x_lin = np.broadcast_to((1.0 - (np.arange(n0) + 0.5) / n0)[:, None, None],
                            k.shape).ravel().copy()
    if x0 is not None:
        given = np.asarray(x0, dtype=np.float64).ravel()
        x_lin = np.where(np.isfinite(given), given, x_lin)
    free = _anchored(A, anchor) if cut_off else None
    if free is not None and not free.all():
        Ar, br, x0 = A[free][:, free].tocsr(), b_full[free], x_lin[free]
    else:
        free = None
        Ar, br, x0 = A, b_full, x_lin
    if maxiter is None:
        maxiter = 500 if method == "amg" else 10**7
    if method == "amg":
        cached = system.cache.get("amg")
        if cached is not None and np.array_equal(cached[0], free if free is not None else []):
            run = cached[1]
            run.setup_s, run.solve_s, run.iterations = 0.0, 0.0, 0
        else:
            # an operator (stencil, links; no empty particles): the conduction hierarchy
            if free is None:
                run = _AMG(system.operator if isinstance(Ar, _LinkedOperator) else Ar,
                           shape=k.shape)
            else:
                run = _AMG(Ar, np.indices(k.shape).reshape(3, -1).T[free])
            if links is None or isinstance(Ar, (_LinkedOperator, StencilOperator)):
                system.cache["amg"] = (free if free is not None else np.zeros(0), run)
    else:
        run = _Explicit(Ar)
    nb = float(np.linalg.norm(br)) or 1.0
    theta = np.full(A.shape[0], np.nan)
    t, xr = tol, x0
    while True:
        xr = run(Ar, br, xr, t, maxiter)
        residual = float(np.linalg.norm(br - Ar @ xr)) / nb
        if not residual <= t * 1.0001:
            raise ConvergenceError(
                f"the {method} solve did not converge: relative residual {residual:.3g} > "
                f"tol {t:g} after {run.iterations} iterations; raise maxiter or check the "
                f"conductivities")
        if free is None:
            theta[:] = xr
        else:
            theta[free] = xr
        th0 = np.nan_to_num(theta)
        q_hot = _sph.plate_heat(*system.ops, th0, 1.0, -1)
        q_cold = -_sph.plate_heat(*system.ops, th0, 0.0, 1)
        if links is not None:
            q_hot += float((rh * (1.0 - th0)).sum())
            q_cold += float((rc * th0).sum())
        q = 0.5 * (q_hot + q_cold)
        plates = 2.0 * hot.sum() + np.sum(rh) + np.sum(rc)
        scale = max(abs(q), float(plates) * 1e-12)                        # q at rounding level
        balance = abs(q_hot - q_cold) / scale if scale > 0 else 0.0
        if balance <= heat_balance or t < 1e-14:
            break
        t *= 0.01
    length, area = n0 * system.dx, n1 * n2 * system.dx**2
    return HeatFlow(
        k_eff=q * length / area, q_hot=q_hot, q_cold=q_cold,
        heat_balance_error=balance, residual=residual, iterations=int(run.iterations), theta=theta.reshape(k.shape),
        n_particles=int(k.size), n_unknowns=int(Ar.shape[0]), method=method,
        assembly_s=system.assembly_s, setup_s=run.setup_s, solve_s=run.solve_s)

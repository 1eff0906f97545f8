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
lattice's own 2x2x2 blocks (:mod:`.multigrid`: :func:`~.multigrid.lattice_hierarchy`;
W-cycles by pyamg: one forward Gauss-Seidel sweep before and one backward sweep after each
coarse correction, so the cycle stays symmetric), from the linear profile, until
``||b - A theta|| <= tol ||b||``.  On the default 6-neighbour stencil the first level is
matrix-free (:mod:`._stencil`: products, Gauss-Seidel sweeps, prolongation and restriction
from three face conductances per particle; its Galerkin product by slabs), so a solve holds
a few hundred bytes per particle (the measured figures are in ``benchmarks/README.md``);
``System.A`` forms the CSR matrix only where it is needed (particles without heat path,
explicit stepping).  BLAS is pinned to one thread during the solve (OpenBLAS thread
wake-ups in every CG iteration cost more than they gain on few cores).
``method="explicit"`` integrates the same operator in time, ``C dtheta/dt = b - A theta``
with forward Euler at the stability limit ``dt = C / max_i A_ii`` (Gershgorin: ``lambda_max
<= 2 max A_ii``) and a uniform heat capacity (the steady state does not depend on it) — the
route of the paper, kept as the reference.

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
from optiporous.solver.multigrid import AMG, StencilOperator, stencil_rows
from optiporous.solver.pcg import norm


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
    theta: np.ndarray  # (n0, n1, n2), nan where no heat flows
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
    ops: tuple = ()  # the kernels' particle arguments
    stencil: tuple | None = None  # (faces g, diagonal) of the 6-point operator
    cache: dict = field(default_factory=dict)  # the AMG hierarchy of the conduction solve

    @property
    def A(self) -> sp.csr_matrix:
        """The operator as a CSR matrix (formed from the stencil on first use)."""
        if self.csr is None:
            g, diag = self.stencil
            self.csr = stencil_rows(g, diag, 0, diag.shape[0])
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
        raise ValueError(f"k must be finite and >= 0 everywhere, but got min {np.nanmin(k)!r}")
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
    if min(k.shape) < reach:  # a mirror ghost must be the image of a sample particle
        raise ValueError(
            f"need at least {reach} particles along every axis for "
            f"h/dx = {h_ratio:g}, got {k.shape}"
        )
    t0 = time.perf_counter()
    ops = (k, kd, nrm, cond.anisotropic, offs, unit, w, dx)
    if len(offs) == 6 and k.min() > 0.0:  # six face neighbours, every particle conducts
        n = k.size
        g = np.empty((3,) + k.shape)
        hot, cold, diag = np.empty(n), np.empty(n), np.zeros(n)
        _stencil.faces(k, kd, nrm, cond.anisotropic, float(w[0]), float(dx), g, hot, cold, diag)
        _stencil.add_lower_faces(g, diag)
        return System(
            csr=None,
            hot=hot,
            cold=cold,
            k=k,
            dx=float(dx),
            offsets=offs,
            weights=w,
            assembly_s=time.perf_counter() - t0,
            ops=ops,
            stencil=(g, diag),
        )
    counts = _sph.row_counts(*ops)
    n = counts.size
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    idx_t = np.int32 if indptr[-1] < 2**31 and n < 2**31 else np.int64
    indices = np.empty(indptr[-1], dtype=idx_t)  # written in place: no int64 copy
    data = np.empty(indptr[-1], dtype=np.float64)
    hot = np.empty(n)
    cold = np.empty(n)
    _sph.fill(*ops, indptr, indices, data, hot, cold)
    A = sp.csr_matrix((data, indices, indptr.astype(idx_t)), shape=(n, n))
    A.has_sorted_indices = True
    return System(
        csr=A,
        hot=hot,
        cold=cold,
        k=k,
        dx=float(dx),
        offsets=offs,
        weights=w,
        assembly_s=time.perf_counter() - t0,
        ops=ops,
    )


class _LinkedOperator(spla.LinearOperator):
    """``A + L + diag(d)`` applied without forming it: the lattice matrix times ``x`` plus the
    links' Laplacian in a numba loop (forming the matrix with scipy costs about as much as
    ten of these products)."""

    def __init__(self, A, p, q, g, d):
        super().__init__(dtype=np.float64, shape=A.shape)
        self.A, self.p, self.q, self.g, self.d = A, p, q, g, d

    def _matvec(self, x):
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
        y = self.A @ x
        _links.links_matvec(x, self.p, self.q, self.g, self.d, y)
        return y

    def _rmatvec(self, x):  # symmetric
        return self._matvec(x)


def _with_links(system: System, links: Links | None, operator: bool = False):
    """The system matrix with the links (a CSR matrix, or with ``operator`` an operator: the
    stencil's, or a :class:`_LinkedOperator`), the plate vectors and the links' plate
    conductances."""
    A = system.operator if operator else system.A
    hot, cold = system.hot, system.cold
    if links is None:
        return A, hot, cold, 0.0, 0.0  # no links: no plate conductances (scalars)
    n = A.shape[0]
    p, q, g = (np.asarray(a) for a in (links.p, links.q, links.g))
    keep = (p != q) & (g > 0)
    if not keep.all():
        p, q, g = p[keep], q[keep], g[keep]
    rh = np.zeros(n) if links.hot is None else np.asarray(links.hot, dtype=np.float64)
    rc = np.zeros(n) if links.cold is None else np.asarray(links.cold, dtype=np.float64)
    if operator:
        return (
            _LinkedOperator(
                A,
                p.astype(np.int64, copy=False),
                q.astype(np.int64, copy=False),
                g.astype(np.float64, copy=False),
                rh + rc,
            ),
            hot,
            cold,
            rh,
            rc,
        )
    # the formed matrix (only where particles are empty: connectivity and sub-matrix)
    L = sp.coo_matrix(
        (
            np.concatenate([g, g, -g, -g]),
            (np.concatenate([p, q, p, q]), np.concatenate([p, q, q, p])),
        ),
        shape=(n, n),
    ).tocsr()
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
        nb = float(norm(b)) or 1.0
        steps = 0
        while steps < maxiter:
            _sph.explicit(self.indptr, self.indices, A.data, b, x, self.dt, self.check_every)
            steps += self.check_every
            if norm(b - A @ x) <= tol * nb:
                break
        self.iterations += steps
        self.solve_s += time.perf_counter() - t0
        return x


def solve(
    system: System,
    links: Links | None = None,
    *,
    tol: float = 1e-7,
    method: str = "amg",
    maxiter: int | None = None,
    heat_balance: float = 1e-6,
    x0: np.ndarray | None = None,
) -> HeatFlow:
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
        criterion of the solver (1e-6; what a tighter one costs is in
        ``benchmarks/README.md``).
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
    A, hot, cold, rh, rc = _with_links(system, links, operator=method == "amg" and not cut_off)
    b_full = 2.0 * hot + rh
    anchor = (hot > 0) | (cold > 0) | (rh > 0) | (rc > 0)
    if not anchor.any():
        raise ConvergenceError("no heat path: no particle with k > 0 touches a plate")
    free, Ar, br, xr = _reduced(A, b_full, _start_profile(k.shape, x0), anchor if cut_off else None)
    if maxiter is None:
        maxiter = 500 if method == "amg" else 10**7
    run = _amg_run(system, links, Ar, free) if method == "amg" else _Explicit(Ar)
    nb = float(norm(br)) or 1.0
    theta = np.full(A.shape[0], np.nan)
    t = tol
    while True:
        xr = run(Ar, br, xr, t, maxiter)
        residual = _checked_residual(Ar, br, xr, nb, t, run, method)
        if free is None:
            theta[:] = xr
        else:
            theta[free] = xr
        q_hot, q_cold, q, balance = _plate_flows(system, links, theta, hot, rh, rc)
        if balance <= heat_balance or t < 1e-14:
            break
        t *= 0.01
    length, area = n0 * system.dx, n1 * n2 * system.dx**2
    return HeatFlow(
        k_eff=q * length / area,
        q_hot=q_hot,
        q_cold=q_cold,
        heat_balance_error=balance,
        residual=residual,
        iterations=int(run.iterations),
        theta=theta.reshape(k.shape),
        n_particles=int(k.size),
        n_unknowns=int(Ar.shape[0]),
        method=method,
        assembly_s=system.assembly_s,
        setup_s=run.setup_s,
        solve_s=run.solve_s,
    )


def _reduced(A, b: np.ndarray, x: np.ndarray, anchor: np.ndarray | None):
    """``(free, A, b, x)`` of the unknowns that carry heat: with ``anchor`` (the particles
    touching a plate, where a particle may carry no heat) the rows connected to one, the
    sub-matrix and the sub-vectors; ``free`` None where every unknown stays."""
    free = _anchored(A, anchor) if anchor is not None else None
    if free is not None and not free.all():
        return free, A[free][:, free].tocsr(), b[free], x[free]
    return None, A, b, x


def _checked_residual(
    A, b: np.ndarray, x: np.ndarray, nb: float, tol: float, run, method: str
) -> float:
    """The relative residual ``||b - A x|| / nb``; ConvergenceError where it misses ``tol``."""
    residual = float(norm(b - A @ x)) / nb
    if not residual <= tol * 1.0001:
        raise ConvergenceError(
            f"the {method} solve did not converge: relative residual {residual:.3g} > "
            f"tol {tol:g} after {run.iterations} iterations; raise maxiter or check the "
            f"conductivities"
        )
    return residual


def _start_profile(shape: tuple[int, int, int], x0: np.ndarray | None) -> np.ndarray:
    """The start temperatures (N,): ``x0`` where finite, else the linear profile from
    ``theta = 1`` at the hot plate to 0 at the cold one."""
    n0 = shape[0]
    x_lin = np.broadcast_to((1.0 - (np.arange(n0) + 0.5) / n0)[:, None, None], shape).ravel().copy()
    if x0 is not None:
        given = np.asarray(x0, dtype=np.float64).ravel()
        x_lin = np.where(np.isfinite(given), given, x_lin)
    return x_lin


def _amg_run(system: System, links: Links | None, Ar, free: np.ndarray | None) -> AMG:
    """The AMG run for the (sub-)system ``Ar`` of the unknowns ``free`` (None: all): the one
    cached in ``system`` for the same unknowns (its counters reset), else a new one, on the
    conduction operator (cached unless it was built on a formed matrix with links)."""
    k = system.k
    cached = system.cache.get("amg")
    if cached is not None and np.array_equal(cached[0], free if free is not None else []):
        run = cached[1]
        run.setup_s, run.solve_s, run.iterations = 0.0, 0.0, 0
        return run
    # an operator (stencil, links; no empty particles): the conduction hierarchy
    if free is None:
        run = AMG(system.operator if isinstance(Ar, _LinkedOperator) else Ar, shape=k.shape)
    else:
        run = AMG(Ar, np.indices(k.shape).reshape(3, -1).T[free])
    if links is None or isinstance(Ar, (_LinkedOperator, StencilOperator)):
        system.cache["amg"] = (free if free is not None else np.zeros(0), run)
    return run


def _plate_flows(
    system: System, links: Links | None, theta: np.ndarray, hot: np.ndarray, rh, rc
) -> tuple[float, float, float, float]:
    """Heat per kelvin into the hot plate's side and out of the cold plate's side (ghost
    pairs plus the links' plate conductances ``rh``, ``rc``), their mean and the heat
    balance error of the temperatures ``theta`` (N,; nan where no heat flows)."""
    th0 = np.nan_to_num(theta)
    q_hot = _sph.plate_heat(*system.ops, th0, 1.0, -1)
    q_cold = -_sph.plate_heat(*system.ops, th0, 0.0, 1)
    if links is not None:
        q_hot += float((rh * (1.0 - th0)).sum())
        q_cold += float((rc * th0).sum())
    q = 0.5 * (q_hot + q_cold)
    plates = 2.0 * hot.sum() + np.sum(rh) + np.sum(rc)
    scale = max(abs(q), float(plates) * 1e-12)  # q at rounding level
    balance = abs(q_hot - q_cold) / scale if scale > 0 else 0.0
    return q_hot, q_cold, q, balance

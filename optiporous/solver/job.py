"""Effective conductivity of a sample (or a phase image) for a ``SolverConfig``.

The solver is handed its inputs: a sample that answers for the phases of lattice cells
(:class:`optiporous.geometry.sample.LatticeSample`) and, for radiation, the pore surfaces
(the ellipsoids, :class:`optiporous.geometry.sample.PoreSurfaces`, or triangles,
:class:`optiporous.geometry.sample.RadiationSurface`); it imports nothing of the geometry.  For each heat-flow axis of ``solver.direction``:

1. particles on the cubic lattice of spacing ``solver.resolution`` (:mod:`.lattice`).  With
   composite particles (``solver.particles``: ``arithmetic``, ``laminate``; ``auto`` picks
   arithmetic for foams, :func:`particle_rule`) a particle that a pore surface cuts carries
   the solid fraction of its cube and the surface normal (the sample's ``cell_fractions``)
   and a conductivity built from them (:mod:`.composite`); with ``centre`` particles it is
   gas or solid by its centre, the pore surfaces offset so that the lattice holds the
   sample's pore fraction (the sample's ``matched_inside``);
2. conduction: the SPH operator (:mod:`.kernel`, :mod:`.conduction`) solved for the steady
   state → ``k_conduction``;
3. radiation (``solver.radiation.enabled``): exchange factors traced on the radiation surface —
   the exact pore surfaces without a mesh (:mod:`.rays.implicit`), or a mesh's triangles with
   Embree (:mod:`.rays.tracer`) — (:mod:`.radiation`) → conductances added to the same system
   → ``k_eff``;
4. ``extrapolation: richardson``: the conduction solve is repeated on the lattice of spacing
   ``2 dx`` (and ``4 dx`` where the lattice allows: the observed order is reported) and
   ``k_conduction = k(dx) + (k(dx) - k(2 dx))/(2^p - 1)`` with the particles' order ``p``
   (:mod:`.extrapolation`); ``k_eff_error_W_mK`` is the size of that correction.  The
   radiative increment ``k_eff(dx) - k_conduction(dx)`` is added unchanged.  The raw values
   are reported as well.  Needs an even number of particles along every axis (otherwise the
   coarse lattice would not be cubic); with an odd number the result says ``extrapolation:
   none (odd lattice)`` and the error is not known (``None``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from optiporous.errors import OptiporousError
from optiporous.solver import lattice as lat
from optiporous.solver.composite import Conductivity, composite_conductivity
from optiporous.solver.conduction import assemble, solve
from optiporous.solver.extrapolation import ORDERS, observed_order, richardson
from optiporous.solver.kernel import stencil
from optiporous.solver.traces import Traces

AXES = "xyz"


@dataclass(frozen=True)
class Solution:
    """What a solve gives: JSON-ready values and the temperature fields, kept apart.

    ``solution[key]``, ``key in solution`` and ``solution.get(key)`` read the values.

    Attributes
    ----------
    values : dict
        JSON-ready results, SI units in the key names (``k_eff_W_mK``, ``k_conduction_W_mK``,
        ``k_eff_error_W_mK``, ``directions`` with each heat-flow axis's own, timings ...).
    fields : dict of str -> (nx, ny, nz) float64
        Temperature (K) on the lattice for each heat-flow axis (``"x"``, ``"y"``, ``"z"``).
    """

    values: dict[str, Any]
    fields: dict[str, np.ndarray]

    def __getitem__(self, key: str) -> Any:
        return self.values[key]

    def __contains__(self, key: object) -> bool:
        return key in self.values

    def get(self, key: str, default: Any = None) -> Any:
        return self.values.get(key, default)


def _flow(grid: np.ndarray, axis: int) -> np.ndarray:
    return np.ascontiguousarray(np.moveaxis(grid, axis, 0))


def _conduct(cond: Conductivity, dx: float, axis: int, solver, links=None):
    system = assemble(cond.along(axis), dx, solver.smoothing_length)
    return system, solve(system, links, tol=solver.tolerance, method=solver.method)


def conductivity_grid(solid: np.ndarray, solver) -> np.ndarray:
    """k per particle (W/m/K) from a boolean solid grid."""
    lat.check_conductivities(solver.k_solid, solver.k_gas)
    return np.where(solid, float(solver.k_solid), float(solver.k_gas))


def _coarse_levels(shape, dx: float, solver, coarsest: float) -> list[int]:
    """The coarsening factors of the extrapolation: 2 (and 4, for the observed order) where
    the lattice divides into whole blocks that leave at least the stencil's reach (and 2)
    particles per axis and the spacing stays at most ``coarsest``."""
    offs, _ = stencil(solver.smoothing_length)
    least = max(2, int(np.abs(offs).max()))
    out = []
    for f in (2, 4):
        if not all(n % f == 0 and n // f >= least for n in shape) or f * dx > coarsest:
            break
        out.append(f)
    return out


def _particles(phases, solver) -> tuple[np.ndarray, Conductivity]:
    """A phase function's result as (solid mask, particle conductivities): a boolean solid
    grid (plain particles), or a pair of the solid mask and composite particles."""
    if isinstance(phases, tuple):
        return phases
    return phases, Conductivity(conductivity_grid(phases, solver))


def particle_rule(particles: str, phase: str, k_solid: float, k_gas: float) -> tuple[str, float]:
    """The particle rule that ``solver.particles`` names for pores of ``phase``, and the
    lattice order of its error there (the Richardson order).

    ``auto``: ``arithmetic`` composite particles where the pores are the less conducting
    phase (a foam: gas pores in a solid), ``centre`` particles where they are the more
    conducting one (a packed bed of solid spheres in gas): arithmetic particles converge at
    second order around insulating pores but at first order, from above, around conducting
    inclusions, where volume-matched centre phases are the more accurate (the figures:
    ``benchmarks/README.md``, "Convergence").  So the order is 2 for arithmetic particles
    around less conducting pores and 1 otherwise (:data:`.ORDERS`).
    """
    k_pores = k_gas if phase == "void" else k_solid
    k_matrix = k_solid if phase == "void" else k_gas
    insulating_pores = k_pores < k_matrix
    rule = particles if particles != "auto" else ("arithmetic" if insulating_pores else "centre")
    order = ORDERS[rule] if rule != "arithmetic" or insulating_pores else 1.0
    return rule, order


def solve_phases(
    solid_of,
    shape,
    dx: float,
    solver,
    *,
    surface=None,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
    rule: str = "centre",
    order: float | None = None,
    coarsest: float = np.inf,
) -> Solution:
    """Solve every direction of ``solver`` for a sample given by a phase function.

    Parameters
    ----------
    solid_of : callable(shape, dx) -> (nx, ny, nz) bool, or (bool grid, Conductivity)
        Solid phase at the particle centres of a lattice, or the solid mask (for the
        radiation's surface particles) and composite particles
        (:mod:`optiporous.solver.composite`).
    shape : tuple of 3 int
        Particles per axis at spacing ``dx``.
    dx : float
        Lattice spacing (m).
    solver : SolverConfig
    surface : PoreSurfaces or RadiationSurface, optional
        For radiation: the exact pore surfaces (:class:`optiporous.geometry.sample.
        PoreSurfaces`) or pore-surface triangles (``vertices``, ``faces``: normals into the
        void, box faces removed; :class:`optiporous.geometry.sample.RadiationSurface`).
    seed : int
        Seed of the ray tracing.
    rule : str
        The particle rule ``solid_of`` follows.
    order : float, optional
        Its Richardson order (default :data:`.ORDERS` of the rule).
    coarsest : float
        Largest spacing ``solid_of`` accepts (m): coarser extrapolation levels are skipped.

    Returns
    -------
    Solution
        JSON-ready values (SI units in the key names) and the (nx, ny, nz) temperature field
        of each direction in K.  ``rays_s`` is the wall time of
        the ray tracing, which runs alongside the phases and the conduction solve;
        ``radiation.rays_wait_s`` the part of it the solve waited for.
    """
    lat.check_conductivities(solver.k_solid, solver.k_gas)
    lat.check_memory(shape, dx)
    traces = Traces(surface, dx, np.asarray(shape, dtype=np.float64) * dx, solver, seed)
    try:
        traces.start(0)
        return _solve_directions(
            solid_of, shape, dx, solver, traces, progress, rule, order, coarsest
        )
    finally:
        traces.cancel()


def _solve_directions(
    solid_of,
    shape,
    dx: float,
    solver,
    traces: Traces,
    progress,
    rule: str,
    order: float | None,
    coarsest: float,
) -> Solution:
    """The body of :func:`solve_phases`: the phases of every level, each direction, the
    summary."""
    say = progress or (lambda m: None)
    factors = (
        _coarse_levels(shape, dx, solver, coarsest) if solver.extrapolation == "richardson" else []
    )
    solid, cond, coarse, phase_s = _levels(solid_of, shape, dx, solver, factors)
    p = ORDERS[rule] if order is None else order  # used where there are coarse levels
    out: dict = {
        "n_particles": int(np.prod(shape)),
        "lattice": list(map(int, shape)),
        "resolution_m": float(dx),
        "solid_fraction": float(solid.mean()),
        "phase_s": phase_s,
        "particles": rule,
        "extrapolation": _extrapolation_label(solver, shape, bool(coarse)),
    }
    fields, per_axis = {}, {}
    for i, name in enumerate(solver.direction):
        per_axis[name], fields[name] = _direction(
            i, name, solid, cond, zip(factors, coarse), dx, solver, traces, p, say
        )
    out.update(_summary(per_axis, solver.direction))
    return Solution(out, fields)


def _levels(solid_of, shape, dx: float, solver, factors: list[int]):
    """The solid mask and particles of the lattice, the particles of the coarse levels
    ``factors`` and the seconds all of it took."""
    t0 = time.perf_counter()
    solid, cond = _particles(solid_of(shape, dx), solver)
    coarse = [
        _particles(solid_of(tuple(n // f for n in shape), f * dx), solver)[1] for f in factors
    ]
    return solid, cond, coarse, time.perf_counter() - t0


def _extrapolation_label(solver, shape, extrapolated: bool) -> str:
    if extrapolated or solver.extrapolation == "none":
        return solver.extrapolation
    return (
        "none (odd lattice)" if any(n % 2 for n in shape) else "none (lattice too coarse for 2 dx)"
    )


def _direction(
    i: int,
    name: str,
    solid,
    cond: Conductivity,
    coarse,
    dx: float,
    solver,
    traces: Traces,
    order: float,
    say,
) -> tuple[dict, np.ndarray]:
    """One heat-flow axis: conduction, radiation, the coarse levels, Richardson; its values
    and its temperature field (K, axes x, y, z)."""
    a = AXES.index(name)
    shape = solid.shape
    traces.start(i)
    say(f"solve {name}: {np.prod(shape):,} particles, conduction")
    system, hc = _conduct(cond, dx, a, solver)
    r = {
        "k_conduction_raw_W_mK": hc.k_eff,
        "assembly_s": hc.assembly_s,
        "setup_s": hc.setup_s,
        "solve_s": hc.solve_s,
        "iterations": hc.iterations,
        "residual": hc.residual,
        "heat_balance_error": hc.heat_balance_error,
        "rays_s": 0.0,
    }
    theta, k_rad = hc.theta, 0.0
    if traces.on:
        theta, k_rad = _radiation(i, name, system, hc, solid, dx, solver, traces, r, say)
    r["k_radiation_W_mK"] = k_rad
    levels = [hc.k_eff]
    for f, c in coarse:
        say(f"solve {name}: conduction at {f} dx (extrapolation)")
        _, hf = _conduct(c, f * dx, a, solver)
        levels.append(hf.k_eff)
        r["solve_s"] += hf.setup_s + hf.solve_s
        r["assembly_s"] += hf.assembly_s
    k_cond, err = hc.k_eff, None
    if len(levels) > 1:
        r["k_conduction_coarse_W_mK"] = levels[1]
        k_cond, err = richardson(levels[0], levels[1], order)
        r["extrapolation_order"] = order
    if len(levels) > 2:
        r["k_conduction_coarse4_W_mK"] = levels[2]
        r["observed_order"] = observed_order(*levels)
    r["k_eff_error_W_mK"] = err
    r["k_conduction_W_mK"] = k_cond
    r["k_eff_W_mK"] = k_cond + k_rad
    dt = float(solver.T_hot - solver.T_cold)
    return r, np.moveaxis(solver.T_cold + dt * theta, 0, a)


def _radiation(
    i: int, name: str, system, hc, solid, dx: float, solver, traces: Traces, r: dict, say
):
    """The radiative solve of direction ``i`` from its conduction solution ``hc`` (``r``
    gets its figures); its temperature (reduced) and its conductivity increment."""
    from optiporous.solver import radiation as rad

    say(
        f"solve {name}: radiation, {traces.describe()}, "
        f"{solver.radiation.rays_per_element} rays per surface element"
    )
    ex, wait_s = traces.result(i)
    traces.start(i + 1)  # traced during this direction's radiative CG
    if traces.implicit:
        pid = rad.cell_particles(ex.cells, solid, dx)
        n_elements = int(np.count_nonzero(ex.areas))
    else:
        pid = rad.triangle_particles(traces.v, traces.f, ex.normals, solid, dx)
        n_elements = int(round(traces.rays.sum() / solver.radiation.rays_per_element))
    links, info = rad.radiative_links(
        ex,
        pid,
        solid.shape,
        AXES.index(name),
        solver.radiation.emissivity,
        0.5 * (solver.T_hot + solver.T_cold),
        area=None if traces.implicit else traces.area,
    )
    if traces.implicit:  # the elements are lattice cells, not triangles
        info["n_cells"] = info.pop("n_triangles")
    info["surface"] = traces.surface.kind
    info["n_elements"] = n_elements
    info["rays_wait_s"] = wait_s
    he = solve(system, links, tol=solver.tolerance, method=solver.method, x0=hc.theta)
    info["solve_s"] = he.setup_s + he.solve_s
    info["iterations"] = he.iterations
    r.update(
        radiation=info,
        rays_s=info["rays_s"],
        solve_s=r["solve_s"] + he.setup_s + he.solve_s,
        iterations=r["iterations"] + he.iterations,
        residual=max(hc.residual, he.residual),
        heat_balance_error=max(hc.heat_balance_error, he.heat_balance_error),
    )
    return he.theta, he.k_eff - hc.k_eff


def _summary(per_axis: dict[str, dict], direction) -> dict:
    """The job's values from its directions': the scalar conductivities are the mean over the
    solved axes (a third of the trace when x, y and z are solved; the axis's own value for
    one), the error bar the mean of theirs (they are correlated: the same lattice), the
    observed order the smallest (None where one is not known); each axis's values as ``k_eff_<a><a>_W_mK``; sums and
    maxima of the solver's figures."""
    rs = [per_axis[name] for name in direction]

    def mean(key: str):
        vals = [r[key] for r in rs]
        return None if any(v is None for v in vals) else math.fsum(vals) / len(vals)

    out = {
        k: mean(k)
        for k in (
            "k_eff_W_mK",
            "k_conduction_W_mK",
            "k_radiation_W_mK",
            "k_conduction_raw_W_mK",
            "k_eff_error_W_mK",
        )
    }
    for key in ("heat_balance_error", "residual"):
        out[key] = max(r[key] for r in rs)
    out["iterations"] = sum(r["iterations"] for r in rs)
    for key in ("assembly_s", "rays_s", "solve_s"):
        out[key] = sum(r[key] for r in rs)
    for name, r in per_axis.items():
        out[f"k_eff_{name}{name}_W_mK"] = r["k_eff_W_mK"]
        out[f"k_conduction_{name}{name}_W_mK"] = r["k_conduction_W_mK"]
        out[f"k_eff_error_{name}{name}_W_mK"] = r["k_eff_error_W_mK"]
    if all("observed_order" in r for r in rs):  # None where a ladder is not monotone
        orders = [r["observed_order"] for r in rs]
        out["observed_order"] = None if None in orders else min(orders)
    out["directions"] = per_axis
    return out


def solve_pores(
    sample, solver, *, surface=None, seed: int = 0, progress: Callable[[str], None] | None = None
) -> Solution:
    """Effective conductivity of a sample of pores (gas pores in a solid, or solid pores).

    Parameters
    ----------
    sample : LatticeSample
        The pores as the solver asks about them (:class:`optiporous.geometry.sample.
        LatticeSample`): ``box``, ``pores_are_solid``, ``cell_fractions(shape, dx,
        subsamples, normals)``, ``matched_inside(shape, dx)``, ``pore_fraction()``,
        ``max_spacing()``.
    solver : SolverConfig
    surface : PoreSurfaces or RadiationSurface, optional
        The pore surfaces of the rays (needed where ``solver.radiation.enabled``:
        :class:`optiporous.geometry.sample.PoreSurfaces` or ``RadiationSurface``).
    seed : int
        Seed of the ray tracing.
    """
    shape = lat.lattice_shape(sample.box, solver.resolution)
    dx = float(sample.box[0]) / shape[0]
    lat.check_memory(shape, dx)
    if solver.radiation.enabled and surface is None:
        raise ValueError("solver.radiation is enabled: pass the radiation surface")
    solid_pores = sample.pores_are_solid
    rule, order = particle_rule(
        solver.particles, "solid" if solid_pores else "void", solver.k_solid, solver.k_gas
    )
    fractions: dict = {}  # pore fraction of each lattice (composite particles)
    offsets: dict = {}  # surface offset of each lattice (centre particles)

    def composite(sh, h):
        frac, normal = sample.cell_fractions(sh, h, solver.subsamples, rule == "laminate")
        fractions[tuple(sh)] = float(frac.mean())
        phi = frac if solid_pores else 1.0 - frac
        return phi >= 0.5, composite_conductivity(phi, normal, solver.k_solid, solver.k_gas, rule)

    def centre(sh, h):
        inside, offsets[tuple(sh)] = sample.matched_inside(sh, h)
        return inside if solid_pores else ~inside

    phases = centre if rule == "centre" else composite
    res = solve_phases(
        phases,
        shape,
        dx,
        solver,
        surface=surface,
        seed=seed,
        progress=progress,
        rule=rule,
        order=order,
        coarsest=np.inf if rule == "centre" else sample.max_spacing(),
    )
    values = dict(res.values)
    if offsets:
        values["pore_fraction"] = float(sample.pore_fraction())
        values["surface_offset"] = {"x".join(map(str, k)): v for k, v in offsets.items()}
    else:  # the lattice's own fractions (sub-sampled)
        values["pore_fraction"] = fractions[tuple(shape)]
        values["solid_fraction"] = (
            fractions[tuple(shape)] if solid_pores else 1.0 - fractions[tuple(shape)]
        )
    return Solution(values, res.fields)


def solve_image(
    solid: np.ndarray, voxel_size: float, solver, *, progress: Callable[[str], None] | None = None
) -> Solution:
    """Effective conductivity of a boolean solid image (axes x, y, z; one particle per voxel).

    No radiation surface is passed here, so ``k_radiation = 0``; the image analysis
    (:func:`optiporous.analysis.pipeline.image_conductivity`) solves with the rays traced on
    the image's smoothed contour.
    """
    solid = np.asarray(solid, dtype=bool)
    if solid.ndim != 3:
        raise OptiporousError(f"the image must be 3-D, but got shape {solid.shape}")

    def solid_of(sh, h):
        # the coarse lattices of the extrapolation keep the solid fraction (volume-matched)
        return lat.coarsen_solid(solid, solid.shape[0] // sh[0])

    return solve_phases(solid_of, solid.shape, float(voxel_size), solver, progress=progress)

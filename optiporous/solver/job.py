"""Effective conductivity of a PoreSet (or a phase image) for a ``SolverConfig``.

For each heat-flow axis of ``solver.direction``:

1. particles on the cubic lattice of spacing ``solver.resolution`` (:mod:`.lattice`).  With
   composite particles (``solver.particles``: ``arithmetic``, ``laminate``; ``auto`` picks
   arithmetic for foams, :func:`particle_rule`) a particle that a pore surface cuts carries
   the solid fraction of its cube and the surface normal
   (:func:`optiporous.geometry.cells.cell_fractions`) and a conductivity built from them
   (:mod:`.composite`); with ``centre`` particles it is gas or solid by its centre, the pore
   surfaces offset so that the lattice holds the geometry's pore fraction
   (:func:`.lattice.matched_phase_grid`);
2. conduction: the SPH operator (:mod:`.kernel`, :mod:`.conduction`) solved for the steady
   state → ``k_conduction``;
3. radiation (``solver.radiation.enabled``): exchange factors of the pore-surface triangles of
   the sample mesh traced with embree (:mod:`.radiation`) → conductances added to the same
   system → ``k_eff``;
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

import time
from typing import Callable

import numpy as np

from optiporous.errors import OptiporousError
from optiporous.solver import lattice as lat
from optiporous.solver.rays.pool import BackgroundMap
from optiporous.solver.composite import Conductivity, composite_conductivity
from optiporous.solver.conduction import assemble, solve
from optiporous.solver.extrapolation import ORDERS, observed_order, richardson
from optiporous.solver.kernel import stencil

AXES = "xyz"
#: Default edge length of the radiation mesh, in lattice spacings.
RADIATION_EDGE = 2.0
#: Mesh engine of the pore surfaces the rays are traced on, whatever ``mesh.engine`` (the
#: exported geometry's): the exact pore surfaces of the boolean engine.  The contour engine
#: samples the pore field on nodes one edge apart, so it loses pores smaller than ~2 edges
#: and narrows the windows between pores; on the paper's PSD (pores 20-400 um, mean 75 um,
#: expansion 1.5, 75 %; dx 25 um) its surface at edge 2 dx had 26 % less area and gave
#: k_rad 1.39 mW/m/K against 1.08 from the boolean mesh, converging only as O(edge)
#: (1.26, 1.18, 1.13 at dx, dx/2, dx/4), while the boolean value was the same at 2 dx, dx
#: and dx/2 (1.08 +- 0.005).
RADIATION_ENGINE = "boolean"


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


class _Traces:
    """The ray tracing of each direction, started ahead on background threads.

    The rays need only the mesh, so a direction's are traced while the phases are set and
    its conduction solve runs (a serial CG that keeps one core busy), and the next
    direction's while this one's radiative solve runs; the rays per surface element and the
    tracer's set-up are computed by a starter thread too.  With one usable core (the study
    runner's workers) everything runs in the calling thread when the rays are needed.
    """

    def __init__(self, mesh, dx: float, box: np.ndarray, solver, seed: int):
        from optiporous.solver.rays import pool
        from optiporous.solver import radiation as rad

        self.rad, self.dx, self.box, self.solver, self.seed = rad, dx, box, solver, seed
        self.on = bool(solver.radiation.enabled and mesh is not None and len(mesh[1]))
        self.helpers = 1 if pool.usable_threads() > 1 else 0
        self.starters: dict = {}
        self.rays = self.area = None
        if self.on:
            self.v, self.f = mesh

    def _begin(self, i: int):
        """Element rays (first call) and the started trace of direction ``i``."""
        if self.rays is None:
            self.rays, self.area = self.rad.element_rays(
                self.v, self.f, self.dx, self.solver.radiation.rays_per_element, self.seed)
        return self.rad.start_trace(self.v, self.f, self.box,
                                    AXES.index(self.solver.direction[i]),
                                    self.solver.radiation, self.seed, rays=self.rays)

    def start(self, i: int) -> None:
        if self.on and i < len(self.solver.direction) and i not in self.starters:
            self.starters[i] = BackgroundMap(self._begin, [(i,)], self.helpers)

    def result(self, i: int):
        """The Exchange of direction ``i`` and the seconds the caller waited for it."""
        t0 = time.perf_counter()
        ex = self.starters.pop(i).result()[0].result()
        return ex, time.perf_counter() - t0

    def cancel(self) -> None:
        for starter in self.starters.values():
            starter.cancel()
            try:
                pending = starter.result()[0]
            except BaseException:                   # dropped before it began, or failed
                continue
            pending.cancel()                        # the trace it had already started


def particle_rule(particles: str, phase: str, k_solid: float, k_gas: float
                  ) -> tuple[str, float]:
    """The particle rule that ``solver.particles`` names for pores of ``phase``, and the
    lattice order of its error there (the Richardson order).

    ``auto``: ``arithmetic`` composite particles where the pores are the less conducting
    phase (a foam: gas pores in a solid), ``centre`` particles where they are the more
    conducting one (a packed bed of solid spheres in gas).  Measured (benchmarks/README.md):
    arithmetic particles converge at order ~2 on the paper's foams and within 0.5 % of
    Rayleigh for simple-cubic arrays of gas pores at 40/20 particles per cell, but at first
    order, from above, around conducting inclusions (+2 % at 40 particles per cell, +3.8 %
    after extrapolation at phi = 0.3), where the centre phases of volume-matched particles
    stay within 1 %.  So the order is 2 for arithmetic particles around less conducting
    pores and 1 otherwise (:data:`.ORDERS`).
    """
    k_pores = k_gas if phase == "void" else k_solid
    k_matrix = k_solid if phase == "void" else k_gas
    insulating_pores = k_pores < k_matrix
    rule = particles if particles != "auto" else \
        ("arithmetic" if insulating_pores else "centre")
    order = ORDERS[rule] if rule != "arithmetic" or insulating_pores else 1.0
    return rule, order


def solve_phases(solid_of, shape, dx: float, solver, *, mesh=None, seed: int = 0,
                 progress: Callable[[str], None] | None = None, rule: str = "centre",
                 order: float | None = None, coarsest: float = np.inf) -> dict:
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
    mesh : (vertices, faces), optional
        Pore-surface triangles (normals into the void, box faces removed) for radiation.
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
    dict
        JSON-ready results (SI units in the key names); ``"fields"`` holds the (nx, ny, nz)
        temperature field of each direction in K (not JSON).  ``rays_s`` is the wall time of
        the ray tracing, which runs alongside the phases and the conduction solve;
        ``radiation.rays_wait_s`` the part of it the solve waited for.
    """
    lat.check_conductivities(solver.k_solid, solver.k_gas)
    lat.check_memory(shape, dx)
    traces = _Traces(mesh, dx, np.asarray(shape, dtype=np.float64) * dx, solver, seed)
    try:
        traces.start(0)
        return _solve_directions(solid_of, shape, dx, solver, traces, progress, rule, order,
                                 coarsest)
    finally:
        traces.cancel()


def _solve_directions(solid_of, shape, dx: float, solver, traces: _Traces, progress,
                      rule: str, order: float | None, coarsest: float) -> dict:
    """The body of :func:`solve_phases`."""
    from optiporous.solver import radiation as rad

    say = progress or (lambda m: None)
    t0 = time.perf_counter()
    phases = solid_of(shape, dx)
    solid, cond = _particles(phases, solver)
    phase_s = time.perf_counter() - t0
    coarse = []                      # conductivities at 2 dx (and 4 dx where the lattice allows)
    factors = _coarse_levels(shape, dx, solver, coarsest) \
        if solver.extrapolation == "richardson" else []
    for f in factors:
        t1 = time.perf_counter()
        coarse.append(_particles(solid_of(tuple(n // f for n in shape), f * dx), solver)[1])
        phase_s += time.perf_counter() - t1
    order = (ORDERS[rule] if order is None else order) if coarse else None
    dt = float(solver.T_hot - solver.T_cold)
    t_mean = 0.5 * (solver.T_hot + solver.T_cold)
    out: dict = {"n_particles": int(np.prod(shape)), "lattice": list(map(int, shape)),
                 "resolution_m": float(dx), "solid_fraction": float(solid.mean()),
                 "phase_s": phase_s,
                 "particles": rule,
                 "extrapolation": solver.extrapolation if coarse or
                 solver.extrapolation == "none" else
                 "none (odd lattice)" if any(n % 2 for n in shape) else
                 "none (lattice too coarse for 2 dx)"}
    fields = {}
    per_axis = {}
    for i, name in enumerate(solver.direction):
        a = AXES.index(name)
        traces.start(i)
        say(f"solve {name}: {np.prod(shape):,} particles, conduction")
        system, hc = _conduct(cond, dx, a, solver)
        r = {"k_conduction_raw_W_mK": hc.k_eff, "assembly_s": hc.assembly_s,
             "setup_s": hc.setup_s, "solve_s": hc.solve_s, "iterations": hc.iterations,
             "residual": hc.residual, "heat_balance_error": hc.heat_balance_error,
             "rays_s": 0.0}
        theta = hc.theta
        k_rad_increment = 0.0
        if traces.on:
            say(f"solve {name}: radiation, {len(traces.f):,} triangles, "
                f"{solver.radiation.rays_per_element} rays per surface element")
            ex, wait_s = traces.result(i)
            traces.start(i + 1)                # traced during this direction's radiative CG
            pid = rad.triangle_particles(traces.v, traces.f, ex.normals, solid, dx)
            links, info = rad.radiative_links(ex, pid, shape, a, solver.radiation.emissivity,
                                              t_mean, area=traces.area)
            info["n_elements"] = int(round(traces.rays.sum() /
                                           solver.radiation.rays_per_element))
            info["rays_wait_s"] = wait_s
            he = solve(system, links, tol=solver.tolerance, method=solver.method, x0=hc.theta)
            k_rad_increment = he.k_eff - hc.k_eff
            info["solve_s"] = he.setup_s + he.solve_s
            info["iterations"] = he.iterations
            theta = he.theta
            r.update(radiation=info, rays_s=info["rays_s"],
                     solve_s=r["solve_s"] + he.setup_s + he.solve_s,
                     iterations=r["iterations"] + he.iterations,
                     residual=max(hc.residual, he.residual),
                     heat_balance_error=max(hc.heat_balance_error, he.heat_balance_error))
        r["k_radiation_W_mK"] = k_rad_increment
        k_cond, err = hc.k_eff, None
        levels = [hc.k_eff]
        for f, c in zip(factors, coarse):
            say(f"solve {name}: conduction at {f} dx (extrapolation)")
            _, hf = _conduct(c, f * dx, a, solver)
            levels.append(hf.k_eff)
            r["solve_s"] += hf.setup_s + hf.solve_s
            r["assembly_s"] += hf.assembly_s
        if len(levels) > 1:
            r["k_conduction_coarse_W_mK"] = levels[1]
            k_cond, err = richardson(levels[0], levels[1], order)
            r["extrapolation_order"] = order
        if len(levels) > 2:
            r["k_conduction_coarse4_W_mK"] = levels[2]
            r["observed_order"] = observed_order(*levels)
        r["k_eff_error_W_mK"] = err
        r["k_conduction_W_mK"] = k_cond
        r["k_eff_W_mK"] = k_cond + k_rad_increment
        fields[name] = np.moveaxis(solver.T_cold + dt * theta, 0, a)
        per_axis[name] = r
        del system, hc, theta     # this direction's matrix and hierarchy: not kept alive
    first = per_axis[solver.direction[0]]
    scalar = ("k_eff_W_mK", "k_conduction_W_mK", "k_radiation_W_mK", "k_conduction_raw_W_mK",
              "k_eff_error_W_mK")
    out.update({k: first[k] for k in scalar})
    for key in ("heat_balance_error", "residual"):
        out[key] = max(r[key] for r in per_axis.values())
    out["iterations"] = sum(r["iterations"] for r in per_axis.values())
    for key in ("assembly_s", "rays_s", "solve_s"):
        out[key] = sum(r[key] for r in per_axis.values())
    if len(per_axis) > 1:
        for name, r in per_axis.items():
            out[f"k_eff_{name}{name}_W_mK"] = r["k_eff_W_mK"]
            out[f"k_conduction_{name}{name}_W_mK"] = r["k_conduction_W_mK"]
            out[f"k_eff_error_{name}{name}_W_mK"] = r["k_eff_error_W_mK"]
    if "observed_order" in first:
        out["observed_order"] = first["observed_order"]
    out["directions"] = per_axis
    out["fields"] = fields
    return out


def solve_pores(pores, solver, *, edge_length: float | None = None, mesh=None, seed: int = 0,
                progress: Callable[[str], None] | None = None,
                mesh_engine: str = RADIATION_ENGINE) -> dict:
    """Effective conductivity of a PoreSet (phase void: pores are gas; solid: pores are solid).

    ``mesh`` (a trimesh of the sample from :func:`optiporous.geometry.mesh.build_mesh`) is built
    with ``edge_length`` and ``mesh_engine`` (default :data:`RADIATION_ENGINE`, see there why)
    when radiation needs it and none is given.  The default edge length is
    :data:`RADIATION_EDGE` lattice spacings: a triangle of edge ``2 dx`` has about the area of
    1.7 surface particles; the exchange runs between particles, so finer elements only add
    rays (a mesh at edge ``dx`` has more triangles than the lattice has surface particles).
    """
    shape = lat.lattice_shape(pores.box, solver.resolution)
    dx = float(pores.box[0]) / shape[0]
    lat.check_memory(shape, dx)                # before the radiation mesh is built
    pores_are_solid = pores.phase == "solid"
    rule, order = particle_rule(solver.particles, pores.phase, solver.k_solid, solver.k_gas)
    fractions: dict = {}               # pore fraction of each lattice (composite particles)
    target: list = []                  # estimated in the first call (while the rays trace)
    offsets = {}

    from optiporous.geometry.cells import max_spacing

    def composite(sh, h):
        from optiporous.geometry.cells import cell_fractions

        frac, normal, _ = cell_fractions(pores, sh, h, solver.subsamples,
                                         normals=rule == "laminate")
        fractions[tuple(sh)] = float(frac.mean())
        phi = frac if pores_are_solid else 1.0 - frac
        return phi >= 0.5, composite_conductivity(phi, normal, solver.k_solid, solver.k_gas,
                                                  rule)

    def centre(sh, h):
        from optiporous.geometry.implicit import union_porosity

        if not target:
            target.append(union_porosity(pores, target_error=5e-4, rng=seed)[0])
        inside, offsets[tuple(sh)] = lat.matched_phase_grid(pores, sh, h, target[0])
        return inside if pores_are_solid else ~inside

    tri = None
    mesh_s = 0.0
    if solver.radiation.enabled:
        t0 = time.perf_counter()
        if mesh is None:
            from optiporous.geometry.mesh import build_mesh

            mesh = build_mesh(pores, edge_length=edge_length or RADIATION_EDGE * dx,
                              progress=progress, engine=mesh_engine)
        from optiporous.solver.radiation import surface_triangles

        v = np.asarray(mesh.vertices, dtype=np.float64)
        tri = (v, surface_triangles(v, np.asarray(mesh.faces), np.asarray(pores.box)))
        mesh_s = time.perf_counter() - t0
    phases = centre if rule == "centre" else composite
    res = solve_phases(phases, shape, dx, solver, mesh=tri, seed=seed, progress=progress,
                       rule=rule, order=order,
                       coarsest=np.inf if rule == "centre" else max_spacing(pores))
    res["mesh_s"] = mesh_s
    if target:
        res["pore_fraction"] = float(target[0])
        res["surface_offset"] = {"x".join(map(str, k)): v for k, v in offsets.items()}
    else:                              # the lattice's own fractions (sub-sampled)
        res["pore_fraction"] = fractions[tuple(shape)]
        res["solid_fraction"] = fractions[tuple(shape)] if pores_are_solid else \
            1.0 - fractions[tuple(shape)]
    return res


def solve_image(solid: np.ndarray, voxel_size: float, solver, *,
                progress: Callable[[str], None] | None = None) -> dict:
    """Effective conductivity of a boolean solid image (axes x, y, z; one particle per voxel).

    Radiation needs a surface mesh and is not computed for images (``k_radiation = 0``).
    """
    solid = np.asarray(solid, dtype=bool)
    if solid.ndim != 3:
        raise OptiporousError(f"the image must be 3-D, but got shape {solid.shape}")

    def solid_of(sh, h):
        # the coarse lattices of the extrapolation keep the solid fraction (volume-matched)
        return lat.coarsen_solid(solid, solid.shape[0] // sh[0])

    return solve_phases(solid_of, solid.shape, float(voxel_size), solver, progress=progress)

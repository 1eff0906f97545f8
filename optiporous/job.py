"""One job end to end: config → geometry → solver inputs → results → files.

Every way of running a job goes through :func:`run_job`: ``optiporous solve`` (with files),
the study runner and the optimizer (without files), and ``optiporous generate`` and the
optimizer's best design through its geometry half, :func:`write_geometry`.  The stages:

1. :func:`build_geometry`: the pores (generated at the target porosity, or read from
   ``geometry.pores_file``) and their metrics;
2. with files: ``pores.csv``, ``slices.png``, the mesh and ``mesh.png`` (``mesh.export``),
   ``metrics.json``;
3. the solver's inputs, built by the geometry: a :class:`~optiporous.geometry.sample.
   LatticeSample` and, for radiation, the exact pore surfaces, smooth or textured
   (:class:`~optiporous.geometry.sample.PoreSurfaces`: no mesh is built for the rays;
   :func:`radiation_surface`);
4. :func:`optiporous.solver.job.solve_pores` → a :class:`~optiporous.solver.job.Solution`
   (3 and 4 together: :func:`conductivity`, also for a PoreSet without a job config);
5. with files: ``temperature.png`` (one per heat-flow axis) and ``result.json``.

Results are :class:`JobResult` objects: the JSON-ready values of ``result.json`` apart from the
pores, the mesh and the temperature fields.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from optiporous.config.schema import JobConfig, SolverConfig
from optiporous.geometry.pores import PoreSet
from optiporous.geometry.sample import LatticeSample, PoreSurfaces
from optiporous.io import atomic_write_json
from optiporous.solver.job import Solution

__all__ = [
    "Geometry",
    "JobResult",
    "build_geometry",
    "conductivity",
    "radiation_surface",
    "run_job",
    "write_geometry",
]

Progress = Callable[[str], None]


@dataclass(frozen=True)
class Geometry:
    """The geometry stage's result.

    Attributes
    ----------
    pores : PoreSet
    metrics : dict
        JSON-ready metrics (``metrics.json``): porosity, its error, pore statistics, the
        calibration, ``generate_s`` and, where a mesh was built, ``mesh``.
    mesh : trimesh.Trimesh or None
        The sample mesh built with the files (``mesh.export``), else None.
    """

    pores: PoreSet
    metrics: dict[str, Any]
    mesh: Any = None


@dataclass(frozen=True)
class JobResult:
    """One finished job.

    Attributes
    ----------
    geometry : Geometry
    solution : Solution
        The solver's values and temperature fields.
    values : dict
        JSON-ready: what ``result.json`` holds (``k_eff_W_mK``, ``k_conduction_W_mK``,
        ``porosity``, ``n_pores``, the solver's values, ``geometry_s``, ``total_s``,
        ``config``).
    """

    geometry: Geometry
    solution: Solution
    values: dict[str, Any]


def _quiet(message: str) -> None:
    """A progress sink that drops the lines."""


def build_geometry(cfg: JobConfig, progress: Progress | None = None) -> Geometry:
    """The pores of a job config (generated and calibrated, or read) and their metrics."""
    from optiporous.geometry.implicit import union_porosity
    from optiporous.geometry.metrics import geometry_metrics
    from optiporous.geometry.pores_io import read_pores_file

    g = cfg.geometry
    t0 = time.perf_counter()
    if g.pores is None:  # geometry.pores_file (exactly one is given)
        pores = read_pores_file(g.pores_file, g.box)
        union, err, _ = union_porosity(pores, target_error=1e-3, rng=g.seed)
        por = union if pores.phase == "void" else 1.0 - union
        extra: dict[str, Any] = {"source": str(g.pores_file)}
    else:
        from optiporous.geometry.porosity import generate_pores

        cg = generate_pores(g, heat_axis=cfg.solver.direction[0], progress=progress)
        pores, por, err = cg.pores, cg.porosity, cg.porosity_error
        extra = {
            "packing_fraction": cg.packing_fraction,
            "target_porosity": g.pores.porosity,
            "calibration": [
                {"packing_fraction": a, "pore_union_fraction": b} for a, b in cg.iterations
            ],
            "seed": g.seed,
        }
    metrics = {**geometry_metrics(pores, por, err), **extra, "generate_s": time.perf_counter() - t0}
    return Geometry(pores, metrics)


def _spacing(box, resolution: float) -> float:
    """The solver's lattice spacing (m): the box edge over whole particles."""
    from optiporous.solver.lattice import lattice_shape

    return float(box[0]) / lattice_shape(box, resolution)[0]


def write_geometry(cfg: JobConfig, out: Path, progress: Progress | None = None) -> Geometry:
    """The geometry stage with its files in ``out``: pores.csv, slices.png, metrics.json and,
    where ``mesh.export`` is set, the mesh (+ mesh.png)."""
    from optiporous.geometry.pictures import plot_slices
    from optiporous.geometry.pores_io import write_pores_csv

    say = progress or _quiet
    geo = build_geometry(cfg, progress=say)
    pores, metrics = geo.pores, dict(geo.metrics)
    por, err = metrics["porosity"], metrics["porosity_error"]
    write_pores_csv(pores, out / "pores.csv")
    say(f"{pores.n:,} pores, porosity {por:.4f} +- {err:.4f}; drawing slices")
    heat = cfg.solver.direction[0]
    plot_slices(
        pores, out / "slices.png", title=f"porosity {por:.4f}, {pores.n:,} pores", heat_axis=heat
    )
    mesh = None
    if cfg.mesh.export is not None:
        from optiporous.geometry.mesh import build_mesh, export_mesh, mesh_metrics
        from optiporous.geometry.pictures import render_mesh

        t1 = time.perf_counter()
        engine = cfg.mesh.engine
        edge = cfg.mesh.edge_length or cfg.solver.resolution
        say(f"meshing ({engine}) with edge length {edge:.3g} m")
        mesh = build_mesh(pores, edge_length=edge, progress=say, engine=engine)
        metrics["mesh"] = {**mesh_metrics(mesh, pores), "mesh_s": time.perf_counter() - t1}
        target = Path(cfg.mesh.export)
        if not target.is_absolute():
            target = out / target
        export_mesh(mesh, target)
        metrics["mesh"]["path"] = str(target)
        render_mesh(mesh, out / "mesh.png", heat_axis=heat)
    atomic_write_json(out / "metrics.json", metrics)
    return Geometry(pores, metrics, mesh)


def radiation_surface(pores: PoreSet, solver: SolverConfig) -> PoreSurfaces | None:
    """The pore surfaces the rays are traced on (None without radiation): the pores' exact
    surfaces, smooth or textured (:class:`PoreSurfaces`; no mesh is built for the rays)."""
    if not solver.radiation.enabled:
        return None
    return PoreSurfaces.from_pores(pores)


def conductivity(
    pores: PoreSet,
    solver: SolverConfig,
    *,
    seed: int = 0,
    progress: Progress | None = None,
) -> Solution:
    """Effective conductivity of a PoreSet: its solver inputs (a :class:`LatticeSample` and,
    for radiation, :func:`radiation_surface`), then :func:`optiporous.solver.job.solve_pores`.

    Parameters
    ----------
    pores : PoreSet
    solver : SolverConfig
    seed : int
        Seed of the rays and of the sample's Monte-Carlo pore fraction.

    Returns
    -------
    Solution
        The solver's values plus ``mesh_s`` (the rays' surface) and ``solver_s`` (all).
    """
    from optiporous.solver.job import solve_pores
    from optiporous.solver.lattice import check_memory, lattice_shape

    shape = lattice_shape(pores.box, solver.resolution)
    check_memory(shape, float(pores.box[0]) / shape[0])  # before the phases are built
    t0 = time.perf_counter()
    surface = radiation_surface(pores, solver)
    mesh_s = time.perf_counter() - t0 if surface is not None else 0.0
    sol = solve_pores(
        LatticeSample(pores, int(seed)), solver, surface=surface, seed=int(seed), progress=progress
    )
    return Solution(
        {**sol.values, "mesh_s": mesh_s, "solver_s": time.perf_counter() - t0}, sol.fields
    )


def run_job(cfg: JobConfig, out: Path | None = None, progress: Progress | None = None) -> JobResult:
    """Run one job: geometry, solver inputs, solve; with ``out``, every file of the job.

    Parameters
    ----------
    cfg : JobConfig
    out : Path, optional
        Folder of the job's files (``optiporous solve``); None: no file is written (a study's
        job, whose store keeps the config, the log and the result).
    progress : callable(str), optional
        Receives the stages' progress lines.
    """
    from optiporous.config.job import job_config_to_dict

    t0 = time.perf_counter()
    _spacing(cfg.geometry.box, cfg.solver.resolution)  # a bad resolution fails first
    if out is None:
        geo = build_geometry(cfg, progress=progress)
    else:
        geo = write_geometry(cfg, out, progress)
    sol = conductivity(geo.pores, cfg.solver, seed=int(cfg.geometry.seed), progress=progress)
    m = geo.metrics
    values = {
        "k_eff_W_mK": sol["k_eff_W_mK"],
        "k_conduction_W_mK": sol["k_conduction_W_mK"],
        "porosity": m["porosity"],
        "n_pores": m["n_pores"],
        **sol.values,
        "geometry_s": m["generate_s"],
        "total_s": time.perf_counter() - t0,
        "config": job_config_to_dict(cfg),
    }
    if out is not None:
        _write_solution(sol, out)
        values["total_s"] = time.perf_counter() - t0
        atomic_write_json(out / "result.json", values)
    return JobResult(geo, sol, values)


def _write_solution(sol: Solution, out: Path) -> None:
    """temperature.png (or temperature_<axis>.png for several heat-flow axes)."""
    from optiporous.solver.pictures import plot_temperature

    for axis, field in sol.fields.items():
        name = "temperature.png" if len(sol.fields) == 1 else f"temperature_{axis}.png"
        k = sol["directions"][axis]["k_eff_W_mK"]
        plot_temperature(
            field, axis, out / name, title=f"k_eff = {k * 1e3:.2f} mW/m/K (heat flow along {axis})"
        )

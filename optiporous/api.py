"""The Python API: what the CLI does, as functions returning typed results.

``import optiporous`` stays light: these functions are loaded on first use
(``optiporous.solve`` etc., through the package's ``__getattr__``).

* :func:`load_job` -- a job config file (YAML) as a frozen :class:`~optiporous.config.JobConfig`;
* :func:`generate` -- the geometry of a job (pores, metrics; files with ``out``);
* :func:`solve` -- a whole job (geometry and k; files with ``out``, the fields for viewers
  among them);
* :func:`show` -- a stored study job rebuilt with all its files;
* :func:`run_study` -- a study file: every job not stored yet, the tables and plots;
* :func:`optimize_study` -- a study file's ``optimize`` block (nlopt), its best design (not
  ``optimize``: that name is the subpackage :mod:`optiporous.optimize`).

A job may be given as a path to a YAML file, a dict of the same keys (units as strings, e.g.
``"25 um"``) or a :class:`~optiporous.config.JobConfig`. Bad input raises
:class:`~optiporous.errors.OptiporousError` (:class:`~optiporous.errors.ConfigError` with every
problem of a file) with the message the CLI prints.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the imports are deferred to the calls
    from optiporous.config.schema import JobConfig
    from optiporous.job import Geometry, JobResult
    from optiporous.study.runner import RunReport

__all__ = [
    "OptimizeResult",
    "Shown",
    "generate",
    "load_job",
    "optimize_study",
    "run_study",
    "show",
    "solve",
]


def load_job(path: str | os.PathLike, *, solver: bool = True) -> JobConfig:
    """Read and check a job config file; ``solver=False`` for a geometry-only use (the solver
    lattice's rule is not checked, as for ``optiporous pack`` and ``generate``)."""
    from optiporous.config import load_job_config

    return load_job_config(path, solver=solver)


def _job(job: Any, *, solver: bool = True) -> JobConfig:
    from optiporous.config import job_config_from_dict
    from optiporous.config.schema import JobConfig

    if isinstance(job, JobConfig):
        return job
    if isinstance(job, dict):
        return job_config_from_dict(job)
    return load_job(job, solver=solver)


def generate(job: Any, out: str | os.PathLike | None = None, progress=None) -> Geometry:
    """The geometry of a job: pores packed, modified and calibrated to the porosity.

    Parameters
    ----------
    job : path, dict or JobConfig
    out : path, optional
        Folder for pores.csv, metrics.json, slices.png (and the mesh where ``mesh.export``
        is set), as ``optiporous generate``.
    progress : callable(str), optional
        Receives progress lines.

    Returns
    -------
    Geometry
        ``pores`` (a PoreSet: centres, semi-axes, rotations in SI), ``metrics`` (porosity and
        its error, pore statistics, the calibration), ``mesh``.
    """
    from optiporous.job import build_geometry, write_geometry

    cfg = _job(job, solver=False)
    if out is None:
        return build_geometry(cfg, progress)
    return write_geometry(cfg, Path(out), progress)


def solve(job: Any, out: str | os.PathLike | None = None, progress=None) -> JobResult:
    """A whole job: the geometry and its effective thermal conductivity.

    Returns
    -------
    JobResult
        ``values`` (what result.json holds: ``k_eff_W_mK`` and its ``k_eff_error_W_mK``,
        ``k_conduction_W_mK``, ``k_radiation_W_mK``, ``porosity``, ...), ``geometry`` and
        ``solution`` (with the temperature fields, K, per heat-flow axis).
    """
    from optiporous.job import run_job
    from optiporous.vtk import write_fields

    cfg = _job(job)
    if progress is not None:
        progress(solve_estimate(cfg))
    if out is None:
        return run_job(cfg, None, progress)
    result = run_job(cfg, Path(out), progress)
    write_fields(out, result.geometry.pores, result.solution, cfg.solver, cfg.geometry.seed)
    return result


#: Seconds per 10^6 lattice particles of the solve, without and with radiation (64 rays per
#: element), measured on the 2-core AMD EPYC of benchmarks/README.md: a rough guide.
SECONDS_PER_MILLION = (3.0, 35.0)


def solve_estimate(cfg: JobConfig) -> str:
    """One line: the particles, memory and time the solve of ``cfg`` will take (the memory
    guard refuses what cannot fit, before any work)."""
    from optiporous.solver.lattice import BYTES_PER_PARTICLE, lattice_shape

    shape = lattice_shape(cfg.geometry.box, cfg.solver.resolution)
    n = int(shape[0]) * int(shape[1]) * int(shape[2])
    rays = bool(cfg.solver.radiation.enabled)
    axes = len(cfg.solver.direction)
    seconds = axes * n / 1e6 * SECONDS_PER_MILLION[rays]
    return (
        f"about {n:,} particles ({shape[0]} x {shape[1]} x {shape[2]}), "
        f"~{n * BYTES_PER_PARTICLE / 2**20:,.0f} MiB, ~{seconds:,.0f} s for the solve on a "
        "2-core machine (more for the geometry of many pores)"
    )


@dataclass(frozen=True)
class Shown:
    """A stored study job rebuilt by :func:`show`.

    Attributes
    ----------
    result : JobResult
        The job computed again (deterministic: the same bytes as when it was stored, by the
        same code).
    stored : dict
        Its stored ``result.json``.
    same : bool
        Whether the recomputed k_eff equals the stored one exactly.
    out : Path
        The folder with its geometry, pictures and ``fields.vti``.
    """

    result: JobResult
    stored: dict
    same: bool
    out: Path


def show(
    results_dir: str | os.PathLike, job_id: str, out: str | os.PathLike | None = None, progress=None
) -> Shown:
    """Rebuild a stored job of a study (``RESULTS_DIR/jobs/JOB_ID``) with all its files:
    pores.csv, metrics.json, slices.png, temperature.png, result.json, the fields for viewers
    and, where the job exports a mesh, the mesh and mesh.png, in ``out`` (default ``RESULTS_DIR/jobs/JOB_ID/show``)."""
    from optiporous.config import job_config_from_dict
    from optiporous.errors import OptiporousError

    folder = Path(results_dir) / "jobs" / str(job_id)
    try:
        config = json.loads((folder / "config.json").read_text())
        stored = json.loads((folder / "result.json").read_text())
    except (OSError, ValueError) as exc:
        raise OptiporousError(
            f"{folder}: no stored job there ({exc}); give a study's output folder and a job_id "
            "of its results.csv"
        ) from None
    target = Path(out) if out is not None else folder / "show"
    result = solve(
        job_config_from_dict(config, source=str(folder / "config.json")), target, progress
    )
    same = result.values.get("k_eff_W_mK") == stored.get("k_eff_W_mK")
    return Shown(result, stored, same, target)


def run_study(path: str | os.PathLike, **options: Any) -> RunReport:
    """Run a study file as ``optiporous run`` (the same keyword options: ``executor``,
    ``workers``, ``scheduler``, ``force``, ``rerun_failed``, ``accept_stale``, ``stream``);
    the tables are in ``report.output``."""
    from optiporous.study.runner import run_study as run

    return run(path, **options)


@dataclass(frozen=True)
class OptimizeResult:
    """What :func:`optimize_study` found.

    Attributes
    ----------
    exit_code : int
        0, 1 after a failed evaluation, 130 after an interruption (as the CLI's).
    design : dict
        The best point: dotted job key -> value (SI).
    objective_mean, objective_std : float
        The objective at the best point (mean and standard deviation over the replicates).
    output : Path
        The output folder (best.json, evaluations.csv, convergence.png, best/).
    record : dict
        The whole best.json.
    """

    exit_code: int
    design: dict
    objective_mean: float | None
    objective_std: float | None
    output: Path
    record: dict


def optimize_study(path: str | os.PathLike, **options: Any) -> OptimizeResult:
    """Run a study file's ``optimize`` block as ``optiporous optimize`` (keyword options
    ``executor``, ``workers``, ``scheduler``, ``stream``); stored evaluations are replayed."""
    from optiporous.optimize.run import optimize_study as run
    from optiporous.optimize.run import parse_optimize
    from optiporous.study.schema import load_study

    code = run(path, **options)
    out = Path(load_study(path, optimize=parse_optimize).output)
    record = json.loads((out / "best.json").read_text())
    return OptimizeResult(
        exit_code=code,
        design=dict(record.get("design") or {}),
        objective_mean=record.get("objective_mean"),
        objective_std=record.get("objective_std"),
        output=out,
        record=record,
    )

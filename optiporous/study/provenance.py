"""Provenance of a study run (``study.json``): what ran, with which software, from which seeds."""

from __future__ import annotations

import datetime as _dt
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

from optiporous import __version__

__all__ = ["DEPENDENCIES", "dependency_versions", "git_commit", "provenance"]

#: Distributions whose versions are recorded (None where not installed).
DEPENDENCIES = (
    "numpy",
    "numba",
    "scipy",
    "nlopt",
    "trimesh",
    "manifold3d",
    "embreex",
    "pandas",
    "PyYAML",
    "pyamg",
    "matplotlib",
    "dask",
    "distributed",
)


def dependency_versions() -> dict[str, str | None]:
    """``{distribution: version or None}`` of :data:`DEPENDENCIES`."""
    out: dict[str, str | None] = {}
    for name in DEPENDENCIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_commit(folder: str | Path | None = None) -> dict[str, Any] | None:
    """``{"commit": sha, "dirty": bool}`` of the git work tree holding ``folder`` (default:
    the optiporous package), or None where there is none (an installed wheel, no git)."""
    folder = Path(folder) if folder is not None else Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=folder, capture_output=True, text=True, timeout=5
        )
        if head.returncode != 0:
            return None
        status = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=folder,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return {
        "commit": head.stdout.strip(),
        "dirty": bool(status.stdout.strip()) if status.returncode == 0 else None,
    }


def provenance(study, *, command: list[str], executor: str) -> dict[str, Any]:
    """The ``study.json`` record of a run (without its final counts).

    Parameters
    ----------
    study
        The loaded :class:`~optiporous.study.schema.Study`.
    command
        The command line.
    executor
        Description of the executor.
    """
    from optiporous.study.jobs import RESULT_SCHEMA, replicate_seeds

    solver = study.base_config.solver
    keys = set(study.keys)
    git = git_commit()
    return {
        "study": study.name,
        "study_file": str(Path(study.source).resolve()),
        "study_hash": study.hash,
        "optiporous_version": __version__,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "dependencies": dependency_versions(),
        "git_commit": git["commit"] if git else None,
        "git_dirty": git["dirty"] if git else None,
        "command": command,
        "executor": executor,
        "root_seed": study.seed,
        "replicates": study.replicates,
        "replicate_seeds": replicate_seeds(study.seed, study.replicates),
        "design_keys": list(study.keys),
        "n_design_points": study.jobs.n_points,
        "n_jobs": len(study.jobs),
        "result_schema": RESULT_SCHEMA,
        "k_gas_W_mK": None if "solver.k_gas" in keys else solver.k_gas,
        "k_solid_W_mK": None if "solver.k_solid" in keys else solver.k_solid,
        "started": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }

"""The job configuration: its spec, and loading from YAML files or plain dicts.

``load_job_config("job.yaml")`` and ``job_config_from_dict({...})`` return a
:class:`~optiporous.config.schema.JobConfig` or raise one
:class:`~optiporous.errors.ConfigError` listing every problem.  :data:`JOB` (a
:class:`~optiporous.config.load.Section`) is public so that the study loader can parse a
study's ``base`` with ``ctx.section(("base",), data, JOB)``.  The sections of ``geometry``
are in :mod:`.geometry`, those of its size distributions in :mod:`.psd`; the solver's and the
mesh's are here.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

from optiporous.config import schema as s
from optiporous.config.fields import (
    boolean,
    choice,
    integer,
    one_of_names,
    quantity,
    section,
)
from optiporous.config.geometry import (
    GEOMETRY,
    ORIENTATION,
    PACKING,
    PORES,
    SHAPE,
    TEXTURE,
    check_packing,
)
from optiporous.config.lattice import lattice_rule
from optiporous.config.load import (
    FAILED,
    Check,
    Context,
    Field,
    Invalid,
    KeyPath,
    Section,
    Value,
    accepts,
    check_with,
    read_yaml,
)
from optiporous.config.properties import conductivity_of_temperature, covers_mean_temperature
from optiporous.config.psd import SIZE_DISTRIBUTIONS

__all__ = [
    "GEOMETRY",
    "JOB",
    "MESH",
    "PACKING",
    "PORES",
    "RADIATION",
    "SOLVER",
    "TEXTURE",
    "check_packing",
    "job_config_from_dict",
    "job_config_to_dict",
    "load_job_config",
    "parse_job",
]


# ---------------------------------------------------------------- solver, mesh, job
@accepts(Value("axis or list of axes", choices=s.AXES, allowed="distinct axes, e.g. [x, y, z]"))
def _direction(ctx: Context, path: KeyPath, value: Any) -> Any:
    rule = "expected x, y, z or a list of distinct axes such as [x, y, z]"
    if isinstance(value, str):
        if value not in s.AXES:
            raise Invalid(rule)
        return (value,)
    if not isinstance(value, list) or not value:
        raise Invalid(rule)
    out, seen = [], set()
    for i, axis in enumerate(value):
        if axis not in s.AXES:
            ctx.problem((*path, i), "must be one of x, y, z", axis)
        elif axis in seen:
            ctx.problem((*path, i), "repeats an axis (axes must be distinct)", axis)
        else:
            seen.add(axis)
        out.append(axis)
    return tuple(out) if len(seen) == len(out) else FAILED


def _temperatures(v: dict[str, Any], given: Mapping[str, Any]) -> Iterator[tuple[str, str]]:
    if not v["T_hot"] > v["T_cold"]:
        if "T_hot" in given:
            yield "T_hot", f"must satisfy T_hot > T_cold (T_cold = {v['T_cold']:g} K)"
        else:
            yield "T_cold", f"must satisfy T_cold < T_hot (T_hot = {v['T_hot']:g} K)"


def _laminate_stencil(v: dict[str, Any], given: Mapping[str, Any]) -> Iterator[tuple[str, str]]:
    # the laminate's pair form is its tensor only on the 6 face neighbours (h/dx < 1/sqrt(2))
    if v["particles"] == "laminate" and not v["smoothing_length"] < 1.0 / math.sqrt(2.0):
        yield (
            "particles",
            (
                "laminate particles need the 6-neighbour stencil "
                f"(smoothing_length < 0.707, got {v['smoothing_length']:g}); use "
                "particles: arithmetic or the default smoothing_length 0.6"
            ),
        )


RADIATION = Section(
    s.RadiationConfig,
    (
        Field(
            "enabled",
            boolean(),
            doc="Add radiative exchange across the pores to the conduction.",
        ),
        Field(
            "emissivity",
            quantity("dimensionless", gt=0.0, le=1.0),
            doc="Hemispherical emissivity eps of the pore walls (gray, diffuse).",
        ),
        Field(
            "model",
            choice("paper", "gray"),
            doc="`paper`: a ray is absorbed at its first hit (conductance 4 eps sigma T^3 A "
            "F); `gray`: absorbed with probability eps, else reflected diffusely.",
        ),
        Field(
            "rays_per_element",
            integer(ge=1),
            doc="Cosine-distributed rays per surface element: per (2 dx)^2 of the exact pore "
            "surfaces (smooth or textured), or per pore surface in a 2x2x2 block of lattice "
            "cells on an image's mesh. More rays, less noise in k_radiation (0.17 % at 64, "
            "0.7 % at 16 on the paper's foam).",
        ),
    ),
    doc="Ray-traced radiation between the pore surfaces, added as conductances between the "
    "solid particles at the mean plate temperature.",
)

SOLVER = Section(
    s.SolverConfig,
    (
        Field(
            "direction",
            _direction,
            doc="Heat-flow axis, or several for the diagonal of the conductivity tensor "
            "(k_eff is then the mean over them).",
        ),
        Field(
            "resolution",
            quantity("length", gt=0.0),
            doc="Spacing dx of the cubic particle lattice; every box edge must be a whole "
            "number of spacings.",
        ),
        Field(
            "k_solid",
            conductivity_of_temperature(gt=0.0),
            doc="Thermal conductivity of the solid phase, or its curve in temperature "
            "(evaluated at the mean plate temperature).",
        ),
        Field(
            "k_gas",
            conductivity_of_temperature(ge=0.0),
            doc="Thermal conductivity of the gas in the pores (0: conduction through the "
            "solid only), `air` (U.S. Standard Atmosphere 1976, 100-1200 K) or a curve in "
            "temperature, evaluated at the mean plate temperature: at 1000 K air conducts "
            "67.6 mW/m/K, not its room-temperature 26.2.",
        ),
        Field(
            "T_hot",
            quantity("temperature", gt=0.0),
            doc="Temperature of the hot plate at coordinate 0 of the heat-flow axis.",
        ),
        Field(
            "T_cold",
            quantity("temperature", gt=0.0),
            doc="Temperature of the cold plate at the far face (the side faces are adiabatic).",
        ),
        Field("radiation", section(RADIATION), doc="Radiation inside the pores."),
        Field(
            "extrapolation",
            choice("richardson", "none"),
            doc="`richardson`: also solve at 2 dx, report k(dx) + (k(dx) - k(2 dx))/(2^p - 1) "
            "(p the particles' order) and the correction as k_eff_error; `none`: k(dx).",
        ),
        Field(
            "particles",
            choice("auto", "arithmetic", "laminate", "centre"),
            doc="Particles cut by a pore surface: solid-fraction mix (`arithmetic`), "
            "tensor of fraction and normal (`laminate`), phase of the centre (`centre`); "
            "`auto`: arithmetic for foams, centre for packed beds.",
        ),
        Field(
            "subsamples",
            integer(ge=1, le=32),
            doc="Sub-grid points per axis that give a cut particle its solid fraction "
            "(n^3 per particle).",
        ),
        Field(
            "method",
            choice("amg", "explicit"),
            doc="`amg`: steady state by multigrid-preconditioned CG; `explicit`: time "
            "stepping of the same operator (a slow reference).",
        ),
        Field(
            "tolerance",
            quantity("dimensionless", gt=0.0, lt=1.0),
            doc="Relative residual of the linear solve (tightened while the heat flows "
            "through the two plates still disagree).",
        ),
        Field(
            "smoothing_length",
            quantity("dimensionless", gt=0.5, le=2.0),
            doc="SPH smoothing length over the spacing, h/dx: 0.6 reaches the 6 face "
            "neighbours, 0.85 also the 12 edge neighbours.",
        ),
    ),
    checks=(
        Check(("T_hot", "T_cold"), _temperatures, doc="`T_hot` > `T_cold`."),
        Check(
            ("k_gas", "k_solid", "T_hot", "T_cold"),
            covers_mean_temperature,
            doc="A conductivity curve is defined at the mean plate temperature.",
        ),
        Check(
            ("particles", "smoothing_length"),
            _laminate_stencil,
            doc="`particles: laminate` needs `smoothing_length` < 0.707 (the 6-neighbour stencil).",
        ),
    ),
    doc="The effective thermal conductivity between two plates: SPH conduction on a cubic "
    "particle lattice, steady state solved directly, plus ray-traced radiation.",
)


@accepts(Value("path", allowed=f"ending in {one_of_names(s.EXPORT_SUFFIXES)}"))
def _export(ctx: Context, path: KeyPath, value: Any) -> str:
    if not isinstance(value, str) or Path(value).suffix.lower() not in s.EXPORT_SUFFIXES:
        raise Invalid(f"expected a file path ending in {one_of_names(s.EXPORT_SUFFIXES)}")
    return value


MESH = Section(
    s.MeshConfig,
    (
        Field(
            "export",
            _export,
            nullable=True,
            doc="Watertight mesh of the material to write (coordinates in mm), relative to "
            "the output folder `--out`; `null`: none.",
        ),
        Field(
            "edge_length",
            quantity("length", gt=0.0),
            nullable=True,
            doc="Target triangle edge (the contour grid spacing); `null`: `solver.resolution`.",
        ),
        Field(
            "engine",
            choice(*s.MESH_ENGINES),
            doc="`contour`: marching cubes of the implicit pore field, volume calibrated; "
            "`boolean`: exact pore surfaces by mesh booleans (manifold3d).",
        ),
    ),
    doc="Optional export of the sample as a surface mesh (`generate`, `solve`; a study's "
    "jobs write no mesh).",
)


def _lattice(v: dict[str, Any], given: Mapping[str, Any]) -> Iterator[tuple[Any, str]]:
    """The particle lattice must fit the box (:func:`optiporous.config.lattice.lattice_rule`)."""
    problem = lattice_rule(v["geometry"].box, v["solver"].resolution)
    if problem is not None:
        yield ("solver", "resolution"), problem


#: The whole job configuration.
JOB = Section(
    s.JobConfig,
    (
        Field("geometry", section(GEOMETRY), required=True, doc="The sample and its pores."),
        Field("solver", section(SOLVER), doc="The conductivity solver (`solve`, studies)."),
        Field("mesh", section(MESH), doc="Mesh export."),
    ),
    checks=(
        Check(
            ("geometry", "solver"),
            _lattice,
            doc="`solver.resolution` < the smallest edge of `geometry.box`, and every edge a "
            "whole number of spacings (not checked by `pack` and `generate`).",
        ),
    ),
    doc="One job: what `optiporous pack|generate|solve CONFIG.yaml` read (`pack` reads "
    "`geometry` only, `generate` `geometry` and `mesh`), and a study's `base`.",
)
#: The job config of a command that only packs or generates (``optiporous pack|generate``): the
#: same keys, without the rules between the geometry and the solver's lattice (a JobConfig
#: built in Python is checked by :data:`JOB`'s rules).
GEOMETRY_JOB = Section(s.JobConfig, JOB.fields)


def _object_rules(spec: Section) -> Callable[[Any], None]:
    """The rules of ``spec`` for an object of its class built in Python: ``ValueError`` with
    every problem (``<Class>: <key>: <rule>, but got <value>``)."""

    def check(obj: Any) -> None:
        ctx = Context(type(obj).__name__)
        ctx.section((), _plain(obj), spec)
        if ctx.problems:
            raise ValueError("; ".join(ctx.problems))

    return check


for _spec in (
    *SIZE_DISTRIBUTIONS.values(),
    ORIENTATION,
    SHAPE,
    TEXTURE,
    PORES,
    PACKING,
    GEOMETRY,
    RADIATION,
    SOLVER,
    MESH,
    JOB,
):
    check_with(_spec.cls, _object_rules(_spec))


# ---------------------------------------------------------------- public API
@accepts(Value("mapping", allowed="a job config (the keys of the job config above)"))
def parse_job(ctx: Context, path: KeyPath, data: Any) -> Any:
    """Parse ``data`` at ``path`` as a job config into ``ctx`` (JobConfig or FAILED)."""
    return ctx.section(path, data, JOB)


def load_job_config(path: str | Path, *, solver: bool = True) -> s.JobConfig:
    """Read and validate a job configuration file.

    Parameters
    ----------
    path
        YAML file; relative paths inside it (``pores_file``) are resolved against its folder.
        A ``.json`` file is read as a stored canonical config (a study job's
        ``config.json``): its numbers are SI, angles in radians, with no unit needed.
    solver
        Check the rules between the geometry and the solver's lattice; False for a command
        that does not solve (``optiporous pack``).

    Returns
    -------
    JobConfig
        The configuration in SI units.

    Raises
    ------
    ConfigError
        With every problem found, each as ``<file>:<line>: <key.path>: <rule>, but got <value>``.
    """
    doc = read_yaml(path)
    ctx = Context.for_document(doc)
    ctx.written = Path(path).suffix.lower() != ".json"  # the store writes SI JSON
    if doc.data is None and doc.problems:  # unreadable or not YAML: nothing to validate
        ctx.raise_if_problems()
    cfg = ctx.section((), doc.data, JOB if solver else GEOMETRY_JOB)
    ctx.raise_if_problems()
    return cfg


def job_config_from_dict(
    data: dict[str, Any], source: str = "<dict>", *, base_dir: str | Path | None = None
) -> s.JobConfig:
    """Validate a job configuration given as plain data (as YAML would parse it).

    Parameters
    ----------
    data
        Mapping with keys ``geometry``, ``solver``, ``mesh``; quantities may be SI numbers
        or strings with units.
    source
        Name used in problem messages (they carry no line numbers).
    base_dir
        Folder for relative ``pores_file`` paths (default: the working directory).

    Returns
    -------
    JobConfig

    Raises
    ------
    ConfigError
        With every problem found, each as ``<source>: <key.path>: <rule>, but got <value>``.
    """
    ctx = Context(source, base_dir=Path(base_dir) if base_dir is not None else None)
    cfg = parse_job(ctx, (), data)
    ctx.raise_if_problems()
    return cfg


def _plain(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out: dict[str, Any] = {"kind": obj.kind} if hasattr(type(obj), "kind") else {}
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if (
                isinstance(obj, s.GeometryConfig)
                and f.name in ("pores", "pores_file")
                and value is None
            ):
                continue
            out[f.name] = _plain(value)
        return out
    if isinstance(obj, (tuple, list)):
        return [_plain(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    return obj


def job_config_to_dict(cfg: s.JobConfig) -> dict[str, Any]:
    """Canonical plain form of ``cfg``: SI numbers, lists, strings and ``None`` only.

    ``job_config_from_dict(job_config_to_dict(cfg)) == cfg``.
    """
    return _plain(cfg)

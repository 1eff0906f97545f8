"""The job configuration: its spec, and loading from YAML files or plain dicts.

``load_job_config("job.yaml")`` and ``job_config_from_dict({...})`` return a
:class:`~optiporous.config.schema.JobConfig` or raise one
:class:`~optiporous.errors.ConfigError` listing every problem.  :data:`JOB` (a
:class:`~optiporous.config.load.Section`) is public so that the study loader can parse a
study's ``base`` with ``ctx.section(("base",), data, JOB)``.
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
    existing_file,
    integer,
    one_of_names,
    quantity,
    section,
    sequence,
    tagged,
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
    check_with,
    read_yaml,
)
from optiporous.config.psd import SIZE_DISTRIBUTIONS
from optiporous.errors import OptiporousError

__all__ = [
    "JOB",
    "check_packing",
    "job_config_from_dict",
    "job_config_to_dict",
    "load_job_config",
    "parse_job",
]


# ---------------------------------------------------------------- pores, packing, geometry
ORIENTATION = Section(
    s.OrientationConfig,
    (
        Field("polar", quantity("angle", ge=0.0, le=math.pi), required=True),
        Field("azimuth", quantity("angle")),
    ),
)


def _orientation(ctx: Context, path: KeyPath, value: Any) -> Any:
    if isinstance(value, dict):
        return ctx.section(path, value, ORIENTATION)
    if value != "random":
        raise Invalid("expected 'random' or a mapping {polar: <angle>, azimuth: <angle>}")
    return "random"


TEXTURE = Section(
    s.TextureConfig,
    (
        Field("amplitude", quantity("dimensionless", ge=0.0, lt=1.0), required=True),
        Field("correlation", quantity("dimensionless", gt=0.0), required=True),
    ),
)

PORES = Section(
    s.PoresConfig,
    (
        Field("size_distribution", tagged(SIZE_DISTRIBUTIONS), required=True),
        Field("porosity", quantity("dimensionless", gt=0.0, lt=1.0), required=True),
        Field("expansion", quantity("dimensionless", ge=1.0)),
        Field("asphericity", quantity("dimensionless", ge=1.0)),
        Field("orientation", _orientation),
        Field("texture", section(TEXTURE), nullable=True),
        Field("phase", choice("void", "solid")),
    ),
)

PACKING = Section(
    s.PackingConfig,
    (
        Field("equilibration_collisions", integer(ge=0)),
        Field("growth_rate", quantity("dimensionless", gt=0.0, le=1.0)),
        Field("n_spheres", integer(ge=2), nullable=True),
    ),
)


def check_packing(values: Mapping[str, Any], source: str = "pack()") -> None:
    """Check packing settings given in Python against the rules of :data:`PACKING`.

    The rules of ``geometry.packing`` are stated once, in :data:`PACKING`; the packing API
    (:class:`optiporous.packing.pack.PackingSettings`) checks its arguments with them.

    Parameters
    ----------
    values
        Some of the keys of :data:`PACKING` (``equilibration_collisions``, ``growth_rate``,
        ``n_spheres``) with their values, in SI.
    source
        What the values came from, at the head of each problem.

    Raises
    ------
    OptiporousError
        One line per value that breaks its rule, as ``<source>: <key>: <rule>, but got <value>``.
    """
    ctx = Context(source)
    for name, value in values.items():
        f = PACKING.by_name[name]
        if not (value is None and f.nullable):
            ctx.run(f.parse, (name,), value)
    if ctx.problems:
        raise OptiporousError("\n".join(ctx.problems))


GEOMETRY = Section(
    s.GeometryConfig,
    (
        Field(
            "box",
            sequence(
                quantity("length", gt=0.0, rule="must be a positive length"),
                length=3,
                what="lengths (x, y, z) such as [2 mm, 2 mm, 2 mm]",
            ),
            required=True,
        ),
        Field("seed", integer(ge=0)),
        Field("pores", section(PORES), nullable=True),
        Field("pores_file", existing_file(), nullable=True),
        Field("packing", section(PACKING)),
        Field("scale", quantity("dimensionless", gt=0.0)),
    ),
    exactly_one=(("pores", "pores_file"),),
)


# ---------------------------------------------------------------- solver, mesh, job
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
        Field("enabled", boolean()),
        Field("emissivity", quantity("dimensionless", gt=0.0, le=1.0)),
        Field("model", choice("paper", "gray")),
        Field("rays_per_element", integer(ge=1)),
    ),
)

SOLVER = Section(
    s.SolverConfig,
    (
        Field("direction", _direction),
        Field("resolution", quantity("length", gt=0.0)),
        Field("k_solid", quantity("conductivity", gt=0.0)),
        Field("k_gas", quantity("conductivity", ge=0.0)),
        Field("T_hot", quantity("temperature", gt=0.0)),
        Field("T_cold", quantity("temperature", gt=0.0)),
        Field("radiation", section(RADIATION)),
        Field("extrapolation", choice("richardson", "none")),
        Field("particles", choice("auto", "arithmetic", "laminate", "centre")),
        Field("subsamples", integer(ge=1, le=32)),
        Field("method", choice("amg", "explicit")),
        Field("tolerance", quantity("dimensionless", gt=0.0, lt=1.0)),
        Field("smoothing_length", quantity("dimensionless", gt=0.5, le=2.0)),
    ),
    checks=(
        Check(("T_hot", "T_cold"), _temperatures),
        Check(("particles", "smoothing_length"), _laminate_stencil),
    ),
)


def _export(ctx: Context, path: KeyPath, value: Any) -> str:
    if not isinstance(value, str) or Path(value).suffix.lower() not in s.EXPORT_SUFFIXES:
        raise Invalid(f"expected a file path ending in {one_of_names(s.EXPORT_SUFFIXES)}")
    return value


MESH = Section(
    s.MeshConfig,
    (
        Field("export", _export, nullable=True),
        Field("edge_length", quantity("length", gt=0.0), nullable=True),
        Field("engine", choice(*s.MESH_ENGINES)),
    ),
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
        Field("geometry", section(GEOMETRY), required=True),
        Field("solver", section(SOLVER)),
        Field("mesh", section(MESH)),
    ),
    checks=(Check(("geometry", "solver"), _lattice),),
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
def parse_job(ctx: Context, path: KeyPath, data: Any) -> Any:
    """Parse ``data`` at ``path`` as a job config into ``ctx`` (JobConfig or FAILED)."""
    return ctx.section(path, data, JOB)


def load_job_config(path: str | Path, *, solver: bool = True) -> s.JobConfig:
    """Read and validate a job configuration file.

    Parameters
    ----------
    path
        YAML file; relative paths inside it (``pores_file``) are resolved against its folder.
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

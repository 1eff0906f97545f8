"""The spec of ``geometry``: the sample's box and seed, the generated pores (orientation,
texture) and their packing, each rule stated once (the job spec :mod:`.job` nests
:data:`GEOMETRY`; the size distributions' sections are in :mod:`.psd`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from optiporous.config import schema as s
from optiporous.config.fields import (
    choice,
    existing_file,
    integer,
    quantity,
    section,
    sequence,
    tagged,
)
from optiporous.config.load import (
    Check,
    Context,
    Field,
    Invalid,
    KeyPath,
    Section,
    Value,
    accepts,
)
from optiporous.config.psd import SIZE_DISTRIBUTIONS
from optiporous.errors import OptiporousError

__all__ = ["GEOMETRY", "ORIENTATION", "PACKING", "PORES", "SHAPE", "TEXTURE", "check_packing"]


def _roll_needed(values: dict[str, Any], given: Mapping[str, Any]):
    if values.get("short_concentration") is not None and values.get("roll") is None:
        yield (
            "short_concentration",
            "needs `roll` (the short axes' mean direction); without it they roll uniformly "
            "at random",
        )


ORIENTATION = Section(
    s.OrientationConfig,
    (
        Field(
            "polar",
            quantity("angle", ge=0.0, le=math.pi),
            required=True,
            doc="Angle of every pore's long axis from the heat-flow axis (the first of "
            "`solver.direction`): 0 deg along the heat flow, 90 deg across it.",
        ),
        Field(
            "azimuth",
            quantity("angle", ge=-2.0 * math.pi, le=2.0 * math.pi),
            doc="Angle of the long axis about the heat-flow axis, from the next axis in "
            "cyclic order (x after z, y after x, z after y).",
        ),
        Field(
            "roll",
            quantity("angle", ge=-2.0 * math.pi, le=2.0 * math.pi),
            nullable=True,
            doc="Angle of the short axis about the long one: 0 deg in the plane of the long "
            "axis and the heat-flow axis (with polar 90 deg: along the heat flow), 90 deg "
            "across that plane (at polar 0 the plane at `azimuth`: roll and azimuth add); "
            "`null`: uniformly random per pore.",
        ),
        Field(
            "concentration",
            quantity("dimensionless", ge=0.0),
            nullable=True,
            doc="von Mises-Fisher concentration kappa of the long axes about their mean "
            "direction: 0 uniformly random, mean cosine coth(kappa) - 1/kappa; `null`: all "
            "aligned. With `roll` the short axes still follow it unless `short_concentration` "
            "spreads them too.",
        ),
        Field(
            "short_concentration",
            quantity("dimensionless", ge=0.0),
            nullable=True,
            doc="The same for the short axes about their mean direction (set by `roll`), each "
            "then projected normal to its pore's long axis; `null`: at `roll`.",
        ),
    ),
    checks=(
        Check(
            ("roll", "short_concentration"),
            _roll_needed,
            doc="`short_concentration` needs `roll`.",
        ),
    ),
    doc="All pores in one frame: the long axis at `polar` from the heat-flow axis, "
    "`azimuth` about it, the short axis at `roll` about the long one; spread about that "
    "frame by von Mises-Fisher concentrations.",
)

SHAPE = Section(
    s.ShapeConfig,
    (
        Field(
            "elongation",
            quantity("dimensionless", ge=1.0),
            doc="a/b, the long semi-axis over the middle one (a >= b >= c); 1: oblate or "
            "spherical.",
        ),
        Field(
            "flattening",
            quantity("dimensionless", ge=1.0),
            doc="b/c, the middle semi-axis over the short one; 1: prolate or spherical.",
        ),
    ),
    doc="Triaxial pores with semi-axes a >= b >= c, the volume of the equivalent sphere of "
    "radius r kept: b = r (flattening / elongation)^(1/3), a = elongation b, c = b / "
    "flattening. `asphericity: s` is the shape {elongation: s, flattening: s}.",
)


def _one_shape(values: dict[str, Any], given: Mapping[str, Any]):
    if values.get("shape") is not None and values.get("asphericity", 1.0) != 1.0:
        yield (
            "asphericity",
            "cannot be given together with shape (asphericity s is the shape "
            "{elongation: s, flattening: s}; give one of them)",
        )


@accepts(Value("`random` or a mapping", choices=("random",), section=ORIENTATION))
def _orientation(ctx: Context, path: KeyPath, value: Any) -> Any:
    if isinstance(value, dict):
        return ctx.section(path, value, ORIENTATION)
    if value != "random":
        raise Invalid("expected 'random' or a mapping {polar: <angle>, azimuth: <angle>}")
    return "random"


TEXTURE = Section(
    s.TextureConfig,
    (
        Field(
            "amplitude",
            quantity(
                "dimensionless",
                ge=0.0,
                lt=1.0 / 3.0,
                rule="0 <= amplitude < 1/3 must hold (the field is clipped to +-3, so the "
                "radius stays positive)",
            ),
            required=True,
            doc="Roughness A relative to the pore radius: r(u) = r0(u) (1 + A n(u)), n a "
            "unit-variance random field clipped to +-3.",
        ),
        Field(
            "correlation",
            quantity("dimensionless", gt=0.0),
            required=True,
            doc="Correlation length of the roughness field, relative to the radius (a chord "
            "on the unit sphere): smaller is finer-grained, larger smoother.",
        ),
    ),
    doc="Rough pore surfaces: a smooth random field on each pore's sphere of directions "
    "modulates its radius (a random shift of the field per pore).",
)

PORES = Section(
    s.PoresConfig,
    (
        Field(
            "size_distribution",
            tagged(SIZE_DISTRIBUTIONS),
            required=True,
            doc="Distribution of the final pore diameters (equivalent spheres, after expansion).",
        ),
        Field(
            "porosity",
            quantity("dimensionless", gt=0.0, lt=1.0),
            required=True,
            doc="Target void fraction of the sample, met by calibrating the packing fraction "
            "(`optiporous pack` takes it as the packing fraction).",
        ),
        Field(
            "expansion",
            quantity("dimensionless", ge=1.0),
            doc="Radius factor e applied after packing: the packing holds diameters d/e, so "
            "e > 1 makes overlapping pores (open cells).",
        ),
        Field(
            "asphericity",
            quantity("dimensionless", ge=1.0),
            doc="Ellipsoid factor s: semi-axes (r s, r, r/s), the volume of the sphere of "
            "radius r kept; 1 is spherical (shorthand of `shape`).",
        ),
        Field(
            "shape",
            section(SHAPE),
            nullable=True,
            doc="Aspect ratios of triaxial pores (instead of `asphericity`); `null`: from "
            "`asphericity`.",
        ),
        Field(
            "orientation",
            _orientation,
            doc="`random` (uniformly random rotations) or the frame of the pores (`polar`, "
            "`azimuth`, `roll`) with an optional spread about it.",
        ),
        Field(
            "texture",
            section(TEXTURE),
            nullable=True,
            doc="Surface roughness of the pores; `null`: smooth.",
        ),
        Field(
            "phase",
            choice("void", "solid"),
            doc="`void`: the pores are gas in solid (a foam); `solid`: the spheres are the "
            "material and the gaps gas (a packed bed).",
        ),
    ),
    checks=(
        Check(
            ("asphericity", "shape"),
            _one_shape,
            doc="`asphericity` other than 1 and `shape` are not both given.",
        ),
    ),
    doc="Generated pores: packed, then expanded, made ellipsoidal, oriented and textured, at "
    "a fixed porosity.",
)

PACKING = Section(
    s.PackingConfig,
    (
        Field(
            "equilibration_collisions",
            integer(ge=0),
            doc="Elastic collisions per sphere at a dilute packing fraction before the "
            "compression starts (the paper: 50).",
        ),
        Field(
            "growth_rate",
            quantity("dimensionless", gt=0.0, le=1.0),
            doc="Lubachevsky-Stillinger growth rate: a sphere of the mean diameter grows at "
            "this times the thermal speed; smaller is slower and nearer equilibrium.",
        ),
        Field(
            "n_spheres",
            integer(ge=2),
            nullable=True,
            doc="Number of spheres; `null`: round(phi V_box / E[v]) from the size "
            "distribution's mean volume.",
        ),
    ),
    doc="The event-driven Lubachevsky-Stillinger compression that packs the pores.",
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
            doc="Edges of the sample, which is also the periodic cell the pores are packed in.",
        ),
        Field(
            "seed",
            integer(ge=0),
            doc="Seed of the packing, the pore rotations and the texture: the same seed "
            "gives the same geometry, bit for bit.",
        ),
        Field(
            "pores",
            section(PORES),
            nullable=True,
            doc="Pores to generate (size distribution, porosity, modifications).",
        ),
        Field(
            "pores_file",
            existing_file(),
            nullable=True,
            doc="A pores.csv (the columns `generate` writes; the quaternion optional) used "
            "instead of `pores`; relative to the folder of the file it is written in.",
        ),
        Field("packing", section(PACKING), doc="Settings of the packing of generated pores."),
        Field(
            "scale",
            quantity("dimensionless", gt=0.0),
            doc="The periodic cell and its pores scaled by this factor before the sample "
            "[0, box) is cropped: pores this much larger at the same porosity.",
        ),
    ),
    exactly_one=(("pores", "pores_file"),),
    doc="The sample: a periodic box of pores, generated (`pores`) or read (`pores_file`).",
)

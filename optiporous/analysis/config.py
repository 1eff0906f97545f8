"""The image configuration (what ``optiporous analyze|replicate`` read).

``load_image_config("scan.yaml")`` returns an :class:`ImageConfig` or raises one
:class:`~optiporous.errors.ConfigError` listing every problem, each as
``<file>:<line>: <dotted.key>: <rule>, but got <value>`` (the strict loader of
:mod:`optiporous.config.load`: unknown keys, duplicate keys, wrong types and out-of-range values
are all reported at once).  Problems that only the image data can reveal (a raw file whose size
does not match ``shape`` and ``dtype``, a grey-level image without a threshold, an empty pore
phase) are raised later by :meth:`ImageConfig.error`, still located at the key's line.

Keys (see :mod:`optiporous.analysis` for the full description)::

    image:      {path, voxel_size, pore, threshold, shape, dtype, header_bytes, byte_order}
    spheres:    {coverage, min_gain, min_radius, max_spheres}      # sphere fitting
    statistics: {bins, border}                                      # PSD / overlap
    solver:     {...}     # the job solver section (optiporous.config.job.SOLVER)
    replicate:  {box, size_distribution, seed, expansion, max_generations,
                 overlap_tolerance, measure, packing}
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from optiporous.analysis.image_source import (  # noqa: F401 (public here too)
    DTYPES,
    IMAGE,
    IMAGE_SUFFIXES,
    PORE_VALUE,
    ImageSource,
    PoreValue,
)
from optiporous.analysis.replicate_config import (  # noqa: F401 (public here too)
    REPLICA_PACKING,
    REPLICATE,
    SIZE_DISTRIBUTION_CHOICES,
    ReplicateConfig,
)
from optiporous.config import schema as s
from optiporous.config.fields import choice, integer, quantity, section
from optiporous.config.job import SOLVER
from optiporous.config.lattice import whole_steps
from optiporous.config.load import (
    FAILED,
    Check,
    Context,
    Field,
    KeyPath,
    Section,
    read_yaml,
)
from optiporous.config.reference import ConfigKind
from optiporous.config.units import format_quantity
from optiporous.errors import ConfigError

__all__ = [
    "DTYPES",
    "IMAGE_REFERENCE",
    "IMAGE_SUFFIXES",
    "ImageConfig",
    "ImageSource",
    "PoreValue",
    "ReplicateConfig",
    "SphereFitConfig",
    "StatisticsConfig",
    "image_config_from_dict",
    "load_image_config",
]


# ---------------------------------------------------------------- dataclasses
@dataclass(frozen=True)
class SphereFitConfig:
    """Greedy sphere coverage of the pore space (:func:`optiporous.analysis.spheres.fit_spheres`).

    Attributes
    ----------
    coverage
        Stop once the accepted spheres cover this fraction of the pore voxels.
    min_gain
        Accept a sphere only if at least this fraction of its voxels is not yet covered.
    min_radius
        Smallest sphere radius (m); ``None``: 2 voxels.
    max_spheres
        Stop after this many spheres (``None``: no limit).
    """

    coverage: float = 0.95
    min_gain: float = 0.1
    min_radius: float | None = None
    max_spheres: int | None = None


@dataclass(frozen=True)
class StatisticsConfig:
    """Statistics of the fitted spheres.

    Attributes
    ----------
    bins
        Logarithmic diameter bins of the PSD and of the overlap versus diameter.
    border
        ``weighted``: only spheres inside the image, with Miles-Lantuéjoul edge-correction
        weights (pores cut by the image faces are seen too small); ``include``: all spheres.
    """

    bins: int = 20
    border: Literal["weighted", "include"] = "weighted"


@dataclass(frozen=True)
class ImageConfig:
    """A whole image configuration, in SI units.

    ``solver`` is ``None`` without a ``solver:`` block; with one, ``solver.resolution`` is the
    voxel size unless given (then a whole multiple of it: the image is coarsened by majority of
    ``n x n x n`` blocks).  ``replicate`` is ``None`` without a ``replicate:`` block
    (``optiporous replicate`` then uses the defaults).
    """

    image: ImageSource
    spheres: SphereFitConfig = field(default_factory=SphereFitConfig)
    statistics: StatisticsConfig = field(default_factory=StatisticsConfig)
    solver: s.SolverConfig | None = None
    replicate: ReplicateConfig | None = None
    source: str = field(default="<dict>", compare=False)
    lines: Mapping[KeyPath, int] = field(default_factory=dict, compare=False, repr=False)
    key_lines: Mapping[KeyPath, int] = field(default_factory=dict, compare=False, repr=False)

    def problem(self, path: KeyPath, rule: str, value: Any) -> ConfigError:
        """A :class:`ConfigError` located at ``path`` of this file (to ``raise``)."""
        ctx = Context(self.source, self.lines, self.key_lines)
        ctx.problem(path, rule, value)
        return ConfigError(ctx.problems)

    @property
    def min_radius(self) -> float:
        """Smallest fitted sphere radius (m): ``spheres.min_radius`` or 2 voxels."""
        r = self.spheres.min_radius
        return 2.0 * self.image.voxel_size if r is None else float(r)

    @property
    def coarsening(self) -> int:
        """Voxels per solver spacing along each axis (1 without a solver)."""
        if self.solver is None:
            return 1
        return max(1, int(round(self.solver.resolution / self.image.voxel_size)))


# ---------------------------------------------------------------- parsers
SPHERES = Section(
    SphereFitConfig,
    (
        Field(
            "coverage",
            quantity("dimensionless", gt=0.0, le=1.0),
            doc="Stop once the accepted spheres cover this fraction of the pore voxels.",
        ),
        Field(
            "min_gain",
            quantity("dimensionless", gt=0.0, le=1.0),
            doc="Accept a sphere only if at least this fraction of its voxels is not yet covered.",
        ),
        Field(
            "min_radius",
            quantity("length", gt=0.0),
            nullable=True,
            doc="Smallest sphere radius; `null`: 2 voxels.",
        ),
        Field(
            "max_spheres",
            integer(ge=1),
            nullable=True,
            doc="Stop after this many spheres; `null`: no limit.",
        ),
    ),
    doc="The greedy sphere coverage of the pore space (exact distance transform, its maxima).",
)

STATISTICS = Section(
    StatisticsConfig,
    (
        Field(
            "bins",
            integer(ge=1, le=200),
            doc="Logarithmic diameter bins of the PSD and of the overlap versus diameter.",
        ),
        Field(
            "border",
            choice("weighted", "include"),
            doc="`weighted`: spheres inside the image with Miles-Lantuejoul edge-correction "
            "weights; `include`: all spheres (those cut by the faces seen too small).",
        ),
    ),
    doc="Statistics of the fitted spheres.",
)


def _solver_lattice(v: dict[str, Any], given: Mapping[str, Any]) -> Iterator[tuple[Any, str]]:
    solver, image = v.get("solver"), v["image"]
    if (
        solver is None
        or solver is FAILED
        or not isinstance(given.get("solver"), Mapping)
        or "resolution" not in given["solver"]
    ):
        return
    vs = image.voxel_size
    n = whole_steps(solver.resolution, vs)
    if n is None:
        yield (
            ("solver", "resolution"),
            (
                f"must be a whole multiple of image.voxel_size = {format_quantity(vs, 'length')} "
                "(the image is solved with one particle per voxel, or per n x n x n block); omit "
                "it to use the voxel size"
            ),
        )
        return
    rep = v.get("replicate")
    if rep is not None and rep is not FAILED and rep.box is not None:
        for axis, edge in zip("xyz", rep.box):
            if whole_steps(edge, solver.resolution) is None:
                yield (
                    ("replicate", "box"),
                    (
                        f"every edge must be a whole number of solver.resolution = "
                        f"{format_quantity(solver.resolution, 'length')} steps, but box {axis} = "
                        f"{edge:g} m is {edge / solver.resolution:.4g} steps"
                    ),
                )
                return


def _top(**values: Any) -> dict[str, Any]:
    return values


TOP = Section(
    _top,
    (
        Field("image", section(IMAGE), required=True, doc="The image and its binarisation."),
        Field("spheres", section(SPHERES), doc="The sphere fit."),
        Field("statistics", section(STATISTICS), doc="The statistics."),
        Field(
            "solver",
            section(SOLVER),
            nullable=True,
            doc="The image's own conductivity (radiation traced on the contour of the smoothed "
            "image); `solver.resolution` defaults to `image.voxel_size`; absent or `null`: not "
            "computed.",
        ),
        Field(
            "replicate",
            section(REPLICATE),
            nullable=True,
            doc="The replica of `optiporous replicate`; absent or `null`: its defaults.",
        ),
    ),
    checks=(
        Check(
            ("image",),
            _solver_lattice,
            doc="`solver.resolution`, where given, is a whole multiple of `image.voxel_size` "
            "(n x n x n voxels per particle), and every edge of `replicate.box` a whole "
            "number of spacings.",
        ),
    ),
    doc="Read by `optiporous analyze|replicate IMAGE.yaml --out DIR`: a 3-D image, its "
    "sphere fit and statistics, optionally its conductivity and a replica.",
)

#: The image config in the config reference (:mod:`optiporous.config.reference`).
IMAGE_REFERENCE = ConfigKind("Image config", TOP)


def _build(ctx: Context, data: Any) -> ImageConfig | Any:
    values = ctx.section((), data, TOP)
    if values is FAILED:
        return FAILED
    solver = values.get("solver")
    if solver is not None and "resolution" not in (data.get("solver") or {}):
        solver = dataclasses.replace(solver, resolution=values["image"].voxel_size)
    return ImageConfig(
        image=values["image"],
        spheres=values.get("spheres") or SphereFitConfig(),
        statistics=values.get("statistics") or StatisticsConfig(),
        solver=solver,
        replicate=values.get("replicate"),
        source=ctx.source,
        lines=dict(ctx.lines),
        key_lines=dict(ctx.key_lines),
    )


def load_image_config(path: str | Path) -> ImageConfig:
    """Read and validate an image configuration file.

    Parameters
    ----------
    path
        YAML file; ``image.path`` is resolved against its folder.

    Returns
    -------
    ImageConfig

    Raises
    ------
    ConfigError
        With every problem, each as ``<file>:<line>: <key.path>: <rule>, but got <value>``.
    """
    doc = read_yaml(path)
    ctx = Context.for_document(doc)
    if doc.data is None and doc.problems:
        ctx.raise_if_problems()
    cfg = _build(ctx, doc.data)
    ctx.raise_if_problems()
    return cfg


def image_config_from_dict(
    data: dict[str, Any], source: str = "<dict>", *, base_dir: str | Path | None = None
) -> ImageConfig:
    """Validate an image configuration given as plain data (as YAML would parse it).

    Parameters
    ----------
    data
        Mapping with ``image`` and optionally ``spheres``, ``statistics``, ``solver``,
        ``replicate``.
    source
        Name used in problem messages (no line numbers).
    base_dir
        Folder for a relative ``image.path`` (default: the working directory).
    """
    ctx = Context(source, base_dir=Path(base_dir) if base_dir is not None else None)
    cfg = _build(ctx, data)
    ctx.raise_if_problems()
    return cfg

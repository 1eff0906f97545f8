"""Frozen dataclasses of the job configuration, in SI units.

Lengths are metres, temperatures kelvin, conductivities W/m/K and angles radians.  The rules
live in one place, the declarative spec of :mod:`optiporous.config.job`: it checks files and
dicts (every problem, with file, line and key), and objects built directly in Python through
``__post_init__`` (:func:`optiporous.config.load.checked`, ``ValueError`` with the same rule
text).  ``__post_init__`` here only normalises (tuples, paths, fractions summing to 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Literal

from optiporous.config.load import checked

__all__ = [
    "AXES",
    "BASES",
    "EXPORT_SUFFIXES",
    "ExponentialPSD",
    "GeometryConfig",
    "JobConfig",
    "LognormalPSD",
    "MeshConfig",
    "MonodispersePSD",
    "NormalPSD",
    "OrientationConfig",
    "PSD_KINDS",
    "PackingConfig",
    "PoresConfig",
    "RadiationConfig",
    "ShapeConfig",
    "SizeDistribution",
    "SolverConfig",
    "TablePSD",
    "TextureConfig",
]

AXES = ("x", "y", "z")
BASES = ("number", "volume")
EXPORT_SUFFIXES = (".stl", ".ply", ".obj", ".3mf")
#: Meshing engines (:mod:`optiporous.geometry.mesh`).
MESH_ENGINES = ("contour", "boolean")


# ---------------------------------------------------------------- pore size distributions
@dataclass(frozen=True)
class ExponentialPSD:
    """Exponential pore diameters, truncated to ``[min_diameter, max_diameter]`` (m)."""

    mean_diameter: float
    min_diameter: float
    max_diameter: float
    basis: Literal["number", "volume"] = "number"
    kind: ClassVar[str] = "exponential"

    def __post_init__(self) -> None:
        checked(self)


@dataclass(frozen=True)
class LognormalPSD:
    """Lognormal pore diameters: median (m), ``sigma`` of ``ln d``, optional truncation."""

    median_diameter: float
    sigma: float
    min_diameter: float | None = None
    max_diameter: float | None = None
    basis: Literal["number", "volume"] = "number"
    kind: ClassVar[str] = "lognormal"

    def __post_init__(self) -> None:
        checked(self)


@dataclass(frozen=True)
class NormalPSD:
    """Normal pore diameters: mean and standard deviation (m), optional truncation."""

    mean_diameter: float
    std_diameter: float
    min_diameter: float | None = None
    max_diameter: float | None = None
    basis: Literal["number", "volume"] = "number"
    kind: ClassVar[str] = "normal"

    def __post_init__(self) -> None:
        checked(self)


@dataclass(frozen=True)
class MonodispersePSD:
    """All pores of one diameter (m)."""

    diameter: float
    kind: ClassVar[str] = "monodisperse"

    def __post_init__(self) -> None:
        checked(self)


@dataclass(frozen=True)
class TablePSD:
    """Tabulated pore volume fraction per diameter (m); fractions are normalised to sum 1."""

    diameters: tuple[float, ...]
    volume_fractions: tuple[float, ...]
    kind: ClassVar[str] = "table"

    def __post_init__(self) -> None:
        checked(self)
        d = tuple(float(x) for x in self.diameters)
        f = tuple(float(x) for x in self.volume_fractions)
        total = math.fsum(f)
        object.__setattr__(self, "diameters", d)
        if abs(total - 1.0) > 1e-12:  # already normalised: keep (round trips stay exact)
            f = tuple(x / total for x in f)
        object.__setattr__(self, "volume_fractions", f)


SizeDistribution = ExponentialPSD | LognormalPSD | NormalPSD | MonodispersePSD | TablePSD
PSD_KINDS: dict[str, type] = {
    c.kind: c for c in (ExponentialPSD, LognormalPSD, NormalPSD, MonodispersePSD, TablePSD)
}


# ---------------------------------------------------------------- geometry
@dataclass(frozen=True)
class OrientationConfig:
    """The frame of the pores against the heat-flow axis (angles in radians): the long
    axis's direction (polar, azimuth), the roll of the short axis about it (None: uniformly
    random per pore) and the von Mises-Fisher concentrations of both axes about that frame
    (None: exactly aligned)."""

    polar: float
    azimuth: float = 0.0
    roll: float | None = None
    concentration: float | None = None
    short_concentration: float | None = None

    def __post_init__(self) -> None:
        checked(self)


@dataclass(frozen=True)
class TextureConfig:
    """Surface roughness of the pores, relative to their radius."""

    amplitude: float
    correlation: float

    def __post_init__(self) -> None:
        checked(self)


@dataclass(frozen=True)
class ShapeConfig:
    """Aspect ratios of triaxial pores, semi-axes a >= b >= c: ``elongation = a / b``,
    ``flattening = b / c`` (the volume of the equivalent sphere kept)."""

    elongation: float = 1.0
    flattening: float = 1.0

    def __post_init__(self) -> None:
        checked(self)


@dataclass(frozen=True)
class PoresConfig:
    """Generated pores: size distribution, target porosity and modifications."""

    size_distribution: SizeDistribution
    porosity: float
    expansion: float = 1.0
    asphericity: float = 1.0
    shape: ShapeConfig | None = None
    orientation: Literal["random"] | OrientationConfig = "random"
    texture: TextureConfig | None = None
    phase: Literal["void", "solid"] = "void"

    def __post_init__(self) -> None:
        checked(self)

    @property
    def aspect_ratios(self) -> tuple[float, float]:
        """``(elongation, flattening)``: from ``shape``, else ``(s, s)`` for the asphericity s
        (semi-axes r s, r, r / s)."""
        if self.shape is not None:
            return (self.shape.elongation, self.shape.flattening)
        return (self.asphericity, self.asphericity)


@dataclass(frozen=True)
class PackingConfig:
    """Lubachevsky-Stillinger packing parameters.

    These defaults are the packing's defaults (:class:`optiporous.packing.pack.PackingSettings`
    extends this class).  The rules of the values are stated once, in
    :data:`optiporous.config.job.PACKING`: a file is checked against them on loading, and the
    packing checks its settings with :func:`optiporous.config.job.check_packing`.
    """

    equilibration_collisions: int = 50
    growth_rate: float = 0.05
    n_spheres: int | None = None

    def __post_init__(self) -> None:
        checked(self)


@dataclass(frozen=True)
class GeometryConfig:
    """The sample: periodic box (m), seed, and generated (``pores``) or given pores."""

    box: tuple[float, float, float]
    seed: int = 1
    pores: PoresConfig | None = None
    pores_file: Path | None = None
    packing: PackingConfig = field(default_factory=PackingConfig)
    scale: float = 1.0

    def __post_init__(self) -> None:
        checked(self)
        object.__setattr__(self, "box", tuple(float(b) for b in self.box))
        if self.pores_file is not None:
            object.__setattr__(self, "pores_file", Path(self.pores_file))


# ---------------------------------------------------------------- solver, mesh, job
@dataclass(frozen=True)
class RadiationConfig:
    """Radiative transfer inside the pores."""

    enabled: bool = True
    emissivity: float = 0.9
    model: Literal["paper", "gray"] = "paper"
    rays_per_element: int = 64

    def __post_init__(self) -> None:
        checked(self)


@dataclass(frozen=True)
class SolverConfig:
    """Effective-conductivity solver (SI: m, W/m/K, K)."""

    direction: tuple[str, ...] = ("z",)
    resolution: float = 10e-6
    k_solid: float = 0.3952
    k_gas: float = 0.0262
    T_hot: float = 288.15
    T_cold: float = 278.15
    radiation: RadiationConfig = field(default_factory=RadiationConfig)
    #: ``richardson``: k = k(dx) + (k(dx) - k(2 dx)) / (2^p - 1) for the conduction part, p
    #: the particles' order (2 arithmetic, 1 laminate and centre); ``none``: k(dx)
    extrapolation: Literal["richardson", "none"] = "richardson"
    #: particles cut by a pore surface: ``arithmetic`` (solid-fraction mix), ``laminate``
    #: (tensor of the fraction and normal), ``centre`` (phase of the particle centre) or
    #: ``auto``: arithmetic where the pores are the less conducting phase (foams), else centre
    particles: Literal["auto", "arithmetic", "laminate", "centre"] = "auto"
    #: sub-grid points per axis that give a cut particle its solid fraction
    subsamples: int = 6
    #: ``amg``: steady state by AMG-preconditioned CG; ``explicit``: time stepping (reference)
    method: Literal["amg", "explicit"] = "amg"
    #: relative residual of the linear solve (tightened until the heat balance is <= 1e-7)
    tolerance: float = 1e-7
    #: SPH smoothing length over the particle spacing, h/dx (0.6: 6 neighbours, 0.85: 18)
    smoothing_length: float = 0.6

    def __post_init__(self) -> None:
        from optiporous.config.properties import at_mean

        # a conductivity curve (air, a table, a power law) becomes its value at the mean
        # plate temperature (optiporous.config.properties)
        for name in ("k_solid", "k_gas"):
            k = getattr(self, name)
            if not isinstance(k, float):
                object.__setattr__(self, name, at_mean(k, self.T_hot, self.T_cold))
        checked(self)
        if isinstance(self.direction, str):
            object.__setattr__(self, "direction", (self.direction,))
        object.__setattr__(self, "direction", tuple(self.direction))


@dataclass(frozen=True)
class MeshConfig:
    """Optional export of the geometry as a surface mesh."""

    export: str | None = None
    edge_length: float | None = None
    engine: str = "contour"

    def __post_init__(self) -> None:
        checked(self)


@dataclass(frozen=True)
class JobConfig:
    """One job: what ``optiporous generate|solve`` read, and a study's ``base``."""

    geometry: GeometryConfig
    solver: SolverConfig = field(default_factory=SolverConfig)
    mesh: MeshConfig = field(default_factory=MeshConfig)

    def __post_init__(self) -> None:
        checked(self)

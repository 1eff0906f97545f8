"""Frozen dataclasses of the job configuration, in SI units.

Lengths are metres, temperatures kelvin, conductivities W/m/K and angles radians.  The
``__post_init__`` checks guard objects built directly in Python (they raise ``ValueError``);
configuration *files* are checked by :mod:`optiporous.config.job`, which reports every problem
with file, line and key.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Literal, Union

__all__ = ["AXES", "BASES", "EXPORT_SUFFIXES", "ExponentialPSD", "GeometryConfig", "JobConfig",
           "LognormalPSD", "MeshConfig", "MonodispersePSD", "NormalPSD", "OrientationConfig",
           "PSD_KINDS", "PackingConfig", "PoresConfig", "RadiationConfig", "SizeDistribution",
           "SolverConfig", "TablePSD", "TextureConfig"]

AXES = ("x", "y", "z")
BASES = ("number", "volume")
EXPORT_SUFFIXES = (".stl", ".ply", ".obj", ".3mf")
#: Meshing engines (:mod:`optiporous.geometry.mesh`).
MESH_ENGINES = ("contour", "boolean")


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise ValueError(message)


def _check_bounds(lo: float | None, mid: float, hi: float | None, lo_min: float = 0.0) -> None:
    _check(lo is None or lo >= lo_min, f"min_diameter must be >= {lo_min} m")
    _check(lo is None or hi is None or lo < hi, "min_diameter must be smaller than max_diameter")
    _check(lo is None or lo < mid, "min_diameter must be smaller than the central diameter")
    _check(hi is None or mid < hi, "max_diameter must be greater than the central diameter")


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
        _check(0 < self.min_diameter < self.mean_diameter < self.max_diameter,
               "need 0 < min_diameter < mean_diameter < max_diameter")
        _check(self.basis in BASES, f"basis must be one of {BASES}")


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
        _check(self.median_diameter > 0 and self.sigma > 0, "need median_diameter, sigma > 0")
        _check_bounds(self.min_diameter, self.median_diameter, self.max_diameter)
        _check(self.basis in BASES, f"basis must be one of {BASES}")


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
        _check(self.mean_diameter > 0 and self.std_diameter > 0,
               "need mean_diameter, std_diameter > 0")
        _check_bounds(self.min_diameter, self.mean_diameter, self.max_diameter)
        _check(self.basis in BASES, f"basis must be one of {BASES}")


@dataclass(frozen=True)
class MonodispersePSD:
    """All pores of one diameter (m)."""

    diameter: float
    kind: ClassVar[str] = "monodisperse"

    def __post_init__(self) -> None:
        _check(self.diameter > 0, "diameter must be > 0")


@dataclass(frozen=True)
class TablePSD:
    """Tabulated pore volume fraction per diameter (m); fractions are normalised to sum 1."""

    diameters: tuple[float, ...]
    volume_fractions: tuple[float, ...]
    kind: ClassVar[str] = "table"

    def __post_init__(self) -> None:
        d = tuple(float(x) for x in self.diameters)
        f = tuple(float(x) for x in self.volume_fractions)
        _check(len(d) >= 1 and len(d) == len(f), "diameters and volume_fractions need equal "
                                                 "lengths >= 1")
        _check(d[0] > 0 and all(a < b for a, b in zip(d, d[1:])),
               "diameters must be positive and strictly increasing")
        total = math.fsum(f)
        _check(all(x >= 0 for x in f) and total > 0, "volume_fractions must be >= 0 with a "
                                                     "positive sum")
        object.__setattr__(self, "diameters", d)
        if abs(total - 1.0) > 1e-12:  # already normalised: keep (round trips stay exact)
            f = tuple(x / total for x in f)
        object.__setattr__(self, "volume_fractions", f)


SizeDistribution = Union[ExponentialPSD, LognormalPSD, NormalPSD, MonodispersePSD, TablePSD]
PSD_KINDS: dict[str, type] = {c.kind: c for c in (ExponentialPSD, LognormalPSD, NormalPSD,
                                                  MonodispersePSD, TablePSD)}


# ---------------------------------------------------------------- geometry
@dataclass(frozen=True)
class OrientationConfig:
    """Long-axis direction of the pores against the heat-flow axis (radians)."""

    polar: float
    azimuth: float = 0.0

    def __post_init__(self) -> None:
        _check(0.0 <= self.polar <= math.pi, "polar must be within [0, pi]")
        _check(math.isfinite(self.azimuth), "azimuth must be finite")


@dataclass(frozen=True)
class TextureConfig:
    """Surface roughness of the pores, relative to their radius."""

    amplitude: float
    correlation: float

    def __post_init__(self) -> None:
        _check(0.0 <= self.amplitude < 1.0, "amplitude must be within [0, 1)")
        _check(self.correlation > 0.0, "correlation must be > 0")


@dataclass(frozen=True)
class PoresConfig:
    """Generated pores: size distribution, target porosity and modifications."""

    size_distribution: SizeDistribution
    porosity: float
    expansion: float = 1.0
    asphericity: float = 1.0
    orientation: Literal["random"] | OrientationConfig = "random"
    texture: TextureConfig | None = None
    phase: Literal["void", "solid"] = "void"

    def __post_init__(self) -> None:
        _check(0.0 < self.porosity < 1.0, "porosity must be within (0, 1)")
        _check(self.expansion >= 1.0 and self.asphericity >= 1.0,
               "expansion and asphericity must be >= 1")
        _check(self.orientation == "random" or isinstance(self.orientation, OrientationConfig),
               "orientation must be 'random' or an OrientationConfig")
        _check(self.phase in ("void", "solid"), "phase must be void or solid")


@dataclass(frozen=True)
class PackingConfig:
    """Lubachevsky-Stillinger packing parameters.

    These defaults are the packing's defaults (:class:`optiporous.packing.pack.PackingSettings`
    extends this class).  The rules of the values are stated once, in
    :data:`optiporous.config.job.PACKING`: a file is checked against them on loading, and the
    packing checks its settings with :func:`optiporous.config.job.check_packing`.
    """

    equilibration_collisions: int = 50
    growth_rate: float = 0.01
    n_spheres: int | None = None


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
        object.__setattr__(self, "box", tuple(float(b) for b in self.box))
        _check(len(self.box) == 3 and all(b > 0 for b in self.box), "box needs 3 positive lengths")
        _check(self.seed >= 0, "seed must be >= 0")
        _check((self.pores is None) != (self.pores_file is None),
               "give exactly one of pores, pores_file")
        if self.pores_file is not None:
            object.__setattr__(self, "pores_file", Path(self.pores_file))
        _check(self.scale > 0, "scale must be > 0")


# ---------------------------------------------------------------- solver, mesh, job
@dataclass(frozen=True)
class RadiationConfig:
    """Radiative transfer inside the pores."""

    enabled: bool = True
    emissivity: float = 0.9
    model: Literal["paper", "gray"] = "paper"
    rays_per_element: int = 64

    def __post_init__(self) -> None:
        _check(0.0 < self.emissivity <= 1.0, "emissivity must be within (0, 1]")
        _check(self.model in ("paper", "gray"), "model must be paper or gray")
        _check(self.rays_per_element >= 1, "rays_per_element must be >= 1")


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
        if isinstance(self.direction, str):
            object.__setattr__(self, "direction", (self.direction,))
        d = tuple(self.direction)
        object.__setattr__(self, "direction", d)
        _check(len(d) >= 1 and all(a in AXES for a in d) and len(set(d)) == len(d),
               "direction must be distinct axes from x, y, z")
        _check(self.resolution > 0 and self.k_solid > 0 and self.k_gas >= 0,
               "need resolution > 0, k_solid > 0, k_gas >= 0")
        _check(0 < self.T_cold < self.T_hot, "need 0 K < T_cold < T_hot")
        _check(self.extrapolation in ("richardson", "none"), "extrapolation: richardson | none")
        _check(self.method in ("amg", "explicit"), "method: amg | explicit")
        _check(self.particles in ("auto", "arithmetic", "laminate", "centre"),
               "particles: auto | arithmetic | laminate | centre")
        _check(self.subsamples >= 1, "subsamples must be >= 1")
        _check(0 < self.tolerance < 1, "tolerance must be within (0, 1)")
        _check(0.5 < self.smoothing_length <= 2.0, "smoothing_length must be within (0.5, 2]")


@dataclass(frozen=True)
class MeshConfig:
    """Optional export of the geometry as a surface mesh."""

    export: str | None = None
    edge_length: float | None = None
    engine: str = "contour"

    def __post_init__(self) -> None:
        _check(self.engine in MESH_ENGINES, f"engine must be one of {MESH_ENGINES}")
        _check(self.export is None or Path(self.export).suffix.lower() in EXPORT_SUFFIXES,
               f"export must end in one of {EXPORT_SUFFIXES}")
        _check(self.edge_length is None or self.edge_length > 0, "edge_length must be > 0")


@dataclass(frozen=True)
class JobConfig:
    """One job: what ``optiporous generate|solve`` read, and a study's ``base``."""

    geometry: GeometryConfig
    solver: SolverConfig = field(default_factory=SolverConfig)
    mesh: MeshConfig = field(default_factory=MeshConfig)

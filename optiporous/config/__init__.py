"""Strict configuration loading shared by all commands.

``load_job_config(path)`` reads a job YAML file (every key: :mod:`optiporous.config.job`), ``job_config_from_dict``
validates the same structure built in Python, ``job_config_to_dict`` gives its canonical
plain form in SI units.  Every problem is reported, all at once, in one
:class:`~optiporous.errors.ConfigError` as ``<file>:<line>: <key.path>: <rule>, but got <value>``.
"""

from __future__ import annotations

from optiporous.config.job import job_config_from_dict, job_config_to_dict, load_job_config
from optiporous.config.schema import (
    ExponentialPSD,
    GeometryConfig,
    JobConfig,
    LognormalPSD,
    MeshConfig,
    MonodispersePSD,
    NormalPSD,
    OrientationConfig,
    PackingConfig,
    PoresConfig,
    RadiationConfig,
    ShapeConfig,
    SizeDistribution,
    SolverConfig,
    TablePSD,
    TextureConfig,
)
from optiporous.config.units import UnitError, parse_quantity
from optiporous.errors import ConfigError

__all__ = [
    "ConfigError",
    "ExponentialPSD",
    "GeometryConfig",
    "JobConfig",
    "LognormalPSD",
    "MeshConfig",
    "MonodispersePSD",
    "NormalPSD",
    "OrientationConfig",
    "PackingConfig",
    "PoresConfig",
    "RadiationConfig",
    "ShapeConfig",
    "SizeDistribution",
    "SolverConfig",
    "TablePSD",
    "TextureConfig",
    "UnitError",
    "job_config_from_dict",
    "job_config_to_dict",
    "load_job_config",
    "parse_quantity",
]

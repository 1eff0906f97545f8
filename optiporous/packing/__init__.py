"""Positioning of the pores: pore size distributions and the event-driven LS packing engine."""

from __future__ import annotations

from optiporous.packing.pack import Compression, Packing, pack
from optiporous.packing.psd import (
    ExponentialPSD,
    LognormalPSD,
    MonodispersePSD,
    NormalPSD,
    PoreSizeDistribution,
    TablePSD,
    psd_from_config,
    volume_per_diameter,
)
from optiporous.packing.settings import PackingSettings, number_of_spheres

__all__ = [
    "Compression",
    "ExponentialPSD",
    "LognormalPSD",
    "MonodispersePSD",
    "NormalPSD",
    "Packing",
    "PackingSettings",
    "PoreSizeDistribution",
    "TablePSD",
    "number_of_spheres",
    "pack",
    "psd_from_config",
    "volume_per_diameter",
]

"""Pores from packings: modifications, implicit test, porosity calibration, mesh, metrics."""

from __future__ import annotations

from optiporous.geometry.modify import make_poreset
from optiporous.geometry.pores import PoreSet

__all__ = ["PoreSet", "make_poreset"]

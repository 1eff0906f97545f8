"""optiporous: model geometries of porous materials and their optimization."""

from __future__ import annotations

__version__ = "0.1.0"

from optiporous.errors import ConfigError, JammingError, OptiporousError

__all__ = ["ConfigError", "JammingError", "OptiporousError", "__version__"]

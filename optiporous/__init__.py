"""optiporous: model geometries of porous materials and their optimization."""

from __future__ import annotations

__version__ = "0.1.0"

from optiporous.errors import ConfigError, JammingError, OptiporousError

__all__ = [
    "ConfigError",
    "JammingError",
    "OptiporousError",
    "__version__",
    "generate",
    "load_job",
    "optimize_study",
    "run_study",
    "show",
    "solve",
]

#: The Python API (:mod:`optiporous.api`), loaded on first use so that ``import optiporous``
#: stays light.
_API = (
    "generate",
    "load_job",
    "optimize_study",
    "run_study",
    "show",
    "solve",
    "OptimizeResult",
    "Shown",
)


def __getattr__(name: str):
    if name in _API:
        from optiporous import api

        return getattr(api, name)
    raise AttributeError(f"module 'optiporous' has no attribute {name!r}")

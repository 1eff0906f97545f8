"""Building a PSD from a configuration: the registry of the kinds and :func:`psd_from_config`."""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from typing import Any

from optiporous.packing.psd.base import PoreSizeDistribution, PSDError
from optiporous.packing.psd.continuous import ExponentialPSD, LognormalPSD, NormalPSD
from optiporous.packing.psd.discrete import MonodispersePSD, TablePSD

#: The distribution class of each ``kind`` (the kinds of
#: :data:`optiporous.config.schema.PSD_KINDS`).
PSD_CLASSES: dict[str, type[PoreSizeDistribution]] = {
    cls.kind: cls for cls in (ExponentialPSD, LognormalPSD, NormalPSD, MonodispersePSD, TablePSD)
}


def _enum_value(value: Any) -> Any:
    return getattr(value, "value", value)  # an Enum's value, anything else as is


def _arguments(cls: type, kind: str, get: Callable[[str], Any]) -> dict[str, Any]:
    """The keyword arguments of ``cls`` read from the config: a parameter without a default is
    required (missing or ``None`` is an error), one with a default takes it when missing or
    ``None``."""
    args: dict[str, Any] = {}
    for name, param in inspect.signature(cls).parameters.items():
        value = get(name)
        if name == "basis":
            value = _enum_value(value)
            value = None if value is None else str(value).strip().lower()
        if value is None:
            if param.default is inspect.Parameter.empty:
                raise PSDError(f"size_distribution of kind {kind!r} needs {name!r}")
            continue
        args[name] = value
    return args


def psd_from_config(cfg: Any) -> PoreSizeDistribution:
    """Build a PSD from a configuration object (duck-typed), by its declared ``kind``.

    Parameters
    ----------
    cfg : object or Mapping or PoreSizeDistribution
        Anything with the attributes (or, for a mapping, keys) of one size distribution, in
        metres: ``kind`` (a key of :data:`PSD_CLASSES`; the config dataclasses of
        :mod:`optiporous.config.schema` declare it) and the parameters of that kind's class:

        * exponential: ``mean_diameter, min_diameter, max_diameter[, basis]``;
        * lognormal: ``median_diameter, sigma[, min_diameter, max_diameter, basis]``;
        * normal: ``mean_diameter, std_diameter[, min_diameter, max_diameter, basis]``;
        * monodisperse: ``diameter``;
        * table: ``diameters, volume_fractions``.

        A missing (or ``None``) ``basis`` means ``"number"``; a missing min/max means none.
        A PoreSizeDistribution is returned as is.

    Returns
    -------
    PoreSizeDistribution

    Raises
    ------
    PSDError
        No or an unknown kind, a missing required field, or invalid values.
    """
    if isinstance(cfg, PoreSizeDistribution):
        return cfg
    if isinstance(cfg, Mapping):

        def get(key: str) -> Any:
            return cfg.get(key, None)
    else:

        def get(key: str) -> Any:
            return getattr(cfg, key, None)

    kind = _enum_value(get("kind"))
    kind = None if kind is None else str(kind).strip().lower()
    cls = PSD_CLASSES.get(kind)
    if cls is None:
        raise PSDError(
            f"size_distribution kind must be one of {', '.join(PSD_CLASSES)}, but got "
            f"{kind!r}" + (f" (from {cfg!r}, which declares no 'kind')" if kind is None else "")
        )
    return cls(**_arguments(cls, kind, get))

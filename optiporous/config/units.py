"""Physical quantities in configuration files.

A quantity is either a plain number, taken to be in SI units (metres, kelvin, W/m/K,
radians), or a string ``"<value> <unit>"`` such as ``"75 um"``, ``"15 degC"`` or
``"26.2 mW/m/K"`` (the space is optional: ``"75um"``).  :func:`parse_quantity` returns the
value in SI units; on bad input it raises :class:`UnitError`, whose ``rule`` is the text
that the loader puts into a ``file:line: key: rule, but got value`` problem line.
"""

from __future__ import annotations

import math
import re
from decimal import Decimal
from typing import Any

__all__ = [
    "DIMENSIONS",
    "UnitError",
    "format_quantity",
    "is_number",
    "parse_quantity",
    "unit_info",
]

#: Unit -> (factor, offset) as decimal strings: ``si = value * factor + offset``, computed
#: in decimal arithmetic so that ``"26.2 mW/m/K"`` is exactly the float ``0.0262``.
_UNITS: dict[str, dict[str, tuple[str, str]]] = {
    "length": {
        "m": ("1", "0"),
        "mm": ("1e-3", "0"),
        "um": ("1e-6", "0"),
        "\u00b5m": ("1e-6", "0"),
        "\u03bcm": ("1e-6", "0"),
        "nm": ("1e-9", "0"),
    },
    "temperature": {"K": ("1", "0"), "degC": ("1", "273.15")},
    "conductivity": {"W/m/K": ("1", "0"), "mW/m/K": ("1e-3", "0")},
    "angle": {"rad": ("1", "0"), "deg": ("nan", "0")},  # deg: math.radians
}
_SI = {"length": "m", "temperature": "K", "conductivity": "W/m/K", "angle": "rad"}
_LISTED = {
    "length": "m, mm, um, nm",
    "temperature": "K, degC",
    "conductivity": "W/m/K, mW/m/K",
    "angle": "deg, rad",
}
_EXAMPLE = {
    "length": "75 um",
    "temperature": "15 degC",
    "conductivity": "26.2 mW/m/K",
    "angle": "90 deg",
}

#: Every dimension that :func:`parse_quantity` accepts.
DIMENSIONS = ("length", "temperature", "conductivity", "angle", "dimensionless")

_NUMBER_UNIT = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(.*?)\s*$")


class UnitError(ValueError):
    """A value that is not a valid quantity of the requested dimension.

    Parameters
    ----------
    rule
        What was expected, phrased to be followed by ``", but got <value>"``.
    """

    def __init__(self, rule: str):
        self.rule = rule
        super().__init__(rule)


def _expected(dimension: str) -> str:
    return (
        f"expected {'an' if dimension == 'angle' else 'a'} {dimension} such as "
        f"'{_EXAMPLE[dimension]}' (units {_LISTED[dimension]})"
    )


def unit_info(dimension: str) -> tuple[str, str, str]:
    """``(SI unit, accepted units, example)`` of a dimension, e.g. ``("m", "m, mm, um, nm",
    "75 um")`` (as the problem messages list them); empty strings for ``"dimensionless"``."""
    if dimension == "dimensionless":
        return "", "", ""
    return _SI[dimension], _LISTED[dimension], _EXAMPLE[dimension]


def _unit_dimension(unit: str) -> str | None:
    for dim, units in _UNITS.items():
        if unit in units:
            return dim
    return None


def _finite(x: float) -> float:
    if not math.isfinite(x):
        raise UnitError("must be a finite number")
    return float(x)


def is_number(value: Any) -> bool:
    """Whether ``value`` is an int or float (booleans are not numbers)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def parse_quantity(value: Any, dimension: str) -> float:
    """Convert a configuration value to a float in SI units.

    Parameters
    ----------
    value
        A plain number (already SI) or a string ``"<value> <unit>"``.  For
        ``dimension="dimensionless"`` only plain numbers are accepted.
    dimension
        One of :data:`DIMENSIONS`.

    Returns
    -------
    float
        The value in metres, kelvin, W/m/K or radians (unchanged if dimensionless).

    Raises
    ------
    UnitError
        If the value is not a number, has no or a wrong unit, or is not finite.
    """
    if dimension not in DIMENSIONS:
        raise ValueError(f"unknown dimension {dimension!r}; expected one of {DIMENSIONS}")
    if is_number(value):
        return _finite(value)
    if isinstance(value, str):
        hit = _PARSED.get((value, dimension))
        if hit is None:
            hit = _PARSED[(value, dimension)] = _parse_text(value, dimension)
            if len(_PARSED) > 65536:  # a study's design values repeat; keep the memo bounded
                _PARSED.clear()
        return hit
    return _parse_text(value, dimension)


# the SI value of each string parsed so far (a pure function; failures are not stored)
_PARSED: dict[tuple[str, str], float] = {}


def _parse_text(value: Any, dimension: str) -> float:
    if dimension == "dimensionless":
        if isinstance(value, str) and _NUMBER_UNIT.match(value):
            unit = _NUMBER_UNIT.match(value).group(2)
            if unit:
                raise UnitError("expected a plain number without unit")
        raise UnitError("expected a number")
    if not isinstance(value, str):
        raise UnitError(_expected(dimension))
    m = _NUMBER_UNIT.match(value)
    if m is None:
        raise UnitError(_expected(dimension))
    number, unit = m.group(1), m.group(2)
    if not unit:
        raise UnitError(f"missing unit; {_expected(dimension)}")
    units = _UNITS[dimension]
    if unit not in units:
        other = _unit_dimension(unit)
        if other is not None:
            raise UnitError(
                f"unit '{unit}' is not {'an' if dimension == 'angle' else 'a'} "
                f"{dimension} unit (units {_LISTED[dimension]})"
            )
        raise UnitError(f"unknown unit '{unit}'; {_expected(dimension)}")
    if dimension == "angle" and unit == "deg":
        return _finite(math.radians(float(number)))
    factor, offset = units[unit]
    return _finite(float(Decimal(number) * Decimal(factor) + Decimal(offset)))


def text_to_si(value: Any) -> float | None:
    """The SI value of ``"<value> <unit>"`` in the dimension its unit belongs to (as
    :func:`parse_quantity` gives it); None for anything else (plain numbers included: their
    field decides their type)."""
    if not isinstance(value, str):
        return None
    m = _NUMBER_UNIT.match(value)
    dim = _unit_dimension(m.group(2)) if m is not None and m.group(2) else None
    if dim is None:
        return None
    try:
        return parse_quantity(value, dim)
    except UnitError:
        return None


def format_quantity(si_value: float, dimension: str) -> str:
    """Format an SI value for messages, e.g. ``format_quantity(7.5e-5, "length")``.

    Parameters
    ----------
    si_value
        Value in SI units.
    dimension
        One of :data:`DIMENSIONS`.

    Returns
    -------
    str
        ``"7.5e-05 m"``, ``"278.15 K"``, ``"90 deg"`` (angles in degrees) or the bare number.
    """
    if dimension == "angle":
        return f"{math.degrees(si_value):g} deg"
    if dimension == "dimensionless":
        return f"{si_value:g}"
    return f"{si_value:g} {_SI[dimension]}"

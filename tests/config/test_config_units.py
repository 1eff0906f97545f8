"""Tests of optiporous.config.units."""

from __future__ import annotations

import math

import pytest

from optiporous.config.units import UnitError, format_quantity, parse_quantity


@pytest.mark.parametrize(
    "value, dimension, expected",
    [
        ("75 um", "length", 7.5e-5),
        ("75um", "length", 7.5e-5),
        ("75 \u00b5m", "length", 7.5e-5),
        ("75 \u03bcm", "length", 7.5e-5),
        ("2 mm", "length", 2e-3),
        ("1e3 nm", "length", 1e-6),
        ("0.5 m", "length", 0.5),
        (3e-4, "length", 3e-4),
        (2, "length", 2.0),
        ("15 degC", "temperature", 288.15),
        ("300 K", "temperature", 300.0),
        ("-273.15 degC", "temperature", 0.0),
        ("26.2 mW/m/K", "conductivity", 0.0262),
        ("395.2 mW/m/K", "conductivity", 0.3952),
        ("1.5 W/m/K", "conductivity", 1.5),
        ("90 deg", "angle", math.pi / 2),
        ("180 deg", "angle", math.pi),
        ("0.5 rad", "angle", 0.5),
        (0.75, "dimensionless", 0.75),
    ],
)
def test_parse_quantity_converts_to_si(value, dimension, expected):
    assert parse_quantity(value, dimension) == expected


@pytest.mark.parametrize(
    "value, dimension, rule",
    [
        ("75 K", "length", "unit 'K' is not a length unit (units m, mm, um, nm)"),
        ("75 um", "temperature", "unit 'um' is not a temperature unit"),
        ("5 deg", "conductivity", "unit 'deg' is not a conductivity unit"),
        ("75 furlong", "length", "unknown unit 'furlong'"),
        ("75", "length", "missing unit; expected a length such as '75 um' (units m, mm, um, nm)"),
        ("abc", "length", "expected a length such as '75 um' (units m, mm, um, nm)"),
        (True, "length", "expected a length"),
        ([1, 2], "angle", "expected an angle such as '90 deg'"),
        (None, "temperature", "expected a temperature"),
        (float("inf"), "length", "must be a finite number"),
        ("0.5", "dimensionless", "expected a number"),
        ("0.5 m", "dimensionless", "expected a plain number without unit"),
        (False, "dimensionless", "expected a number"),
    ],
)
def test_parse_quantity_rejects(value, dimension, rule):
    with pytest.raises(UnitError) as info:
        parse_quantity(value, dimension)
    assert info.value.rule.startswith(rule)


def test_unknown_dimension_is_a_programming_error():
    with pytest.raises(ValueError, match="unknown dimension"):
        parse_quantity(1.0, "mass")


def test_format_quantity():
    assert format_quantity(7.5e-5, "length") == "7.5e-05 m"
    assert format_quantity(math.pi, "angle") == "180 deg"
    assert format_quantity(278.15, "temperature") == "278.15 K"

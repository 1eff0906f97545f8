"""Conductivities that depend on temperature: air's correlation against tabulated data, tables,
power laws, their rules in config files, and a homogeneous gas sample that conducts exactly
k_gas(T_mean)."""

from __future__ import annotations

import numpy as np
import pytest

from optiporous.config import ConfigError, job_config_from_dict, job_config_to_dict
from optiporous.config.properties import AIR, PowerLawConductivity, TableConductivity
from optiporous.config.schema import RadiationConfig, SolverConfig

BASE = {
    "geometry": {
        "box": ["1 mm"] * 3,
        "pores": {
            "size_distribution": {"kind": "monodisperse", "diameter": "100 um"},
            "porosity": 0.3,
        },
    }
}


def solver_of(**solver):
    return job_config_from_dict({**BASE, "solver": solver}).solver


@pytest.mark.parametrize(
    "T, k_table",  # Incropera & DeWitt, Fundamentals of Heat and Mass Transfer, Table A.4
    [
        (200, 18.1e-3),
        (300, 26.3e-3),
        (400, 33.8e-3),
        (600, 46.9e-3),
        (800, 57.3e-3),
        (1000, 66.7e-3),
    ],
)
def test_air_follows_the_tables(T, k_table):
    assert AIR(T) == pytest.approx(k_table, rel=0.015)


def test_table_and_power_law():
    t = TableConductivity((300.0, 600.0, 1000.0), (0.0263, 0.0469, 0.0667))
    assert t(300.0) == 0.0263 and t(1000.0) == 0.0667
    assert t(450.0) == pytest.approx(0.5 * (0.0263 + 0.0469), rel=1e-12)
    p = PowerLawConductivity(0.0262, 300.0, 0.8)
    assert p(600.0) == pytest.approx(0.0262 * 2**0.8, rel=1e-12)


def test_a_curve_is_evaluated_at_the_mean_plate_temperature():
    s = solver_of(k_gas="air", T_hot="1010 K", T_cold="990 K")
    assert s.k_gas == AIR(1000.0)
    s = solver_of(
        k_solid={"table": [["300 K", "1.2 W/m/K"], ["1300 K", "2.2 W/m/K"]]},
        k_gas={"power_law": {"k_ref": "26.2 mW/m/K", "T_ref": "300 K", "exponent": 0.8}},
        T_hot="805 K",
        T_cold="795 K",
    )
    assert s.k_solid == pytest.approx(1.7, rel=1e-12)
    assert s.k_gas == pytest.approx(0.0262 * (800 / 300) ** 0.8, rel=1e-12)
    # the resolved config holds the value used (and parses back to the same job)
    cfg = job_config_from_dict(
        {**BASE, "solver": {"k_gas": "air", "T_hot": "1010 K", "T_cold": "990 K"}}
    )
    d = job_config_to_dict(cfg)
    assert d["solver"]["k_gas"] == AIR(1000.0)
    assert job_config_from_dict(d) == cfg
    # built in Python
    assert SolverConfig(k_gas=AIR, T_hot=610.0, T_cold=590.0).k_gas == AIR(600.0)


@pytest.mark.parametrize(
    "k_gas, match",
    [
        (
            {"table": [["300 K", "26 mW/m/K"], ["600 K", "46 mW/m/K"]]},
            r"solver\.k_gas: is given for 300 K <= T <= 600 K, but the mean plate temperature \(T_hot \+ T_cold\) / 2 is 1000 K",
        ),
        (
            {"table": [["600 K", "46 mW/m/K"], ["300 K", "26 mW/m/K"]]},
            r"solver\.k_gas\.table: the temperatures must increase",
        ),
        (
            {"table": [["300 K", "-1 mW/m/K"], ["1300 K", "46 mW/m/K"]]},
            r"solver\.k_gas\.table\[0\]\[1\]: a conductivity must be >= 0 W/m/K",
        ),
        ({"table": [["300 K"]]}, r"expected a table \[\[T, k\], \.\.\.\] of at least two points"),
        (
            {"table": [["300 K"], ["1300 K", "1 W/m/K"]]},
            r"solver\.k_gas\.table\[0\]: expected a point \[T, k\]",
        ),
        ("argon", r"solver\.k_gas: expected a conductivity such as 26\.2 mW/m/K, `air`"),
        (
            {"power_law": {"k_ref": "26 mW/m/K", "T_ref": "300 K"}},
            r"solver\.k_gas\.power_law\.exponent: required key is missing",
        ),
        ({"formula": "0.02 + T"}, r"expected a conductivity such as"),
    ],
)
def test_bad_curves(k_gas, match):
    with pytest.raises(ConfigError, match=match):
        solver_of(k_gas=k_gas, T_hot="1010 K", T_cold="990 K")


def test_air_outside_its_range_is_refused():
    with pytest.raises(ConfigError, match=r"solver\.k_gas: is given for 100 K <= T <= 1200 K"):
        solver_of(k_gas="air", T_hot="1510 K", T_cold="1490 K")


def test_a_homogeneous_gas_sample_conducts_exactly_the_gas_at_the_mean_temperature():
    from optiporous.solver.job import solve_phases

    s = solver_of(
        k_gas="air",
        T_hot="1005 K",
        T_cold="995 K",
        resolution="10 um",
        extrapolation="none",
        radiation={"enabled": False},
    )
    res = solve_phases(lambda shape, dx: np.zeros(shape, bool), (8, 8, 8), 1e-5, s)
    assert res["k_eff_W_mK"] == pytest.approx(AIR(1000.0), rel=1e-9)
    assert RadiationConfig().enabled  # the default is untouched

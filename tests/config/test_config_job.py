"""Tests of the job configuration loader (optiporous.config)."""

from __future__ import annotations

import math
import re
import textwrap
from pathlib import Path

import pytest

from optiporous.config import (
    ConfigError,
    ExponentialPSD,
    JobConfig,
    LognormalPSD,
    MonodispersePSD,
    NormalPSD,
    OrientationConfig,
    TablePSD,
    TextureConfig,
    job_config_from_dict,
    job_config_to_dict,
    load_job_config,
)

FULL = """\
geometry:
  box: [2 mm, 2 mm, 2 mm]        # sample = periodic generation cell (x, y, z)
  seed: 1
  pores:                         # generated pores ...
    size_distribution: {kind: exponential, mean_diameter: 75 um, min_diameter: 20 um, max_diameter: 400 um}
    porosity: 0.75               # final void fraction of the sample
    expansion: 1.0               # radius factor after packing (>= 1)
    asphericity: 1.0             # semi-axes (a*s, a/s, a), s >= 1
    orientation: random          # or {polar: 90 deg, azimuth: 0 deg}
    texture: null                # or {amplitude: 0.05, correlation: 0.3}
    phase: void                  # void (foam) | solid (packed bed)
  packing: {equilibration_collisions: 50, growth_rate: 0.01}
  scale: 1.0
solver:
  direction: z
  resolution: 10 um
  k_solid: 395.2 mW/m/K
  k_gas: 26.2 mW/m/K
  T_hot: 15 degC
  T_cold: 5 degC
  radiation: {enabled: true, emissivity: 0.9, model: paper, rays_per_element: 64}
mesh: {export: null, edge_length: null}
"""

MINIMAL = """\
geometry:
  box: [1 mm, 1 mm, 1 mm]
  pores:
    size_distribution: {kind: monodisperse, diameter: 100 um}
    porosity: 0.5
"""


def write(tmp_path: Path, text: str, name: str = "job.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def problems_of(path: Path, match: str) -> list[str]:
    """Load ``path``, expect a ConfigError matching ``match`` (literal), return its problems."""
    with pytest.raises(ConfigError, match=re.escape(match)) as info:
        load_job_config(path)
    return info.value.problems


def with_pores(sd: str, porosity: str = "0.5") -> str:
    return (
        "geometry:\n  box: [1 mm, 1 mm, 1 mm]\n  pores:\n"
        f"    size_distribution: {sd}\n    porosity: {porosity}\n"
    )


# ------------------------------------------------------------------ valid input
def test_full_design_config_parses_in_si_units(tmp_path):
    cfg = load_job_config(write(tmp_path, FULL))
    assert isinstance(cfg, JobConfig)
    g = cfg.geometry
    assert g.box == (2e-3, 2e-3, 2e-3)
    assert g.seed == 1 and g.scale == 1.0 and g.pores_file is None
    sd = g.pores.size_distribution
    assert sd == ExponentialPSD(mean_diameter=7.5e-5, min_diameter=2e-5, max_diameter=4e-4)
    assert sd.mean_diameter == 7.5e-5 and sd.basis == "number"
    p = g.pores
    assert (p.porosity, p.expansion, p.asphericity) == (0.75, 1.0, 1.0)
    assert p.orientation == "random" and p.texture is None and p.phase == "void"
    assert (g.packing.equilibration_collisions, g.packing.growth_rate) == (50, 0.01)
    s = cfg.solver
    assert s.direction == ("z",)
    assert s.resolution == pytest.approx(1e-5, rel=1e-15)
    assert s.k_solid == 0.3952 and s.k_gas == 0.0262
    assert s.T_hot == pytest.approx(288.15) and s.T_cold == pytest.approx(278.15)
    assert (
        s.radiation.enabled,
        s.radiation.emissivity,
        s.radiation.model,
        s.radiation.rays_per_element,
    ) == (True, 0.9, "paper", 64)
    assert cfg.mesh.export is None and cfg.mesh.edge_length is None


def test_defaults(tmp_path):
    cfg = load_job_config(write(tmp_path, MINIMAL))
    g, s = cfg.geometry, cfg.solver
    assert g.seed == 1 and g.scale == 1.0
    assert g.pores.size_distribution == MonodispersePSD(diameter=1e-4)
    assert (
        g.pores.expansion,
        g.pores.asphericity,
        g.pores.orientation,
        g.pores.texture,
        g.pores.phase,
    ) == (1.0, 1.0, "random", None, "void")
    assert (g.packing.equilibration_collisions, g.packing.growth_rate, g.packing.n_spheres) == (
        50,
        0.05,
        None,
    )
    assert s.direction == ("z",) and s.resolution == 1e-5
    assert s.k_solid == 0.3952 and s.k_gas == 0.0262
    assert s.T_hot == 288.15 and s.T_cold == 278.15
    assert s.radiation.enabled and s.radiation.emissivity == 0.9
    assert s.radiation.model == "paper" and s.radiation.rays_per_element == 64
    assert cfg.mesh.export is None and cfg.mesh.edge_length is None


def test_orientation_texture_direction_and_mesh(tmp_path):
    text = (
        MINIMAL
        + textwrap.indent(
            textwrap.dedent("""\
        orientation: {polar: 90 deg}
        texture: {amplitude: 0.05, correlation: 0.3}
        phase: solid
        asphericity: 1.5
        expansion: 1.2
    """),
            "    ",
        )
        + textwrap.dedent("""\
        solver:
          direction: [x, y, z]
          T_hot: 300 K
          T_cold: 1e-5
        mesh: {export: out/geom.STL, edge_length: 5 um}
    """)
    )
    cfg = load_job_config(write(tmp_path, text))
    p = cfg.geometry.pores
    assert p.orientation == OrientationConfig(polar=math.pi / 2, azimuth=0.0)
    assert p.texture == TextureConfig(amplitude=0.05, correlation=0.3)
    assert (p.phase, p.asphericity, p.expansion) == ("solid", 1.5, 1.2)
    assert cfg.solver.direction == ("x", "y", "z")
    assert cfg.solver.T_cold == 1e-5  # YAML 1.2 float without a dot
    assert cfg.mesh.export == "out/geom.STL" and cfg.mesh.edge_length == 5e-6
    assert cfg.mesh.engine == "contour"  # the default


@pytest.mark.parametrize(
    "sd, expected",
    [
        (
            "{kind: lognormal, median_diameter: 50 um, sigma: 0.4, basis: volume}",
            LognormalPSD(median_diameter=5e-5, sigma=0.4, basis="volume"),
        ),
        (
            "{kind: lognormal, median_diameter: 50 um, sigma: 0.4, min_diameter: 0, max_diameter: 1 mm}",
            LognormalPSD(median_diameter=5e-5, sigma=0.4, min_diameter=0.0, max_diameter=1e-3),
        ),
        (
            "{kind: normal, mean_diameter: 50 um, std_diameter: 5 um, min_diameter: 10 um}",
            NormalPSD(mean_diameter=5e-5, std_diameter=5e-6, min_diameter=1e-5),
        ),
        (
            "{kind: table, diameters: [10 um, 20 um, 40 um], volume_fractions: [1, 2, 1]}",
            TablePSD(diameters=(1e-5, 2e-5, 4e-5), volume_fractions=(0.25, 0.5, 0.25)),
        ),
    ],
)
def test_other_size_distributions(tmp_path, sd, expected):
    cfg = load_job_config(write(tmp_path, with_pores(sd)))
    assert cfg.geometry.pores.size_distribution == expected


def test_pores_file_is_resolved_against_the_config_folder(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "pores.csv").write_text("x_m,y_m,z_m,a_m,b_m,c_m\n")
    path = write(tmp_path / "sub", "geometry: {box: [1 mm, 1 mm, 1 mm], pores_file: pores.csv}\n")
    cfg = load_job_config(path)
    assert cfg.geometry.pores is None
    assert cfg.geometry.pores_file == (tmp_path / "sub" / "pores.csv").resolve()


# ------------------------------------------------------------------ one problem each
def test_negative_diameter(tmp_path):
    path = write(tmp_path, with_pores("{kind: monodisperse, diameter: -5 um}"))
    probs = problems_of(
        path,
        "job.yaml:4: geometry.pores.size_distribution.diameter: "
        "must satisfy diameter > 0 m, but got '-5 um'",
    )
    assert len(probs) == 1


def test_negative_min_diameter(tmp_path):
    path = write(
        tmp_path,
        with_pores(
            "{kind: exponential, mean_diameter: 75 um, min_diameter: -20 um, max_diameter: 400 um}"
        ),
    )
    problems_of(
        path,
        "job.yaml:4: geometry.pores.size_distribution.min_diameter: "
        "must satisfy min_diameter > 0 m, but got '-20 um'",
    )


def test_swapped_min_max_diameters(tmp_path):
    path = write(
        tmp_path,
        with_pores(
            "{kind: exponential, mean_diameter: 75 um, min_diameter: 400 um, max_diameter: 20 um}"
        ),
    )
    probs = problems_of(
        path,
        "job.yaml:4: geometry.pores.size_distribution.max_diameter: must "
        "satisfy min_diameter < max_diameter (min_diameter = 0.0004 m), "
        "but got '20 um'",
    )
    assert len(probs) == 1


def test_mean_outside_truncation(tmp_path):
    path = write(
        tmp_path,
        with_pores(
            "{kind: exponential, mean_diameter: 1 mm, min_diameter: 20 um, max_diameter: 400 um}"
        ),
    )
    problems_of(
        path,
        "job.yaml:4: geometry.pores.size_distribution.mean_diameter: must satisfy "
        "min_diameter < mean_diameter < max_diameter",
    )


def test_lognormal_min_above_median(tmp_path):
    path = write(
        tmp_path,
        with_pores("{kind: lognormal, median_diameter: 50 um, sigma: 0.5, min_diameter: 60 um}"),
    )
    problems_of(
        path,
        "geometry.pores.size_distribution.min_diameter: must satisfy "
        "min_diameter < median_diameter (median_diameter = 5e-05 m), but got '60 um'",
    )


@pytest.mark.parametrize("value", ["0", "1", "1.5", "-0.1"])
def test_porosity_out_of_range(tmp_path, value):
    path = write(tmp_path, with_pores("{kind: monodisperse, diameter: 100 um}", value))
    problems_of(
        path, f"job.yaml:5: geometry.pores.porosity: must satisfy 0 < porosity < 1, but got {value}"
    )


def test_unknown_kind(tmp_path):
    path = write(tmp_path, with_pores("{kind: weibull, scale: 3}"))
    problems_of(
        path,
        "job.yaml:4: geometry.pores.size_distribution.kind: unknown kind (allowed: "
        "exponential, lognormal, normal, monodisperse, table), but got 'weibull'",
    )


def test_missing_required_keys(tmp_path):
    path = write(
        tmp_path,
        "geometry:\n  box: [1 mm, 1 mm, 1 mm]\n  pores:\n"
        "    size_distribution: {kind: exponential, mean_diameter: 75 um}\n",
    )
    probs = problems_of(
        path, "job.yaml:3: geometry.pores.porosity: required key is missing, but got nothing"
    )
    assert probs[1].endswith(
        "job.yaml:4: geometry.pores.size_distribution.min_diameter: "
        "required key is missing, but got nothing"
    )
    assert len(probs) == 3  # porosity, min_diameter, max_diameter


def test_unknown_key_with_did_you_mean(tmp_path):
    path = write(tmp_path, MINIMAL + "    expnsion: 1.2\n")
    problems_of(
        path,
        "job.yaml:6: geometry.pores.expnsion: unknown key, did you mean "
        "'expansion'? (allowed: asphericity, expansion, orientation, phase, "
        "porosity, shape, size_distribution, texture), but got 'expnsion'",
    )


def test_unknown_key_without_close_match(tmp_path):
    path = write(tmp_path, MINIMAL + "colour: blue\n")
    probs = problems_of(
        path, "job.yaml:6: colour: unknown key (allowed: geometry, mesh, solver), but got 'colour'"
    )
    assert "did you mean" not in probs[0]


def test_duplicate_key_reports_both_lines(tmp_path):
    path = write(tmp_path, MINIMAL + "    porosity: 0.6\n")
    problems_of(
        path,
        "job.yaml:6: geometry.pores.porosity: duplicate key (first on line 5, "
        "again on line 6), but got 'porosity'",
    )


def test_merge_keys_may_be_overridden(tmp_path):
    text = MINIMAL + "solver:\n  radiation: {<<: {enabled: false, model: gray}, model: paper}\n"
    cfg = load_job_config(write(tmp_path, text))
    assert cfg.solver.radiation.enabled is False and cfg.solver.radiation.model == "paper"


def test_wrong_unit(tmp_path):
    path = write(tmp_path, with_pores("{kind: monodisperse, diameter: 75 K}"))
    problems_of(
        path,
        "job.yaml:4: geometry.pores.size_distribution.diameter: unit 'K' is not a "
        "length unit (units m, mm, um, nm), but got '75 K'",
    )


def test_missing_unit_in_string(tmp_path):
    path = write(tmp_path, MINIMAL + "solver: {resolution: '10'}\n")
    problems_of(
        path, "job.yaml:6: solver.resolution: missing unit; expected a length such as '75 um'"
    )


@pytest.mark.parametrize(
    "line, match",
    [
        (
            "    porosity: '0.5'",
            "job.yaml:5: geometry.pores.porosity: expected a number, but got '0.5'",
        ),
        (
            "    porosity: 50 %",
            "geometry.pores.porosity: expected a plain number without unit, but got '50 %'",
        ),
        ("    porosity: true", "geometry.pores.porosity: expected a number, but got True"),
    ],
)
def test_wrong_type_for_porosity(tmp_path, line, match):
    path = write(tmp_path, MINIMAL.replace("    porosity: 0.5", line))
    problems_of(path, match)


@pytest.mark.parametrize(
    "line, match",
    [
        ("  seed: 1.0", "job.yaml:2: geometry.seed: expected an integer >= 0, but got 1.0"),
        ("  seed: -1", "job.yaml:2: geometry.seed: must satisfy seed >= 0, but got -1"),
        (
            "  packing: [1, 2]",
            "job.yaml:2: geometry.packing: expected a mapping with keys "
            "equilibration_collisions, growth_rate, n_spheres, but got [1, 2]",
        ),
        ("  box: [1 mm, 1 mm]", "job.yaml:2: geometry.box: expected a list of 3 lengths"),
        (
            "  box: [1 mm, 0, 1 mm]",
            "job.yaml:2: geometry.box[1]: must be a positive length, but got 0",
        ),
        ("  scale: 0", "job.yaml:2: geometry.scale: must satisfy scale > 0, but got 0"),
    ],
)
def test_wrong_types_in_geometry(tmp_path, line, match):
    text = MINIMAL.replace("geometry:\n", f"geometry:\n{line}\n", 1)
    problems_of(write(tmp_path, text), match)


@pytest.mark.parametrize(
    "solver, match",
    [
        ("{direction: w}", "solver.direction: expected x, y, z or a list of distinct axes"),
        ("{direction: [x, x]}", "solver.direction[1]: repeats an axis"),
        ("{k_gas: -1 mW/m/K}", "solver.k_gas: must satisfy k_gas >= 0 W/m/K, but got '-1 mW/m/K'"),
        ("{k_solid: 1 W/m}", "solver.k_solid: unknown unit 'W/m'"),
        (
            "{radiation: {enabled: yes}}",
            "solver.radiation.enabled: expected true or false, but got 'yes'",
        ),
        (
            "{radiation: {emissivity: 0}}",
            "solver.radiation.emissivity: must satisfy 0 < emissivity <= 1, but got 0",
        ),
        ("{radiation: {model: black}}", "solver.radiation.model: must be one of paper, gray"),
        (
            "{radiation: {rays_per_element: 0}}",
            "solver.radiation.rays_per_element: must satisfy rays_per_element >= 1",
        ),
        ("{T_hot: -300 degC}", "solver.T_hot: must satisfy T_hot > 0 K"),
    ],
)
def test_bad_solver_values(tmp_path, solver, match):
    problems_of(write(tmp_path, MINIMAL + f"solver: {solver}\n"), f"job.yaml:6: {match}")


@pytest.mark.parametrize(
    "temps, key, match",
    [
        (
            "T_hot: 5 degC, T_cold: 15 degC",
            "T_hot",
            "must satisfy T_hot > T_cold (T_cold = 288.15 K)",
        ),
        (
            "T_hot: 10 degC, T_cold: 10 degC",
            "T_hot",
            "must satisfy T_hot > T_cold (T_cold = 283.15 K)",
        ),
        ("T_cold: 20 degC", "T_cold", "must satisfy T_cold < T_hot (T_hot = 288.15 K)"),
    ],
)
def test_t_hot_must_exceed_t_cold(tmp_path, temps, key, match):
    path = write(tmp_path, MINIMAL + f"solver: {{{temps}}}\n")
    problems_of(path, f"job.yaml:6: solver.{key}: {match}, but got")


def test_bad_texture_orientation_and_mesh(tmp_path):
    text = MINIMAL + (
        "    orientation: {polar: 200 deg}\n"
        "    texture: {amplitude: 1, correlation: 0.3}\n"
        "mesh: {export: geom.step, edge_length: 0 um, engine: voxels}\n"
    )
    probs = problems_of(
        write(tmp_path, text),
        "job.yaml:6: geometry.pores.orientation.polar: must satisfy "
        "0 deg <= polar <= 180 deg, but got '200 deg'",
    )
    assert [p[p.index("job.yaml") :] for p in probs[1:]] == [
        "job.yaml:7: geometry.pores.texture.amplitude: 0 <= amplitude < 1/3 must hold (the field is clipped to +-3, so the radius stays positive), but got 1",
        "job.yaml:8: mesh.export: expected a file path ending in .stl, .ply, .obj or .3mf, "
        "but got 'geom.step'",
        "job.yaml:8: mesh.edge_length: must satisfy edge_length > 0 m, but got '0 um'",
        "job.yaml:8: mesh.engine: must be one of contour, boolean, but got 'voxels'",
    ]


def test_bad_table(tmp_path):
    path = write(
        tmp_path,
        with_pores("{kind: table, diameters: [10 um, 30 um, 20 um], volume_fractions: [1, 1]}"),
    )
    probs = problems_of(
        path,
        "job.yaml:4: geometry.pores.size_distribution.diameters[2]: "
        "diameters must be strictly increasing",
    )
    assert len(probs) == 1  # the length check needs valid diameters
    path = write(
        tmp_path,
        with_pores("{kind: table, diameters: [10 um, 20 um], volume_fractions: [0, 0, 0]}"),
    )
    probs = problems_of(
        path,
        "geometry.pores.size_distribution.volume_fractions: must have a "
        "positive sum, but got [0, 0, 0]",
    )


def test_pores_and_pores_file(tmp_path):
    path = write(tmp_path, "geometry: {box: [1 mm, 1 mm, 1 mm]}\n")
    problems_of(
        path,
        "job.yaml:1: geometry.pores: required key is missing (give exactly one of "
        "pores, pores_file), but got nothing",
    )
    (tmp_path / "p.csv").write_text("x\n")
    path = write(tmp_path, MINIMAL + "  pores_file: p.csv\n")
    problems_of(path, "job.yaml:6: geometry.pores_file: cannot be given together with pores")
    path = write(tmp_path, "geometry: {box: [1 mm, 1 mm, 1 mm], pores_file: missing.csv}\n")
    problems_of(path, "job.yaml:1: geometry.pores_file: file not found")


# ------------------------------------------------------------------ file-level problems
def test_several_problems_are_all_reported(tmp_path):
    text = textwrap.dedent("""\
        geometry:
          box: [2 mm, -2 mm, 2 mm]
          seed: 1.5
          pores:
            size_distribution: {kind: exponential, mean_diameter: 75 um, min_diameter: -20 um, max_diameter: 400 um}
            porosity: 1.5
            expnsion: 1.0
        solver:
          k_gas: 26.2 K
          T_hot: 5 degC
          T_cold: 15 degC
          radiation: {enabled: yes}
        """)
    with pytest.raises(ConfigError, match=r"^8 problems in the configuration:") as info:
        load_job_config(write(tmp_path, text))
    probs = info.value.problems
    assert len(probs) == 8
    lines = [int(p.split(":")[1]) for p in probs]
    assert lines == [2, 3, 5, 6, 7, 9, 10, 12]
    assert all(p.startswith(f"{tmp_path / 'job.yaml'}:") for p in probs)
    assert all(", but got " in p for p in probs)


def test_yaml_syntax_error(tmp_path):
    path = write(tmp_path, "geometry:\n  box: [1 mm, 1 mm\n  seed: 1\n")
    with pytest.raises(ConfigError, match=r"job\.yaml:\d+: \(yaml\): invalid YAML") as info:
        load_job_config(path)
    assert len(info.value.problems) == 1


@pytest.mark.parametrize(
    "text, match",
    [
        (
            "geometry: !!python/object:os.system {}\n",
            "job.yaml:1: (yaml): invalid YAML (unsupported tag",
        ),
        ("a: 1\n---\nb: 2\n", "job.yaml:2: (yaml): invalid YAML (expected a single document"),
        ("geometry:\n\tbox: 1\n", "job.yaml:2: (yaml): invalid YAML"),
    ],
)
def test_unsafe_or_odd_yaml_is_rejected(tmp_path, text, match):
    assert len(problems_of(write(tmp_path, text), match)) == 1


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match=r"nope\.yaml: \(file\): cannot read the configuration"):
        load_job_config(tmp_path / "nope.yaml")


@pytest.mark.parametrize(
    "text, shown", [("- 1\n- 2\n", "[1, 2]"), ("", "None"), ("just text\n", "'just text'")]
)
def test_top_level_must_be_a_mapping(tmp_path, text, shown):
    problems_of(
        write(tmp_path, text),
        f"job.yaml:1: (top level): expected a mapping with keys "
        f"geometry, mesh, solver, but got {shown}",
    )


# ------------------------------------------------------------------ dicts and round trip
def test_from_dict_reports_without_line_numbers():
    data = {
        "geometry": {
            "box": ["1 mm"] * 3,
            "pores": {
                "size_distribution": {"kind": "monodisperse", "diameter": "1 um"},
                "porosity": 1.5,
            },
        }
    }
    with pytest.raises(ConfigError) as info:
        job_config_from_dict(data, source="study.yaml#base")
    assert info.value.problems == [
        "study.yaml#base: geometry.pores.porosity: must satisfy 0 < porosity < 1, but got 1.5"
    ]


@pytest.mark.parametrize(
    "text",
    [
        FULL,
        MINIMAL + "    orientation: {polar: 30 deg, azimuth: 10 deg}\n"
        "    texture: {amplitude: 0.1, correlation: 0.5}\n"
        "solver: {direction: [y, x], radiation: {enabled: false, model: gray}}\n"
        "mesh: {export: a.ply, edge_length: 3 um}\n",
        with_pores(
            "{kind: table, diameters: [1 um, 2 um, 3 um], volume_fractions: [0.1, 0.7, 0.3]}"
        ),
        with_pores("{kind: lognormal, median_diameter: 5 um, sigma: 0.3, max_diameter: 1 mm}"),
    ],
)
def test_round_trip(tmp_path, text):
    cfg = load_job_config(write(tmp_path, text))
    data = job_config_to_dict(cfg)
    assert job_config_from_dict(data) == cfg
    assert job_config_to_dict(job_config_from_dict(data)) == data
    assert data["solver"]["k_gas"] == 0.0262
    assert isinstance(data["solver"]["direction"], list)


def test_round_trip_with_pores_file(tmp_path):
    (tmp_path / "pores.csv").write_text("x_m\n")
    cfg = load_job_config(write(tmp_path, "geometry: {box: [1, 1, 1], pores_file: pores.csv}\n"))
    data = job_config_to_dict(cfg)
    assert "pores" not in data["geometry"] and isinstance(data["geometry"]["pores_file"], str)
    assert job_config_from_dict(data) == cfg


def test_configs_are_frozen_and_checked_in_python(tmp_path):
    cfg = load_job_config(write(tmp_path, MINIMAL))
    with pytest.raises(AttributeError):
        cfg.geometry.seed = 2  # type: ignore[misc]
    with pytest.raises(ValueError):
        ExponentialPSD(mean_diameter=1e-5, min_diameter=2e-5, max_diameter=1e-4)


# ---------------------------------------------------------------- shape and frame
def test_shape_roll_and_spread_parse(tmp_path):
    text = MINIMAL + (
        "    shape: {elongation: 1.5, flattening: 3}\n"
        "    orientation: {polar: 90 deg, azimuth: 0 deg, roll: 30 deg, concentration: 20,"
        " short_concentration: 5}\n"
    )
    p = load_job_config(write(tmp_path, text)).geometry.pores
    assert (p.shape.elongation, p.shape.flattening) == (1.5, 3.0)
    assert p.aspect_ratios == (1.5, 3.0)
    assert p.orientation.roll == pytest.approx(math.radians(30))
    assert (p.orientation.concentration, p.orientation.short_concentration) == (20.0, 5.0)
    # the canonical dict parses back to the same config (a study's stored config.json)
    cfg = load_job_config(write(tmp_path, text))
    assert job_config_from_dict(job_config_to_dict(cfg)) == cfg


def test_asphericity_is_the_shape_of_equal_ratios(tmp_path):
    p = load_job_config(write(tmp_path, MINIMAL + "    asphericity: 1.4\n")).geometry.pores
    assert p.shape is None and p.aspect_ratios == (1.4, 1.4)


@pytest.mark.parametrize(
    "lines, match",
    [
        (
            "    asphericity: 1.5\n    shape: {flattening: 2}\n",
            "job.yaml:6: geometry.pores.asphericity: cannot be given together with shape",
        ),
        (
            "    shape: {flattening: 0.5}\n",
            "job.yaml:6: geometry.pores.shape.flattening: must satisfy flattening >= 1, but got 0.5",
        ),
        (
            "    shape: {elongaton: 2}\n",
            "geometry.pores.shape.elongaton: unknown key, did you mean 'elongation'?",
        ),
        (
            "    orientation: {polar: 90 deg, short_concentration: 3}\n",
            "job.yaml:6: geometry.pores.orientation.short_concentration: needs `roll`",
        ),
        (
            "    orientation: {polar: 90 deg, roll: 1.2}\n",
            "job.yaml:6: geometry.pores.orientation.roll: write the angle with its unit",
        ),
        (
            "    orientation: {polar: 90 deg, concentration: -1}\n",
            "job.yaml:6: geometry.pores.orientation.concentration: must satisfy concentration >= 0",
        ),
    ],
)
def test_bad_shape_and_frame(tmp_path, lines, match):
    problems_of(write(tmp_path, MINIMAL + lines), match)

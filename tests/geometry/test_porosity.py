"""Fixed-porosity calibration and the generate command."""

from __future__ import annotations

import json

import numpy as np
import pytest

from optiporous.cli import main
from optiporous.config import job_config_from_dict
from optiporous.errors import OptiporousError
from optiporous.geometry.porosity import generate_pores


def _geometry(
    porosity,
    expansion=1.0,
    asphericity=1.0,
    orientation="random",
    texture=None,
    box="0.6 mm",
    scale=1.0,
):
    pores = {
        "size_distribution": {"kind": "monodisperse", "diameter": "100 um"},
        "porosity": porosity,
        "expansion": expansion,
        "asphericity": asphericity,
        "orientation": orientation,
    }
    if texture:
        pores["texture"] = texture
    d = {
        "geometry": {
            "box": [box, box, box],
            "seed": 3,
            "pores": pores,
            "packing": {"equilibration_collisions": 10, "growth_rate": 0.05},
            "scale": scale,
        }
    }
    return job_config_from_dict(d).geometry


def test_closed_cells_porosity_equals_packing_fraction():
    cg = generate_pores(_geometry(0.45))
    assert cg.porosity == pytest.approx(0.45, abs=1e-9)
    assert cg.porosity_error == 0.0


@pytest.mark.parametrize(
    "target, expansion, asphericity",
    [
        (0.75, 1.3, 1.0),
        (0.75, 2.0, 1.0),
        (0.5, 1.0, 2.0),
        (0.75, 1.5, 1.5),
        (0.75, 3.0, 2.5),
        (0.9, 3.0, 1.0),
    ],
)
def test_calibrated_porosity_on_target(target, expansion, asphericity):
    from optiporous.geometry.implicit import union_porosity

    cg = generate_pores(_geometry(target, expansion, asphericity))
    assert abs(cg.porosity - target) <= 0.005
    # independent re-estimate with other random points
    p, err, _ = union_porosity(cg.pores, target_error=1e-3, rng=123)
    assert abs(p - target) <= 0.005 + 3 * err


def test_calibration_with_texture_and_orientation():
    cg = generate_pores(
        _geometry(0.7, 1.4, 1.5, {"polar": "90 deg"}, {"amplitude": 0.1, "correlation": 0.4})
    )
    assert abs(cg.porosity - 0.7) <= 0.005


@pytest.mark.parametrize(
    "shape, orientation",
    [
        ({"elongation": 1.0, "flattening": 3.0}, {"polar": "90 deg", "roll": "0 deg"}),
        ({"elongation": 2.0, "flattening": 1.5}, {"polar": "30 deg", "concentration": 2.0}),
    ],
)
def test_calibration_over_the_shape_space(shape, orientation):
    """Oblate pores flat across the heat flow and spread triaxial ones reach the target."""
    from optiporous.geometry.implicit import union_porosity

    g = _geometry(0.75, 1.5, 1.0, orientation)
    d = {"geometry": {**_as_dict(g), "pores": {**_as_dict(g)["pores"], "shape": shape}}}
    d["geometry"]["pores"].pop("asphericity")
    cg = generate_pores(job_config_from_dict(d).geometry)
    assert abs(cg.porosity - 0.75) <= 0.005
    a, c, b = cg.pores.semi_axes.T
    np.testing.assert_allclose(
        (a / b, b / c), [[shape["elongation"]] * cg.pores.n, [shape["flattening"]] * cg.pores.n]
    )
    p, err, _ = union_porosity(cg.pores, target_error=1e-3, rng=123)
    assert abs(p - 0.75) <= 0.005 + 3 * err


def _as_dict(geometry) -> dict:
    from optiporous.config.job import job_config_to_dict
    from optiporous.config.schema import JobConfig

    return job_config_to_dict(JobConfig(geometry=geometry))["geometry"]


def test_closed_cells_beyond_jamming_fail_with_advice():
    with pytest.raises(OptiporousError, match=r"expansion > 1"):
        generate_pores(_geometry(0.75))


def test_unreachable_with_small_expansion_fails_clearly():
    with pytest.raises(OptiporousError, match=r"not reachable with expansion 1\.05"):
        generate_pores(_geometry(0.97, 1.05))


def test_generate_cli_writes_outputs(tmp_path, capsys):
    cfg = tmp_path / "job.yaml"
    cfg.write_text("""\
geometry:
  box: [0.5 mm, 0.5 mm, 0.5 mm]
  seed: 2
  pores:
    size_distribution: {kind: monodisperse, diameter: 100 um}
    porosity: 0.7
    expansion: 1.3
  packing: {equilibration_collisions: 10, growth_rate: 0.05}
""")
    assert main(["generate", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert abs(m["porosity"] - 0.7) <= 0.005
    assert m["n_pores"] > 0 and 0 < m["open_cell_fraction"] <= 1
    assert (tmp_path / "out" / "slices.png").read_bytes()[:4] == b"\x89PNG"
    lines = (tmp_path / "out" / "pores.csv").read_text().splitlines()
    assert lines[0] == "x_m,y_m,z_m,a_m,b_m,c_m,qw,qx,qy,qz" and len(lines) == m["n_pores"] + 1


def test_generate_with_mesh_export_matches_implicit_porosity(tmp_path):
    import trimesh

    cfg = tmp_path / "job.yaml"
    cfg.write_text("""\
geometry:
  box: [0.4 mm, 0.4 mm, 0.4 mm]
  seed: 5
  pores:
    size_distribution: {kind: monodisperse, diameter: 100 um}
    porosity: 0.6
    expansion: 1.2
    asphericity: 1.3
  packing: {equilibration_collisions: 10, growth_rate: 0.05}
mesh: {export: foam.ply, edge_length: 15 um}
""")
    assert main(["generate", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    mesh = trimesh.load(tmp_path / "out" / "foam.ply")
    assert mesh.is_watertight and mesh.is_winding_consistent
    # enclosed (solid) volume of the foam vs the implicit porosity: within 1 % relative
    mesh_porosity = 1.0 - mesh.volume / 0.4**3  # the file is in mm
    assert mesh_porosity == pytest.approx(m["porosity"], rel=0.01)
    assert m["mesh"]["specific_surface_area_1_per_m"] > 0
    assert (tmp_path / "out" / "mesh.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("asphericity", 0.5, r"geometry\.pores\.asphericity"),
        ("expansion", 0.9, r"geometry\.pores\.expansion"),
        ("porosity", 0, r"geometry\.pores\.porosity"),
        ("porosity", 1, r"geometry\.pores\.porosity"),
    ],
)
def test_generate_bad_input_exit_2(tmp_path, capsys, key, value, match):
    import re

    pores = {"porosity": 0.7, "expansion": 1.3, key: value}
    lines = "".join(f"    {k}: {v}\n" for k, v in pores.items())
    cfg = tmp_path / "job.yaml"
    cfg.write_text(
        "geometry:\n  box: [0.5 mm, 0.5 mm, 0.5 mm]\n  pores:\n"
        "    size_distribution: {kind: monodisperse, diameter: 100 um}\n" + lines
    )
    rc = main(["generate", str(cfg), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and re.search(match, err), err


def test_generate_unreadable_pores_file_exit_2(tmp_path, capsys):
    (tmp_path / "pores.csv").write_text("x_m,y_m\n1,2\n")
    cfg = tmp_path / "job.yaml"
    cfg.write_text("geometry:\n  box: [1 mm, 1 mm, 1 mm]\n  pores_file: pores.csv\n")
    rc = main(["generate", str(cfg), "--out", str(tmp_path / "o"), "--quiet"])
    assert rc == 2 and "missing column" in capsys.readouterr().err


def test_scale_keeps_porosity():
    """Scaling the periodic geometry up and cropping the sample keeps the porosity up to the
    fluctuation of the smaller cropped volume (and exactly for f = 1)."""
    from optiporous.geometry.implicit import union_porosity
    from optiporous.geometry.modify import make_poreset
    from optiporous.packing import MonodispersePSD, pack

    n = 3000
    L = (n * np.pi / 6 * (1e-4) ** 3 / 0.4) ** (1 / 3)
    p = pack(
        [L] * 3,
        MonodispersePSD(1e-4),
        0.4,
        seed=2,
        n_spheres=n,
        growth_rate=0.05,
        equilibration_collisions=5,
    )
    base = make_poreset(p.centres, p.radii, p.box, expansion=1.3)
    p1, e1, _ = union_porosity(base, target_error=1e-3, rng=1)
    vals = []
    for f in (1.5, 2.0):
        scaled = make_poreset(p.centres, p.radii, p.box, expansion=1.3, scale=f)
        vals.append(union_porosity(scaled, target_error=1e-3, rng=1)[0])
    # ~n / f^3 pores in the crop: binomial-like fluctuation of the covered fraction
    for f, v in zip((1.5, 2.0), vals):
        sd = np.sqrt(p1 * (1 - p1) / (n / f**3))
        assert abs(v - p1) < 4 * sd


def test_free_volume_boolean_model_limits():
    from optiporous.geometry.porosity import model_packing_fraction, model_porosity

    for phi in (0.1, 0.3, 0.5):
        assert model_porosity(phi, 1.0) == pytest.approx(phi, abs=1e-15)  # no overlap
    assert model_porosity(1e-4, 1.5) == pytest.approx(1e-4 * 1.5**3, rel=1e-3)  # dilute
    for target in (0.6, 0.75, 0.9):
        phi = model_packing_fraction(target, 1.4)
        assert model_porosity(phi, 1.4) == pytest.approx(target, abs=1e-9)


def test_packed_bed_porosity_is_the_void_between_the_spheres(tmp_path):
    """phase: solid (packed bed): the spheres are the material, porosity = 1 - their union."""
    from optiporous.geometry.implicit import union_porosity

    g = job_config_from_dict(
        {
            "geometry": {
                "box": ["0.6 mm"] * 3,
                "seed": 3,
                "pores": {
                    "size_distribution": {"kind": "monodisperse", "diameter": "100 um"},
                    "porosity": 0.45,
                    "phase": "solid",
                },
                "packing": {"equilibration_collisions": 10, "growth_rate": 0.05},
            }
        }
    ).geometry
    cg = generate_pores(g)
    assert cg.porosity == pytest.approx(0.45, abs=1e-9)
    assert cg.packing_fraction == pytest.approx(0.55, abs=1e-9)  # spheres fill 55 %
    g2 = job_config_from_dict(
        {
            "geometry": {
                "box": ["0.6 mm"] * 3,
                "seed": 3,
                "pores": {
                    "size_distribution": {"kind": "monodisperse", "diameter": "100 um"},
                    "porosity": 0.45,
                    "phase": "solid",
                    "expansion": 1.1,
                },
                "packing": {"equilibration_collisions": 10, "growth_rate": 0.05},
            }
        }
    ).geometry
    cg2 = generate_pores(g2)
    assert abs(cg2.porosity - 0.45) <= 0.005
    union, err, _ = union_porosity(cg2.pores, target_error=1e-3, rng=9)
    assert abs((1 - union) - 0.45) <= 0.005 + 3 * err

"""Bad input never gives a traceback: mutated job, study, optimize and image configs (types,
units, ranges, keys, YAML syntax) end in a config or a ``file:line`` problem (ConfigError /
OptiporousError), never in another exception.  Seeded (``derandomize``): the same cases on
every run, about 2,400 of them."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from optiporous.errors import OptiporousError

JOB = {
    "geometry": {
        "box": ["1 mm", "1 mm", "1 mm"],
        "seed": 3,
        "pores": {
            "size_distribution": {
                "kind": "exponential",
                "mean_diameter": "75 um",
                "min_diameter": "20 um",
                "max_diameter": "400 um",
            },
            "porosity": 0.75,
            "expansion": 1.5,
            "asphericity": 1.2,
            "orientation": {"polar": "30 deg", "azimuth": "10 deg"},
            "texture": {"amplitude": 0.1, "correlation": 0.5},
        },
        "packing": {"equilibration_collisions": 50, "growth_rate": 0.05},
    },
    "solver": {
        "direction": ["x", "z"],
        "resolution": "25 um",
        "k_solid": "395.2 mW/m/K",
        "T_hot": "15 degC",
        "T_cold": "5 degC",
        "radiation": {"enabled": True, "emissivity": 0.9, "rays_per_element": 64},
        "particles": "auto",
    },
    "mesh": {"export": "pores.stl", "engine": "contour"},
}
STUDY = {
    "study": "fuzz",
    "base": JOB,
    "design": {
        "product": {"geometry.pores.porosity": {"linspace": [0.6, 0.8, 3]}},
        "zip": {
            "solver.T_hot": {"values": ["15 degC", "1005 K"]},
            "solver.T_cold": {"values": ["5 degC", "995 K"]},
        },
    },
    "replicates": 2,
    "seed": 7,
    "executor": {"kind": "process", "workers": 2},
    "on_error": "continue",
    "output": "out",
}
OPTIMIZE = {
    "study": "fuzz",
    "base": JOB,
    "replicates": 2,
    "output": "out",
    "optimize": {
        "objective": "k_eff_W_mK",
        "variables": {
            "geometry.pores.asphericity": [1.0, 2.0],
            "geometry.pores.orientation.polar": ["0 deg", "90 deg"],
        },
        "initial": {"geometry.pores.asphericity": 1.5},
        "algorithm": "LN_BOBYQA",
        "max_evals": 10,
    },
}
IMAGE = {
    "image": {"path": "scan.npy", "voxel_size": "5 um", "pore": {"value": 1}},
    "spheres": {"min_radius": "2 um"},
    "solver": {"direction": "z", "extrapolation": "none", "radiation": {"enabled": False}},
}

#: Values a mutation puts anywhere: wrong types, units, ranges, sizes, non-finite numbers.
VALUES = st.sampled_from(
    [
        None,
        True,
        False,
        0,
        -1,
        1,
        2,
        3,
        10**30,
        -(10**30),
        1e308,
        -1e-300,
        0.5,
        math.inf,
        "nan",
        "inf",
        "",
        "abc",
        "1 mm",
        "5 parsecs",
        "-5 K",
        "30 deg",
        "1e999 m",
        "0 um",
        "200 mW/m/K",
        "x",
        "random",
        [],
        {},
        [1, 2],
        [1, 2, 3],
        ["a", "b", "c"],
        {"a": 1},
        {"values": []},
        {"linspace": [0, 1, 10**9]},
        {"range": [0, 1e12, 1]},
        {"logspace": [0, 1]},
        {"kind": "lhs", "n": 10**9},
        {"kind": "bogus"},
    ]
)


def _paths(d, prefix=()):
    out = [prefix] if prefix else []
    if isinstance(d, dict):
        for k, v in d.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            out += _paths(v, (*prefix, i))
    return out


def _mutate(doc, draw):
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        action = draw(st.sampled_from(["set", "set", "delete", "unknown"]))
        if action == "set":
            parent[path[-1]] = copy.deepcopy(draw(VALUES))
        elif action == "delete" and isinstance(parent, dict):
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[draw(st.sampled_from(["bogus", "seeed", "porosty", "kind"]))] = copy.deepcopy(
                draw(VALUES)
            )
    return doc


@st.composite
def _documents(draw, base):
    text = yaml.safe_dump(_mutate(base, draw), sort_keys=False, allow_unicode=True)
    if draw(st.integers(0, 9)) == 0:  # YAML syntax: a character inserted or a line cut
        i = draw(st.integers(0, len(text)))
        text = text[:i] + draw(st.sampled_from([":", "\t", "[", "{", "'", "&a", "*b", "\n  -"]))
        text += text[i:] if draw(st.booleans()) else ""
    return text


def _loads_or_refuses(load, path: Path) -> None:
    try:
        load(path)
    except OptiporousError as e:  # ConfigError included: the problems, with file and line
        assert str(e), "an error without a message"
        assert "Traceback" not in str(e)


FUZZ = settings(
    max_examples=600,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@FUZZ
@given(text=_documents(JOB))
def test_mutated_job_configs_load_or_are_refused(tmp_path, text):
    from optiporous.config.job import load_job_config

    path = tmp_path / "job.yaml"
    path.write_text(text)
    _loads_or_refuses(load_job_config, path)
    _loads_or_refuses(lambda p: load_job_config(p, solver=False), path)


@FUZZ
@given(text=_documents(STUDY))
def test_mutated_studies_load_or_are_refused(tmp_path, text):
    from optiporous.study.schema import load_study

    path = tmp_path / "study.yaml"
    path.write_text(text)
    _loads_or_refuses(load_study, path)


@FUZZ
@given(text=_documents(OPTIMIZE))
def test_mutated_optimize_blocks_load_or_are_refused(tmp_path, text):
    from optiporous.optimize.spec import parse_optimize
    from optiporous.study.schema import load_study

    path = tmp_path / "opt.yaml"
    path.write_text(text)
    _loads_or_refuses(lambda p: load_study(p, optimize=parse_optimize), path)


@FUZZ
@given(text=_documents(IMAGE))
def test_mutated_image_configs_load_or_are_refused(tmp_path, text):
    from optiporous.analysis.config import load_image_config

    np.save(tmp_path / "scan.npy", np.zeros((8, 8, 8), np.uint8))
    path = tmp_path / "image.yaml"
    path.write_text(text)
    _loads_or_refuses(load_image_config, path)


@pytest.mark.parametrize("command", ["plan", "solve", "pack", "generate"])
def test_a_bad_file_exits_2_from_the_command_line(tmp_path, capsys, command):
    from optiporous.cli import main

    path = tmp_path / "bad.yaml"
    path.write_text("geometry: {box: [1 mm, 1 mm], seed: -1}\nsolver: {k_gas: 5 parsecs}\n")
    assert (
        main([command, str(path), *(["--out", str(tmp_path / "o")] if command != "plan" else [])])
        == 2
    )
    err = capsys.readouterr().err
    assert "bad.yaml:1" in err and "Traceback" not in err

"""Strict study loading: every problem at once, with file:line, key, rule and value."""

from __future__ import annotations

import re
import sys

import numpy as np
import pytest
from study_helpers import BASE, write_study

from optiporous.cli import main
from optiporous.errors import ConfigError
from optiporous.study.schema import ExecutorSpec, load_study

LINE = "geometry.pores.expansion: {values: [1.0, 1.2]}"


def _problems(tmp_path, text):
    with pytest.raises(ConfigError) as ei:
        load_study(write_study(tmp_path, text))
    return str(ei.value)


@pytest.mark.parametrize(
    "design, match",
    [
        (
            "geometry.pores.expansion: {logspace: [0, 2, 3]}",
            r"s\.yaml:\d+: design\.product\."
            r"geometry\.pores\.expansion\.logspace: logspace bounds must be > 0",
        ),
        ("geometry.pores.expansion: {linspace: [1, 2]}", r"expected three numbers"),
        (
            "geometry.pores.expansion: {values: [0.5]}",
            r"s\.yaml:15: design\.product\.geometry\."
            r"pores\.expansion\.values\[0\]: the value geometry\.pores\.expansion = 0\.5 gives an "
            r"invalid job: geometry\.pores\.expansion: must satisfy expansion >= 1, but got 0\.5",
        ),
        (
            "geometry.pores.porosty: {values: [0.3]}",
            r"s\.yaml:15: design\.product\.geometry\.pores"
            r"\.porosty: not a key of the job config: geometry\.pores\.porosty: unknown key, did you "
            r"mean 'porosity'\?",
        ),
        (
            "geometry.pores.expansion: {linspace: [0.5, 1.5, 3]}",
            r"the end value geometry\.pores"
            r"\.expansion = 0\.5 gives an invalid job",
        ),
        ("solver.resolution: {values: [35 um]}", r"whole spacings"),
    ],
)
def test_bad_design_names_file_line_and_key(tmp_path, design, match):
    with pytest.raises(ConfigError, match=match):
        load_study(write_study(tmp_path, BASE.replace(LINE, design)))


def test_combination_problems_are_found(tmp_path):
    # each value is fine with the base, but a 0.2 mm box has no whole 80 um spacings
    text = BASE.replace(
        LINE,
        "geometry.box: {values: [[0.4 mm, 0.4 mm, 0.4 mm], "
        "[0.2 mm, 0.2 mm, 0.2 mm]]}\n    solver.resolution: "
        "{values: [40 um, 80 um]}",
    )
    msg = _problems(tmp_path, text)
    assert "1 problem" in msg
    assert (
        "s.yaml:13: design: the design point geometry.box = ['0.2 mm', '0.2 mm', '0.2 mm'], "
        "solver.resolution = '80 um' gives an invalid job: solver.resolution: must divide "
        "every box edge into whole spacings" in msg
    )


def test_all_problems_at_once(tmp_path):
    text = (
        BASE.replace("replicates: 2", "replicates: 0\nreplicate: 2")
        .replace("seed: 3", "seed: -1\non_error: halt")
        .replace("executor: {kind: serial}", "executor: {kind: slurm, workers: 0}")
        .replace(LINE, "geometry.pores.porosty: {values: [0.3]}")
    )
    msg = _problems(tmp_path, text)
    assert "7 problems" in msg, msg
    for part in (
        "replicates: must be an integer >= 1, but got 0",
        "replicate: unknown key, did you mean 'replicates'?",
        "seed: must be an integer >= 0, but got -1",
        "on_error: must be continue",
        "executor.kind: must be one of serial, process, dask, but got 'slurm'",
        "executor.workers: the number of worker processes must be an integer >= 1",
        "did you mean 'porosity'",
    ):
        assert part in msg


def test_duplicate_keys_and_bad_base(tmp_path):
    text = BASE.replace("seed: 3", "seed: 3\nseed: 4").replace("porosity: 0.5", "porosity: 1.5")
    msg = _problems(tmp_path, text)
    assert re.search(r"s\.yaml:\d+: seed: duplicate key", msg)
    assert re.search(
        r"s\.yaml:8: base\.geometry\.pores\.porosity: must satisfy 0 < porosity "
        r"< 1, but got 1\.5",
        msg,
    )


def test_optimize_block_is_accepted_and_ignored(tmp_path):
    text = BASE + (
        "optimize:\n  objective: k_eff_W_mK\n  variables: "
        "{geometry.pores.asphericity: [1.0, 2.0]}\n  algorithm: LN_BOBYQA\n"
    )
    st = load_study(write_study(tmp_path, text))
    assert st.optimize["algorithm"] == "LN_BOBYQA" and len(st.jobs) == 4
    msg = _problems(tmp_path, BASE + "optimize: 3\n")
    assert "optimize: expected a mapping" in msg


def test_executor_spec_and_overrides(tmp_path):
    st = load_study(
        write_study(
            tmp_path,
            BASE.replace(
                "executor: {kind: serial}", "executor: {kind: dask, scheduler: 'tcp://h:8786'}"
            ),
        )
    )
    assert st.executor == ExecutorSpec("dask", None, "tcp://h:8786")
    assert st.executor.override(kind="process", workers=3) == ExecutorSpec("process", 3, None)
    assert ExecutorSpec().override(scheduler="tcp://x:1").kind == "dask"
    from optiporous.errors import OptiporousError

    with pytest.raises(OptiporousError, match="--scheduler needs --executor dask"):
        ExecutorSpec().override(kind="serial", scheduler="tcp://x:1")
    msg = _problems(
        tmp_path,
        BASE.replace(
            "executor: {kind: serial}", "executor: {kind: process, scheduler: 'tcp://h:1'}"
        ),
    )
    assert "executor.scheduler: a scheduler address needs kind: dask" in msg


@pytest.mark.parametrize("command", ["plan", "run"])
def test_cli_bad_study_exits_2_with_file_line(tmp_path, capsys, command):
    study = write_study(tmp_path, BASE.replace(LINE, "geometry.pores.porosty: {values: [0.3]}"))
    assert main([command, str(study)]) == 2
    err = capsys.readouterr().err
    assert (
        re.search(
            r"s\.yaml:15: design\.product\.geometry\.pores\.porosty: .*did you mean "
            r"'porosity'",
            err,
        )
        and "Traceback" not in err
    )
    assert not (tmp_path / "out").exists()  # nothing ran, nothing was written


def test_cli_bad_yaml_exits_2(tmp_path, capsys):
    p = tmp_path / "bad.yaml"
    p.write_text("study: x\nbase: {geometry: [\n")
    assert main(["run", str(p)]) == 2
    assert re.search(r"bad\.yaml:\d+: \(yaml\): invalid YAML", capsys.readouterr().err)


def test_cli_missing_dask_exits_2_with_the_fix(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # import fails
    study = write_study(tmp_path, BASE)
    assert main(["run", str(study), "--executor", "dask"]) == 2
    err = capsys.readouterr().err
    assert "pip install 'optiporous[dask]'" in err and "--executor process" in err


def test_cli_bad_workers_exits_2(tmp_path, capsys):
    assert main(["run", str(write_study(tmp_path, BASE)), "--workers", "0"]) == 2
    assert "--workers must be >= 1" in capsys.readouterr().err


def test_quickstart_study_is_valid():
    from pathlib import Path

    st = load_study(Path(__file__).parents[2] / "studies" / "quickstart.yaml")
    assert len(st.jobs) == 6 and st.keys == ["geometry.pores.porosity"]


def test_every_sampled_point_is_checked_against_the_rules_across_keys(tmp_path):
    # each bound is fine with the base, but points with min_diameter >= mean_diameter are not:
    # the points are checked one by one (the parse reuses the unchanged keys of the last
    # clean point), so the count must equal the rule applied to every sampled point
    design = (
        "  sampler:\n    kind: lhs\n    n: 64\n    seed: 5\n    bounds: "
        "{geometry.pores.size_distribution.min_diameter: [20 um, 90 um], "
        "geometry.pores.size_distribution.mean_diameter: [40 um, 100 um]}\n"
    )
    text = BASE.replace("  product:\n    " + LINE + "\n", design).replace(
        "{kind: monodisperse, diameter: 100 um}",
        "{kind: exponential, mean_diameter: 100 um, min_diameter: 20 um, max_diameter: 400 um}",
    )
    msg = _problems(tmp_path, text)
    from optiporous.study.space import sample_unit_cube

    u = sample_unit_cube("lhs", 2, 64, 5)
    bad = int(np.sum(20 + 70 * u[:, 0] >= 40 + 60 * u[:, 1]))
    assert 0 < bad < 64
    assert f"{bad} of 64 design points give invalid jobs" in msg
    assert (
        msg.count(
            "gives an invalid job: geometry.pores.size_distribution.mean_diameter: "
            "must satisfy min_diameter < mean_diameter"
        )
        == 8
    )  # the first 8 shown


def test_a_sampler_without_a_seed_takes_the_study_seed(tmp_path):
    from optiporous.config.load import Context
    from optiporous.study.space import parse_design

    sampler = {"kind": "lhs", "n": 4, "bounds": {"geometry.pores.expansion": [1.0, 1.4]}}
    text = BASE.replace(
        "  product:\n    " + LINE + "\n",
        "  sampler: {kind: lhs, n: 4, bounds: {geometry.pores.expansion: [1.0, 1.4]}}\n",
    )
    st = load_study(write_study(tmp_path, text))
    assert st.seed == 3
    want = parse_design(Context("x"), ("design",), {"sampler": sampler}, root_seed=3)
    assert st.space.axes[0].values == want.axes[0].values
    assert (
        st.space.axes[0].values
        != parse_design(Context("x"), ("design",), {"sampler": sampler}).axes[0].values
    )

"""Angles in degrees wherever a person reads or writes them: tables, plan, progress lines;
in files an angle needs its unit (a bare number would be radians), while stored configs and
Python dicts keep SI numbers."""

from __future__ import annotations

import io
import json
import math

import pandas as pd
import pytest
from study_helpers import BASE, write_study

from optiporous.cli import main
from optiporous.config import job_config_from_dict, load_job_config
from optiporous.errors import ConfigError
from optiporous.study import display
from optiporous.study.runner import run_study

ANGLED = BASE.replace(
    "      porosity: 0.5\n",
    "      porosity: 0.5\n      asphericity: 1.5\n      orientation: {polar: 0 deg}\n",
).replace(
    "geometry.pores.expansion: {values: [1.0, 1.2]}",
    "geometry.pores.orientation.polar: {values: [0 deg, 45 deg]}",
)


def test_the_angle_keys_come_from_the_spec():
    assert display.is_angle("geometry.pores.orientation.polar")
    assert display.is_angle("geometry.pores.orientation.azimuth")
    assert not display.is_angle("geometry.pores.porosity") and not display.is_angle("nope.x")
    assert (
        display.column("geometry.pores.orientation.polar") == "geometry.pores.orientation.polar_deg"
    )
    assert display.shown("geometry.pores.orientation.polar", math.pi / 4) == 45.0
    assert display.shown("geometry.pores.expansion", 1.5) == 1.5
    assert display.format_value("geometry.pores.orientation.polar", math.pi / 8) == "22.5 deg"
    assert display.written("geometry.pores.orientation.polar", math.pi / 2) == "90 deg"


def test_tables_plan_and_progress_show_degrees(tmp_path, fake, capsys):
    study = write_study(tmp_path, ANGLED)
    err = io.StringIO()
    run_study(study, stream=err)
    assert "geometry.pores.orientation.polar=45 deg" in err.getvalue()
    df = pd.read_csv(tmp_path / "out" / "results.csv")
    assert list(df.columns[:2]) == ["geometry.pores.orientation.polar_deg", "replicate"]
    assert list(df["geometry.pores.orientation.polar_deg"]) == [0.0, 0.0, 45.0, 45.0]
    s = pd.read_csv(tmp_path / "out" / "summary.csv")
    assert list(s["geometry.pores.orientation.polar_deg"]) == [0.0, 45.0]
    assert (tmp_path / "out" / "polar.png").exists()
    capsys.readouterr()
    assert main(["plan", str(study)]) == 0
    assert "geometry.pores.orientation.polar=45 deg" in capsys.readouterr().out
    assert main(["plot", str(tmp_path / "out" / "results.csv")]) == 0  # reads the _deg column
    assert capsys.readouterr().out.strip().endswith("polar.png")
    # the stored config keeps SI radians, and loads again as it is
    job = df["job_id"].iloc[2]
    stored = json.loads((tmp_path / "out" / "jobs" / job / "config.json").read_text())
    assert stored["geometry"]["pores"]["orientation"]["polar"] == pytest.approx(math.pi / 4)
    assert job_config_from_dict(stored).geometry.pores.orientation.polar == pytest.approx(
        math.pi / 4
    )


def test_a_bare_angle_in_a_file_is_refused(tmp_path):
    job = tmp_path / "job.yaml"
    text = ANGLED.split("base:\n", 1)[1].split("design:")[0].replace("\n  ", "\n").lstrip()
    job.write_text(text.replace("polar: 0 deg", "polar: 45"))
    with pytest.raises(
        ConfigError,
        match=r"job.yaml:\d+: geometry.pores.orientation.polar: write the angle with its unit, e.g. '45 deg' \(a bare number would be SI: radians\), but got 45",
    ):
        load_job_config(job)
    job.write_text(text.replace("polar: 0 deg", "polar: 0"))  # zero is zero in any unit
    assert load_job_config(job).geometry.pores.orientation.polar == 0.0


@pytest.mark.parametrize(
    "design",
    [
        "geometry.pores.orientation.polar: {values: [0.5]}",
        "geometry.pores.orientation.polar: {linspace: [0, 1.5, 3]}",
    ],
)
def test_a_bare_design_angle_is_refused(tmp_path, capsys, design):
    study = write_study(
        tmp_path,
        ANGLED.replace("geometry.pores.orientation.polar: {values: [0 deg, 45 deg]}", design),
    )
    assert main(["plan", str(study)]) == 2
    assert "write the angle with its unit" in capsys.readouterr().err


def test_a_bare_angle_nested_in_a_design_mapping_is_refused(tmp_path, capsys):
    design = "geometry.pores.orientation: {values: [{polar: 0.5}]}"
    study = write_study(
        tmp_path,
        ANGLED.replace("geometry.pores.orientation.polar: {values: [0 deg, 45 deg]}", design),
    )
    assert main(["plan", str(study)]) == 2
    assert "write the angle with its unit" in capsys.readouterr().err


def test_a_stored_json_config_solves_as_it_is(tmp_path, fake):
    # the store writes SI JSON (radians): `optiporous solve jobs/<id>/config.json` reads it
    run_study(write_study(tmp_path, ANGLED), stream=io.StringIO())
    job = pd.read_csv(tmp_path / "out" / "results.csv")["job_id"].iloc[2]
    cfg = load_job_config(tmp_path / "out" / "jobs" / job / "config.json")
    assert cfg.geometry.pores.orientation.polar == pytest.approx(math.pi / 4)

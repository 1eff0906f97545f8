"""Study runner (first part): grammar, validation, cached jobs, tables."""
from __future__ import annotations

import pandas as pd
import pytest

from optiporous.cli import main
from optiporous.config.load import Context
from optiporous.errors import ConfigError
from optiporous.study.runner import load_study
from optiporous.study.space import expand_product

BASE = """\
study: t
base:
  geometry:
    box: [0.4 mm, 0.4 mm, 0.4 mm]
    pores:
      size_distribution: {kind: monodisperse, diameter: 100 um}
      porosity: 0.5
    packing: {equilibration_collisions: 5, growth_rate: 0.05}
design:
  product:
    geometry.pores.expansion: {values: [1.0, 1.2]}
replicates: 2
seed: 3
"""


def _study(tmp_path, text, name="s.yaml"):
    p = tmp_path / name
    p.write_text(text.replace("study: t", f"study: t\noutput: {tmp_path / 'out'}"))
    return p


def test_grammar():
    ctx = Context("<t>")
    keys, pts = expand_product(ctx, ("design", "product"), {
        "a": {"linspace": [0, 1, 3]}, "b": {"logspace": [1, 100, 3]},
        "c": {"range": [1, 2, 0.5]}, "d": {"values": ["x"]}})
    assert not ctx.problems
    assert keys == ["a", "b", "c", "d"] and len(pts) == 3 * 3 * 3
    assert sorted({p[1] for p in pts}) == pytest.approx([1.0, 10.0, 100.0])
    assert sorted({p[2] for p in pts}) == [1.0, 1.5, 2.0]


@pytest.mark.parametrize("design, match", [
    ("geometry.pores.expansion: {logspace: [0, 2, 3]}", r"logspace bounds must be > 0"),
    ("geometry.pores.expansion: {linspace: [1, 2]}", r"expected three numbers"),
    ("geometry.pores.expansion: {values: [0.5]}", r"geometry\.pores\.expansion"),
    ("geometry.pores.expnsion: {values: [1.1]}", r"expnsion"),
])
def test_bad_design_names_file_line_and_key(tmp_path, design, match):
    text = BASE.replace("geometry.pores.expansion: {values: [1.0, 1.2]}", design)
    with pytest.raises(ConfigError, match=match) as ei:
        load_study(_study(tmp_path, text))
    assert "s.yaml:" in str(ei.value)


def test_unknown_top_key_and_bad_replicates_reported_together(tmp_path):
    text = BASE.replace("replicates: 2", "replicates: 0\nreplicate: 2")
    with pytest.raises(ConfigError) as ei:
        load_study(_study(tmp_path, text))
    msg = str(ei.value)
    assert "2 problems" in msg and "replicates: must be an integer >= 1" in msg
    assert "replicate: unknown key" in msg


def test_job_ids_stable_and_sensitive(tmp_path):
    a = load_study(_study(tmp_path, BASE))
    b = load_study(_study(tmp_path, BASE.replace("seed: 3", "seed: 3\n# a comment")))
    c = load_study(_study(tmp_path, BASE.replace("porosity: 0.5", "porosity: 0.51")))
    ids = [j["id"] for j in a["jobs"]]
    assert len(set(ids)) == 4  # 2 points x 2 replicates
    assert ids == [j["id"] for j in b["jobs"]]
    assert not set(ids) & {j["id"] for j in c["jobs"]}
    # common random numbers: replicate r has the same seed at every design point
    assert [j["seed"] for j in a["jobs"][:2]] == [j["seed"] for j in a["jobs"][2:]]


def test_run_writes_tables_and_rerun_uses_the_cache(tmp_path, capsys):
    study = _study(tmp_path, BASE)
    assert main(["run", str(study)]) == 0
    df = pd.read_csv(tmp_path / "out" / "results.csv")
    assert list(df.columns[:2]) == ["geometry.pores.expansion", "replicate"]
    assert len(df) == 4 and (df["status"] == "ok").all()
    assert (abs(df["porosity"] - 0.5) <= 0.005).all()
    closed = df[df["geometry.pores.expansion"] == 1.0]
    assert (closed["open_cell_fraction"] == 0).all()  # no overlaps without expansion
    assert (df[df["geometry.pores.expansion"] == 1.2]["open_cell_fraction"] > 0.5).all()
    s = pd.read_csv(tmp_path / "out" / "summary.csv")
    assert list(s["n"]) == [2, 2]
    assert (tmp_path / "out" / "expansion.png").read_bytes()[:4] == b"\x89PNG"
    capsys.readouterr()
    assert main(["run", str(study)]) == 0
    err = capsys.readouterr().err
    assert "cached 4" in err and "done 0" in err
    assert pd.read_csv(tmp_path / "out" / "results.csv").equals(df)


def test_quickstart_study_is_valid():
    from pathlib import Path

    st = load_study(Path(__file__).parents[2] / "studies" / "quickstart.yaml")
    assert len(st["jobs"]) == 6 and st["keys"] == ["geometry.pores.porosity"]

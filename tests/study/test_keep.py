"""keep: [geometry, pictures, fields]: a study job keeps those files beside its config and
result (the store's files untouched, no temp file left), and the report shows a picture per
design point."""

from __future__ import annotations

import io
import json

import pytest
from study_helpers import TINY, write_study

from optiporous.cli import main
from optiporous.study.report import write_report
from optiporous.study.runner import run_study

pytestmark = pytest.mark.slow  # real jobs


def test_jobs_keep_their_files_and_the_report_shows_them(tmp_path):
    text = TINY.replace("replicates: 2", "replicates: 1\nkeep: [geometry, pictures, fields]")
    report = run_study(write_study(tmp_path, text), executor="serial", stream=io.StringIO())
    assert report.done == 2 and report.failed == 0
    for job in (tmp_path / "out" / "jobs").iterdir():
        names = sorted(p.name for p in job.iterdir())
        # no mesh.png: this job builds no mesh (no radiation, no export)
        assert names == [
            "config.json",
            "fields.vti",
            "log.txt",
            "metrics.json",
            "pores.csv",
            "result.json",
            "slices.png",
            "temperature.png",
        ], names
        rec = json.loads((job / "result.json").read_text())
        assert rec["status"] == "ok" and rec["job_id"] == job.name  # the store's record
    page = write_report(tmp_path / "out").read_text()
    assert "<h2>Design points</h2>" in page and page.count("<h3>") == 2


def test_keep_is_checked(tmp_path, capsys):
    study = write_study(tmp_path, TINY + "keep: [pictures, movies]\n")
    assert main(["plan", str(study)]) == 2
    assert "keep: must be a list of geometry, pictures, fields" in capsys.readouterr().err

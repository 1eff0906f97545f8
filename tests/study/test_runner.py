"""Running studies in this process with a fake job: tables, cache, failures, plan, plots."""

from __future__ import annotations

import io
import json
import re

import pandas as pd
import pytest
from study_helpers import BASE, write_study

from optiporous.cli import main
from optiporous.study.plan import plan_study
from optiporous.study.runner import run_study
from optiporous.study.tables import OUTPUTS, TIMES

ROW = re.compile(
    r"^\[run\] (\d+)/(\d+) ([0-9a-f]{16}) (ok|failed|cached) (.*) "
    r"\(done (\d+), cached (\d+), failed (\d+), remaining (\d+), ETA (?:\d+ s|\?)\)$"
)


def _lines(err):
    return [ROW.match(line) for line in err.splitlines() if ROW.match(line)]


def test_run_writes_tables_provenance_and_plots(tmp_path, fake, capsys):
    study = write_study(tmp_path, BASE)
    assert main(["run", str(study)]) == 0
    out = tmp_path / "out"
    df = pd.read_csv(out / "results.csv")
    assert list(df.columns) == [
        "geometry.pores.expansion",
        "replicate",
        *OUTPUTS,
        *TIMES,
        "job_id",
        "seed",
        "status",
        "error",
        "version",
    ]
    assert len(df) == 4 and (df["status"] == "ok").all() and len(fake.calls) == 4
    assert list(df["geometry.pores.expansion"]) == [1.0, 1.0, 1.2, 1.2]
    assert list(df["replicate"]) == [0, 1, 0, 1]
    assert df["k_eff_W_mK"].iloc[2] == pytest.approx(0.032 + 1e-4 * (df["seed"].iloc[2] % 7))
    for j in df["job_id"]:
        folder = out / "jobs" / j
        rec = json.loads((folder / "result.json").read_text())
        assert rec["status"] == "ok" and rec["job_id"] == j
        assert json.loads((folder / "config.json").read_text())["geometry"]["seed"] == rec["seed"]
        assert "fake job at expansion" in (folder / "log.txt").read_text()
    s = pd.read_csv(out / "summary.csv")
    assert list(s["n"]) == [2, 2] and list(s.columns[:2]) == [
        "geometry.pores.expansion",
        "k_eff_W_mK_mean",
    ]
    assert s["k_eff_W_mK_mean"].iloc[1] == pytest.approx(df["k_eff_W_mK"].iloc[2:].mean())
    assert s["k_eff_W_mK_std"].iloc[1] == pytest.approx(df["k_eff_W_mK"].iloc[2:].std())
    info = json.loads((out / "study.json").read_text())
    assert info["study"] == "t" and info["root_seed"] == 3 and info["n_jobs"] == 4
    assert info["command"][:2] == ["optiporous", "run"] and info["status"] == "finished"
    assert len(info["study_hash"]) == 64 and info["python"].count(".") == 2
    for dep in (
        "numpy",
        "numba",
        "scipy",
        "nlopt",
        "trimesh",
        "manifold3d",
        "embreex",
        "pandas",
        "PyYAML",
        "pyamg",
    ):
        assert dep in info["dependencies"]
    assert "git_commit" in info and info["counts"]["done"] == 4
    assert (out / "expansion.png").read_bytes()[:4] == b"\x89PNG"
    lines = _lines(capsys.readouterr().err)
    assert [m.group(4) for m in lines] == ["ok"] * 4
    assert [int(m.group(9)) for m in lines] == [3, 2, 1, 0]
    assert "k_eff=" in lines[0].group(5) and "geometry.pores.expansion=1 replicate=0" in lines[
        0
    ].group(5)


def test_rerun_uses_the_store_and_force_recomputes(tmp_path, fake, capsys):
    study = write_study(tmp_path, BASE)
    assert main(["run", str(study)]) == 0
    files = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in (tmp_path / "out").glob("[!.]*.*")}
    capsys.readouterr()
    assert main(["run", str(study)]) == 0
    err = capsys.readouterr().err
    assert "cached 4" in err and "done 0" in err and len(fake.calls) == 4
    # a run that computes nothing writes nothing: tables, plots and study.json untouched
    assert {
        p: (p.read_bytes(), p.stat().st_mtime_ns) for p in (tmp_path / "out").glob("[!.]*.*")
    } == files
    info = json.loads((tmp_path / "out" / "study.json").read_text())
    assert [r["counts"]["done"] for r in info["runs"]] == [4]
    assert main(["run", str(study), "--force"]) == 0
    assert len(fake.calls) == 8 and "done 4" in capsys.readouterr().err
    # a new design point reuses the stored ones
    assert (
        main(
            [
                "run",
                str(
                    write_study(
                        tmp_path, BASE.replace("[1.0, 1.2]", "[1.0, 1.2, 1.4]"), name="s2.yaml"
                    )
                ),
            ]
        )
        == 0
    )
    assert len(fake.calls) == 10
    assert len(pd.read_csv(tmp_path / "out" / "results.csv")) == 6


def test_failed_jobs_continue_and_rerun_failed(tmp_path, fake, capsys):
    fake.fail = {1.2}
    study = write_study(tmp_path, BASE)
    assert main(["run", str(study)]) == 1
    out = tmp_path / "out"
    df = pd.read_csv(out / "results.csv", keep_default_na=False)
    assert list(df["status"]) == ["ok", "ok", "failed", "failed"]
    assert df["error"].iloc[2] == "ValueError: cannot do expansion 1.2 second line"
    log = (out / "jobs" / df["job_id"].iloc[2] / "log.txt").read_text()
    assert "Traceback (most recent call last)" in log and "ValueError" in log
    rec = json.loads((out / "jobs" / df["job_id"].iloc[2] / "result.json").read_text())
    assert rec["status"] == "failed"
    err = capsys.readouterr().err
    assert "2 jobs failed" in err and "--rerun-failed" in err
    assert pd.read_csv(out / "summary.csv")["n"].tolist() == [2]  # ok points only
    # stored failures are shown, not recomputed, and still fail the run
    assert main(["run", str(study)]) == 1 and len(fake.calls) == 4
    assert "error=ValueError" in capsys.readouterr().err
    fake.fail = set()
    assert main(["run", str(study), "--rerun-failed"]) == 0
    assert len(fake.calls) == 6
    assert (pd.read_csv(out / "results.csv")["status"] == "ok").all()


def test_on_error_stop_cancels_the_pending_jobs(tmp_path, fake, capsys):
    fake.fail = {1.0}
    study = write_study(tmp_path, BASE.replace("seed: 3", "seed: 3\non_error: stop"))
    assert main(["run", str(study)]) == 1
    df = pd.read_csv(tmp_path / "out" / "results.csv")
    assert list(df["status"]) == ["failed"] and len(fake.calls) == 1
    err = capsys.readouterr().err
    assert "on_error is stop" in err and "not run 3" in err
    info = json.loads((tmp_path / "out" / "study.json").read_text())
    assert info["status"] == "stopped" and info["counts"]["not_run"] == 3


def test_plan_lists_ids_of_run_and_cached_flags(tmp_path, fake, capsys):
    study = write_study(tmp_path, BASE)
    assert main(["plan", str(study)]) == 0
    text = capsys.readouterr().out
    rows = [line.split() for line in text.splitlines()[1:-1]]
    assert len(rows) == 4 and [r[4] for r in rows] == ["no"] * 4
    assert text.splitlines()[-1].startswith(
        "plan: 4 jobs (2 design points x 2 replicates): 0 cached, 4 to run"
    )
    assert not fake.calls and not (tmp_path / "out").exists()
    fake.fail = {1.2}
    run_study(study, stream=io.StringIO())
    ids = pd.read_csv(tmp_path / "out" / "results.csv")["job_id"].tolist()
    assert [r[1] for r in rows] == ids
    assert [int(r[3]) for r in rows] == pd.read_csv(tmp_path / "out" / "results.csv")[
        "seed"
    ].tolist()
    buf = io.StringIO()
    plan_study(study, stream=buf)
    lines = buf.getvalue().splitlines()
    assert [line.split()[4] for line in lines[1:-1]] == ["yes", "yes", "failed", "failed"]
    assert "2 cached, 2 failed" in lines[-1] and "0 to run" in lines[-1]
    assert "geometry.pores.expansion=1.2" in lines[3]


def test_plot_command(tmp_path, fake, capsys):
    text = BASE.replace(
        "geometry.pores.expansion: {values: [1.0, 1.2]}",
        "geometry.pores.expansion: {values: [1.0, 1.2, 1.4]}\n"
        "    solver.radiation.enabled: {values: [true, false]}",
    )
    study = write_study(tmp_path, text)
    assert main(["run", str(study)]) == 0
    out = tmp_path / "out"
    assert (out / "expansion.png").exists() and (out / "enabled.png").exists()
    capsys.readouterr()
    assert main(["plot", str(out / "results.csv"), "--out", str(tmp_path / "pics")]) == 0
    printed = capsys.readouterr().out.split()
    assert sorted(p.rsplit("/", 1)[-1] for p in printed) == ["enabled.png", "expansion.png"]
    assert (tmp_path / "pics" / "expansion.png").read_bytes()[:4] == b"\x89PNG"
    # without study.json, k_gas and k_solid come from a job's config
    (out / "study.json").unlink()
    assert main(["plot", str(out / "results.csv")]) == 0
    assert main(["plot", str(tmp_path / "nope.csv")]) == 2
    (tmp_path / "x.csv").write_text("a,b\n1,2\n")
    assert main(["plot", str(tmp_path / "x.csv")]) == 2
    assert "not a study's results table" in capsys.readouterr().err


def test_a_sampled_study_runs_and_plots(tmp_path, fake):
    text = BASE.replace(
        "  product:\n    geometry.pores.expansion: {values: [1.0, 1.2]}\n",
        "  sampler: {kind: lhs, n: 16, bounds: {geometry.pores.expansion: "
        "[1.0, 1.5], geometry.pores.porosity: [0.3, 0.5]}}\n",
    )
    study = write_study(tmp_path, text.replace("replicates: 2", "replicates: 1"))
    report = run_study(study, stream=io.StringIO())
    assert report.done == 16 and report.failed == 0
    df = pd.read_csv(tmp_path / "out" / "results.csv")
    assert df["geometry.pores.expansion"].between(1.0, 1.5).all()
    assert (tmp_path / "out" / "porosity.png").exists()


def test_a_job_stored_by_other_code_is_stale_recomputed_or_kept(tmp_path, fake, capsys):
    study = write_study(tmp_path, BASE)
    assert main(["run", str(study)]) == 0
    out = tmp_path / "out"
    jid = pd.read_csv(out / "results.csv")["job_id"].iloc[1]
    path = out / "jobs" / jid / "result.json"
    rec = json.loads(path.read_text())
    assert len(rec["code"]["fingerprint"]) == 16 and rec["code"]["platform"]["numpy"]
    rec["code"]["fingerprint"] = "0" * 16  # made by another code
    path.write_text(json.dumps(rec))
    capsys.readouterr()
    plan_study(study)
    plan = capsys.readouterr().out
    assert f"{jid}" in plan and "stale" in plan.splitlines()[2]
    assert "3 cached, 1 stale (made by other code" in plan.splitlines()[-1]
    assert ", 1 to run ->" in plan.splitlines()[-1]  # a stale job is run again
    assert main(["run", str(study), "--accept-stale"]) == 0
    assert len(fake.calls) == 4  # kept, not recomputed
    df = pd.read_csv(out / "results.csv")
    assert list(df["status"]) == ["ok", "stale", "ok", "ok"]
    assert list(pd.read_csv(out / "summary.csv")["n"]) == [2, 2]  # a stale row counts
    assert "1 made by other code: kept, --accept-stale" in capsys.readouterr().err
    assert main(["run", str(study)]) == 0
    assert len(fake.calls) == 5  # recomputed
    assert list(pd.read_csv(out / "results.csv")["status"]) == ["ok"] * 4
    assert "1 made by other code: recomputed" in capsys.readouterr().err


def test_a_second_run_on_the_same_output_is_refused_until_the_first_is_gone(tmp_path, fake, capsys):
    import subprocess
    import sys

    from optiporous.study.lock import LOCK_NAME

    study = write_study(tmp_path, BASE)
    out = tmp_path / "out"
    holder = (  # another run: holds the lock, as a run does, until it is killed
        "import sys, time\n"
        "from optiporous.study.lock import OutputLock\n"
        f"OutputLock({str(out)!r}, 'optiporous run t').acquire()\n"
        "print('held', flush=True)\n"
        "time.sleep(60)\n"
    )
    other = subprocess.Popen([sys.executable, "-c", holder], stdout=subprocess.PIPE, text=True)
    try:
        assert other.stdout.readline().strip() == "held"
        assert main(["run", str(study)]) == 2
        err = capsys.readouterr().err
        assert f"in use by optiporous run t (pid {other.pid}" in err, err
        assert not (out / "results.csv").exists() and len(fake.calls) == 0
    finally:
        other.kill()  # SIGKILL: the system drops its lock, no stale lock is left behind
        other.wait()
    assert main(["run", str(study)]) == 0
    assert len(fake.calls) == 4 and (out / LOCK_NAME).read_bytes() == b""

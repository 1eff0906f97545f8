"""Real tiny jobs on every executor give the same table (jobs are deterministic)."""

from __future__ import annotations

import io

import pandas as pd
import pytest
from study_helpers import BASE, TINY, FakeJob, write_study

from optiporous.study.runner import run_study

pytestmark = pytest.mark.slow  # whole jobs / worker processes

SAME = [
    "geometry.pores.expansion",
    "replicate",
    "k_eff_W_mK",
    "k_conduction_W_mK",
    "porosity",
    "n_pores",
    "open_cell_fraction",
    "n_particles",
    "job_id",
    "seed",
    "status",
]


def test_a_job_that_kills_its_worker_fails_alone(tmp_path, monkeypatch):
    """fork start method: the workers inherit the monkeypatched job (nothing numba has run)."""
    import os

    from optiporous.study import worker
    from optiporous.study.jobs import replicate_seeds

    job = FakeJob()
    first = replicate_seeds(3, 2)[0]  # replicate 0

    def dying(cfg, progress=None):
        if cfg.geometry.pores.expansion == 1.2 and cfg.geometry.seed == first:
            os._exit(3)
        return job(cfg, progress)

    monkeypatch.setenv("OPTIPOROUS_START_METHOD", "fork")
    monkeypatch.setattr(worker, "evaluate", dying)
    study = write_study(tmp_path, BASE.replace("[1.0, 1.2]", "[1.0, 1.1, 1.2]"))
    err = io.StringIO()
    report = run_study(study, executor="process", workers=2, stream=err)
    df = pd.read_csv(tmp_path / "out" / "results.csv", keep_default_na=False)
    dead = (df["geometry.pores.expansion"] == 1.2) & (df["replicate"] == 0)
    assert dead.sum() == 1 and report.failed == 1 and len(df) == 6, err.getvalue()
    assert (df[~dead]["status"] == "ok").all()
    assert (
        df[dead]["error"]
        .iloc[0]
        .startswith("the executor lost this job: BrokenProcessPool: the worker process")
    )
    # a lost job is a failure of this code, not a stale record: plan counts it as failed
    from optiporous.study.plan import plan_study

    shown = io.StringIO()
    plan_study(study, stream=shown)
    assert "1 failed (stored" in shown.getvalue() and "stale" not in shown.getvalue()


def test_on_error_stop_on_a_process_pool(tmp_path, monkeypatch):
    from optiporous.study import worker

    job = FakeJob(fail={1.0})
    monkeypatch.setenv("OPTIPOROUS_START_METHOD", "fork")
    monkeypatch.setattr(worker, "evaluate", job)
    text = BASE.replace("[1.0, 1.2]", "[1.0, 1.1, 1.2, 1.3, 1.4]").replace(
        "seed: 3", "seed: 3\non_error: stop"
    )
    report = run_study(
        write_study(tmp_path, text), executor="process", workers=2, stream=io.StringIO()
    )
    df = pd.read_csv(tmp_path / "out" / "results.csv")
    assert report.stopped and report.failed >= 1 and report.not_run >= 4
    assert len(df) == 10 - report.not_run and df["job_id"].is_unique


@pytest.fixture(scope="module")
def serial_table(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("serial")
    report = run_study(write_study(tmp, TINY), executor="serial", stream=io.StringIO())
    assert report.done == 4 and report.failed == 0
    df = pd.read_csv(tmp / "out" / "results.csv")
    # the physics of the tiny foam: porosity as asked, cells open only when expanded
    assert (abs(df["porosity"] - 0.3) <= 0.005).all()
    assert (df[df["geometry.pores.expansion"] == 1.0]["open_cell_fraction"] == 0).all()
    assert (df[df["geometry.pores.expansion"] == 1.2]["open_cell_fraction"] > 0.5).all()
    assert (df["k_eff_W_mK"] > 0.0262).all() and (df["k_eff_W_mK"] < 0.3952).all()
    return df


def _compare(a, b):
    pd.testing.assert_frame_equal(a[SAME], b[SAME], check_exact=False, rtol=1e-9)


def test_process_pool_gives_the_serial_table(tmp_path, serial_table):
    err = io.StringIO()
    report = run_study(write_study(tmp_path, TINY), executor="process", workers=2, stream=err)
    assert report.done == 4, err.getvalue()
    assert "process pool (2 workers" in err.getvalue()
    _compare(serial_table, pd.read_csv(tmp_path / "out" / "results.csv"))
    pids = {
        pd.read_json(f, typ="series")["pid"]
        for f in (tmp_path / "out" / "jobs").glob("*/result.json")
    }
    assert len(pids) >= 1 and not (pids & {__import__("os").getpid()})


def test_dask_local_cluster_gives_the_serial_table(tmp_path, serial_table):
    pytest.importorskip("dask.distributed")
    err = io.StringIO()
    report = run_study(write_study(tmp_path, TINY), executor="dask", workers=2, stream=err)
    assert report.done == 4, err.getvalue()
    assert "dask (LocalCluster, 2 workers)" in err.getvalue()
    _compare(serial_table, pd.read_csv(tmp_path / "out" / "results.csv"))


#: Imported by every Python process started while it is on PYTHONPATH (the Dask workers):
#: the first run of the job at expansion 1.2, replicate seed SEED, kills its worker mid-job.
_KILLER = """
import os, pathlib
from optiporous.study import worker

_real = worker.evaluate
_marker = pathlib.Path(os.environ["OPTIPOROUS_TEST_KILL_MARKER"])


def evaluate(cfg, progress=None):
    if cfg.geometry.pores.expansion == 1.2 and cfg.geometry.seed == SEED:
        try:
            fd = os.open(_marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            pass  # the retry: run it
        else:
            os.write(fd, str(os.getpid()).encode())
            os.close(fd)
            os._exit(9)  # the worker dies in the middle of the job
    return _real(cfg, progress)


worker.evaluate = evaluate
"""


def test_dask_retries_the_job_of_a_killed_worker(tmp_path, monkeypatch, serial_table):
    """A Dask worker killed mid-job: the scheduler hands the job to a new worker, nothing is
    lost and the table is complete and equal to the serial one."""
    pytest.importorskip("dask.distributed")
    import os

    from optiporous.study.jobs import replicate_seeds

    hook = tmp_path / "hook"
    hook.mkdir()
    seed = replicate_seeds(3, 2)[0]
    (hook / "sitecustomize.py").write_text(_KILLER.replace("SEED", str(seed)))
    marker = tmp_path / "killed"
    monkeypatch.setenv("OPTIPOROUS_TEST_KILL_MARKER", str(marker))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(hook), os.environ.get("PYTHONPATH", "")]))
    err = io.StringIO()
    report = run_study(write_study(tmp_path, TINY), executor="dask", workers=2, stream=err)
    assert marker.exists(), "no worker was killed: the hook did not run"
    assert report.done == 4 and report.failed == 0, err.getvalue()
    _compare(serial_table, pd.read_csv(tmp_path / "out" / "results.csv"))

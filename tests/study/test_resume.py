"""A run killed with SIGKILL mid-study: the rerun computes only the missing jobs."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest
from study_helpers import BASE, write_study

pytestmark = pytest.mark.slow  # a study killed and resumed in subprocesses

#: Runs `optiporous run` with a slow fake job; each call appends a line to the marks file.
DRIVER = """\
import os, sys, time
import optiporous.study.worker as worker

def job(cfg, progress=None):
    with open(sys.argv[2], "a") as f:
        f.write(f"{cfg.geometry.pores.expansion} {cfg.geometry.seed}\\n")
    time.sleep(float(os.environ["FAKE_JOB_SLEEP"]))
    return {"k_eff_W_mK": 0.03 * cfg.geometry.pores.expansion, "job_s": 0.0}

worker.evaluate = job
from optiporous.cli import main
sys.exit(main(["run", sys.argv[1], "--executor", "serial"]))
"""


def _run(tmp_path, study, sleep, **kw):
    env = {**os.environ, "FAKE_JOB_SLEEP": str(sleep)}
    return subprocess.Popen(
        [sys.executable, str(tmp_path / "driver.py"), str(study), str(tmp_path / "marks.txt")],
        env=env,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def test_resume_after_sigkill(tmp_path):
    (tmp_path / "driver.py").write_text(DRIVER)
    study = write_study(tmp_path, BASE.replace("[1.0, 1.2]", "[1.0, 1.1, 1.2]"))  # 6 jobs
    jobs = tmp_path / "out" / "jobs"

    def stored():
        return sorted(p.parent.name for p in jobs.glob("*/result.json"))

    proc = _run(tmp_path, study, sleep=0.6)
    t0 = time.monotonic()
    while len(stored()) < 2 and time.monotonic() - t0 < 60:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    before = stored()
    assert 2 <= len(before) < 6
    started = (tmp_path / "marks.txt").read_text().splitlines()
    assert len(before) <= len(started) <= len(before) + 1  # at most the job in flight
    df = pd.read_csv(tmp_path / "out" / "results.csv")  # complete and parseable
    assert set(df["job_id"]) <= set(before) and len(df) >= len(before) - 1
    assert df["job_id"].is_unique and (df["status"] == "ok").all()

    proc = _run(tmp_path, study, sleep=0.0)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    rerun = (tmp_path / "marks.txt").read_text().splitlines()[len(started) :]
    assert len(rerun) == 6 - len(before)  # only the missing jobs
    assert f"cached {len(before)}" in err and f"done {6 - len(before)}" in err
    df = pd.read_csv(tmp_path / "out" / "results.csv")
    assert len(df) == 6 and df["job_id"].is_unique and (df["status"] == "ok").all()
    assert set(df["job_id"]) == set(stored())
    assert list(df["geometry.pores.expansion"]) == [1.0, 1.0, 1.1, 1.1, 1.2, 1.2]

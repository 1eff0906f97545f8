"""`optiporous optimize` through the study job machinery (cheap analytic jobs), resume,
failures and bad optimize blocks."""

from __future__ import annotations

import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from optiporous.optimize.run import optimize_study

BASE = """\
study: opt_test
base:
  geometry:
    box: [0.3 mm, 0.3 mm, 0.3 mm]
    pores:
      size_distribution: {kind: monodisperse, diameter: 100 um}
      porosity: 0.3
    packing: {equilibration_collisions: 10, growth_rate: 0.05}
  solver: {resolution: 30 um, radiation: {enabled: false}}
replicates: 2
seed: 3
executor: {kind: serial}
output: OUT
optimize:
  variables:
    geometry.pores.asphericity: [1.0, 2.5]
    geometry.pores.orientation.polar: [0 deg, 90 deg]
  algorithm: ALGO
  max_evals: EVALS
  xtol_rel: 1.0e-6
  ftol_rel: 1.0e-10
"""


def analytic(cfg, progress=None):
    """k_eff with a known minimum at asphericity 1.7, polar 0.4 rad, plus replicate noise
    that depends on the seed only (common random numbers keep the objective smooth)."""
    p = cfg.geometry.pores
    a, polar = p.asphericity, p.orientation.polar
    noise = 1e-4 * ((cfg.geometry.seed % 7) - 3)
    return {
        "k_eff_W_mK": 0.05 + 0.01 * ((a - 1.7) ** 2 + (polar - 0.4) ** 2) + noise,
        "k_conduction_W_mK": 0.05,
        "porosity": 0.3,
    }


@pytest.fixture
def cheap_jobs(monkeypatch):
    import optiporous.study.worker as worker

    monkeypatch.setattr(worker, "evaluate", analytic)


def _study(tmp_path: Path, algo="LN_BOBYQA", evals=120, text=BASE) -> Path:
    p = tmp_path / "opt.yaml"
    p.write_text(
        text.replace("OUT", str(tmp_path / "out"))
        .replace("ALGO", algo)
        .replace("EVALS", str(evals))
    )
    return p


@pytest.mark.parametrize(
    "algo, evals",
    [
        ("LN_BOBYQA", 80),
        ("LN_COBYLA", 120),
        ("LN_NELDERMEAD", 150),
        ("GN_DIRECT_L", 150),
        ("GN_CRS2_LM", 250),
    ],
)
def test_finds_the_known_minimum(tmp_path, cheap_jobs, algo, evals):
    code = optimize_study(_study(tmp_path, algo, evals), best_geometry=False)
    assert code == 0
    best = json.loads((tmp_path / "out" / "best.json").read_text())
    d = best["design"]
    assert d["geometry.pores.asphericity"] == pytest.approx(1.7, abs=0.05)
    assert d["geometry.pores.orientation.polar"] == pytest.approx(0.4, abs=0.05)
    ev = pd.read_csv(tmp_path / "out" / "evaluations.csv")
    assert len(ev) == best["evaluations"] <= evals
    assert ev["geometry.pores.asphericity"].between(1.0, 2.5).all()
    # a person reads the table: the angle in degrees, its column named so
    assert ev["geometry.pores.orientation.polar_deg"].between(0, 90 + 1e-9).all()
    polar = best["design_written"]["geometry.pores.orientation.polar"]
    assert polar.endswith(" deg") and float(polar[:-4]) == pytest.approx(
        math.degrees(d["geometry.pores.orientation.polar"])
    )
    assert (ev["k_eff_W_mK_std"] > 0).all() and (ev["n"] == 2).all()
    assert (tmp_path / "out" / "convergence.png").stat().st_size > 0


def test_rerun_replays_the_stored_jobs(tmp_path, cheap_jobs, monkeypatch):
    study = _study(tmp_path, evals=30)
    log = io.StringIO()
    assert optimize_study(study, best_geometry=False, stream=log) == 0
    first = json.loads((tmp_path / "out" / "best.json").read_text())
    n = 2 * first["evaluations"]
    assert f"; {n} jobs run, 0 replayed)" in log.getvalue().splitlines()[-1]
    assert first["jobs"] == n
    import optiporous.study.worker as worker

    monkeypatch.setattr(worker, "evaluate", lambda *a, **k: pytest.fail("job was rerun"))
    log = io.StringIO()
    assert optimize_study(study, best_geometry=False, stream=log) == 0
    second = json.loads((tmp_path / "out" / "best.json").read_text())
    assert f"; 0 jobs run, {n} replayed)" in log.getvalue().splitlines()[-1]
    assert second == first


def test_failed_evaluation_stops_and_keeps_the_best(tmp_path, monkeypatch, capsys):
    import optiporous.study.worker as worker

    calls = []

    def flaky(cfg, progress=None):
        calls.append(1)
        if len(calls) > 6:
            raise RuntimeError("solver blew up")
        return analytic(cfg)

    monkeypatch.setattr(worker, "evaluate", flaky)
    assert optimize_study(_study(tmp_path, evals=30), best_geometry=False) == 1
    best = json.loads((tmp_path / "out" / "best.json").read_text())
    assert best["evaluations"] == 3 and "solver blew up" in best["error"]
    assert best["design"] is not None
    assert "solver blew up" in capsys.readouterr().err


@pytest.mark.parametrize(
    "edit, match",
    [
        (
            ("geometry.pores.asphericity: [1.0, 2.5]", "geometry.pores.asphericty: [1.0, 2.5]"),
            r"opt.yaml:\d+: optimize.variables.geometry.pores.asphericty: is not a key of the job "
            r"config \(unknown key, did you mean 'asphericity'",
        ),
        (
            ("geometry.pores.asphericity: [1.0, 2.5]", "geometry.pores.asphericity: [2.5, 1.0]"),
            r"opt.yaml:\d+: optimize.variables.geometry.pores.asphericity: low < high must hold",
        ),
        (("algorithm: ALGO", "algorithm: LN_MAGIC"), r"optimize.algorithm: must be one of"),
        (("max_evals: EVALS", "max_evals: 0"), r"optimize.max_evals: must be an integer > 0"),
    ],
)
def test_bad_optimize_block_exits_2(tmp_path, capsys, edit, match):
    from optiporous.cli import main

    p = _study(tmp_path, text=BASE.replace(*edit))
    assert main(["optimize", str(p)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    import re

    assert re.search(match, err), err


@pytest.mark.slow
def test_tiny_real_optimization_end_to_end(tmp_path):
    text = BASE.replace("replicates: 2", "replicates: 1").replace(
        "    geometry.pores.orientation.polar: [0 deg, 90 deg]\n", ""
    )
    assert optimize_study(_study(tmp_path, "LN_BOBYQA", 2, text)) == 0
    best = json.loads((tmp_path / "out" / "best.json").read_text())
    assert best["evaluations"] == 2 and 0 < best["objective_mean"] < 0.3952
    for f in ("pores.csv", "metrics.json", "slices.png", "pores.stl"):
        assert (tmp_path / "out" / "best" / f).stat().st_size > 0
    assert np.isfinite(pd.read_csv(tmp_path / "out" / "evaluations.csv")["k_eff_W_mK_mean"]).all()
    # best/ names the design it holds, and best.json says whether it is this run's
    held = json.loads((tmp_path / "out" / "best" / "design.json").read_text())
    assert held["job_id"] == best["best_job_ids"][0] and held["design"] == best["design"]
    assert best["best_geometry"] == {"folder": "best", "job_id": held["job_id"], "current": True}
    from optiporous.optimize.outputs import geometry_record  # an interrupted run's view of best/

    stale = geometry_record(tmp_path / "out" / "best", None, "the run was interrupted")
    assert stale["current"] is False and stale["job_id"] == held["job_id"]
    assert stale["note"].endswith("(the run was interrupted)")


def test_the_spec_comes_from_the_study_pass_with_its_defaults(tmp_path):
    from optiporous.optimize.spec import OptimizeSpec, parse_optimize
    from optiporous.study.schema import load_study

    text = (
        BASE.replace("  xtol_rel: 1.0e-6\n  ftol_rel: 1.0e-10\n", "")
        + "  initial: {geometry.pores.orientation.polar: 30 deg}\n"
    )
    st = load_study(_study(tmp_path, text=text), optimize=parse_optimize)
    assert st.optimize_spec == OptimizeSpec(
        "k_eff_W_mK",
        ("geometry.pores.asphericity", "geometry.pores.orientation.polar"),
        (1.0, 0.0),
        (2.5, math.pi / 2),
        (1.75, math.pi / 6),
        "LN_BOBYQA",
        120,
        1e-3,
        1e-4,
        3,
    )
    assert load_study(_study(tmp_path, text=text)).optimize_spec is None  # plan and run


def test_study_and_optimize_problems_are_reported_together(tmp_path):
    from optiporous.errors import ConfigError
    from optiporous.optimize.spec import parse_optimize
    from optiporous.study.schema import load_study

    text = (
        BASE.replace("replicates: 2", "replicates: 0").replace("ALGO", "LN_MAGIC")
        + "  initial: {geometry.pores.asphericity: 3.0}\n"
    )
    with pytest.raises(ConfigError) as ei:
        load_study(_study(tmp_path, text=text), optimize=parse_optimize)
    msg = str(ei.value)
    assert "3 problems" in msg, msg
    for part in (
        r"opt.yaml:10: replicates: must be an integer >= 1",
        r"opt.yaml:18: optimize.algorithm: must be one of",
        r"opt.yaml:22: optimize.initial.geometry.pores.asphericity: must lie within "
        r"the bounds \[1, 2.5\], but got 3.0",
    ):
        assert re.search(part, msg), msg


def test_run_ignores_a_bad_optimize_block_and_optimize_needs_one(tmp_path, capsys):
    from optiporous.cli import main

    p = _study(tmp_path, text=BASE.replace("ALGO", "LN_MAGIC"))
    capsys.readouterr()
    assert main(["plan", str(p)]) == 0
    out = capsys.readouterr().out  # the optimizer chooses the jobs: no bogus base jobs listed
    assert "is an optimization: `optiporous optimize` chooses its jobs" in out
    assert "0 stored" in out and "job_id" not in out
    q = _study(tmp_path, text=BASE.split("optimize:")[0])
    assert main(["optimize", str(q)]) == 2
    assert re.search(
        r"opt.yaml:1: optimize: expected a mapping with keys algorithm, .*, but got "
        r"None",
        capsys.readouterr().err,
    )

"""The polish stage, infeasible designs as penalties, the re-evaluation with more replicates,
the Latin-hypercube comparison, and a replay that leaves the output folder as it was (cheap
analytic jobs; one real infeasible geometry)."""

from __future__ import annotations

import io
import json
import math
import re
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from optiporous.errors import OptiporousError
from optiporous.optimize.run import optimize_study

BASE = """\
study: stages_test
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
  algorithm: GN_DIRECT_L
  max_evals: 20
  xtol_rel: 1.0e-6
  ftol_rel: 1.0e-10
"""
#: What the porosity calibration says of a porosity it cannot reach (the stored one-line
#: error is this, after the class name).
UNREACHABLE = (
    "geometry.pores.porosity: 0.3 is not reachable with expansion 1: the packing jammed at "
    "0.6400 before the pores filled it; raise geometry.pores.expansion or lower the porosity"
)


def analytic(cfg, progress=None):
    """k_eff with a known minimum at asphericity 1.7, polar 0.4 rad (replicate noise by the
    seed only); no geometry above asphericity 2.2."""
    p = cfg.geometry.pores
    a, polar = p.asphericity, p.orientation.polar
    if a > 2.2:
        raise OptiporousError(UNREACHABLE)
    noise = 1e-4 * ((cfg.geometry.seed % 7) - 3)
    return {
        "k_eff_W_mK": 0.05 + 0.01 * ((a - 1.7) ** 2 + (polar - 0.4) ** 2) + noise,
        "k_conduction_W_mK": 0.05,
        "porosity": 0.3,
        "job_s": 0.25,
    }


@pytest.fixture
def cheap_jobs(monkeypatch):
    import optiporous.study.worker as worker

    monkeypatch.setattr(worker, "evaluate", analytic)


def _study(tmp_path: Path, extra: str = "", text: str = BASE, out: str = "out") -> Path:
    p = tmp_path / f"{out}.yaml"
    p.write_text(text.replace("OUT", str(tmp_path / out)) + extra)
    return p


def _run(path: Path, **kw) -> tuple[int, str]:
    log = io.StringIO()
    code = optimize_study(path, stream=log, best_geometry=kw.pop("best_geometry", False), **kw)
    return code, log.getvalue()


def _best(tmp_path: Path, out: str = "out") -> dict:
    return json.loads((tmp_path / out / "best.json").read_text())


PENALTY = "  infeasible: {penalty: 1.0}\n"
POLISH = "  polish: {algorithm: LN_BOBYQA, max_evals: 12}\n"


# ---------------------------------------------------------------- the polish
def test_a_polish_follows_the_global_stage_from_its_best(tmp_path, cheap_jobs):
    code, log = _run(_study(tmp_path, POLISH + PENALTY))
    assert code == 0
    ev = pd.read_csv(tmp_path / "out" / "evaluations.csv")
    best = _best(tmp_path)
    main, polish = best["stages"]
    assert main["stage"] == "GN_DIRECT_L" and polish["stage"] == "LN_BOBYQA (polish)"
    assert main["evaluations"] == 20 and main["result"] == "MAXEVAL_REACHED"
    assert polish["first_evaluation"] == 20 and 1 <= polish["evaluations"] <= 12
    assert polish["result_code"] > 0 and best["result"] == polish["result"]
    assert list(ev["evaluation"]) == list(range(len(ev))) == list(range(best["evaluations"]))
    assert list(ev["stage"]) == ["GN_DIRECT_L"] * 20 + ["LN_BOBYQA (polish)"] * (len(ev) - 20)
    # it starts at the global stage's best and does not make it worse
    cols = ["geometry.pores.asphericity", "geometry.pores.orientation.polar_deg"]
    g = ev[ev["stage"] == "GN_DIRECT_L"]
    g_best = g[g["feasible"]]["k_eff_W_mK_mean"].idxmin()
    assert ev.loc[20, cols].tolist() == ev.loc[g_best, cols].tolist()
    assert best["objective_mean"] <= ev.loc[g_best, "k_eff_W_mK_mean"]
    assert best["design"]["geometry.pores.asphericity"] == pytest.approx(1.7, abs=0.02)
    # the progress line names the stage and counts against both budgets
    assert re.search(r"\[optimize\] 21/32 LN_BOBYQA \(polish\): asphericity=", log), log
    assert re.search(r"\[optimize\] 1/32 GN_DIRECT_L: asphericity=", log), log


@pytest.mark.parametrize("step", [0.05, 0.2])
def test_the_polish_takes_its_first_step(tmp_path, cheap_jobs, step):
    """BOBYQA's first points lie one initial step (a fraction of each range) from the start."""
    polish = f"  polish: {{algorithm: LN_BOBYQA, max_evals: 4, initial_step: {step}}}\n"
    assert _run(_study(tmp_path, polish + PENALTY))[0] == 0
    ev = pd.read_csv(tmp_path / "out" / "evaluations.csv")
    a = ev["geometry.pores.asphericity"].to_numpy()
    moves = np.abs(a[21:] - a[20]) / (2.5 - 1.0)  # the asphericity's range is [1.0, 2.5]
    assert moves.max() == pytest.approx(step, rel=1e-9)


def test_no_polish_after_a_failed_main_stage(tmp_path, monkeypatch):
    import optiporous.study.worker as worker

    calls = []

    def flaky(cfg, progress=None):
        calls.append(1)
        if len(calls) > 6:
            raise RuntimeError("solver blew up")
        return analytic(cfg)

    monkeypatch.setattr(worker, "evaluate", flaky)
    code, log = _run(_study(tmp_path, POLISH + PENALTY))
    best = _best(tmp_path)
    assert code == 1 and [s["stage"] for s in best["stages"]] == ["GN_DIRECT_L"]
    assert "(polish)" not in pd.read_csv(tmp_path / "out" / "evaluations.csv")["stage"].tolist()
    assert "solver blew up" in best["error"]


# ---------------------------------------------------------------- infeasible designs
def test_an_infeasible_design_gets_the_penalty_and_is_never_the_best(tmp_path, cheap_jobs):
    code, log = _run(_study(tmp_path, PENALTY))
    assert code == 0
    ev = pd.read_csv(tmp_path / "out" / "evaluations.csv")
    bad = ev[~ev["feasible"]]
    assert len(bad) > 0 and (bad["geometry.pores.asphericity"] > 2.2).all()
    assert (bad["k_eff_W_mK_mean"] == 1.0).all() and bad["k_eff_W_mK_std"].isna().all()
    assert bad["note"].str.startswith("infeasible (2 of 2 replicates): " + UNREACHABLE).all()
    assert ev[ev["feasible"]]["note"].isna().all()
    best = _best(tmp_path)
    assert best["infeasible_evaluations"] == len(bad) and best["penalty"] == 1.0
    assert best["objective_mean"] < 0.06 and best["design"]["geometry.pores.asphericity"] <= 2.2
    assert re.search(r"k_eff_W_mK=penalty 1, infeasible \(2 of 2 replicates\): geometry", log)


def test_an_infeasible_design_stops_the_run_without_a_penalty(tmp_path, cheap_jobs):
    code, log = _run(_study(tmp_path))
    assert code == 1
    best = _best(tmp_path)
    assert "EvaluationFailed" in best["error"] and UNREACHABLE in best["error"]
    assert "optiporous optimize: error: job " in log


def test_a_crash_stops_the_run_even_with_a_penalty(tmp_path, monkeypatch):
    import optiporous.study.worker as worker

    def crash(cfg, progress=None):
        if cfg.geometry.pores.asphericity > 2.0:
            raise OptiporousError("the solver did not converge")  # not a geometry
        return analytic(cfg)

    monkeypatch.setattr(worker, "evaluate", crash)
    code, log = _run(_study(tmp_path, PENALTY))
    assert code == 1 and "the solver did not converge" in _best(tmp_path)["error"]


def test_stored_infeasible_jobs_replay(tmp_path, cheap_jobs, monkeypatch):
    study = _study(tmp_path, PENALTY)
    assert _run(study)[0] == 0
    import optiporous.study.worker as worker

    monkeypatch.setattr(worker, "evaluate", lambda *a, **k: pytest.fail("job was rerun"))
    code, log = _run(study)
    assert code == 0 and "; 0 jobs run, 40 replayed)" in log.splitlines()[-1]


def test_the_real_calibration_failure_reads_as_infeasible(tmp_path):
    """A porosity above the jamming density with expansion 1: the calibration's own error
    (fails in the packing, fast), told from a crash and a lost job."""
    from optiporous.optimize.jobs import infeasible_reason
    from optiporous.study.worker import WARM_UP_JOB, job_record, run_job

    cfg = json.loads(json.dumps(WARM_UP_JOB))
    cfg["geometry"]["pores"].update(porosity=0.8, expansion=1.0)
    t0 = time.perf_counter()
    res = run_job({"id": "x", "config": cfg})
    assert time.perf_counter() - t0 < 5
    rec = job_record(res, design={}, replicate=0, seed=1)
    why = infeasible_reason(rec)
    assert why is not None and why.startswith("geometry.pores.porosity: 0.8 is above the jamming")
    crash = {**rec, "error": "ConvergenceError: geometry.pores.porosity: made up"}
    lost = {**rec, "error": "the executor lost this job: OptiporousError: geometry.pores.p"}
    assert infeasible_reason(crash) is None and infeasible_reason(lost) is None
    assert infeasible_reason({**rec, "status": "ok"}) is None


def test_a_pore_longer_than_half_the_box_reads_as_infeasible():
    """A shape whose longest pores exceed half the periodic cell cannot be made in that box
    (the pore index's minimum image): a design to penalise, not a crash."""
    from optiporous.optimize.jobs import infeasible_reason
    from optiporous.study.worker import WARM_UP_JOB, job_record, run_job

    cfg = json.loads(json.dumps(WARM_UP_JOB))
    cfg["geometry"]["pores"].update(expansion=1.2, shape={"elongation": 6.0, "flattening": 1.0})
    rec = job_record(run_job({"id": "x", "config": cfg}), design={}, replicate=0, seed=1)
    why = infeasible_reason(rec)
    assert why is not None and why.startswith("pores must be smaller than half the periodic cell")


# ---------------------------------------------------------------- re-evaluation
def test_the_best_design_is_reevaluated_with_more_replicates(tmp_path, cheap_jobs):
    code, log = _run(_study(tmp_path, PENALTY + "  reevaluate: {replicates: 5}\n"))
    assert code == 0
    best = _best(tmp_path)
    r = best["reevaluated"]
    assert r["replicates"] == 5 and len(r["job_ids"]) == 5 and r["feasible"]
    assert r["job_ids"][:2] == best["best_job_ids"]  # the optimization's seeds come first
    seeds = [
        json.loads((tmp_path / "out" / "jobs" / i / "result.json").read_text())["seed"]
        for i in r["job_ids"]
    ]
    from optiporous.study.jobs import replicate_seeds

    assert seeds == replicate_seeds(3, 5)
    assert r["sem"] == pytest.approx(r["std"] / math.sqrt(5)) and r["std"] > 0
    assert r["mean"] == pytest.approx(best["objective_mean"], abs=5e-4)
    assert best["jobs"] == 40 + 3  # only the 3 new replicates ran
    assert re.search(r"re-evaluated with 5 replicates: 0\.0\d+ ± \S+ \(sem \S+\)", log), log


# ---------------------------------------------------------------- Latin hypercube
def test_a_latin_hypercube_of_the_same_budget_is_compared(tmp_path, cheap_jobs, monkeypatch):
    import optiporous.study.worker as worker

    batches = []
    real = worker.compute_jobs

    def counting(ex, payloads, store, record_of):
        batches.append(len(payloads))
        return real(ex, payloads, store, record_of)

    monkeypatch.setattr(worker, "compute_jobs", counting)
    code, log = _run(_study(tmp_path, POLISH + PENALTY + "  compare_latin_hypercube: true\n"))
    assert code == 0
    best = _best(tmp_path)
    n = best["evaluations"]
    lhs = pd.read_csv(tmp_path / "out" / "latin_hypercube.csv")
    ev = pd.read_csv(tmp_path / "out" / "evaluations.csv")
    assert list(lhs.columns) == list(ev.columns) and len(lhs) == n
    assert (lhs["stage"] == "latin hypercube").all() and (lhs["n"] == 2).all()
    assert batches[-1] == 2 * n  # one batch: the workers run its points in parallel
    # long work shows progress: a line per job of the batch
    assert f"[optimize] batch: {2 * n}/{2 * n} jobs, ~0.0 min left" in log, log
    # a Latin hypercube: one point in each of the n strata of every variable
    for col, lo, hi in (
        ("geometry.pores.asphericity", 1.0, 2.5),
        ("geometry.pores.orientation.polar_deg", 0.0, 90.0),
    ):
        strata = np.floor((lhs[col] - lo) / (hi - lo) * n).astype(int)
        assert sorted(strata) == list(range(n))
    c = best["latin_hypercube"]
    assert c["evaluations"] == n and c["seed"] == 3
    assert c["infeasible"] == int((~lhs["feasible"]).sum())
    assert c["objective_mean"] == lhs[lhs["feasible"]]["k_eff_W_mK_mean"].min()
    assert c["optimizer_beats_latin_hypercube"] is True
    diff = c["objective_mean"] - best["objective_mean"]
    assert c["difference"] == pytest.approx(diff)
    assert c["difference_in_std"] == pytest.approx(
        diff / math.hypot(best["objective_std"], c["objective_std"])
    )
    assert f"beats the latin hypercube of {n} evaluations" in log.splitlines()[-1]


def test_the_latin_hypercube_is_deterministic(tmp_path):
    from scipy.stats import qmc

    from optiporous.optimize.compare import latin_hypercube_points
    from optiporous.optimize.spec import parse_optimize
    from optiporous.study.schema import load_study

    spec = load_study(_study(tmp_path), optimize=parse_optimize).optimize_spec
    a, b = latin_hypercube_points(spec, 7), latin_hypercube_points(spec, 7)
    assert a.tobytes() == b.tobytes()
    u = qmc.LatinHypercube(d=2, rng=np.random.default_rng(3)).random(7)
    assert np.array_equal(a, np.array([1.0, 0.0]) + u * np.array([1.5, math.pi / 2]))


# ---------------------------------------------------------------- a replay rewrites nothing
def _snapshot(folder: Path) -> dict[str, tuple[int, bytes]]:
    from optiporous.study.lock import LOCK_NAME  # the lock is taken (written) by every run

    return {
        str(p.relative_to(folder)): (p.stat().st_mtime_ns, p.read_bytes())
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != LOCK_NAME
    }


ALL = POLISH + PENALTY + "  reevaluate: {replicates: 4}\n  compare_latin_hypercube: true\n"


def test_a_replay_rewrites_nothing(tmp_path, cheap_jobs, monkeypatch):
    import optiporous.job

    drawn = []

    def fake_geometry(cfg, folder):
        drawn.append(folder)
        Path(folder).mkdir(parents=True, exist_ok=True)
        for name in ("pores.csv", "metrics.json", "slices.png", "pores.stl"):
            (Path(folder) / name).write_text(name)

    monkeypatch.setattr(optiporous.job, "write_geometry", fake_geometry)
    study = _study(tmp_path, ALL)
    assert _run(study, best_geometry=True)[0] == 0
    assert len(drawn) == 1 and _best(tmp_path)["best_geometry"]["current"] is True
    # a fresh clone has no STL (it is not committed): best/ is not made again for it
    (tmp_path / "out" / "best" / "pores.stl").unlink()
    before = _snapshot(tmp_path / "out")
    assert {"best.json", "evaluations.csv", "latin_hypercube.csv", "convergence.png"} <= set(before)
    assert "best/design.json" in before and "best/pores.csv" in before
    import optiporous.study.worker as worker

    monkeypatch.setattr(worker, "evaluate", lambda *a, **k: pytest.fail("job was rerun"))
    time.sleep(0.01)
    code, log = _run(study, best_geometry=True)
    assert code == 0 and len(drawn) == 1  # best/ holds the design already
    assert re.search(r"; 0 jobs run, \d+ replayed\)", log.splitlines()[-1]), log
    after = _snapshot(tmp_path / "out")
    assert after.keys() == before.keys()
    changed = [k for k in before if before[k] != after[k]]
    assert not changed, changed


def test_a_resumed_run_ends_as_an_uninterrupted_one(tmp_path, monkeypatch):
    import optiporous.study.worker as worker

    runs = ("straight", "resumed")
    monkeypatch.setattr(worker, "evaluate", analytic)
    assert _run(_study(tmp_path, ALL, out="straight"))[0] == 0
    calls = []

    def interrupted(cfg, progress=None):
        calls.append(1)
        if len(calls) == 15:
            raise KeyboardInterrupt
        return analytic(cfg)

    monkeypatch.setattr(worker, "evaluate", interrupted)
    study = _study(tmp_path, ALL, out="resumed")
    code, _ = _run(study)
    assert code == 130 and _best(tmp_path, "resumed")["reevaluated"] is None
    monkeypatch.setattr(worker, "evaluate", analytic)
    assert _run(study)[0] == 0
    # the same, but for the measured seconds of the failed (infeasible) jobs
    for name in ("evaluations.csv", "latin_hypercube.csv"):
        a, b = (pd.read_csv(tmp_path / d / name).drop(columns="seconds") for d in runs)
        pd.testing.assert_frame_equal(a, b)
    a, b = ({**_best(tmp_path, d), "compute_s": 0} for d in runs)
    assert a == b
    a, b = ((tmp_path / d / "convergence.png").read_bytes() for d in runs)
    assert a == b


# ---------------------------------------------------------------- bad values
@pytest.mark.parametrize(
    "extra, match",
    [
        (
            "  polish: {algorithm: GN_DIRECT_L}\n",
            r"opt.yaml:\d+: optimize.polish.algorithm: must be one of LN_BOBYQA, LN_COBYLA, "
            r"LN_NELDERMEAD, LN_SBPLX, but got 'GN_DIRECT_L'",
        ),
        (
            "  polish: {max_evals: 0}\n",
            r"optimize.polish.max_evals: must be an integer > 0, but got 0",
        ),
        ("  polish: LN_BOBYQA\n", r"optimize.polish: expected a mapping with keys algorithm"),
        (
            "  polish: {initial_step: 1.5}\n",
            r"optimize.polish.initial_step: must satisfy 0 < initial_step <= 1, but got 1.5",
        ),
        (
            "  infeasible: {penalty: .inf}\n",
            r"optimize.infeasible.penalty: must be a finite number \(in the objective's "
            r"units\), but got inf",
        ),
        ("  infeasible: {penalty: high}\n", r"optimize.infeasible.penalty: must be a finite"),
        ("  infeasible: {}\n", r"optimize.infeasible.penalty: required key is missing"),
        ("  infeasible: {penalty: 1, cost: 2}\n", r"optimize.infeasible.cost: unknown key"),
        (
            "  reevaluate: {replicates: 1}\n",
            r"optimize.reevaluate.replicates: must be an integer >= 2 .*, but got 1",
        ),
        (
            "  reevaluate: {replicates: 2}\n",
            r"opt.yaml:\d+: optimize.reevaluate.replicates: must be an integer > the study's "
            r"replicates \(2\).*, but got 2",
        ),
        (
            "  compare_latin_hypercube: yes please\n",
            r"optimize.compare_latin_hypercube: expected true or false, but got 'yes please'",
        ),
    ],
)
def test_bad_values_of_the_new_keys(tmp_path, capsys, extra, match):
    from optiporous.cli import main
    from optiporous.errors import ConfigError

    p = _study(tmp_path, extra, out="opt")
    with pytest.raises(ConfigError, match=match):
        optimize_study(p, stream=io.StringIO())
    assert main(["optimize", str(p)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and re.search(match, err), err

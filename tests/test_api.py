"""The Python API (optiporous.load_job/generate/solve/run_study/optimize_study): the CLI's work as
functions, loaded on first use, returning typed results equal to the CLI's files."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import pytest

import optiporous
from optiporous.errors import ConfigError

JOB = """\
geometry:
  box: [0.3 mm, 0.3 mm, 0.3 mm]
  seed: 2
  pores:
    size_distribution: {kind: monodisperse, diameter: 100 um}
    porosity: 0.3
  packing: {equilibration_collisions: 10}
solver: {resolution: 30 um, radiation: {enabled: false}}
"""


def test_import_optiporous_stays_light():
    code = "import sys, optiporous; print(int(any(m.startswith('optiporous.job') or m == 'numba' for m in sys.modules)))"
    assert (
        subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        ).stdout.strip()
        == "0"
    )
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        optiporous.nope  # noqa: B018


def test_a_file_a_dict_and_a_config_give_one_job(tmp_path):
    path = tmp_path / "job.yaml"
    path.write_text(JOB)
    cfg = optiporous.load_job(path)
    import yaml

    as_dict = yaml.safe_load(JOB)
    a = optiporous.solve(path)
    b = optiporous.solve(as_dict)
    c = optiporous.solve(cfg, out=tmp_path / "out")
    assert a.values["k_eff_W_mK"] == b.values["k_eff_W_mK"] == c.values["k_eff_W_mK"]
    stored = json.loads((tmp_path / "out" / "result.json").read_text())
    assert stored["k_eff_W_mK"] == c.values["k_eff_W_mK"]
    g = optiporous.generate(path, out=tmp_path / "geo")
    assert (tmp_path / "geo" / "pores.csv").exists() and g.pores.n == a.geometry.pores.n


def test_bad_input_raises_the_cli_message(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(JOB.replace("porosity: 0.3", "porosity: 1.3"))
    with pytest.raises(ConfigError, match=r"bad.yaml:6: geometry.pores.porosity"):
        optiporous.load_job(path)


def test_run_study_and_optimize(tmp_path, monkeypatch):
    import optiporous.study.worker as worker

    def analytic(cfg, progress=None):
        a = cfg.geometry.pores.asphericity
        return {
            "k_eff_W_mK": 0.05 + 0.01 * (a - 1.7) ** 2,
            "k_conduction_W_mK": 0.05,
            "porosity": 0.3,
        }

    monkeypatch.setattr(worker, "evaluate", analytic)
    base = JOB.replace("\n", "\n  ").rstrip()
    study = tmp_path / "s.yaml"
    study.write_text(
        f"study: api\nbase:\n  {base}\nreplicates: 1\nseed: 3\nexecutor: {{kind: serial}}\n"
        f"output: {tmp_path / 'out'}\n"
        "design:\n  product:\n    geometry.pores.asphericity: {values: [1.0, 2.0]}\n"
    )
    report = optiporous.run_study(study, stream=io.StringIO())
    assert report.done == 2 and Path(report.output, "results.csv").exists()
    opt = tmp_path / "o.yaml"
    opt.write_text(
        study.read_text().split("design:")[0].replace("out\n", "opt\n")
        + "optimize:\n  variables:\n    geometry.pores.asphericity: [1.0, 2.5]\n"
        "  algorithm: LN_BOBYQA\n  max_evals: 25\n  xtol_rel: 1.0e-6\n"
    )
    best = optiporous.optimize_study(opt, stream=io.StringIO())
    assert best.exit_code == 0 and best.output == tmp_path / "opt"
    assert best.design["geometry.pores.asphericity"] == pytest.approx(1.7, abs=1e-2)
    assert best.objective_mean == pytest.approx(0.05, abs=1e-5)
    assert best.record == json.loads((tmp_path / "opt" / "best.json").read_text())


def test_the_api_names_survive_importing_the_subpackages():
    import optiporous.optimize.run  # noqa: F401  (sets optiporous.optimize to the subpackage)

    assert callable(optiporous.optimize_study) and callable(optiporous.run_study)


def test_solve_announces_its_size_first(tmp_path):
    lines: list[str] = []
    optiporous.solve(optiporous.load_job(_job_file(tmp_path)), progress=lines.append)
    assert lines[0].startswith("about 1,000 particles (10 x 10 x 10), ~0 MiB, ~0 s")


def _job_file(tmp_path: Path) -> Path:
    path = tmp_path / "job.yaml"
    path.write_text(JOB)
    return path


def test_every_api_name_is_there():
    for name in optiporous.__all__:
        assert getattr(optiporous, name) is not None
    assert optiporous.show.__name__ == "show" and optiporous.Shown.__name__ == "Shown"

"""`optiporous pack`: outputs, reproducibility and bad input (exit code 2, key named)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from optiporous.cli import main
from optiporous.packing.output import TIMING_KEYS

GOOD = """\
geometry:
  box: [0.5 mm, 0.5 mm, 0.5 mm]
  seed: 4
  pores:
    size_distribution: {kind: exponential, mean_diameter: 50 um, min_diameter: 20 um, max_diameter: 200 um}
    porosity: 0.45
  packing: {equilibration_collisions: 20, growth_rate: 0.05}
"""


def _write(tmp_path: Path, text: str, name: str = "job.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_pack_writes_csv_and_json(tmp_path, capsys):
    cfg = _write(tmp_path, GOOD)
    assert main(["pack", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    csv = np.loadtxt(tmp_path / "out" / "packing.csv", delimiter=",", skiprows=1)
    meta = json.loads((tmp_path / "out" / "packing.json").read_text())
    assert (tmp_path / "out" / "packing.csv").read_text().startswith("x_m,y_m,z_m,radius_m\n")
    assert csv.shape == (meta["n_spheres"], 4)
    assert meta["box_m"] == pytest.approx([5e-4] * 3)
    phi = np.sum(4 / 3 * np.pi * csv[:, 3] ** 3) / np.prod(meta["box_m"])
    assert phi == pytest.approx(0.45, rel=1e-9)
    assert meta["packing_fraction"] == pytest.approx(0.45, rel=1e-12)
    for key in ("seed", "collisions", "events", "wall_s", "psd_requested", "psd_result"):
        assert key in meta
    assert meta["psd_requested"]["kind"] == "exponential"
    assert sum(meta["psd_result"]["volume_fraction"]) == pytest.approx(1.0)
    assert "packed" in capsys.readouterr().out
    png = (tmp_path / "out" / "packing.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_progress_line_with_the_compression_eta(monkeypatch):
    import io

    from optiporous import cli

    clock = iter([0.0, 10.0, 20.0])
    monkeypatch.setattr(cli.time, "perf_counter", lambda: next(clock))
    buf = io.StringIO()
    prog = cli._Progress(stream=buf, every_s=0.0)
    for ev, phi in ((10, 0.40), (20, 0.45)):  # +0.05 in 10 s: 0.15 to go takes 30 s
        prog(
            {
                "stage": "compression",
                "phi": phi,
                "target": 0.6,
                "collisions": ev,
                "events": ev,
                "wall_s": 1.0,
                "reduced_pressure": 14.0,
            }
        )
    lines = buf.getvalue().splitlines()
    assert len(lines) == 2 and "compression" in lines[0] and "phi=0.4000/0.6000" in lines[0]
    assert "ETA" not in lines[0] and lines[1].endswith("ETA 30s")


def test_quickstart_config_is_valid():
    from optiporous.config import load_job_config

    cfg = load_job_config(Path(__file__).parents[1] / "studies" / "quickstart_pack.yaml")
    assert cfg.geometry.pores.porosity == 0.5


def test_same_config_and_seed_give_identical_files(tmp_path):
    cfg = _write(tmp_path, GOOD)
    for d in ("a", "b"):
        assert main(["pack", str(cfg), "--out", str(tmp_path / d), "--quiet"]) == 0
    a, b = tmp_path / "a", tmp_path / "b"
    assert (a / "packing.csv").read_bytes() == (b / "packing.csv").read_bytes()
    ja, jb = (json.loads((x / "packing.json").read_text()) for x in (a, b))
    for k in TIMING_KEYS:  # wall-clock fields are the only ones allowed to differ
        ja.pop(k), jb.pop(k)
    assert ja == jb


BAD = {
    "negative diameter": (
        GOOD.replace("min_diameter: 20 um", "min_diameter: -20 um"),
        r"geometry\.pores\.size_distribution\.min_diameter",
    ),
    "swapped diameters": (
        GOOD.replace(
            "min_diameter: 20 um, max_diameter: 200 um", "min_diameter: 200 um, max_diameter: 20 um"
        ),
        r"geometry\.pores\.size_distribution\.(min|max)_diameter",
    ),
    "porosity 0": (GOOD.replace("porosity: 0.45", "porosity: 0"), r"geometry\.pores\.porosity"),
    "porosity 1": (GOOD.replace("porosity: 0.45", "porosity: 1"), r"geometry\.pores\.porosity"),
    "porosity 1.5": (GOOD.replace("porosity: 0.45", "porosity: 1.5"), r"geometry\.pores\.porosity"),
    "unknown kind": (
        GOOD.replace("kind: exponential", "kind: weibull"),
        r"geometry\.pores\.size_distribution\.kind.*weibull",
    ),
    "unknown key": (
        GOOD.replace("porosity: 0.45", "porosity: 0.45\n    expnsion: 1.2"),
        r"geometry\.pores\.expnsion.*did you mean 'expansion'",
    ),
    "duplicate key": (
        GOOD.replace("porosity: 0.45", "porosity: 0.45\n    porosity: 0.5"),
        r"geometry\.pores\.porosity: duplicate key",
    ),
    "wrong unit": (
        GOOD.replace("mean_diameter: 50 um", "mean_diameter: 50 K"),
        r"geometry\.pores\.size_distribution\.mean_diameter.*not a length unit",
    ),
    "growth rate": (
        GOOD.replace("growth_rate: 0.05", "growth_rate: -1"),
        r"geometry\.packing\.growth_rate",
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_exit_2_names_key(tmp_path, capsys, case):
    text, pattern = BAD[case]
    cfg = _write(tmp_path, text)
    rc = main(["pack", str(cfg), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "Traceback" not in err
    assert f"{cfg}:" in err  # file:line
    import re

    assert re.search(pattern, err), err
    assert not (tmp_path / "out" / "packing.csv").exists()


def test_all_problems_reported_at_once(tmp_path, capsys):
    text = GOOD.replace("porosity: 0.45", "porosity: 1.5").replace("seed: 4", "seed: -4")
    text = text.replace("kind: exponential", "kind: weibull")
    rc = main(["pack", str(_write(tmp_path, text)), "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "3 problems" in err


def test_jamming_target_exit_2_with_advice(tmp_path, capsys):
    text = """\
geometry:
  box: [0.4 mm, 0.4 mm, 0.4 mm]
  pores:
    size_distribution: {kind: monodisperse, diameter: 60 um}
    porosity: 0.72
  packing: {equilibration_collisions: 5, growth_rate: 0.05}
"""
    out = tmp_path / "out"
    out.mkdir()
    (out / "packing.csv").write_text("keep me")
    rc = main(["pack", str(_write(tmp_path, text)), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "jammed at 0.6" in err and "expansion > 1" in err
    assert (out / "packing.csv").read_text() == "keep me"  # nothing written is lost


def test_console_entry_point_no_traceback(tmp_path):
    cfg = _write(tmp_path, GOOD.replace("porosity: 0.45", "porosity: 1.5"))
    r = subprocess.run(
        [sys.executable, "-m", "optiporous", "pack", str(cfg), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    assert "geometry.pores.porosity" in r.stderr and "Traceback" not in r.stderr


def test_pores_file_config_rejected_by_pack(tmp_path, capsys):
    (tmp_path / "pores.csv").write_text("x_m,y_m,z_m,a_m,b_m,c_m\n0,0,0,1e-5,1e-5,1e-5\n")
    text = "geometry:\n  box: [1 mm, 1 mm, 1 mm]\n  pores_file: pores.csv\n"
    rc = main(["pack", str(_write(tmp_path, text)), "--out", str(tmp_path / "o"), "--quiet"])
    assert rc == 2
    assert "geometry.pores" in capsys.readouterr().err


def test_atomic_write_keeps_usual_permissions(tmp_path):
    import os
    import stat

    from optiporous.io import atomic_write_text

    atomic_write_text(tmp_path / "a.txt", "x")
    mode = stat.S_IMODE(os.stat(tmp_path / "a.txt").st_mode)
    mask = os.umask(0)
    os.umask(mask)
    assert mode == 0o666 & ~mask
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_pack_does_not_ask_for_a_solver_lattice(tmp_path, capsys):
    """A box that the (unused) default solver spacing does not divide packs; solve refuses it
    and names the rule."""
    text = GOOD.replace("[0.5 mm, 0.5 mm, 0.5 mm]", "[0.5005 mm, 0.5 mm, 0.5 mm]")
    cfg = _write(tmp_path, text)
    assert main(["pack", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    assert main(["solve", str(cfg), "--out", str(tmp_path / "s"), "--quiet"]) == 2
    assert "solver.resolution: must divide every box edge" in capsys.readouterr().err

"""fields.vti: the arrays read back from the file are the computed fields (an independent
reader of the VTK XML format), the solid fraction is the material's share, the temperatures
lie between the plates; `show` rebuilds a stored study job to the same k, bit for bit."""

from __future__ import annotations

import io
import re
import sys
from pathlib import Path

import numpy as np
import pytest

import optiporous
from optiporous.cli import main
from optiporous.config import job_config_from_dict
from optiporous.vtk import field_arrays, write_fields

sys.path.insert(0, str(Path(__file__).parent / "study"))
from study_helpers import TINY, write_study  # noqa: E402

pytestmark = pytest.mark.slow

JOB = {
    "geometry": {
        "box": ["0.6 mm"] * 3,
        "seed": 1,
        "pores": {
            "size_distribution": {"kind": "monodisperse", "diameter": "100 um"},
            "porosity": 0.6,
        },
    },
    "solver": {"resolution": "30 um", "radiation": {"enabled": False}},
}


def read_vti(path: Path) -> tuple[dict[str, np.ndarray], tuple[int, int, int], float]:
    """A minimal reader of VTK ImageData with raw appended UInt64-headed Float64 arrays."""
    raw = path.read_bytes()
    head, data = raw.split(b'<AppendedData encoding="raw">', 1)
    data = data[data.index(b"_") + 1 :]
    text = head.decode("ascii")
    ext = [int(v) for v in re.search(r'WholeExtent="([^"]+)"', text).group(1).split()]
    shape = (ext[1] - ext[0], ext[3] - ext[2], ext[5] - ext[4])
    dx = float(re.search(r'Spacing="([^"]+)"', text).group(1).split()[0])
    arrays = {}
    for name, offset in re.findall(r'Name="([^"]+)"[^>]*offset="(\d+)"', text):
        o = int(offset)
        n = int(np.frombuffer(data[o : o + 8], "<u8")[0])
        arrays[name] = np.frombuffer(data[o + 8 : o + 8 + n], "<f8").reshape(shape, order="F")
    return arrays, shape, dx


def test_the_file_holds_the_fields(tmp_path):
    cfg = job_config_from_dict(JOB)
    r = optiporous.solve(cfg)
    path = write_fields(tmp_path, r.geometry.pores, r.solution, cfg.solver, cfg.geometry.seed)
    got, shape, dx = read_vti(path)
    want, dx0 = field_arrays(r.geometry.pores, r.solution, cfg.solver, cfg.geometry.seed)
    assert shape == (20, 20, 20) and dx == pytest.approx(dx0) == pytest.approx(30e-6)
    assert sorted(got) == ["heat_flux_W_m2_z", "solid_fraction", "temperature_K_z"]
    for name in want:
        np.testing.assert_array_equal(got[name], want[name])
    assert got["solid_fraction"].mean() == pytest.approx(1 - r.values["porosity"], abs=0.02)
    T = got["temperature_K_z"]
    assert cfg.solver.T_cold <= np.nanmin(T) and np.nanmax(T) <= cfg.solver.T_hot
    assert (got["heat_flux_W_m2_z"] >= 0).all()
    assert not list(tmp_path.glob(".fields.*"))  # the temp folder is gone


def test_show_rebuilds_a_stored_job_to_the_bit(tmp_path, capsys):
    from optiporous.study.runner import run_study

    run_study(write_study(tmp_path, TINY), stream=io.StringIO())
    job = sorted((tmp_path / "out" / "jobs").iterdir())[0].name
    assert main(["show", str(tmp_path / "out"), job, "--quiet"]) == 0
    assert "the stored value, to the bit" in capsys.readouterr().out
    folder = tmp_path / "out" / "jobs" / job / "show"
    for f in ("pores.csv", "slices.png", "temperature.png", "result.json", "fields.vti"):
        assert (folder / f).stat().st_size > 0
    assert main(["show", str(tmp_path / "out"), "nope"]) == 2
    assert "no stored job there" in capsys.readouterr().err

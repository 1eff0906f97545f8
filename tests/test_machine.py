"""Size guards (optiporous.machine): work that cannot fit the memory is refused before it
starts, with the estimate, the available memory and the fix; --force-size starts it."""

from __future__ import annotations

import numpy as np
import pytest

from optiporous import machine
from optiporous.cli import main
from optiporous.errors import OptiporousError
from optiporous.geometry.mesh import check_mesh_size
from optiporous.geometry.pores import PoreSet

PACK = """\
geometry:
  box: [0.5 mm, 0.5 mm, 0.5 mm]
  seed: 1
  pores:
    size_distribution: {kind: monodisperse, diameter: 60 um}
    porosity: 0.3
  packing: {equilibration_collisions: 5, growth_rate: 0.05}
"""


@pytest.fixture
def small_machine(monkeypatch):
    """A machine with 1 MiB available."""
    monkeypatch.setattr(machine, "available_memory", lambda: 2**20)
    monkeypatch.delenv(machine.FORCE_SIZE_ENV, raising=False)


def test_available_memory_is_read():
    m = machine.available_memory()
    assert m is None or m > 0


def test_check_fits_states_the_estimate_the_memory_and_the_fix(small_machine, monkeypatch):
    machine.check_fits("x", 100, "items", 1000.0, "fix it")  # 100 kB fit
    with pytest.raises(
        OptiporousError,
        match=r"x gives about 2,000 items, .*\(~1,000 B each\), more than the 0.0 GiB .*; fix it, or pass --force-size",
    ):
        machine.check_fits("x", 2000, "items", 1000.0, "fix it")
    monkeypatch.setenv(machine.FORCE_SIZE_ENV, "1")
    machine.check_fits("x", 2000, "items", 1000.0, "fix it")


def test_pack_refuses_before_writing_and_force_size_starts_it(small_machine, tmp_path, capsys):
    cfg = tmp_path / "pack.yaml"
    cfg.write_text(PACK)
    out = tmp_path / "out"
    assert main(["pack", str(cfg), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "spheres" in err and "geometry.box" in err and "--force-size" in err
    assert not (out / "packing.csv").exists()
    assert main(["pack", str(cfg), "--out", str(out), "--quiet", "--force-size"]) == 0
    assert (out / "packing.csv").stat().st_size > 0
    assert machine.FORCE_SIZE_ENV not in __import__("os").environ  # restored after the command


@pytest.mark.parametrize("engine, unit", [("contour", "nodes"), ("boolean", "triangles")])
def test_a_mesh_too_large_is_refused(small_machine, engine, unit):
    pores = PoreSet(
        cell=np.full(3, 1e-3),
        box=np.full(3, 1e-3),
        centres=np.full((1, 3), 5e-4),
        semi_axes=np.full((1, 3), 3e-4),
        rotations=np.eye(3)[None],
    )
    check_mesh_size(pores, 2e-4, engine)  # a coarse mesh fits
    with pytest.raises(
        OptiporousError,
        match=rf"the {engine} mesh at edge 2e-06 m gives about .* {unit}.*mesh.edge_length",
    ):
        check_mesh_size(pores, 2e-6, engine)


def _cgroup(tmp_path, me: str, files: dict[str, str]):
    tmp_path.mkdir(parents=True, exist_ok=True)
    (tmp_path / "self").write_text(me)
    for rel, text in files.items():
        f = tmp_path / "fs" / rel
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(text)
    return machine._cgroup_free(str(tmp_path / "fs"), str(tmp_path / "self"))


def test_the_cgroup_limit_caps_the_memory(tmp_path):
    v2 = {"job/memory.max": "1073741824\n", "job/memory.current": "73741824\n"}
    assert _cgroup(tmp_path / "a", "0::/job\n", v2) == 1_000_000_000
    v1 = {
        "memory/batch/memory.limit_in_bytes": "2000\n",
        "memory/batch/memory.usage_in_bytes": "500\n",
    }
    assert _cgroup(tmp_path / "b", "4:memory:/batch\n0::/\n", v1) == 1500
    unlimited = {"memory.max": "max\n", "memory.current": "5\n"}
    assert _cgroup(tmp_path / "c", "0::/\n", unlimited) is None
    assert machine._cgroup_free(str(tmp_path / "none"), str(tmp_path / "none")) is None

"""optiporous.io: a full disk or a read-only folder gives a clear message, never a traceback
or a half-written file, and the previous file stays as it was."""

from __future__ import annotations

import errno
import os

import pytest

from optiporous import io as oio
from optiporous.cli import main
from optiporous.errors import OptiporousError


def _failing(code: int):
    def fsync(fd):
        raise OSError(code, os.strerror(code))

    return fsync


@pytest.mark.parametrize("code, name", [(errno.ENOSPC, "ENOSPC"), (errno.EROFS, "EROFS")])
def test_a_failed_write_names_the_file_and_keeps_the_old_one(tmp_path, monkeypatch, code, name):
    target = tmp_path / "result.json"
    target.write_text("old")
    monkeypatch.setattr(oio.os, "fsync", _failing(code))
    with pytest.raises(
        OptiporousError, match=rf"cannot write {target}: .*\({name}\); nothing was half-written"
    ):
        oio.atomic_write_text(target, "new")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]  # no temp file left


def test_an_unwritable_folder(tmp_path, monkeypatch):
    def mkstemp(**kw):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(oio.tempfile, "mkstemp", mkstemp)
    with pytest.raises(OptiporousError, match=r"\(EACCES\).*choose a writable output folder"):
        oio.atomic_write_bytes(tmp_path / "a.csv", b"x")


def test_the_cli_exits_2_on_a_full_disk(tmp_path, monkeypatch, capsys):
    cfg = tmp_path / "pack.yaml"
    cfg.write_text(
        "geometry:\n  box: [0.4 mm, 0.4 mm, 0.4 mm]\n  seed: 1\n  pores:\n"
        "    size_distribution: {kind: monodisperse, diameter: 100 um}\n    porosity: 0.3\n"
        "  packing: {equilibration_collisions: 5, growth_rate: 0.05}\n"
    )
    monkeypatch.setattr(oio.os, "fsync", _failing(errno.ENOSPC))
    assert main(["pack", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "optiporous pack: error: cannot write" in err and "ENOSPC" in err
    assert "Traceback" not in err
    assert not any(p.name.endswith(".tmp") for p in (tmp_path / "out").rglob("*"))

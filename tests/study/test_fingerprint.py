"""The code fingerprint: blind to comments, docstrings and layout, not to code."""

from __future__ import annotations

import shutil
from pathlib import Path

import optiporous
from optiporous.study.fingerprint import STAGES, code_fingerprint, fingerprint_of

ROOT = Path(optiporous.__file__).parent


def _copy(tmp_path: Path) -> Path:
    dst = tmp_path / "optiporous"
    for stage in STAGES:
        src = ROOT / stage
        if src.is_dir():
            shutil.copytree(src, dst / stage, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            dst.mkdir(parents=True, exist_ok=True)
            shutil.copy(src, dst / stage)
    return dst


def test_the_fingerprint_is_of_code_not_of_comments_or_docstrings(tmp_path):
    root = _copy(tmp_path)
    assert fingerprint_of(root) == code_fingerprint()
    kernel = root / "solver" / "extrapolation.py"
    text = kernel.read_text()
    edited = text.replace('"""', '"""A changed docstring. ', 1) + "\n# a comment\n\n"
    kernel.write_text(edited)
    assert fingerprint_of(root) == code_fingerprint()
    kernel.write_text(edited + "EXTRA = 1\n")
    assert fingerprint_of(root) != code_fingerprint()


def test_every_stage_is_fingerprinted():
    for stage in STAGES:
        assert (ROOT / stage).exists(), stage

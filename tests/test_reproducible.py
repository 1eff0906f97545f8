"""The same config, seed and code give the same bytes on any x86-64 machine (issue 18).

Another machine is imitated by what differs between machines: numba's code generation
(``NUMBA_CPU_NAME=generic`` instead of this CPU), numpy's SIMD dispatch
(``NPY_DISABLE_CPU_FEATURES``: no AVX2/AVX-512 loops) and OpenBLAS's kernels
(``OPENBLAS_CORETYPE=Prescott``). A packing (``optiporous pack``) and a whole job with
ellipsoidal oriented pores and radiation (``optiporous solve``) run in fresh processes under
both settings; their ``packing.csv``, ``pores.csv`` and k must be the same bytes, and equal to
the committed golden values, which came from another machine of the project.  The generic
run compiles every kernel once more (about a minute on 2 cores, then cached).
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

PACK = """\
geometry:
  box: [0.8 mm, 0.8 mm, 0.8 mm]
  seed: 3
  pores:
    size_distribution: {kind: exponential, mean_diameter: 60 um, min_diameter: 20 um, max_diameter: 250 um, basis: volume}
    porosity: 0.55
  packing: {equilibration_collisions: 20, growth_rate: 0.05}
"""

SOLVE = """\
geometry:
  box: [0.6 mm, 0.6 mm, 0.6 mm]
  seed: 5
  pores:
    size_distribution: {kind: exponential, mean_diameter: 75 um, min_diameter: 20 um, max_diameter: 300 um}
    porosity: 0.7
    expansion: 1.3
    asphericity: 1.5
    orientation: {polar: 30 deg}
  packing: {equilibration_collisions: 20, growth_rate: 0.05}
solver:
  resolution: 30 um
  radiation: {enabled: true, rays_per_element: 16}
"""

OTHER_MACHINE = {
    "NUMBA_CPU_NAME": "generic",
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 X86_V3",
    "OPENBLAS_CORETYPE": "Prescott",
}

#: sha256 (first 16 hex digits) of the outputs and the k values (repr), as made by the code
#: of this commit; a change of any stage that moves a bit must update them (and results/).
GOLDEN = {
    "packing.csv": "559b2dfe528b34dc",
    "pores.csv": "728203840a44cb84",
    "k": "70dbbf7f6a91e8f4",  # since the rays on the exact pore surfaces (issue 16)
}


def _outputs(tmp: Path, env: dict[str, str]) -> dict[str, str]:
    tmp.mkdir()
    (tmp / "pack.yaml").write_text(PACK)
    (tmp / "solve.yaml").write_text(SOLVE)
    full = {**os.environ, **env}
    for cmd, cfg, out in (("pack", "pack.yaml", "p"), ("solve", "solve.yaml", "s")):
        args = [sys.executable, "-m", "optiporous", cmd, str(tmp / cfg), "--out", str(tmp / out)]
        done = subprocess.run(args + ["--quiet"], env=full, capture_output=True, text=True)
        assert done.returncode == 0, done.stderr[-2000:]
    r = json.loads((tmp / "s" / "result.json").read_text())
    ks = " ".join(repr(r[key]) for key in ("k_eff_W_mK", "k_conduction_W_mK", "k_radiation_W_mK"))

    def h(data: bytes) -> str:
        return hashlib.sha256(data).hexdigest()[:16]

    return {
        "packing.csv": h((tmp / "p" / "packing.csv").read_bytes()),
        "pores.csv": h((tmp / "s" / "pores.csv").read_bytes()),
        "k": h(ks.encode()),
    }


def test_the_same_bytes_on_another_machine(tmp_path):
    here = _outputs(tmp_path / "host", {})
    there = _outputs(tmp_path / "other", OTHER_MACHINE)
    assert there == here
    assert here == GOLDEN

"""Shared pieces of the study tests: study texts, a cheap fake job, helpers."""

from __future__ import annotations

from pathlib import Path

#: A valid study of 2 design points x 2 replicates (cheap base; real jobs take ~2 s each).
BASE = """\
study: t
base:
  geometry:
    box: [0.4 mm, 0.4 mm, 0.4 mm]
    pores:
      size_distribution: {kind: monodisperse, diameter: 100 um}
      porosity: 0.5
    packing: {equilibration_collisions: 5, growth_rate: 0.05}
  solver:
    resolution: 40 um
    radiation: {enabled: false}
design:
  product:
    geometry.pores.expansion: {values: [1.0, 1.2]}
replicates: 2
seed: 3
executor: {kind: serial}
"""

#: A tiny real job (~1 s): 0.3 mm box, 15 pores of 100 um, 1,000 particles, no radiation.
TINY = """\
study: tiny
base:
  geometry:
    box: [0.3 mm, 0.3 mm, 0.3 mm]
    pores:
      size_distribution: {kind: monodisperse, diameter: 100 um}
      porosity: 0.3
    packing: {equilibration_collisions: 10, growth_rate: 0.05}
  solver:
    resolution: 30 um
    radiation: {enabled: false}
design:
  product:
    geometry.pores.expansion: {values: [1.0, 1.2]}
replicates: 2
seed: 3
"""


def write_study(tmp_path: Path, text: str, name: str = "s.yaml", out: str = "out") -> Path:
    """Write a study whose output goes to ``tmp_path/out``."""
    p = tmp_path / name
    first, rest = text.split("\n", 1)
    p.write_text(f"{first}\noutput: {tmp_path / out}\n{rest}")
    return p


class FakeJob:
    """A cheap deterministic stand-in for :func:`optiporous.study.worker.evaluate`.

    ``k_eff = 30 mW/m/K + 10 mW/m/K x (expansion - 1) + seed-dependent noise``; jobs whose
    expansion is in ``fail`` raise; every call is recorded in ``calls``.
    """

    def __init__(self, fail=()):
        self.fail = set(fail)
        self.calls: list[tuple[float, int]] = []

    def __call__(self, cfg, progress=None):
        p = cfg.geometry.pores
        self.calls.append((p.expansion, cfg.geometry.seed))
        if progress:
            progress(f"fake job at expansion {p.expansion}")
        if p.expansion in self.fail:
            raise ValueError(f"cannot do expansion {p.expansion}\nsecond line")
        k = 0.03 + 0.01 * (p.expansion - 1.0) + 1e-4 * (cfg.geometry.seed % 7)
        return {
            "k_eff_W_mK": k,
            "k_conduction_W_mK": 0.8 * k,
            "k_radiation_W_mK": 0.2 * k,
            "porosity": p.porosity,
            "n_pores": 12,
            "open_cell_fraction": p.expansion - 1,
            "job_s": 0.001,
        }

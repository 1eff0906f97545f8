r"""A solved job's fields for viewers (ParaView, VisIt): VTK image data, ``fields.vti``.

One cell per lattice particle (spacing dx, origin at the box corner, metres), with the cell
arrays

* ``solid_fraction``: the material fraction of each particle's cell, by the cell fractions
  of :meth:`~optiporous.geometry.sample.LatticeSample.cell_fractions` at 4 subsamples per
  edge (a picture of the phases; the solver's particle rule may count a cell differently),
  1 in the solid, 0 in a pore;
* ``temperature_K_<axis>``: the steady temperature of the solve with heat flowing along that
  axis (plates at ``solver.T_hot`` and ``solver.T_cold``);
* ``heat_flux_W_m2_<axis>``: :math:`|q| = k \, |\nabla T|`, with :math:`\nabla T` by central
  differences of the particle temperatures and :math:`k = f k_s + (1 - f) k_g` of each cell
  (a picture of where the heat flows, not the solver's face fluxes).

Written with :mod:`pyevtk` (binary, appended), read by any VTK reader.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from optiporous.config.schema import SolverConfig
from optiporous.geometry.pores import PoreSet
from optiporous.geometry.sample import LatticeSample
from optiporous.solver.job import Solution

__all__ = ["FIELDS_FILE", "field_arrays", "write_fields"]

#: The file name ``solve`` and ``show`` write.
FIELDS_FILE = "fields.vti"
#: Subsamples per cell edge of the solid fractions written.
SUBSAMPLES = 4


def field_arrays(
    pores: PoreSet, solution: Solution, solver: SolverConfig, seed: int
) -> tuple[dict[str, np.ndarray], float]:
    """The cell arrays (name -> (nx, ny, nz) float64) and the spacing dx (m)."""
    if not solution.fields:
        return {}, 0.0
    shape = next(iter(solution.fields.values())).shape
    dx = float(pores.box[0]) / shape[0]
    sample = LatticeSample(pores, int(seed))
    pore, _ = sample.cell_fractions(shape, dx, SUBSAMPLES, False)
    pore = np.asarray(pore, dtype=np.float64).reshape(shape)
    solid = pore if sample.pores_are_solid else 1.0 - pore
    k = solid * float(solver.k_solid) + (1.0 - solid) * float(solver.k_gas)
    arrays = {"solid_fraction": solid}
    for axis, T in solution.fields.items():
        T = np.asarray(T, dtype=np.float64)
        grad = np.gradient(T, dx)
        arrays[f"temperature_K_{axis}"] = T
        arrays[f"heat_flux_W_m2_{axis}"] = k * np.sqrt(sum(g * g for g in grad))
    return arrays, dx


def write_fields(
    folder: str | Path, pores: PoreSet, solution: Solution, solver: SolverConfig, seed: int
) -> Path | None:
    """Write ``folder/fields.vti`` (a temp file renamed over it: a reader never sees half a
    file); None where the solution holds no field."""
    import os
    import tempfile

    from pyevtk.hl import imageToVTK

    arrays, dx = field_arrays(pores, solution, solver, seed)
    if not arrays:
        return None
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    data = {name: np.asfortranarray(a) for name, a in arrays.items()}  # VTK: x fastest
    with tempfile.TemporaryDirectory(dir=folder, prefix=".fields.") as tmp:
        written = imageToVTK(
            str(Path(tmp) / "fields"), origin=(0.0, 0.0, 0.0), spacing=(dx, dx, dx), cellData=data
        )
        os.replace(written, folder / FIELDS_FILE)
    return folder / FIELDS_FILE

"""Files of the ``pack`` command: ``packing.csv`` and ``packing.json``."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from optiporous import __version__
from optiporous.io import atomic_write_json, atomic_write_text
from optiporous.packing.pack import Packing
from optiporous.packing.psd import volume_per_diameter

#: Keys of packing.json that are wall-clock measurements (the only ones that differ between
#: two runs of the same config and seed).
TIMING_KEYS = ("wall_s", "events_per_s", "pregrowth_s", "equilibration_s", "compression_s")


def packing_csv(p: Packing) -> str:
    """CSV text with columns x_m, y_m, z_m, radius_m (17 significant digits: exact round trip)."""
    buf = io.StringIO()
    buf.write("x_m,y_m,z_m,radius_m\n")
    data = np.column_stack([p.centres, p.radii])
    np.savetxt(buf, data, fmt="%.17g", delimiter=",")
    return buf.getvalue()


def packing_json(p: Packing, psd_description: dict[str, Any] | None) -> dict[str, Any]:
    """The summary of a packing: box, fraction, counts, timings and both PSDs (the requested
    distribution and the realised one as pore volume per diameter)."""
    s = p.stats
    out: dict[str, Any] = {
        "optiporous_version": __version__,
        "box_m": [float(x) for x in p.box],
        "packing_fraction": p.packing_fraction,
        "n_spheres": p.n,
        "seed": p.seed,
        "collisions": s["collisions"],
        "events": s["events"],
        "other_events": s["other_events"],
        "neighbour_rebuilds": s["neighbour_rebuilds"],
        "stale_predictions": s["stale_predictions"],
        "reduced_pressure": s["reduced_pressure"],
        "min_gap_relative": s["min_gap_relative"],
        "phi_lattice": s["phi_lattice"],
        "phi_equilibration": s["phi_equilibration"],
        "psd_requested": psd_description,
        "psd_result": volume_per_diameter(2.0 * p.radii),
    }
    for k in TIMING_KEYS:
        out[k] = float(s[k])
    return out


def write_packing(p: Packing, out_dir: str | Path, psd_description: dict[str, Any] | None) -> None:
    """Write ``out_dir/packing.csv`` and ``out_dir/packing.json`` atomically."""
    out_dir = Path(out_dir)
    atomic_write_text(out_dir / "packing.csv", packing_csv(p))
    atomic_write_json(out_dir / "packing.json", packing_json(p, psd_description))

"""The study's tables: ``results.csv`` (one row per job) and ``summary.csv`` (per design point).

``results.csv`` columns, in order: the design variables by their dotted names (an angle as
``<key>_deg``, in degrees: :mod:`optiporous.study.display`), ``replicate``,
the outputs (:data:`OUTPUTS`, SI units in the names), the wall times per stage
(:data:`TIMES`, seconds), then ``job_id``, ``seed``, ``status`` (ok | failed | stale: a
stored result of other code kept with ``--accept-stale``), ``error`` (one line) and
``version`` (of optiporous that computed the job). Rows are in study order; only
finished jobs have a row.

``summary.csv``: one row per design point (over the jobs with a result, :data:`RESULTS`): the design
variables, then ``<output>_mean`` of every output, ``<output>_std`` of every output (sample
standard deviation over the replicates; empty for one replicate) and ``n`` (ok replicates).
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Sequence
from typing import Any

from optiporous.io import atomic_write_text
from optiporous.study.display import column, shown

__all__ = ["META", "OUTPUTS", "RESULTS", "TIMES", "columns", "write_results", "write_summary"]

#: Outputs of a job (results.csv columns after the design variables and ``replicate``).
OUTPUTS = (
    "k_eff_W_mK",
    "k_eff_error_W_mK",
    "k_eff_xx_W_mK",
    "k_eff_yy_W_mK",
    "k_eff_zz_W_mK",
    "k_conduction_W_mK",
    "k_radiation_W_mK",
    "k_conduction_raw_W_mK",
    "observed_order",
    "porosity",
    "porosity_error",
    "packing_fraction",
    "n_pores",
    "open_cell_fraction",
    "mean_overlap",
    "mean_pore_diameter_m",
    "n_particles",
    "heat_balance_error",
)
#: Wall times per stage (s), after the outputs.
TIMES = ("geometry_s", "mesh_s", "assembly_s", "rays_s", "solve_s", "job_s")
#: The statuses of rows with a result (summary and plots use them).
RESULTS = ("ok", "stale")
#: Metadata columns, last.
META = ("job_id", "seed", "status", "error", "version")


def columns(keys: Sequence[str]) -> list[str]:
    """The results.csv header for the given design keys (angle keys as ``<key>_deg``)."""
    return [*(column(k) for k in keys), "replicate", *OUTPUTS, *TIMES, *META]


def _shown(keys: Sequence[str], row: dict[str, Any]) -> dict[str, Any]:
    """A row keyed by the table's columns: the design values as shown (angles in degrees)."""
    out = dict(row)
    for k in keys:
        out[column(k)] = shown(k, row.get(k))
    return out


def _cell(v: Any) -> Any:
    if v is None:
        return ""
    if isinstance(v, float) and v != v:  # NaN
        return ""
    if isinstance(v, str):
        return " ".join(v.split("\n")) if "\n" in v else v
    return v


def write_results(
    path: str | os.PathLike, keys: Sequence[str], rows: Sequence[dict[str, Any]]
) -> None:
    """Write results.csv atomically (a reader never sees a partial table)."""
    cols = columns(keys)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        r = _shown(keys, r)
        w.writerow([_cell(r.get(c)) for c in cols])
    atomic_write_text(path, buf.getvalue())


def write_summary(
    path: str | os.PathLike, keys: Sequence[str], rows: Sequence[dict[str, Any]]
) -> bool:
    """Write summary.csv atomically; False (and no file) when no job succeeded."""
    import pandas as pd

    ok = [_shown(keys, r) for r in rows if r.get("status") in RESULTS]
    if not ok:
        return False
    df = pd.DataFrame(ok, columns=columns(keys))
    keys = [column(k) for k in keys]  # the table's names (angles as <key>_deg)
    vals = df[list(OUTPUTS)].apply(pd.to_numeric, errors="coerce")
    if keys:
        g = vals.join(df[keys]).groupby(keys, sort=False, dropna=False)
        summary = g.mean().add_suffix("_mean").join(g.std().add_suffix("_std"))
        summary["n"] = g.size()
        summary = summary.reset_index()
    else:
        summary = pd.concat([vals.mean().add_suffix("_mean"), vals.std().add_suffix("_std")])
        summary = summary.to_frame().T
        summary["n"] = len(ok)
    order = [*keys, *(f"{o}_mean" for o in OUTPUTS), *(f"{o}_std" for o in OUTPUTS), "n"]
    atomic_write_text(path, summary[order].to_csv(index=False))
    return True

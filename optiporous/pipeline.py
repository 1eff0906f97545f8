"""One job end to end: geometry (generated or read) → mesh → effective conductivity.

Used by ``optiporous generate`` / ``optiporous solve`` and the optimizer's best geometry
(with files: :func:`write_geometry`) and by the study runner (without files).  Results are JSON-ready dicts with SI units in the key names.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import numpy as np


def build_geometry(cfg, progress: Callable[[str], None] | None = None):
    """PoreSet of a job config, its porosity and JSON metrics (generate or read pores_file)."""
    from optiporous.geometry.implicit import union_porosity
    from optiporous.geometry.metrics import geometry_metrics
    from optiporous.geometry.pores_io import read_pores_file

    g = cfg.geometry
    t0 = time.perf_counter()
    if g.pores_file is not None:
        pores = read_pores_file(g.pores_file, g.box)
        union, err, _ = union_porosity(pores, target_error=1e-3, rng=g.seed)
        por = union if pores.phase == "void" else 1.0 - union
        extra = {"source": str(g.pores_file)}
    else:
        from optiporous.geometry.porosity import generate_pores

        cg = generate_pores(g, heat_axis=cfg.solver.direction[0], progress=progress)
        pores, por, err = cg.pores, cg.porosity, cg.porosity_error
        extra = {"packing_fraction": cg.packing_fraction, "target_porosity": g.pores.porosity,
                 "calibration": [{"packing_fraction": a, "pore_union_fraction": b}
                                 for a, b in cg.iterations],
                 "seed": g.seed}
    metrics = {**geometry_metrics(pores, por, err), **extra,
               "generate_s": time.perf_counter() - t0}
    return pores, metrics


def write_geometry(cfg, out: Path, say: Callable[[str], None], need_mesh: bool):
    """Geometry stage with its files: pores.csv, slices.png, metrics.json, mesh (+ mesh.png).

    ``need_mesh`` (radiation): the rays need a mesh of the radiation's engine
    (:data:`optiporous.solver.job.RADIATION_ENGINE`); without an export one is built here at
    the radiation's edge, an export of that engine is used for it too.  Returns the pores,
    the metrics and that mesh for the rays (None where there is none: the solver builds it).
    """
    from optiporous.geometry.pictures import plot_slices
    from optiporous.geometry.pores_io import write_pores_csv
    from optiporous.io import atomic_write_json

    pores, metrics = build_geometry(cfg, progress=say)
    por, err = metrics["porosity"], metrics["porosity_error"]
    write_pores_csv(pores, out / "pores.csv")
    say(f"{pores.n:,} pores, porosity {por:.4f} +- {err:.4f}; drawing slices")
    plot_slices(pores, out / "slices.png", title=f"porosity {por:.4f}, {pores.n:,} pores")
    mesh, for_rays = None, False
    if cfg.mesh.export is not None or need_mesh:
        from optiporous.geometry.mesh import build_mesh, export_mesh, mesh_metrics
        from optiporous.geometry.pictures import render_mesh
        from optiporous.solver.job import RADIATION_EDGE, RADIATION_ENGINE

        t1 = time.perf_counter()
        engine = cfg.mesh.engine if cfg.mesh.export is not None else RADIATION_ENGINE
        for_rays = need_mesh and engine == RADIATION_ENGINE
        edge = cfg.mesh.edge_length or (
            RADIATION_EDGE * cfg.solver.resolution if for_rays else cfg.solver.resolution)
        say(f"meshing ({engine}) with edge length {edge:.3g} m")
        mesh = build_mesh(pores, edge_length=edge, progress=say, engine=engine)
        metrics["mesh"] = {**mesh_metrics(mesh, pores), "mesh_s": time.perf_counter() - t1}
        if cfg.mesh.export is not None:
            target = Path(cfg.mesh.export)
            if not target.is_absolute():
                target = out / target
            export_mesh(mesh, target)
            metrics["mesh"]["path"] = str(target)
        render_mesh(mesh, out / "mesh.png")
    atomic_write_json(out / "metrics.json", metrics)
    return pores, metrics, mesh if for_rays else None


def solve_job(cfg, pores, mesh=None, progress: Callable[[str], None] | None = None) -> dict:
    """Solver results of a job's PoreSet (``fields`` = temperature grids, not JSON)."""
    from optiporous.solver.job import solve_pores

    t0 = time.perf_counter()
    res = solve_pores(pores, cfg.solver, edge_length=cfg.mesh.edge_length, mesh=mesh,
                      seed=int(cfg.geometry.seed), progress=progress)
    res["solver_s"] = time.perf_counter() - t0
    return res


def plot_temperature(field: np.ndarray, axis: str, path: Path, title: str = "") -> None:
    """PNG of the temperature (K) on the mid slice containing the heat-flow axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from optiporous.io import atomic_write_bytes

    a = "xyz".index(axis)
    other = [b for b in range(3) if b != a]
    cut = other[0]                              # slice normal to the first side axis
    sl = np.take(field, field.shape[cut] // 2, axis=cut)   # axes: the two remaining, in order
    rem = [b for b in range(3) if b != cut]
    img = sl if rem[0] == a else sl.T            # rows = heat-flow axis
    fig, ax = plt.subplots(figsize=(5.2, 4.4))
    im = ax.imshow(img - 273.15, origin="lower", cmap="inferno", aspect="equal",
                   interpolation="nearest")
    side = "xyz"[rem[1] if rem[0] == a else rem[0]]
    ax.set_xlabel(f"{side} (particles)")
    ax.set_ylabel(f"{axis} (particles): hot plate at 0")
    ax.set_title(title or f"temperature, mid {'xyz'[cut]} slice", fontsize=9)
    fig.colorbar(im, ax=ax, label="T (°C)")
    fig.tight_layout()
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(Path(path), buf.getvalue())

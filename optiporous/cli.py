"""Command line: ``optiporous <command> ...``.

Exit codes: 0 success, 2 bad input (a message, no traceback; also an unreachable target such
as a packing beyond jamming), 1 an internal error.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Callable, Sequence

from optiporous import __version__
from optiporous.errors import OptiporousError


class _Progress:
    """One line on stderr every few seconds: stage, packing fraction, counters, events/s."""

    def __init__(self, stream=sys.stderr, every_s: float = 2.0):
        self.stream = stream
        self.every_s = every_s
        self.t_last = -1e9
        self.ev_last = 0
        self.t0 = time.perf_counter()

    def __call__(self, info: dict) -> None:
        now = time.perf_counter()
        if now - self.t_last < self.every_s:
            return
        rate = (info["events"] - self.ev_last) / max(now - self.t_last, 1e-9) if self.ev_last else 0
        self.t_last, self.ev_last = now, info["events"]
        print(f"[pack] {info['stage']:<13} phi={info['phi']:.4f} collisions={info['collisions']:,} "
              f"events={info['events']:,} ({rate:,.0f}/s) Z={info['reduced_pressure']:.3g} "
              f"{info['wall_s']:.0f}s", file=self.stream, flush=True)


def _cmd_pack(args: argparse.Namespace) -> int:
    from optiporous.config import load_job_config
    from optiporous.packing import pack, psd_from_config
    from optiporous.packing.output import write_packing

    cfg = load_job_config(args.config)
    g = cfg.geometry
    if g.pores is None:
        raise OptiporousError(
            f"{args.config}: geometry.pores: `pack` generates pores and needs "
            "geometry.pores (size_distribution, porosity), but the file gives geometry.pores_file")
    psd = psd_from_config(g.pores.size_distribution)
    t0 = time.perf_counter()
    p = pack(g.box, psd, g.pores.porosity, seed=g.seed, n_spheres=g.packing.n_spheres,
             equilibration_collisions=g.packing.equilibration_collisions,
             growth_rate=g.packing.growth_rate, progress=None if args.quiet else _Progress())
    write_packing(p, args.out, psd.describe())
    if not args.no_plot:
        from optiporous.packing.plots import plot_packing

        plot_packing(p, Path(args.out) / "packing.png", psd)
    s = p.stats
    print(f"packed {p.n:,} spheres to phi={p.packing_fraction:.6f} in {time.perf_counter() - t0:.1f} s "
          f"({s['collisions']:,} collisions, {s['events']:,} events, "
          f"{s['events_per_s']:,.0f} events/s, Z={s['reduced_pressure']:.3g}) -> "
          f"{Path(args.out) / 'packing.csv'}")
    return 0


def _cmd_generate(args: argparse.Namespace) -> int:
    from optiporous.config import load_job_config
    from optiporous.geometry.implicit import union_porosity
    from optiporous.geometry.metrics import geometry_metrics
    from optiporous.geometry.pictures import plot_slices
    from optiporous.geometry.pores_io import read_pores_file, write_pores_csv
    from optiporous.io import atomic_write_json

    cfg = load_job_config(args.config)
    g = cfg.geometry
    out = Path(args.out)
    say = (lambda m: None) if args.quiet else (
        lambda m: print(f"[generate] {m}", file=sys.stderr, flush=True))
    t0 = time.perf_counter()
    if g.pores_file is not None:
        pores = read_pores_file(g.pores_file, g.box)
        union, err, _ = union_porosity(pores, target_error=1e-3, rng=g.seed)
        por = union if pores.phase == "void" else 1.0 - union
        extra = {"source": str(g.pores_file)}
    else:
        from optiporous.geometry.porosity import generate_pores

        cg = generate_pores(g, heat_axis=cfg.solver.direction[0], progress=say)
        pores, por, err = cg.pores, cg.porosity, cg.porosity_error
        extra = {"packing_fraction": cg.packing_fraction, "target_porosity": g.pores.porosity,
                 "calibration": [{"packing_fraction": a, "pore_union_fraction": b}
                                 for a, b in cg.iterations],
                 "seed": g.seed}
    t_geo = time.perf_counter() - t0
    metrics = {**geometry_metrics(pores, por, err), **extra, "generate_s": t_geo}
    write_pores_csv(pores, out / "pores.csv")
    say(f"{pores.n:,} pores, porosity {por:.4f} +- {err:.4f}; drawing slices")
    plot_slices(pores, out / "slices.png", title=f"porosity {por:.4f}, {pores.n:,} pores")
    if cfg.mesh.export is not None:
        from optiporous.geometry.mesh import build_mesh, export_mesh, mesh_metrics

        t1 = time.perf_counter()
        edge = cfg.mesh.edge_length or cfg.solver.resolution
        say(f"meshing with edge length {edge:.3g} m")
        mesh = build_mesh(pores, edge_length=edge, progress=say)
        target = Path(cfg.mesh.export)
        if not target.is_absolute():
            target = out / target
        export_mesh(mesh, target)
        metrics["mesh"] = {**mesh_metrics(mesh, pores), "path": str(target),
                           "mesh_s": time.perf_counter() - t1}
        from optiporous.geometry.pictures import render_mesh

        render_mesh(mesh, out / "mesh.png")
    atomic_write_json(out / "metrics.json", metrics)
    print(f"generated {pores.n:,} pores, porosity {por:.4f} +- {err:.4f} "
          f"in {time.perf_counter() - t0:.1f} s -> {out}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from optiporous.study.runner import run_study

    failed = run_study(args.study, force=args.force)
    return 1 if failed else 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="optiporous",
        description="Model geometries of porous materials and their thermal conductivity.")
    ap.add_argument("--version", action="version", version=f"optiporous {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("pack", help="pack spheres (event-driven MD + Lubachevsky-Stillinger)",
                       description="Read geometry.box, geometry.seed, "
                       "geometry.pores.size_distribution, geometry.pores.porosity (the target "
                       "packing fraction) and geometry.packing from a job config; write "
                       "OUT/packing.csv, OUT/packing.json and OUT/packing.png.")
    p.add_argument("config", help="job config (YAML)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--no-plot", action="store_true", help="do not write packing.png")
    p.set_defaults(func=_cmd_pack)
    p = sub.add_parser("generate", help="pack, modify and calibrate pores; slices, metrics, mesh",
                       description="Build the pores of a job config at its porosity (or read "
                       "geometry.pores_file); write OUT/pores.csv, OUT/metrics.json, "
                       "OUT/slices.png and, when mesh.export is set, the mesh and OUT/mesh.png.")
    p.add_argument("config", help="job config (YAML)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_cmd_generate)
    p = sub.add_parser("run", help="run a study: design space -> cached jobs -> CSV + plots",
                       description="Expand the study's design (product of values / linspace / "
                       "logspace / range over dotted job keys) and replicates, run every job "
                       "not yet stored (geometry stage until the solver lands) and write "
                       "OUTPUT/results.csv, summary.csv, study.json and a plot.")
    p.add_argument("study", help="study file (YAML)")
    p.add_argument("--force", action="store_true", help="rerun jobs that are stored")
    p.set_defaults(func=_cmd_run)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except OptiporousError as e:
        print(f"optiporous {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"optiporous {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

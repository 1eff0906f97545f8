"""Command line: ``optiporous <command> ...``.

Exit codes: 0 success, 2 bad input (a message, no traceback; also an unreachable target such
as a packing beyond jamming), 1 an internal error.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from optiporous import __version__
from optiporous.errors import OptiporousError
from optiporous.machine import FORCE_SIZE_ENV


class _Progress:
    """One line on stderr every few seconds: stage, packing fraction, counters, events/s."""

    def __init__(self, stream=sys.stderr, every_s: float = 2.0):
        self.stream = stream
        self.every_s = every_s
        self.t_last = -1e9
        self.ev_last = 0
        self.phi_last: float | None = None
        self.t0 = time.perf_counter()

    def __call__(self, info: dict) -> None:
        now = time.perf_counter()
        if now - self.t_last < self.every_s:
            return
        dt = max(now - self.t_last, 1e-9)
        rate = (info["events"] - self.ev_last) / dt if self.ev_last else 0
        eta = ""
        if info["stage"] == "compression" and self.phi_last is not None:
            # the recent growth of phi, extrapolated: the compression slows toward jamming
            grow = (info["phi"] - self.phi_last) / dt
            if grow > 0:
                eta = f" ETA {max(info['target'] - info['phi'], 0.0) / grow:.0f}s"
        self.t_last, self.ev_last = now, info["events"]
        self.phi_last = info["phi"] if info["stage"] == "compression" else None
        print(
            f"[pack] {info['stage']:<13} phi={info['phi']:.4f}/{info['target']:.4f} "
            f"collisions={info['collisions']:,} "
            f"events={info['events']:,} ({rate:,.0f}/s) Z={info['reduced_pressure']:.3g} "
            f"{info['wall_s']:.0f}s{eta}",
            file=self.stream,
            flush=True,
        )


def _cmd_pack(args: argparse.Namespace) -> int:
    from optiporous.config import load_job_config
    from optiporous.packing import pack, psd_from_config
    from optiporous.packing.output import write_packing

    cfg = load_job_config(args.config, solver=False)  # packing needs no solver lattice
    g = cfg.geometry
    if g.pores is None:
        raise OptiporousError(
            f"{args.config}: geometry.pores: `pack` generates pores and needs "
            "geometry.pores (size_distribution, porosity), but the file gives geometry.pores_file"
        )
    psd = psd_from_config(g.pores.size_distribution)
    t0 = time.perf_counter()
    p = pack(
        g.box,
        psd,
        g.pores.porosity,
        seed=g.seed,
        n_spheres=g.packing.n_spheres,
        equilibration_collisions=g.packing.equilibration_collisions,
        growth_rate=g.packing.growth_rate,
        progress=None if args.quiet else _Progress(),
    )
    write_packing(p, args.out, psd.describe())
    if not args.no_plot:
        from optiporous.packing.plots import plot_packing

        plot_packing(p, Path(args.out) / "packing.png", psd)
    s = p.stats
    print(
        f"packed {p.n:,} spheres to phi={p.packing_fraction:.6f} in {time.perf_counter() - t0:.1f} s "
        f"({s['collisions']:,} collisions, {s['events']:,} events, "
        f"{s['events_per_s']:,.0f} events/s, Z={s['reduced_pressure']:.3g}) -> "
        f"{Path(args.out) / 'packing.csv'}"
    )
    return 0


def _say(args, tag: str):
    return (
        (lambda m: None)
        if args.quiet
        else (lambda m: print(f"[{tag}] {m}", file=sys.stderr, flush=True))
    )


def _cmd_generate(args: argparse.Namespace) -> int:
    from optiporous.config import load_job_config
    from optiporous.job import write_geometry

    cfg = load_job_config(args.config, solver=False)  # no solve: no lattice rule
    out = Path(args.out)
    t0 = time.perf_counter()
    geo = write_geometry(cfg, out, _say(args, "generate"))
    m = geo.metrics
    print(
        f"generated {geo.pores.n:,} pores, porosity {m['porosity']:.4f} +- "
        f"{m['porosity_error']:.4f} in {time.perf_counter() - t0:.1f} s -> {out}"
    )
    return 0


def _cmd_solve(args: argparse.Namespace) -> int:
    from optiporous.api import load_job, solve

    cfg = load_job(args.config)
    out = Path(args.out)
    t0 = time.perf_counter()
    r = solve(cfg, out, _say(args, "solve")).values
    print(
        f"k_eff = {r['k_eff_W_mK'] * 1e3:.3f} mW/m/K (conduction "
        f"{r['k_conduction_W_mK'] * 1e3:.3f}), porosity {r['porosity']:.4f}, "
        f"{r['n_particles']:,} particles, heat balance {r['heat_balance_error']:.1e}, "
        f"{time.perf_counter() - t0:.1f} s -> {out}"
    )
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    from optiporous.api import show

    t0 = time.perf_counter()
    shown = show(args.results, args.job_id, args.out, _say(args, "show"))
    k, k0 = shown.result.values["k_eff_W_mK"], shown.stored.get("k_eff_W_mK")
    same = "the stored value, to the bit" if shown.same else f"stored: {k0!r}"
    print(
        f"k_eff = {k * 1e3:.3f} mW/m/K ({same}), {time.perf_counter() - t0:.1f} s -> "
        f"{shown.out} (fields.vti for ParaView)"
    )
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from optiporous.study.runner import run_study

    command = ["optiporous", "run", args.study]
    for flag in ("executor", "workers", "scheduler"):
        if getattr(args, flag) is not None:
            command += [f"--{flag}", str(getattr(args, flag))]
    command += [
        f
        for f, on in (
            ("--force", args.force),
            ("--rerun-failed", args.rerun_failed),
            ("--accept-stale", args.accept_stale),
        )
        if on
    ]
    report = run_study(
        args.study,
        executor=args.executor,
        workers=args.workers,
        scheduler=args.scheduler,
        force=args.force,
        rerun_failed=args.rerun_failed,
        command=command,
        accept_stale=args.accept_stale,
    )
    return 1 if report.failed else 0


def _cmd_plan(args: argparse.Namespace) -> int:
    from optiporous.study.plan import plan_study

    plan_study(args.study)
    return 0


def _cmd_optimize(args: argparse.Namespace) -> int:
    from optiporous.optimize.run import optimize_study

    executor = "dask" if args.scheduler and not args.executor else args.executor
    return optimize_study(
        args.study, executor=executor, workers=args.workers, scheduler=args.scheduler
    )


def _cmd_report(args: argparse.Namespace) -> int:
    from optiporous.study.report import write_report

    print(write_report(args.results))
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from optiporous.study.plots import plot_results_file

    for p in plot_results_file(args.results, args.out):
        print(p)
    return 0


def _cmd_config(args: argparse.Namespace) -> int:
    from optiporous.analysis.config import IMAGE_REFERENCE
    from optiporous.config.reference import JOB_REFERENCE, reference_markdown
    from optiporous.optimize.spec import OPTIMIZE_REFERENCE
    from optiporous.study.schema import STUDY_REFERENCE

    kinds = (JOB_REFERENCE, STUDY_REFERENCE, OPTIMIZE_REFERENCE, IMAGE_REFERENCE)
    sys.stdout.write(reference_markdown(kinds))
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="optiporous",
        description="Model geometries of porous materials and their thermal conductivity.",
    )
    ap.add_argument("--version", action="version", version=f"optiporous {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_job_commands(sub)
    _add_study_commands(sub)
    _add_report_command(sub)
    from optiporous.analysis.commands import add_subcommands

    add_subcommands(sub)
    _add_config_command(sub)
    for p in sub.choices.values():
        p.add_argument(
            "--force-size",
            action="store_true",
            help="start work that the size guards refuse as too large for this machine's memory",
        )
    return ap


def _add_job_commands(sub) -> None:
    """pack, generate, solve: one job config."""
    p = sub.add_parser(
        "pack",
        help="pack spheres (event-driven MD + Lubachevsky-Stillinger)",
        description="Read geometry.box, geometry.seed, "
        "geometry.pores.size_distribution, geometry.pores.porosity (the target "
        "packing fraction) and geometry.packing from a job config; write "
        "OUT/packing.csv, OUT/packing.json and OUT/packing.png.",
    )
    p.add_argument("config", help="job config (YAML)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--no-plot", action="store_true", help="do not write packing.png")
    p.set_defaults(func=_cmd_pack)
    p = sub.add_parser(
        "generate",
        help="pack, modify and calibrate pores; slices, metrics, mesh",
        description="Build the pores of a job config at its porosity (or read "
        "geometry.pores_file); write OUT/pores.csv, OUT/metrics.json, "
        "OUT/slices.png and, when mesh.export is set, the mesh and OUT/mesh.png.",
    )
    p.add_argument("config", help="job config (YAML)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_cmd_generate)
    p = sub.add_parser(
        "solve",
        help="generate (or read) the geometry and compute k_eff",
        description="Geometry as for `generate`, then the effective thermal "
        "conductivity (SPH conduction + ray-traced radiation) along "
        "solver.direction; write OUT/result.json, OUT/temperature.png and "
        "OUT/fields.vti (temperature, solid fraction and heat flux for ParaView) "
        "besides the geometry files.",
    )
    p.add_argument("config", help="job config (YAML)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_cmd_solve)
    p = sub.add_parser(
        "show",
        help="rebuild a stored study job with its geometry, pictures and fields",
        description="Compute the job RESULTS_DIR/jobs/JOB_ID again from its config.json "
        "(deterministic: the same k as stored, by the same code) and write its pores.csv, "
        "metrics.json, slices.png, temperature.png, result.json, fields.vti "
        "(VTK image data for ParaView) and, where the job exports a mesh, the mesh and "
        "mesh.png to OUT (default RESULTS_DIR/jobs/JOB_ID/show).",
    )
    p.add_argument("results", help="a study's output folder")
    p.add_argument("job_id", help="a job_id of its results.csv")
    p.add_argument("--out", help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_cmd_show)


def _add_report_command(sub) -> None:
    """report: a study's or an optimization's output folder as one page."""
    p = sub.add_parser(
        "report",
        help="one self-contained report.html of a study's or an optimization's folder",
        description="Write RESULTS/report.html: the table per design point, the plots, the "
        "provenance and, for an optimization, the best design, its convergence and "
        "pictures; images embedded, no outside resources (opens offline).",
    )
    p.add_argument("results", help="a study's or an optimization's output folder")
    p.set_defaults(func=_cmd_report)


def _add_study_commands(sub) -> None:
    """run, plan, plot, optimize: a study file."""
    p = sub.add_parser(
        "run",
        help="run a study: design space -> cached jobs -> CSV + plots",
        description="Expand the study's design (product / zip of values, "
        "linspace, logspace, range; lhs / sobol samples) and replicates, run "
        "every job not yet stored in OUTPUT/jobs/<id>/ and write "
        "OUTPUT/results.csv, summary.csv, study.json and one plot per design "
        "key. Exit code 1 if a job failed, 2 for a bad study.",
    )
    p.add_argument("study", help="study file (YAML)")
    p.add_argument(
        "--executor",
        choices=("serial", "process", "dask"),
        help="where the jobs run (default: the study's executor, else process)",
    )
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="worker processes (default: the study's, else one per CPU core)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDR",
        help="a running Dask scheduler, e.g. tcp://10.0.0.5:8786 (implies dask)",
    )
    p.add_argument("--force", action="store_true", help="rerun jobs that are stored")
    p.add_argument(
        "--accept-stale",
        action="store_true",
        help="keep stored jobs that other code made (another code fingerprint) "
        "instead of recomputing them; their rows say status stale",
    )
    p.add_argument(
        "--rerun-failed",
        action="store_true",
        help="rerun stored jobs that failed (they are skipped otherwise)",
    )
    p.set_defaults(func=_cmd_run)
    p = sub.add_parser(
        "plan",
        help="list a study's jobs (id, design, seed, cached); run nothing",
        description="Validate a study and print every job: index, id, "
        "replicate, seed, whether OUTPUT/jobs/<id> holds its result, design "
        "values; then a count line.",
    )
    p.add_argument("study", help="study file (YAML)")
    p.set_defaults(func=_cmd_plan)
    p = sub.add_parser(
        "plot",
        help="plots of a study's results.csv",
        description="k_eff and k_conduction versus each design variable of a "
        "results.csv (error bars = replicate std, dashed k_gas and k_solid), "
        "one PNG per design key.",
    )
    p.add_argument("results", help="results.csv of a study")
    p.add_argument("--out", help="folder for the PNG files (default: the table's folder)")
    p.set_defaults(func=_cmd_plot)

    p = sub.add_parser(
        "optimize",
        help="minimise a result column over dotted job keys (nlopt)",
        description="Run the study's optimize block: every evaluation is the "
        "mean over the replicates (same seeds everywhere), every job is stored "
        "and replayed on a rerun (a finished run rewrites nothing); the optional "
        "polish, infeasible, reevaluate and compare_latin_hypercube keys add a local "
        "stage, penalties, a re-evaluation and a Latin-hypercube comparison; writes "
        "OUTPUT/evaluations.csv, latin_hypercube.csv, best.json, convergence.png and the "
        "best geometry in OUTPUT/best/.",
    )
    p.add_argument("study", help="study file (YAML) with an optimize block")
    p.add_argument(
        "--executor",
        choices=("serial", "process", "dask"),
        help="how the replicates of an evaluation run (default: the study's)",
    )
    p.add_argument("--workers", type=int, metavar="N", help="worker processes")
    p.add_argument("--scheduler", metavar="ADDR", help="a running Dask scheduler")
    p.set_defaults(func=_cmd_optimize)


def _add_config_command(sub) -> None:
    """config: the reference of every config key."""
    p = sub.add_parser(
        "config",
        help="print the reference of every config key (Markdown)",
        description="With --reference: print the reference of the job config, the study "
        "file, its optimize block and the image config (every key, its type, unit, default, "
        "allowed values and meaning), generated from the specs the loaders check; "
        "docs/config.md is its output.",
    )
    p.add_argument(
        "--reference",
        action="store_true",
        required=True,
        help="print the Markdown reference to stdout (optiporous config --reference > "
        "docs/config.md)",
    )
    p.set_defaults(func=_cmd_config)


def main(argv: Sequence[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    before = os.environ.get(FORCE_SIZE_ENV)
    if args.force_size:  # the environment reaches the worker processes too
        os.environ[FORCE_SIZE_ENV] = "1"
    try:
        return func(args)
    except OptiporousError as e:
        print(f"optiporous {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"optiporous {args.command}: interrupted", file=sys.stderr)
        return 130
    finally:
        if before is None:
            os.environ.pop(FORCE_SIZE_ENV, None)
        else:
            os.environ[FORCE_SIZE_ENV] = before


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""``optiporous analyze`` and ``optiporous replicate`` as plain functions.

Both read an image configuration (:mod:`optiporous.analysis.config`), write their files into
``out_dir`` and return the exit code 0; bad input raises
:class:`~optiporous.errors.OptiporousError` (a :class:`~optiporous.errors.ConfigError` with
``file:line: key: rule`` where a key is to blame), which the command line prints and turns
into exit code 2.  :func:`add_subcommands` registers both on an argparse subparsers object.

Files
-----
``analyze``: ``metrics.json`` (porosity, n_spheres, coverage, PSD, number PSD, fits, overlap,
open-cell fraction, the image's axes; with a ``solver:`` block the image's ``k_eff_W_mK`` and,
for ``direction: [x, y, z]``, ``k_eff_xx_W_mK`` ...), ``pores.csv`` (the fitted spheres: x_m,
y_m, z_m, a_m, b_m, c_m, qw..qz), ``slices.png``, ``psd.png``.

``replicate``: the same for the image plus ``replica_pores.csv``, ``comparison.csv`` (quantity,
unit, image, replica, relative_difference, replica_generated; also printed), and the replica in
``metrics.json`` (``replica``, ``comparison``); ``slices.png`` gains the replica's slice and
``psd.png`` its curves.
"""

from __future__ import annotations

import csv
import io
import sys
import time
from collections.abc import Callable
from pathlib import Path

__all__ = ["add_subcommands", "analyze", "replicate"]


def _say(quiet: bool, tag: str) -> Callable[[str], None]:
    if quiet:
        return lambda m: None
    return lambda m: print(f"[{tag}] {m}", file=sys.stderr, flush=True)


def _pictures(analysis, out: Path, replica=None) -> None:
    from optiporous.analysis.image import grey_slice
    from optiporous.analysis.pictures import plot_psd, plot_slices, replica_slice

    img, fit = analysis.image, analysis.fit
    k = img.shape[2] // 2
    grey = grey_slice(analysis.cfg, k)
    rep_xy = None
    if replica is not None:
        z = (k + 0.5) * img.voxel_size
        b = replica.pores.box
        shape = (int(round(b[0] / img.voxel_size)), int(round(b[1] / img.voxel_size)))
        if z < b[2]:
            rep_xy = replica_slice(replica.pores, img.voxel_size, shape, z)
    plot_slices(
        out / "slices.png",
        grey,
        img.pore,
        img.voxel_size,
        fit.centres,
        fit.radii,
        k,
        replica_xy=rep_xy,
        title=f"porosity {img.porosity:.4f}, {fit.n:,} spheres covering "
        f"{fit.coverage:.3f} of the pore space",
    )
    plot_psd(
        out / "psd.png",
        analysis.stats,
        replica.measured if replica is not None else None,
        title=f"{analysis.cfg.image.path.name}: {fit.n:,} fitted spheres"
        + (f"; replica (expansion {replica.expansion:.3f})" if replica else ""),
    )


def _run_analysis(config_path, out: Path, say):
    from optiporous.analysis.config import load_image_config
    from optiporous.analysis.pipeline import analyse
    from optiporous.analysis.spheres import write_spheres_csv

    cfg = load_image_config(config_path)
    analysis = analyse(cfg, progress=say)
    out.mkdir(parents=True, exist_ok=True)
    write_spheres_csv(analysis.fit, out / "pores.csv")
    return cfg, analysis


def _k_text(c: dict | None) -> str:
    if c is None:
        return ""
    text = f", k_eff {c['k_eff_W_mK'] * 1e3:.3f} mW/m/K"
    dirs = c.get("directions", {})
    if len(dirs) > 1:
        text += (
            " ("
            + ", ".join(f"{a}{a} {r['k_eff_W_mK'] * 1e3:.3f}" for a, r in dirs.items())
            + " mW/m/K)"
        )
    return text


def analyze(config_path: str | Path, out_dir: str | Path, quiet: bool = False) -> int:
    """Analyse an image: metrics.json, pores.csv, slices.png, psd.png in ``out_dir``.

    Parameters
    ----------
    config_path
        Image configuration (YAML).
    out_dir
        Output folder (created).
    quiet
        No progress lines on stderr.

    Returns
    -------
    int
        0.

    Raises
    ------
    OptiporousError
        Bad input (the command line exits with 2).
    """
    from optiporous.io import atomic_write_json

    t0 = time.perf_counter()
    out = Path(out_dir)
    say = _say(quiet, "analyze")
    cfg, analysis = _run_analysis(config_path, out, say)
    metrics = analysis.metrics()
    metrics["total_s"] = time.perf_counter() - t0
    atomic_write_json(out / "metrics.json", metrics)
    _pictures(analysis, out)
    print(
        f"porosity {analysis.image.porosity:.4f}, {analysis.fit.n:,} spheres covering "
        f"{analysis.fit.coverage:.3f} of the pore space, mean overlap "
        f"{analysis.stats['mean_overlap']:.4f}, open-cell fraction "
        f"{analysis.stats['open_cell_fraction']:.3f}{_k_text(analysis.conductivity)} in "
        f"{time.perf_counter() - t0:.1f} s -> {out}"
    )
    return 0


def replicate(config_path: str | Path, out_dir: str | Path, quiet: bool = False) -> int:
    """Analyse an image and generate a replica with its statistics; print the comparison.

    Parameters
    ----------
    config_path
        Image configuration (YAML); ``replicate:`` is optional (defaults).
    out_dir
        Output folder (created).
    quiet
        No progress lines on stderr.

    Returns
    -------
    int
        0.

    Raises
    ------
    OptiporousError
        Bad input or an unreachable replica (the command line exits with 2).
    """
    from optiporous.analysis.replicate import comparison_rows, format_table, replicate_image
    from optiporous.geometry.pores_io import write_pores_csv
    from optiporous.io import atomic_write_json, atomic_write_text

    t0 = time.perf_counter()
    out = Path(out_dir)
    say = _say(quiet, "replicate")
    cfg, analysis = _run_analysis(config_path, out, say)
    replica = replicate_image(analysis, progress=say)
    write_pores_csv(replica.pores, out / "replica_pores.csv")
    rows = comparison_rows(analysis, replica)
    buf = io.StringIO()
    cols = ["quantity", "unit", "image", "replica", "relative_difference", "replica_generated"]
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow(
            {
                k: ("" if r[k] is None else (f"{r[k]:.10g}" if isinstance(r[k], float) else r[k]))
                for k in cols
            }
        )
    atomic_write_text(out / "comparison.csv", buf.getvalue())
    metrics = analysis.metrics()
    metrics["replica"] = replica.metrics()
    metrics["comparison"] = rows
    metrics["total_s"] = time.perf_counter() - t0
    atomic_write_json(out / "metrics.json", metrics)
    _pictures(analysis, out, replica)
    print(format_table(rows, replica.measure))
    print(
        f"replica: {replica.pores.n:,} pores, expansion {replica.expansion:.4f}, "
        f"{len(replica.search)} generation(s), {time.perf_counter() - t0:.1f} s -> {out}"
    )
    return 0


def add_subcommands(sub) -> None:
    """Register ``analyze`` and ``replicate`` on an argparse subparsers object.

    Each gets ``config``, ``--out`` (required) and ``--quiet``; ``func(args) -> int``.
    """
    p = sub.add_parser(
        "analyze",
        help="analyse a 3-D image: porosity, fitted spheres, PSD, overlap (+ k_eff)",
        description="Read a 3-D image (TIFF stack, .npy or .raw) as the image config says, "
        "binarise it, fit spheres to the pore space and write OUT/metrics.json, OUT/pores.csv, "
        "OUT/slices.png and OUT/psd.png; with a solver: block, metrics.json also holds the "
        "image's own k_eff_W_mK. Exit code 2 for bad input.",
    )
    p.add_argument("config", help="image config (YAML)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=lambda a: analyze(a.config, a.out, a.quiet))
    p = sub.add_parser(
        "replicate",
        help="generate a geometry with an image's porosity, PSD and overlap",
        description="Analyse the image as `analyze` does, then generate a replica with the "
        "measured size distribution at the measured porosity, with the expansion chosen so "
        "that the mean overlap matches; write OUT/comparison.csv (also printed), "
        "OUT/replica_pores.csv and the analysis files. Exit code 2 for bad input.",
    )
    p.add_argument("config", help="image config (YAML)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=lambda a: replicate(a.config, a.out, a.quiet))

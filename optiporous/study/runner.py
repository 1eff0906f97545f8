"""Run a study: expand the design, run each job once (cached by its id), write the tables.

Study file (subset of DESIGN.md §5 available now)::

    study: name
    base: {geometry: ..., solver: ..., mesh: ...}    # a job config
    design: {product: {geometry.pores.expansion: {values: [1.0, 1.3]}, ...}}
    replicates: 2                                    # seeds per design point
    seed: 7                                          # root seed
    output: results/name                             # relative to the current folder

A job is the fully resolved job config with its seed (``geometry.seed``, derived from the
root seed with ``numpy.random.SeedSequence``: replicate r of every design point gets the
same seed, common random numbers). Its id is the SHA-256 of the canonical JSON of the
resolved config and ``RESULT_SCHEMA``. A job is the whole pipeline: packing, modifications,
porosity calibration, (mesh,) conduction + radiation solve; it reports the conductivities and
the geometry metrics.
Finished jobs are stored atomically in ``output/jobs/<id>/result.json``; a rerun skips them.
"""
from __future__ import annotations

import copy
import hashlib
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from optiporous import __version__
from optiporous.config.job import job_config_to_dict, parse_job
from optiporous.config.load import Context, read_yaml, unknown_key_rule
from optiporous.io import atomic_write_json, atomic_write_text
from optiporous.study.space import expand_product, set_dotted

RESULT_SCHEMA = "job-2"
TOP_KEYS = ("study", "base", "design", "replicates", "seed", "output")
OUTPUTS = ("k_eff_W_mK", "k_conduction_W_mK", "k_radiation_W_mK", "k_conduction_raw_W_mK",
           "porosity", "porosity_error", "packing_fraction", "n_pores", "open_cell_fraction",
           "mean_overlap", "mean_pore_diameter_m", "n_particles", "heat_balance_error")
#: wall times per stage (s), after the outputs in results.csv
TIMES = ("geometry_s", "mesh_s", "assembly_s", "rays_s", "solve_s", "job_s")


def job_id(cfg) -> str:
    text = json.dumps({"schema": RESULT_SCHEMA, "job": job_config_to_dict(cfg)},
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load_study(path) -> dict[str, Any]:
    """Validate a study file; returns name, output, design keys and the resolved jobs.
    Every problem (file:line, dotted key, rule, value) is reported at once."""
    doc = read_yaml(path)
    ctx = Context.for_document(doc)
    data = doc.data
    if not isinstance(data, dict):
        ctx.problem((), f"expected a mapping with keys {', '.join(TOP_KEYS)}", data)
        ctx.raise_if_problems()
    for k in data:
        if k not in TOP_KEYS:
            ctx.problem((k,), unknown_key_rule(k, TOP_KEYS), k, key=True)
    name = data.get("study")
    if not isinstance(name, str) or not name.strip():
        ctx.problem(("study",), "expected a non-empty name", name)
    reps = data.get("replicates", 1)
    if isinstance(reps, bool) or not isinstance(reps, int) or reps < 1:
        ctx.problem(("replicates",), "must be an integer >= 1", reps)
        reps = 1
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        ctx.problem(("seed",), "must be an integer >= 0", seed)
        seed = 0
    out = data.get("output", f"results/{name}")
    base = data.get("base")
    if not isinstance(base, dict):
        ctx.problem(("base",), "expected a job config (geometry, solver, mesh)", base)
        ctx.raise_if_problems()
    design = data.get("design", {}) or {}
    keys, points = [], [()]
    if not isinstance(design, dict) or any(k != "product" for k in design):
        ctx.problem(("design",), "expected {product: {dotted.key: {values|linspace|logspace|"
                    "range: ...}}} (zip and samplers come with the full study runner)", design)
    elif "product" in design:
        keys, points = expand_product(ctx, ("design", "product"), design["product"])
    parse_job(ctx, ("base",), base)  # the base itself must be valid
    ctx.raise_if_problems()
    seeds = np.random.SeedSequence(seed).generate_state(reps).tolist()
    jobs = []
    for values in points:
        for r in range(reps):
            d = copy.deepcopy(base)
            for k, v in zip(keys, values):
                set_dotted(d, k, v)
            set_dotted(d, "geometry.seed", int(seeds[r]) % (2**31))
            sub = Context(doc.source, doc.lines, doc.key_lines, doc.base_dir)
            cfg = parse_job(sub, (), d)
            if sub.problems:
                at = ", ".join(f"{k}={v!r}" for k, v in zip(keys, values))
                for p in sub.problems:
                    ctx.problem(("design", "product"), f"the design point {at} gives an "
                                f"invalid job ({p.split(': ', 1)[-1]})", list(values))
                continue
            jobs.append({"design": dict(zip(keys, values)), "replicate": r,
                         "seed": cfg.geometry.seed, "config": cfg, "id": job_id(cfg)})
    ctx.raise_if_problems()
    return {"name": name, "output": Path(out), "keys": keys, "jobs": jobs, "root_seed": seed}


def _evaluate(cfg) -> dict[str, Any]:
    from optiporous.pipeline import build_geometry, solve_job

    t0 = time.perf_counter()
    pores, m = build_geometry(cfg)
    res = solve_job(cfg, pores)
    res.pop("fields")
    out = {k: res[k] if k in res else m.get(k) for k in OUTPUTS}
    out.update({k: res.get(k) for k in TIMES}, geometry_s=m["generate_s"],
               job_s=time.perf_counter() - t0)
    return out


def run_study(path, *, force: bool = False, stream=None) -> int:
    """Run every job not yet stored; write results.csv, summary.csv, study.json and plots.
    Returns the number of failed jobs."""
    import pandas as pd

    stream = stream or sys.stderr
    st = load_study(path)
    out = st["output"]
    jobs = st["jobs"]
    t0 = time.perf_counter()
    rows, failed, done, cached = [], 0, 0, 0
    for n, job in enumerate(jobs, start=1):
        f = out / "jobs" / job["id"] / "result.json"
        if f.exists() and not force:
            res = json.loads(f.read_text())
            cached += 1
        else:
            try:
                res = {"status": "ok", "error": "", **_evaluate(job["config"])}
            except Exception as e:  # a failed job is a row, not the end of the study
                res = {"status": "failed", "error": f"{type(e).__name__}: {e}"}
                failed += 1
            else:
                done += 1
            atomic_write_json(out / "jobs" / job["id"] / "config.json",
                              job_config_to_dict(job["config"]))
            if res["status"] == "ok":
                atomic_write_json(f, res)
        el = time.perf_counter() - t0
        eta = el / max(done + failed, 1) * (len(jobs) - n) if done + failed else 0.0
        print(f"[run] {n}/{len(jobs)} {job['id']} {res['status']} "
              f"{', '.join(f'{k}={v}' for k, v in job['design'].items())} "
              f"k_eff={1e3 * (res.get('k_eff_W_mK') or float('nan')):.2f} mW/m/K "
              f"porosity={res.get('porosity', float('nan')):.4f} "
              f"(done {done}, cached {cached}, failed {failed}, ETA {eta:.0f} s)",
              file=stream, flush=True)
        rows.append({**job["design"], "replicate": job["replicate"],
                     **{k: res.get(k) for k in (*OUTPUTS, *TIMES)},
                     "job_id": job["id"], "seed": job["seed"], "status": res["status"],
                     "error": res.get("error", ""), "version": __version__})
    df = pd.DataFrame(rows)
    atomic_write_text(out / "results.csv", df.to_csv(index=False))
    ok = df[df["status"] == "ok"]
    if st["keys"] and len(ok):
        g = ok.groupby(st["keys"])[list(OUTPUTS)]
        summary = g.mean().add_suffix("_mean").join(g.std().add_suffix("_std"))
        summary["n"] = g.size()
        atomic_write_text(out / "summary.csv", summary.reset_index().to_csv(index=False))
        base = jobs[0]["config"].solver
        plot_study(ok, st["keys"][0], out / f"{st['keys'][0].split('.')[-1]}.png", st["name"],
                   k_gas=base.k_gas, k_solid=base.k_solid)
    atomic_write_json(out / "study.json", {
        "study": st["name"], "optiporous_version": __version__, "root_seed": st["root_seed"],
        "command": sys.argv, "n_jobs": len(jobs), "python": sys.version.split()[0],
        "result_schema": RESULT_SCHEMA})
    return failed


def plot_study(df, key: str, path, title: str, k_gas: float | None = None,
               k_solid: float | None = None) -> None:
    """k_eff and k_conduction (mW/m/K) versus the first swept variable, error bars = replicate
    standard deviation, dashed lines at k_gas and k_solid (the paper's figure style); beside
    it the porosity and the open-cell fraction."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from optiporous.io import atomic_write_bytes

    g = df.groupby(key)
    x = np.array(sorted(g.groups))
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)

    def bars(ax, col, scale=1.0, **kw):
        ax.errorbar(x, scale * g[col].mean().loc[x], yerr=scale * g[col].std().fillna(0).loc[x],
                    marker="o", capsize=3, **kw)

    ax = axes[0]
    bars(ax, "k_eff_W_mK", 1e3, label="k_eff (conduction + radiation)")
    bars(ax, "k_conduction_W_mK", 1e3, label="k_conduction", ls="--")
    for k, name in ((k_gas, "k_gas"), (k_solid, "k_solid")):
        if k is not None:
            ax.axhline(1e3 * k, color="grey", ls=":", lw=1)
            ax.annotate(name, (x[0], 1e3 * k), fontsize=8, color="grey",
                        xytext=(2, 2), textcoords="offset points")
    ax.set_ylabel("thermal conductivity (mW/m/K)")
    ax.legend(fontsize=8)
    for ax, col in zip(axes[1:], ("porosity", "open_cell_fraction")):
        bars(ax, col)
        ax.set_ylabel(col)
    for ax in axes:
        ax.set_xlabel(key)
    fig.suptitle(title)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())

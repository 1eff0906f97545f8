"""The files of an optimization: the evaluation tables, the convergence plot, ``best/``.

Every file is written atomically and only where its bytes change
(:func:`optiporous.io.atomic_write_bytes` leaves a file that already holds them untouched,
its modification time too), so a rerun that replays every evaluation rewrites nothing:

* ``evaluations.csv`` is written after every evaluation unless the file already begins with
  the table so far (a replay of a run, or a resumed run's replayed part, finds its rows
  there); the closing write puts the whole table (:func:`write_table`).
* ``convergence.png`` carries no metadata that changes between runs (no software version,
  no date), so equal evaluations give equal bytes.
* ``best/`` is left as it is where its ``design.json`` already names the best design's job
  and every file it lists exists (:func:`geometry_is_current`).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from optiporous.io import atomic_write_bytes, atomic_write_json, atomic_write_text
from optiporous.optimize.driver import Evaluation
from optiporous.optimize.spec import OptimizeSpec
from optiporous.study.display import column, shown

__all__ = [
    "evaluations_csv",
    "geometry_is_current",
    "geometry_record",
    "plot_convergence",
    "write_best_geometry",
    "write_table",
]


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


def evaluations_csv(spec: OptimizeSpec, evals: Sequence[Evaluation]) -> str:
    """The table of ``evals``: evaluation (the running index), stage, the variables (an angle
    in degrees, as ``<key>_deg``), the objective's mean and std (std empty where infeasible),
    n (replicates), feasible, note (why infeasible), seconds (the stored compute time of its
    jobs), job ids.  Each row is formatted on its own, so the table of the first k
    evaluations is a prefix of the table of more."""
    cols = [
        "evaluation",
        "stage",
        *(column(k) for k in spec.keys),
        f"{spec.objective}_mean",
        f"{spec.objective}_std",
        "n",
        "feasible",
        "note",
        "seconds",
        "job_ids",
    ]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for e in evals:
        w.writerow(
            [
                _cell(v)
                for v in (
                    e.index,
                    e.stage,
                    *(float(shown(k, float(v))) for k, v in zip(spec.keys, e.x)),
                    float(e.value),
                    float(e.std),
                    int(e.info.get("n", 0)),
                    bool(e.feasible),
                    e.note,
                    float(e.seconds),
                    " ".join(e.info.get("job_ids", [])),
                )
            ]
        )
    return buf.getvalue()


def write_table(path: Path, text: str, *, final: bool) -> None:
    """Write the table ``text`` to ``path``; before the end of the run (``final`` False) not
    where the file already begins with it (it holds these rows, and maybe more of an earlier
    run that this one is replaying)."""
    if not final:
        try:
            with open(path, encoding="utf-8") as f:
                if f.read(len(text)) == text:
                    return
        except (OSError, UnicodeDecodeError):
            pass
    atomic_write_text(path, text)


def plot_convergence(spec: OptimizeSpec, evals: Sequence[Evaluation], path: Path) -> None:
    """Objective of every feasible evaluation (error bars: replicate std), the best so far,
    and a mark where an evaluation was infeasible (its penalty is not plotted)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [e for e in evals if e.feasible]
    i = np.array([e.index for e in ok])
    v = np.array([e.value for e in ok])
    s = np.array([e.std for e in ok])
    scale = 1e3 if spec.objective.endswith("_W_mK") else 1.0
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.errorbar(i, scale * v, yerr=scale * s, fmt="o", ms=4, capsize=2, label="evaluation")
    if ok:
        ax.step(i, scale * np.minimum.accumulate(v), where="post", label="best so far")
    bad = [e.index for e in evals if not e.feasible]
    for n, b in enumerate(bad):
        ax.axvline(b, color="tab:red", alpha=0.3, lw=1, label="infeasible" if n == 0 else None)
    starts = [e.index for a, e in zip(evals, evals[1:]) if e.stage != a.stage]
    for b in starts:
        ax.axvline(b - 0.5, color="0.5", ls="--", lw=1)
    ax.set_xlabel("evaluation")
    ax.set_ylabel(spec.objective.replace("_W_mK", " (mW/m/K)") if scale != 1 else spec.objective)
    ax.legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def _design_json(spec: OptimizeSpec, best: Evaluation, files: list[str]) -> dict[str, Any]:
    return {
        "design": dict(zip(spec.keys, map(float, best.x))),
        "objective_mean": best.value,
        "job_id": best.info["job_ids"][0],
        "files": files,
    }


def geometry_is_current(spec: OptimizeSpec, best: Evaluation, folder: Path) -> bool:
    """Whether ``folder`` already holds the geometry of ``best``: its ``design.json`` (written
    after the files) names the same design and job, and every file it lists exists."""
    try:
        held = json.loads((folder / "design.json").read_text())
    except (OSError, ValueError):
        return False
    files = held.get("files") if isinstance(held, dict) else None
    return (
        isinstance(files, list)
        and held == _design_json(spec, best, files)
        and all((folder / str(f)).is_file() for f in files)
    )


def geometry_record(folder: Path, best: Evaluation | None, why_not: str | None) -> dict | None:
    """What ``best.json`` says of ``best/``: the job whose geometry it holds and whether that
    is this run's best design (``best``, written now), or, with the reason it is not
    (``why_not``), the earlier design ``best/design.json`` says it holds (None: nothing)."""
    if why_not is None and best is not None:
        return {"folder": folder.name, "job_id": best.info["job_ids"][0], "current": True}
    try:
        held = json.loads((folder / "design.json").read_text())
    except (OSError, ValueError):
        return None
    return {
        "folder": folder.name,
        "job_id": held.get("job_id"),
        "current": False,
        "note": f"an earlier run's best design, not this run's ({why_not})",
    }


def write_best_geometry(study, best: Evaluation, folder: Path, stream) -> None:
    """Geometry files of the best design (replicate 0), with its mesh as STL, and
    ``design.json`` naming the design, the job and the files."""
    from optiporous.config.job import job_config_from_dict
    from optiporous.job import write_geometry
    from optiporous.study.space import set_dotted
    from optiporous.study.store import JobStore

    cfg_dict = json.loads(
        (JobStore(study.output).folder(best.info["job_ids"][0]) / "config.json").read_text()
    )
    set_dotted(cfg_dict, "mesh.export", "pores.stl")
    cfg = job_config_from_dict(cfg_dict, source="best design")
    (folder / "design.json").unlink(missing_ok=True)  # written once the files are
    write_geometry(cfg, folder)
    # the files a replay needs to find to leave best/ alone: not the STL, which is large and
    # kept out of version control (a fresh clone lacks it; rebuilding best/ for it would
    # rewrite metrics.json with new timings)
    files = sorted(
        p.name
        for p in folder.iterdir()
        if p.is_file()
        and p.name != "design.json"
        and not p.name.startswith(".")
        and p.suffix != ".stl"
    )
    atomic_write_json(folder / "design.json", _design_json(study.optimize_spec, best, files))
    print(f"[optimize] best geometry -> {folder}", file=stream, flush=True)

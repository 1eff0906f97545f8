"""``optiporous report RESULTS_DIR``: one self-contained ``report.html`` of a study's output.

The page holds the summary table (k in mW/m/K as mean ± replicate standard deviation ±
discretisation error, per design point), every plot of the folder, a slice picture per design
point where the jobs kept their pictures (``keep: [pictures]``), the provenance
(``study.json``: command, code, platform, library versions) and, for an optimization
(``best.json``), the best design, the convergence plot, the evaluations and the best
geometry's pictures. Images are embedded (base64), the style is inline and there is no
script from outside: it opens offline, from a mail or a USB stick. A small inline script
marks the page ``data-images-ok`` once every image has loaded (what the browser test reads).
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Any

from optiporous.errors import OptiporousError
from optiporous.io import atomic_write_text

__all__ = ["REPORT_FILE", "write_report"]

REPORT_FILE = "report.html"

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 2em; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0; }
td, th { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: right; }
th { background: #f3f3f3; } td.l, th.l { text-align: left; }
img { max-width: 100%; border: 1px solid #eee; margin: 0.5em 0; }
.note { color: #666; font-size: 0.85em; }
"""

_CHECK = """
window.addEventListener("load", function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.every(function (i) { return i.complete && i.naturalWidth > 0; });
  document.body.setAttribute("data-images-ok", ok ? "yes" : "no");
});
"""


def _img(path: Path, alt: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def _table(header: list[str], rows: list[list[Any]], left: int = 0) -> str:
    def cell(tag: str, i: int, v: Any) -> str:
        cls = ' class="l"' if i < left else ""
        return f"<{tag}{cls}>{html.escape(str(v))}</{tag}>"

    head = "".join(cell("th", i, h) for i, h in enumerate(header))
    body = "".join(
        "<tr>" + "".join(cell("td", i, v) for i, v in enumerate(r)) + "</tr>" for r in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def _mw(x: Any, digits: int = 1) -> str:
    """A conductivity (W/m/K) in mW/m/K; "" where there is none."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return ""
    return f"{1e3 * v:.{digits}f}" if v == v else ""


def _summary(folder: Path) -> str:
    """The per-design-point table of summary.csv."""
    import pandas as pd

    s = pd.read_csv(folder / "summary.csv")
    keys = list(s.columns[: list(s.columns).index("k_eff_W_mK_mean")])
    rows = []
    for _, r in s.iterrows():
        spread = [_mw(r.get("k_eff_W_mK_std")), _mw(r.get("k_eff_error_W_mK_mean"))]
        k = " ± ".join([_mw(r["k_eff_W_mK_mean"]), *(x for x in spread if x)])
        rows.append(
            [
                *(r[c] for c in keys),
                k,
                _mw(r.get("k_conduction_W_mK_mean")),
                _mw(r.get("k_radiation_W_mK_mean"), 2),
                f"{r.get('porosity_mean', float('nan')):.3f}",
                int(r["n"]),
            ]
        )
    header = [*keys, "k_eff (mW/m/K)", "k_conduction", "k_radiation", "porosity", "n"]
    return _table(header, rows, left=len(keys))


def _pictures(folder: Path) -> list[str]:
    """A slice picture per design point: the first job of each point that kept its pictures
    (a study with ``keep: [pictures]``)."""
    import pandas as pd

    if not (folder / "results.csv").exists():
        return []
    df = pd.read_csv(folder / "results.csv", keep_default_na=False, dtype={"job_id": str})
    keys = list(df.columns[: list(df.columns).index("replicate")])
    parts: list[str] = []
    for _, r in df.drop_duplicates(subset=keys or None).iterrows():
        ids = df[(df[keys] == r[keys]).all(axis=1)]["job_id"] if keys else df["job_id"]
        shot = next(
            (
                folder / "jobs" / i / "slices.png"
                for i in ids
                if (folder / "jobs" / i / "slices.png").exists()
            ),
            None,
        )
        if shot is not None:
            what = ", ".join(f"{k} = {r[k]}" for k in keys) or "the study's point"
            parts += [f"<h3>{html.escape(what)}</h3>", _img(shot, what)]
    return ["<h2>Design points</h2>", *parts] if parts else []


def _provenance(info: dict) -> str:
    keep = (
        "study",
        "study_file",
        "command",
        "executor",
        "started",
        "finished",
        "wall_s",
        "n_jobs",
        "replicates",
        "root_seed",
        "optiporous_version",
        "git_commit",
        "python",
    )
    rows = [
        [k, info[k] if not isinstance(info[k], list) else " ".join(map(str, info[k]))]
        for k in keep
        if k in info
    ]
    for name, version in sorted((info.get("dependencies") or {}).items()):
        rows.append([name, version])
    return _table(["", "value"], rows, left=2)


def _optimization(folder: Path) -> list[str]:
    best = json.loads((folder / "best.json").read_text())
    parts = ["<h2>Optimization</h2>"]
    design = best.get("design_written") or best.get("design") or {}
    rows = [[k, v] for k, v in design.items()]
    rows += [
        [
            best.get("objective", "objective"),
            f"{best.get('objective_mean')} ± {best.get('objective_std')}",
        ],
        ["algorithm", best.get("algorithm")],
        ["result", best.get("result")],
        ["evaluations", best.get("evaluations")],
    ]
    parts.append(_table(["best design", ""], rows, left=2))
    for name in ("convergence.png", "best/slices.png", "best/mesh.png"):
        if (folder / name).exists():
            parts.append(_img(folder / name, name))
    if (folder / "evaluations.csv").exists():
        import pandas as pd

        ev = pd.read_csv(folder / "evaluations.csv").drop(columns=["job_ids"], errors="ignore")
        parts.append(_table(list(ev.columns), ev.round(6).values.tolist()))
    return parts


def write_report(folder: str | Path) -> Path:
    """Write ``folder/report.html`` from a study's (or an optimization's) output folder.

    Raises
    ------
    OptiporousError
        Where the folder holds neither a study's tables nor an optimization's best.json.
    """
    folder = Path(folder)
    has_study = (folder / "summary.csv").exists()
    has_opt = (folder / "best.json").exists()
    if not (has_study or has_opt):
        raise OptiporousError(
            f"{folder}: no summary.csv or best.json there; give the output folder of "
            "`optiporous run` or `optiporous optimize`"
        )
    info = (
        json.loads((folder / "study.json").read_text()) if (folder / "study.json").exists() else {}
    )
    title = html.escape(str(info.get("study") or folder.name))
    parts = [
        f"<h1>{title}</h1>",
        '<p class="note">k ± replicate standard deviation ± discretisation error '
        "(mW/m/K); made by optiporous report from the files of this folder.</p>",
    ]
    if has_study:
        parts += ["<h2>Results per design point</h2>", _summary(folder)]
        for png in sorted(folder.glob("*.png")):
            if png.name != "convergence.png":
                parts.append(_img(png, png.name))
        parts += _pictures(folder)
    if has_opt:
        parts += _optimization(folder)
    if info:
        parts += ["<h2>Provenance</h2>", _provenance(info)]
    page = (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{title}</title><style>{_STYLE}</style><script>{_CHECK}</script></head>"
        f"<body>{''.join(parts)}</body></html>\n"
    )
    out = folder / REPORT_FILE
    atomic_write_text(out, page)
    return out

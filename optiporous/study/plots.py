"""Plots of a study's results table, in the paper's figure style.

One PNG per design key, ``<last part of the key>.png`` (the whole dotted key where two keys
share their last part): k_eff and k_conduction (mW/m/K) versus the key with error bars of the
replicate standard deviation and the mean discretisation error (``k_eff_error_W_mK``) added in
quadrature; the y-axis spans the data, the Hashin--Shtrikman band where the porosity is the key,
dashed lines at k_gas and k_solid where they fall in that range (else named in a note); beside
it the porosity and the open-cell fraction. Angles are shown in degrees, lengths in µm. A key
with a single value gets no plot. Other design keys: one curve per combination of their values when
there are at most six, else the mean over them at each value of the key; a space-filling
sample (each value of the key at one design point) is drawn as points, not curves.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from optiporous.errors import OptiporousError
from optiporous.study.display import DEG_SUFFIX, format_value, is_angle
from optiporous.study.tables import RESULTS

__all__ = ["plot_results", "plot_results_file"]

_MAX_CURVES = 6

#: How a design key is shown on an axis: (unit, factor from SI), by the key's last part
#: (angles, in degrees, by :func:`optiporous.study.display.is_angle`).
_DISPLAY = {
    "resolution": ("µm", 1e6),
    "diameter": ("µm", 1e6),
    "mean_diameter": ("µm", 1e6),
    "median_diameter": ("µm", 1e6),
    "min_diameter": ("µm", 1e6),
    "max_diameter": ("µm", 1e6),
    "edge_length": ("µm", 1e6),
    "correlation": ("–", 1.0),
    "T_hot": ("K", 1.0),
    "T_cold": ("K", 1.0),
    "k_solid": ("mW/m/K", 1e3),
    "k_gas": ("mW/m/K", 1e3),
}


def axis_label(key: str) -> tuple[str, float]:
    """The axis label of a design key with its unit, and the factor from its values (SI, or
    degrees in a table column ``<key>_deg``)."""
    if key.endswith(DEG_SUFFIX):
        return f"{key.removesuffix(DEG_SUFFIX)} (deg)", 1.0
    if is_angle(key):
        return f"{key} (deg)", 180.0 / np.pi
    unit, factor = _DISPLAY.get(key.split(".")[-1], ("", 1.0))
    return (f"{key} ({unit})" if unit else key), factor


def _file_names(keys: Sequence[str]) -> dict[str, str]:
    last = [k.removesuffix(DEG_SUFFIX).split(".")[-1] for k in keys]
    return {k: (s if last.count(s) == 1 else k) + ".png" for k, s in zip(keys, last)}


def _xvalues(col) -> tuple[np.ndarray, list[str] | None]:
    """Numeric x positions of a column, and tick labels where it is not numeric."""
    import pandas as pd

    num = pd.to_numeric(col, errors="coerce")
    if num.notna().all() and col.map(lambda v: not isinstance(v, (bool, np.bool_))).all():
        return num.to_numpy(dtype=float), None
    labels = sorted({str(v) for v in col})
    pos = {s: i for i, s in enumerate(labels)}
    return np.array([pos[str(v)] for v in col], dtype=float), labels


def _plot_key(
    df,
    key: str,
    others: list[str],
    path: Path,
    title: str,
    k_gas: float | None,
    k_solid: float | None,
) -> None:
    """Write the PNG of the results ``df`` versus the design key ``key`` to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from optiporous.io import atomic_write_bytes

    x, labels = _xvalues(df[key])
    xlabel, factor = axis_label(key)
    if labels is None:
        x = x * factor
    d = df.assign(_x=x)
    series, scatter = _series(d, x, others)
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for n, (label, sub) in enumerate(series):
        c = colors[n % len(colors)]
        # one curve: k_eff and k_conduction in two colours; several: one colour per curve
        c2 = colors[1] if len(series) == 1 else c
        suffix = f" ({label})" if label else ""
        for ax, col, scale, ls, mk, cc, name in (
            (axes[0], "k_eff_W_mK", 1e3, "-", "o", c, "k_eff (conduction + radiation)"),
            (axes[0], "k_conduction_W_mK", 1e3, "--", "s", c2, "k_conduction"),
            (axes[1], "porosity", 1.0, "-", "o", c, None),
            (axes[2], "open_cell_fraction", 1.0, "-", "o", c, None),
        ):
            lab = f"{name}{suffix}" if name else (label or None)
            _errorbars(ax, sub, col, scale, ls="none" if scatter else ls, mk=mk, cc=cc, lab=lab)
    _draw_bounds(axes[0], d, key, k_gas, k_solid)
    _label_axes(axes, xlabel, labels, several=len(series) > 1)
    fig.suptitle(title)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def _series(d, x: np.ndarray, others: list[str]) -> tuple[list[tuple[str, object]], bool]:
    """The labelled curves to draw (one per combination of ``others``) and whether as points."""
    combos = d.groupby(others, dropna=False, sort=True) if others else None
    n_combo = combos.ngroups if combos is not None else 1
    # sampled jointly with the other keys (each value of x at one design point): points with
    # replicate error bars, not curves through unrelated design points
    scatter = (
        bool(others)
        and len(np.unique(x)) > 12
        and int(d.groupby("_x")[others].nunique(dropna=False).max().max()) <= 1
    )
    if combos is not None and n_combo <= _MAX_CURVES and not scatter:
        series = [
            (
                ", ".join(
                    f"{k.removesuffix(DEG_SUFFIX).split('.')[-1]}="
                    + (f"{v:g} deg" if k.endswith(DEG_SUFFIX) else format_value(k, v))
                    for k, v in zip(others, g if isinstance(g, tuple) else (g,))
                ),
                sub,
            )
            for g, sub in combos
        ]
    else:
        series = [("", d)]
    return series, scatter


def _errorbars(ax, sub, col: str, scale: float, *, ls: str, mk: str, cc, lab) -> None:
    """Draw the mean of ``col`` at each x with its replicate (and discretisation) error."""
    y = scale * sub[col].astype(float)
    g = y.groupby(sub["_x"])
    xs = np.array(sorted(g.groups))
    yerr = g.std().fillna(0).loc[xs]
    if col.startswith("k_") and "k_eff_error_W_mK" in sub:
        import pandas as pd

        # replicate spread and the lattice's discretisation error, in quadrature
        disc = (
            (scale * pd.to_numeric(sub["k_eff_error_W_mK"], errors="coerce"))
            .groupby(sub["_x"])
            .mean()
            .fillna(0)
            .loc[xs]
        )
        yerr = np.sqrt(yerr**2 + disc**2)
    ax.errorbar(
        xs,
        g.mean().loc[xs],
        yerr=yerr,
        marker=mk,
        ms=4,
        capsize=3,
        ls=ls,
        color=cc,
        label=lab,
        mfc="none" if mk == "s" else cc,
    )


def hashin_shtrikman(porosity, k_gas: float, k_solid: float) -> tuple:
    r"""The Hashin--Shtrikman bounds (W/m/K) of an isotropic two-phase material of gas fraction
    ``porosity`` (Hashin & Shtrikman, J. Appl. Phys. 33, 3125 (1962)):

    .. math:: k_{HS}^{\pm} = k_1 + \frac{\phi_2}{1/(k_2 - k_1) + \phi_1 / (3 k_1)}

    with phase 1 the solid (upper bound) or the gas (lower bound)."""
    p = np.asarray(porosity, dtype=float)
    ks, kg = float(k_solid), float(k_gas)
    upper = ks + p / (1.0 / (kg - ks) + (1.0 - p) / (3.0 * ks))
    lower = kg + (1.0 - p) / (1.0 / (ks - kg) + p / (3.0 * kg)) if kg > 0 else np.zeros_like(p)
    return lower, upper


def _draw_bounds(ax, d, key: str, k_gas: float | None, k_solid: float | None) -> None:
    """The y-range of the data (the error bars drawn), then what helps read it: the
    Hashin--Shtrikman band where the porosity is the design key, and dashed lines at k_gas and
    k_solid where they fall inside that range (outside it they are named in a note: drawing
    them would flatten the trend to a line)."""
    lo, hi = ax.get_ylim()
    if key.endswith("pores.porosity") and k_gas is not None and k_solid is not None:
        g = d.groupby("_x")["porosity"].mean().sort_index()
        hs_lo, hs_hi = hashin_shtrikman(g.to_numpy(), k_gas, k_solid)
        ax.fill_between(
            g.index,
            1e3 * hs_lo,
            1e3 * hs_hi,
            color="grey",
            alpha=0.15,
            lw=0,
            label="Hashin-Shtrikman bounds",
        )
        lo, hi = min(lo, 1e3 * hs_lo.min()), max(hi, 1e3 * hs_hi.max())
    off = []
    for k, name in ((k_gas, "k_gas"), (k_solid, "k_solid")):
        if k is None:
            continue
        if lo <= 1e3 * k <= hi:
            ax.axhline(1e3 * k, color="grey", ls="--", lw=1)
            ax.annotate(
                name,
                (0.01, 1e3 * k),
                xycoords=("axes fraction", "data"),
                fontsize=8,
                color="grey",
                xytext=(2, 2),
                textcoords="offset points",
            )
        else:
            off.append(f"{name} = {1e3 * k:.1f}")
    ax.set_ylim(lo, hi)
    if off:
        ax.set_title(", ".join(off) + " mW/m/K (off scale)", fontsize=8, color="grey")


def _label_axes(axes, xlabel: str, labels: list[str] | None, *, several: bool) -> None:
    """Label the three panels, with legends and the key's tick labels where not numeric."""
    ax = axes[0]
    ax.set_ylabel("thermal conductivity (mW/m/K)")
    ax.legend(fontsize=7)
    axes[1].set_ylabel("porosity")
    axes[2].set_ylabel("open-cell fraction")
    if several:
        axes[1].legend(fontsize=7)
    for ax in axes:
        ax.set_xlabel(xlabel)
        if labels is not None:
            ax.set_xticks(range(len(labels)), labels)


def plot_results(
    rows,
    keys: Sequence[str],
    out_dir: str | os.PathLike,
    title: str = "",
    k_gas: float | None = None,
    k_solid: float | None = None,
) -> list[Path]:
    """Write one PNG per design key from results rows (dicts) or a DataFrame.

    Parameters
    ----------
    rows
        results.csv rows (only those with a result, status ok or stale, are drawn).
    keys
        Dotted design keys (the x axes).
    out_dir
        Folder of the PNG files.
    title
        Figure title (the study's name).
    k_gas, k_solid
        Dashed reference lines (W/m/K), or None.

    Returns
    -------
    list of Path
        The files written (none when no job succeeded, or no key takes two values).
    """
    import pandas as pd

    df = rows if isinstance(rows, pd.DataFrame) else pd.DataFrame(list(rows))
    if df.empty or "status" not in df:
        return []
    ok = df[df["status"].isin(RESULTS)]
    if ok.empty:
        return []
    # a key with one value is no axis (and no curve label): it is the same at every point
    varied = [k for k in keys if ok[k].astype(str).nunique() > 1]
    names = _file_names(varied)
    out = []
    for key in varied:
        p = Path(out_dir) / names[key]
        _plot_key(ok, key, [k for k in varied if k != key], p, title, k_gas, k_solid)
        out.append(p)
    return out


def _reference_lines(folder: Path, df) -> tuple[str, float | None, float | None]:
    """Title, k_gas and k_solid from study.json next to the table, else a job's config."""
    try:
        info = json.loads((folder / "study.json").read_text())
        return info.get("study", ""), info.get("k_gas_W_mK"), info.get("k_solid_W_mK")
    except (OSError, ValueError):
        pass
    for jid in df.get("job_id", []):
        try:
            cfg = json.loads((folder / "jobs" / str(jid) / "config.json").read_text())
            s = cfg.get("solver", {})
            return folder.name, s.get("k_gas"), s.get("k_solid")
        except (OSError, ValueError):
            continue
    return folder.name, None, None


def plot_results_file(
    path: str | os.PathLike, out_dir: str | os.PathLike | None = None
) -> list[Path]:
    """The plots of a results.csv (``optiporous plot``).

    Parameters
    ----------
    path
        A study's results.csv; the design keys are its columns before ``replicate``.
    out_dir
        Folder of the PNG files (default: the table's folder).

    Raises
    ------
    OptiporousError
        If the file cannot be read or is not a study's results table.
    """
    import pandas as pd

    path = Path(path)
    try:
        df = pd.read_csv(path)
    except (OSError, ValueError) as exc:
        raise OptiporousError(
            f"{path}: cannot read the results table ({exc}); give the "
            "results.csv that `optiporous run` wrote"
        ) from None
    need = {"replicate", "status", "k_eff_W_mK", "k_conduction_W_mK"}
    if not need <= set(df.columns):
        raise OptiporousError(
            f"{path}: not a study's results table (missing columns "
            f"{', '.join(sorted(need - set(df.columns)))}); give the "
            "results.csv that `optiporous run` wrote"
        )
    keys = list(df.columns[: list(df.columns).index("replicate")])
    if not keys:
        raise OptiporousError(
            f"{path}: the table has no design variables (columns before "
            "'replicate'), so there is nothing to plot against"
        )
    if not df["status"].isin(RESULTS).any():
        raise OptiporousError(f"{path}: no job with status ok, nothing to plot")
    title, k_gas, k_solid = _reference_lines(path.parent, df)
    return plot_results(df, keys, Path(out_dir) if out_dir else path.parent, title, k_gas, k_solid)

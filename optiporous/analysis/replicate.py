r"""Replication: an artificial geometry with the statistics of an image (the paper's demo A).

1. The image is analysed (:func:`optiporous.analysis.pipeline.analyse`): porosity
   :math:`\phi`, fitted spheres, PSD, fits, mean overlap :math:`\bar o`.
2. The **size distribution** of the replica (``replicate.size_distribution``): ``table`` — the
   fitted sphere diameters themselves (a ``table`` PSD of the distinct diameters with their
   summed sphere volumes, so the replica draws from the empirical distribution), ``exponential``
   / ``lognormal`` — the maximum-likelihood fits (:mod:`optiporous.analysis.stats`, by number,
   truncated to the observed range), ``fit`` — the fit of lower AIC.  The PSD describes the
   final pores (after expansion), as everywhere in optiporous.
3. The **geometry**: :func:`optiporous.geometry.porosity.generate_pores` with that PSD, the
   image's porosity as target and an expansion :math:`e`.  The expansion is the only knob of
   the overlap; with ``expansion: auto`` it is searched in :math:`[1, 3]` so that the replica's
   mean overlap matches the image's: a bracketing secant search (regula falsi with the
   Illinois modification) on :math:`g(e) = \bar o_\mathrm{replica}(e) - \bar o_\mathrm{image}`,
   started from :math:`e_0 = 1/(1 - 1.5\,\bar o)` (hard-sphere contacts expanded by
   :math:`e` overlap by :math:`1 - 1/e`; the mean over all overlapping neighbours is about 2/3
   of that), each step one generation; an expansion at which the porosity is unreachable
   (jamming below, too much overlap above) counts as too small / too large.  It stops at
   ``overlap_tolerance`` (relative), after ``max_generations``, or at a bound, and keeps the
   generation closest to the target.
4. **Like with like** (``measure: analysis``, the default): the replica is voxelised at the
   image's voxel size and analysed exactly like the image (same binary rule, same sphere fit,
   same bins), so a bias of the sphere fit (e.g. pores deep inside larger ones are not
   separated) affects both sides alike.  ``measure: pores`` measures the replica's own pores
   (exact, cheaper).  The table reports both.
5. **Conductivity** (with a ``solver:`` block): the image by
   :func:`~optiporous.analysis.pipeline.image_conductivity`, the replica by
   :func:`optiporous.job.conductivity` with the same solver settings and resolution.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from optiporous.analysis.config import ImageConfig, ReplicateConfig
from optiporous.analysis.expansion import EXPANSION_RANGE, Trials, secant_search
from optiporous.analysis.pipeline import ImageAnalysis
from optiporous.errors import OptiporousError

__all__ = [
    "Replica",
    "comparison_rows",
    "format_table",
    "replica_box",
    "replicate_image",
    "size_distribution_config",
]


@dataclass
class Replica:
    """The chosen replica and how it was found.

    Attributes
    ----------
    pores : PoreSet
    porosity : float
        Union porosity of the generated pores (Monte Carlo, as generated).
    expansion : float
    size_distribution : dict
        The PSD given to the generator (SI, as in a job config).
    measured : dict
        Statistics of the replica measured like the image (``measure``).
    generated : dict
        Statistics of the replica's own pores (periodic).
    search : list of dict
        Every generation: expansion, overlap, porosity, n_pores, status.
    conductivity : dict or None
    measure : str
    timings : dict
    """

    pores: Any
    porosity: float
    expansion: float
    size_distribution: dict
    measured: dict
    generated: dict
    search: list
    conductivity: dict | None = None
    measure: str = "analysis"
    timings: dict = field(default_factory=dict)

    def metrics(self) -> dict[str, Any]:
        out = {
            "expansion": self.expansion,
            "porosity_generated": self.porosity,
            "n_pores": int(self.pores.n),
            "box_m": np.asarray(self.pores.box).tolist(),
            "size_distribution": self.size_distribution,
            "measure": self.measure,
            "measured": self.measured,
            "generated": self.generated,
            "search": self.search,
            "timings": self.timings,
        }
        if self.conductivity is not None:
            out["conductivity"] = self.conductivity
        return out


def replica_box(cfg: ImageConfig, image_box: np.ndarray) -> np.ndarray:
    """``replicate.box``, or the image's extent cropped to whole solver spacings."""
    rep = cfg.replicate or ReplicateConfig()
    if rep.box is not None:
        return np.asarray(rep.box, dtype=np.float64)
    box = np.asarray(image_box, dtype=np.float64)
    if cfg.solver is not None:
        h = cfg.solver.resolution
        box = np.floor(box / h + 1e-6) * h
    return box


def size_distribution_config(kind: str, analysis: ImageAnalysis) -> dict[str, Any]:
    """The replica's ``size_distribution`` (a job-config mapping in SI units).

    Raises
    ------
    OptiporousError
        When the requested fit does not exist (too few spheres) or is unusable (a lognormal
        whose median lies outside the observed range).
    """
    d = analysis.fit.diameters
    fits = analysis.stats.get("fits") or {}
    if kind == "fit":
        kind = fits.get("best") or "table"
    if kind == "table":
        w = np.ones_like(d)
        if analysis.stats.get("border") == "weighted":
            from optiporous.analysis.stats import border_weights

            _, w = border_weights(analysis.fit.centres, analysis.fit.radii, analysis.fit.box)
            d, w = d[w > 0], w[w > 0]
        u, inv = np.unique(d, return_inverse=True)
        vol = np.bincount(inv, weights=w * (d / d.max()) ** 3)
        return {"kind": "table", "diameters": u.tolist(), "volume_fractions": vol.tolist()}
    f = fits.get(kind)
    if f is None:
        raise OptiporousError(
            f"replicate.size_distribution: {kind} needs at least 3 distinct "
            f"fitted sphere diameters, but the fit found {analysis.fit.n} "
            "sphere(s); use size_distribution: table"
        )
    if kind == "exponential":
        return {
            "kind": "exponential",
            "mean_diameter": f["mean_diameter_m"],
            "min_diameter": f["min_diameter_m"],
            "max_diameter": f["max_diameter_m"],
        }
    if not f["min_diameter_m"] < f["median_diameter_m"] < f["max_diameter_m"]:
        raise OptiporousError(
            f"replicate.size_distribution: the lognormal fit has its median "
            f"{f['median_diameter_m']:.4g} m outside the observed diameters "
            f"[{f['min_diameter_m']:.4g}, {f['max_diameter_m']:.4g}] m; use exponential or "
            "table"
        )
    return {
        "kind": "lognormal",
        "median_diameter": f["median_diameter_m"],
        "sigma": f["sigma"],
        "min_diameter": f["min_diameter_m"],
        "max_diameter": f["max_diameter_m"],
    }


def replicate_image(
    analysis: ImageAnalysis, progress: Callable[[str], None] | None = None
) -> Replica:
    """Generate the replica of an analysed image (see the module docstring).

    Raises
    ------
    OptiporousError
        The box is too small for the largest pore, no expansion in [1, 3] reaches the porosity,
        or the size distribution cannot be built.
    """
    say = progress or (lambda m: None)
    cfg = analysis.cfg
    rep = cfg.replicate or ReplicateConfig()
    box = replica_box(cfg, analysis.image.box)
    psd = size_distribution_config(rep.size_distribution, analysis)
    d_max = float(analysis.stats["moments"]["max_diameter_m"])
    if not d_max < float(box.min()):
        raise OptiporousError(
            f"replicate.box: every edge must exceed the largest pore diameter {d_max:.4g} m (a "
            f"pore must be smaller than half the periodic cell), but got box {box.tolist()} m; "
            "set a larger replicate.box"
        )
    porosity = analysis.image.porosity
    target = float(analysis.stats["mean_overlap"])
    heat_axis = cfg.solver.direction[0] if cfg.solver is not None else "z"
    t0 = time.perf_counter()
    trials = Trials(analysis, box, psd, rep, heat_axis, target, say)
    lo_e, hi_e = EXPANSION_RANGE
    if rep.expansion is not None:
        trials(rep.expansion)
    elif target <= 0.0:  # closed cells: the smallest expansion that reaches the porosity
        for e in (1.0, 1.05, 1.1, 1.2, 1.4, 1.7, 2.0, 2.5, 3.0)[: rep.max_generations]:
            if math.isfinite(trials(e)):
                break
    else:
        secant_search(trials, target, lo_e, hi_e, rep.max_generations, trials.done)
    if not trials.best:
        reasons = "; ".join(
            f"e = {t['expansion']:.3f}: {t['status']}" for t in trials.tried.values()
        )
        raise OptiporousError(
            f"replicate: no expansion in [{lo_e:g}, {hi_e:g}] gives a geometry at the image's "
            f"porosity {porosity:.4f} ({reasons}); check the image's porosity and size "
            "distribution, or give replicate.expansion"
        )
    rel, e, cg, measured, generated = min(trials.best, key=lambda b: (b[0], b[1]))
    t1 = time.perf_counter()
    say(
        f"replicate: chose expansion {e:.4f}: overlap {measured['mean_overlap']:.4f} vs image "
        f"{target:.4f} ({len(trials.tried)} generation(s), {t1 - t0:.1f} s)"
    )
    replica = Replica(
        pores=cg.pores,
        porosity=float(cg.porosity),
        expansion=e,
        size_distribution=psd,
        measured=measured,
        generated=generated,
        search=trials.log(),
        measure=rep.measure,
        timings={"search_s": t1 - t0},
    )
    if cfg.solver is not None:
        from optiporous.job import conductivity

        t2 = time.perf_counter()
        res = conductivity(cg.pores, cfg.solver, seed=int(rep.seed), progress=progress)
        replica.conductivity = dict(res.values)
        replica.timings["solve_s"] = time.perf_counter() - t2
    return replica


# ---------------------------------------------------------------- the comparison table
_ROWS = (
    ("porosity", "porosity", "1"),
    ("n_spheres_per_mm3", None, "1/mm^3"),
    ("number_mean_diameter_m", "number_mean_diameter_m", "m"),
    ("number_std_diameter_m", "number_std_diameter_m", "m"),
    ("number_median_diameter_m", "number_median_diameter_m", "m"),
    ("volume_mean_diameter_m", "volume_mean_diameter_m", "m"),
    ("sauter_mean_diameter_m", "sauter_mean_diameter_m", "m"),
    ("d90_m", "d90_m", "m"),
    ("mean_overlap", "mean_overlap", "1"),
    ("open_cell_fraction", "open_cell_fraction", "1"),
)


def _row_value(st: dict, key: str, src: str | None, volume: float) -> float | None:
    if key == "n_spheres_per_mm3":
        n = st.get("number_per_m3")
        return (n if n is not None else st["n_spheres"] / volume) * 1e-9
    if src in st:
        return float(st[src])
    return float(st["moments"][src])


def comparison_rows(analysis: ImageAnalysis, replica: Replica) -> list[dict[str, Any]]:
    """Rows ``quantity, image, replica, relative_difference, replica_generated``.

    ``replica`` is measured like the image (``measure``); ``replica_generated`` on the replica's
    own pores; ``relative_difference = (replica - image) / image``.  With a solver, the rows
    ``k_conduction_W_mK`` and ``k_eff_W_mK`` (with radiation also ``k_radiation_W_mK``:
    the image's traced on its smoothed contour, the replica's on its pores' mesh) and, for
    several directions, ``k_eff_<aa>_W_mK``.
    """
    v_img = float(np.prod(analysis.image.box))
    v_rep = float(np.prod(replica.pores.box))
    rows = []
    for key, src, unit in _ROWS:
        a = _row_value(analysis.stats | {"porosity": analysis.image.porosity}, key, src, v_img)
        b = _row_value(replica.measured, key, src, v_rep)
        c = _row_value(replica.generated, key, src, v_rep)
        rows.append(
            {
                "quantity": key,
                "unit": unit,
                "image": a,
                "replica": b,
                "relative_difference": (b - a) / a if a else None,
                "replica_generated": c,
            }
        )
    ci, cr = analysis.conductivity, replica.conductivity
    if ci is not None and cr is not None:
        keys = ["k_conduction_W_mK", "k_eff_W_mK"]
        if ci.get("k_radiation_W_mK") or cr.get("k_radiation_W_mK"):
            keys.insert(1, "k_radiation_W_mK")
        dirs = list(ci.get("directions", {}))
        if len(dirs) > 1:
            keys += [f"k_eff_{a}{a}_W_mK" for a in dirs]
        for key in keys:
            if key.startswith("k_eff_") and key != "k_eff_W_mK":
                a_ = key[6]
                a, b = ci["directions"][a_]["k_eff_W_mK"], cr["directions"][a_]["k_eff_W_mK"]
            else:
                a, b = ci[key], cr[key]
            rows.append(
                {
                    "quantity": key,
                    "unit": "W/m/K",
                    "image": a,
                    "replica": b,
                    "relative_difference": (b - a) / a if a else None,
                    "replica_generated": b,
                }
            )
    return rows


def format_table(rows: list[dict[str, Any]], measure: str) -> str:
    """The comparison as aligned text (what ``optiporous replicate`` prints)."""
    head = ("quantity", "image", f"replica ({measure})", "difference", "replica pores")
    lines = [head]
    for r in rows:

        def f(x):
            return "" if x is None else f"{x:.5g}"

        rel = r["relative_difference"]
        diff = "" if rel is None else f"{100 * rel:+.1f} %"
        lines.append(
            (r["quantity"], f(r["image"]), f(r["replica"]), diff, f(r["replica_generated"]))
        )
    w = [max(len(x[i]) for x in lines) for i in range(len(head))]
    out = [
        "  ".join(x[i].ljust(w[i]) if i == 0 else x[i].rjust(w[i]) for i in range(len(head)))
        for x in lines
    ]
    out.insert(1, "  ".join("-" * n for n in w))
    return "\n".join(out)

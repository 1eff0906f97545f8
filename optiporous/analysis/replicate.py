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
from optiporous.analysis.pipeline import ImageAnalysis, analyse_pores
from optiporous.analysis.stats import sphere_statistics
from optiporous.errors import OptiporousError

__all__ = [
    "Replica",
    "comparison_rows",
    "format_table",
    "replica_box",
    "replicate_image",
    "size_distribution_config",
]

EXPANSION_RANGE = (1.0, 3.0)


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


def _generate(
    box,
    psd: dict,
    porosity: float,
    expansion: float,
    rep: ReplicateConfig,
    heat_axis: str,
    progress,
):
    from optiporous.config import job_config_from_dict
    from optiporous.geometry.porosity import generate_pores

    data = {
        "geometry": {
            "box": [float(b) for b in box],
            "seed": int(rep.seed),
            "pores": {
                "size_distribution": psd,
                "porosity": float(porosity),
                "expansion": float(expansion),
            },
            "packing": {
                "equilibration_collisions": rep.packing.equilibration_collisions,
                "growth_rate": rep.packing.growth_rate,
                "n_spheres": rep.packing.n_spheres,
            },
        }
    }
    g = job_config_from_dict(data, source="replicate").geometry
    return generate_pores(g, heat_axis=heat_axis, progress=progress)


def _measure(cg, analysis: ImageAnalysis, measure: str, edges: np.ndarray):
    """(measured stats, generated stats) of a generated geometry."""
    pores = cg.pores
    r = 0.5 * pores.equivalent_diameters()
    generated = sphere_statistics(
        pores.centres, r, cg.porosity, edges=edges, cell=pores.cell, fits=False
    )
    if measure == "pores":
        return generated, generated
    from optiporous.geometry.implicit import voxelize

    vs = analysis.image.voxel_size
    pore = voxelize(pores, vs)
    _, measured = analyse_pores(pore, vs, analysis.cfg, edges=edges, fits=False)
    return measured, generated


def _infeasible(msg: str) -> int:
    """-1: the expansion is too small (jammed / unreachable), +1: too large."""
    return +1 if "lower geometry.pores.expansion" in msg else -1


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
    trials = _Trials(analysis, box, psd, rep, heat_axis, target, say)
    lo_e, hi_e = EXPANSION_RANGE
    if rep.expansion is not None:
        trials(rep.expansion)
    elif target <= 0.0:  # closed cells: the smallest expansion that reaches the porosity
        for e in (1.0, 1.05, 1.1, 1.2, 1.4, 1.7, 2.0, 2.5, 3.0)[: rep.max_generations]:
            if math.isfinite(trials(e)):
                break
    else:
        _search(trials, target, lo_e, hi_e, rep.max_generations, trials.done)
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


class _Trials:
    """The generations of the expansion search: ``g(e)`` = the replica's measured mean
    overlap minus the image's, each (rounded, clipped) expansion generated once.

    ``tried`` holds a record of every expansion tried, ``best`` ``(|relative difference|, e,
    geometry, measured, generated)`` of every one that reached the porosity.
    """

    def __init__(
        self,
        analysis: ImageAnalysis,
        box,
        psd,
        rep: ReplicateConfig,
        heat_axis: str,
        target: float,
        say: Callable[[str], None],
    ):
        self.analysis, self.box, self.psd, self.rep = analysis, box, psd, rep
        self.heat_axis, self.target, self.say = heat_axis, target, say
        self.porosity = analysis.image.porosity
        self.edges = np.asarray(analysis.stats["psd"]["bin_edges_m"])
        self.tried: dict[float, dict] = {}
        self.best: list = []  # (|rel diff|, e, cg, measured, generated)

    def __call__(self, e: float) -> float:
        """Overlap difference g(e) (or +-inf when the porosity is unreachable at e)."""
        say, tried, target = self.say, self.tried, self.target
        e = float(np.clip(round(e, 4), *EXPANSION_RANGE))
        if e in tried:
            return tried[e]["g"]
        say(f"replicate: generating with expansion {e:.4f}")
        try:
            cg = _generate(
                self.box, self.psd, self.porosity, e, self.rep, self.heat_axis, progress=None
            )
        except OptiporousError as exc:
            g = _infeasible(str(exc)) * math.inf
            tried[e] = {"expansion": e, "g": g, "status": f"unreachable: {exc}"}
            say(f"replicate: expansion {e:.4f}: porosity unreachable")
            return g
        measured, generated = _measure(cg, self.analysis, self.rep.measure, self.edges)
        o = float(measured["mean_overlap"])
        g = o - target
        tried[e] = {
            "expansion": e,
            "g": g,
            "status": "ok",
            "mean_overlap": o,
            "porosity": float(measured["porosity"]),
            "n_pores": int(cg.pores.n),
            "mean_overlap_generated": float(generated["mean_overlap"]),
            "porosity_generated": float(cg.porosity),
        }
        rel = abs(g) / target if target > 0 else abs(g)
        self.best.append((rel, e, cg, measured, generated))
        say(
            f"replicate: expansion {e:.4f}: mean overlap {o:.4f} (image {target:.4f}), "
            f"porosity {measured['porosity']:.4f}, {cg.pores.n:,} pores"
        )
        return g

    def done(self) -> bool:
        """Whether a generation is within the overlap tolerance."""
        return bool(self.best) and min(b[0] for b in self.best) <= self.rep.overlap_tolerance

    def log(self) -> list[dict]:
        """The record of every generation, with its overlap difference (None where the
        porosity was unreachable)."""
        return [
            {k: v for k, v in t.items() if k != "g"}
            | {"overlap_difference": None if not math.isfinite(t["g"]) else t["g"]}
            for t in self.tried.values()
        ]


def _search(evaluate, target: float, lo_e: float, hi_e: float, max_evals: int, done) -> None:
    """Bracketing secant search of g(e) = 0 on [lo_e, hi_e] (Illinois regula falsi)."""
    n = 0
    e = float(np.clip(1.0 / max(1.0 - 1.5 * target, 1.0 / hi_e), lo_e, hi_e))
    below: tuple[float, float] | None = None  # (e, g) with g < 0
    above: tuple[float, float] | None = None  # (e, g) with g > 0
    side = 0
    while n < max_evals:
        g = evaluate(e)
        n += 1
        if done():
            return
        if g < 0 and (below is None or e > below[0]):
            below = (e, g)
            side = side - 1 if side < 0 else -1
        elif g > 0 and (above is None or e < above[0]):
            above = (e, g)
            side = side + 1 if side > 0 else 1
        if below is not None and above is not None:
            (e0, g0), (e1, g1) = below, above
            if not (math.isfinite(g0) and math.isfinite(g1)):
                e = 0.5 * (e0 + e1)
            else:
                # Illinois: halve the value of the end that stayed twice in a row
                if side <= -2:
                    g1 *= 0.5 ** (-side - 1)
                elif side >= 2:
                    g0 *= 0.5 ** (side - 1)
                e = e0 + (e1 - e0) * (-g0) / (g1 - g0)
                e = min(max(e, e0 + 0.02 * (e1 - e0)), e1 - 0.02 * (e1 - e0))
            if e1 - e0 < 2e-3:
                return
        elif below is not None:  # overlap too small: expand more
            e0, g0 = below
            if e0 >= hi_e:
                return
            slope = 0.3  # d(overlap)/d(expansion), typical near e = 1.2-1.8
            step = (-g0) / slope if math.isfinite(g0) else 0.25
            e = min(hi_e, e0 + min(max(step, 0.02), 0.6))
        else:  # overlap too large: expand less
            e1, g1 = above
            if e1 <= lo_e:
                return
            step = g1 / 0.3 if math.isfinite(g1) else 0.25
            e = max(lo_e, e1 - min(max(step, 0.02), 0.6))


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
    ``k_conduction_W_mK`` and ``k_eff_W_mK`` and, for several directions, ``k_eff_<aa>_W_mK``;
    images have no radiation, so when the replica's includes some the image's ``k_eff`` cells
    are empty (compare ``k_conduction``).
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
        dirs = list(ci.get("directions", {}))
        if len(dirs) > 1:
            keys += [f"k_eff_{a}{a}_W_mK" for a in dirs]
        for key in keys:
            if key.startswith("k_eff_") and key != "k_eff_W_mK":
                a_ = key[6]
                a, b = ci["directions"][a_]["k_eff_W_mK"], cr["directions"][a_]["k_eff_W_mK"]
            else:
                a, b = ci[key], cr[key]
            if key.startswith("k_eff") and cr.get("k_radiation_W_mK", 0.0):
                a = None  # the image has no radiation: only k_conduction compares alike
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

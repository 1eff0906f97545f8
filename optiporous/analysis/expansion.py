"""The replica's expansion search: :class:`Trials` generates a geometry at a given expansion
(once per rounded expansion), measures it like the image and records ``g(e)``, the replica's
mean overlap minus the image's; :func:`secant_search` finds ``g(e) = 0`` in
:data:`EXPANSION_RANGE` by a bracketing secant search (Illinois regula falsi).  The method is
described in :mod:`optiporous.analysis.replicate`, whose :func:`replicate_image` drives it.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from optiporous.analysis.config import ReplicateConfig
from optiporous.analysis.pipeline import ImageAnalysis, analyse_pores
from optiporous.analysis.stats import sphere_statistics
from optiporous.errors import OptiporousError

__all__ = ["EXPANSION_RANGE", "Trials", "secant_search"]

EXPANSION_RANGE = (1.0, 3.0)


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


class Trials:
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


def secant_search(evaluate, target: float, lo_e: float, hi_e: float, max_evals: int, done) -> None:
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

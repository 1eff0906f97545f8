"""Lattice convergence of the conductivity on the paper-study foam (issue: converged k).

Foam: the paper's PSD (exponential by number, mean 75 um, 20-400 um), 75 % porosity, expansion
1.5, spherical pores, k_solid 395.2 / k_gas 26.2 mW/m/K, conduction along z, radiation off.
For each box and seed the pores are generated once; then for each particle rule
(``arithmetic``, ``laminate``, ``centre``) and spacing the raw lattice k (``extrapolation:
none``) is solved, and the study's default (``solver.particles: auto`` with Richardson from
dx / 2 dx, its error bar ``k_eff_error_W_mK``) at each spacing of ``--default``.

Continuum estimate: the arithmetic particles converge from above and the centre particles
from below; the reference is the arithmetic ladder's finest value, its uncertainty the
difference of its two finest levels (the printed ``k_ref`` and ``k_ref_unc``).

Prints one JSON line per (box, seed, rule, spacing) with time and peak memory of the
process so far, then a summary per box and seed: the default's error against the reference
at each spacing, the observed order of each rule from its three finest levels.

    python benchmarks/convergence.py --box 0.75 --seeds 11 12 13 \\
        --spacings 50 25 12.5 6.25 [--rules arithmetic laminate centre] [--default 25 12.5]
    python benchmarks/convergence.py --foam puma --box 1 --seeds 1 \\
        --spacings 20 10 5 2.5 --rules arithmetic centre --default 10 5   # beside PuMA
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import resource
import time

#: the paper-study foam, and the foam of benchmarks/puma_compare.py (whose voxels NASA PuMA's
#: finite-volume solver was run on: benchmarks/README.md, "Solver")
FOAMS = {
    "paper": {
        "size_distribution": {
            "kind": "exponential",
            "mean_diameter": "75 um",
            "min_diameter": "20 um",
            "max_diameter": "400 um",
        },
        "porosity": 0.75,
        "expansion": 1.5,
    },
    "puma": {
        "size_distribution": {"kind": "monodisperse", "diameter": "100 um"},
        "porosity": 0.75,
        "expansion": 1.3,
    },
}


def _pores(box_mm: float, seed: int, foam: str = "paper"):
    from optiporous.config.job import job_config_from_dict
    from optiporous.job import build_geometry

    cfg = job_config_from_dict(
        {
            "geometry": {
                "box": [f"{box_mm} mm"] * 3,
                "seed": seed,
                "pores": FOAMS[foam],
                "packing": {"equilibration_collisions": 50, "growth_rate": 0.05},
            }
        }
    )
    return build_geometry(cfg).pores


def _solver(um: float, **kw):
    from optiporous.config.schema import RadiationConfig, SolverConfig

    return SolverConfig(resolution=um * 1e-6, radiation=RadiationConfig(enabled=False), **kw)


def _rss_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20


def main() -> None:
    from optiporous.job import conductivity
    from optiporous.solver.extrapolation import observed_order

    ap = argparse.ArgumentParser()
    ap.add_argument("--box", type=float, default=0.75, help="box edge, mm")
    ap.add_argument("--foam", choices=sorted(FOAMS), default="paper")
    ap.add_argument("--seeds", type=int, nargs="+", default=[11])
    ap.add_argument("--spacings", type=float, nargs="+", default=[50, 25, 12.5, 6.25])
    ap.add_argument("--rules", nargs="+", default=["arithmetic", "laminate", "centre"])
    ap.add_argument("--default", type=float, nargs="*", default=[25, 12.5])
    a = ap.parse_args()
    print(
        json.dumps(
            {
                "machine": platform.processor() or platform.machine(),
                "python": platform.python_version(),
                "box_mm": a.box,
                "foam": a.foam,
            }
        ),
        flush=True,
    )
    for seed in a.seeds:
        t0 = time.perf_counter()
        pores = _pores(a.box, seed, a.foam)
        print(
            json.dumps(
                {
                    "seed": seed,
                    "n_pores": int(pores.n),
                    "generate_s": round(time.perf_counter() - t0, 1),
                }
            ),
            flush=True,
        )
        ladders: dict = {}
        for rule in a.rules:
            for um in sorted(a.spacings, reverse=True):
                t1 = time.perf_counter()
                r = conductivity(pores, _solver(um, particles=rule, extrapolation="none"))
                k = r["k_conduction_W_mK"] * 1e3
                ladders.setdefault(rule, []).append(k)
                print(
                    json.dumps(
                        {
                            "seed": seed,
                            "rule": rule,
                            "spacing_um": um,
                            "n_particles": r["n_particles"],
                            "k_mW_mK": round(k, 3),
                            "wall_s": round(time.perf_counter() - t1, 2),
                            "phase_s": round(r["phase_s"], 2),
                            "solve_s": round(r["solve_s"], 2),
                            "peak_rss_gb": round(_rss_gb(), 2),
                        }
                    ),
                    flush=True,
                )
        ref = unc = None
        if "arithmetic" in ladders and len(ladders["arithmetic"]) >= 2:
            ref = ladders["arithmetic"][-1]
            unc = abs(ladders["arithmetic"][-1] - ladders["arithmetic"][-2])
        defaults = []
        for um in a.default:
            t1 = time.perf_counter()
            r = conductivity(pores, _solver(um))
            k, e = r["k_conduction_W_mK"] * 1e3, (r["k_eff_error_W_mK"] or math.nan) * 1e3
            defaults.append(
                {
                    "spacing_um": um,
                    "k_mW_mK": round(k, 3),
                    "error_bar_mW_mK": round(e, 3),
                    "observed_order": r.get("observed_order"),
                    "off_ref_percent": None if ref is None else round(100 * (k / ref - 1), 2),
                    "bar_covers_ref": None
                    if ref is None
                    else bool(abs(k - ref) <= e + (unc or 0.0)),
                    "wall_s": round(time.perf_counter() - t1, 2),
                }
            )
        orders = {
            rule: observed_order(*ks[-1:-4:-1]) if len(ks) >= 3 else None
            for rule, ks in ladders.items()
        }
        print(
            json.dumps(
                {
                    "summary": {
                        "box_mm": a.box,
                        "seed": seed,
                        "ladders_mW_mK": {k: [round(x, 2) for x in v] for k, v in ladders.items()},
                        "spacings_um": sorted(a.spacings, reverse=True),
                        "k_ref": ref,
                        "k_ref_unc": unc,
                        "observed_order_finest": orders,
                        "default": defaults,
                    }
                }
            ),
            flush=True,
        )


if __name__ == "__main__":
    main()

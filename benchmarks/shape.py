"""Benchmark of the pore shape space (issue 17): what flattened, elongated and spread pores cost.

For each shape (elongation a/b, flattening b/c) and orientation: the paper foam (exponential
PSD 20-400 um, mean 75 um, 75 % porosity, expansion 1.5) in a 1.5 mm box, generated (packing
and porosity calibration) and solved by conduction at 25 um (Richardson from 25/50 um).
Prints per case the number of pores, the calibrated porosity, the wall time of the geometry
and of the solve, the peak memory of the process, k_eff, its discretisation error, and the
time ratio against spherical pores (the bounding sphere of a pore grows with its largest
semi-axis, so the pore index tests more candidates per point).

Each case runs in its own process (peak memory per case).

    python benchmarks/shape.py [--box 1.5] [--resolution 25]
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys

CASE = r"""
import json, resource, sys, time
from optiporous.config.job import job_config_from_dict
from optiporous.job import build_geometry, conductivity
E, F, polar, roll, kappa, box, res = sys.argv[1:8]
pores = {"size_distribution": {"kind": "exponential", "mean_diameter": "75 um",
         "min_diameter": "20 um", "max_diameter": "400 um"}, "porosity": 0.75, "expansion": 1.5,
         "shape": {"elongation": float(E), "flattening": float(F)}}
if polar != "random":
    o = {"polar": f"{polar} deg", "roll": f"{roll} deg"}
    if kappa != "none":
        o["concentration"] = float(kappa)
    pores["orientation"] = o
cfg = job_config_from_dict({
    "geometry": {"box": [f"{box} mm"] * 3, "seed": 1, "pores": pores,
                 "packing": {"equilibration_collisions": 50, "growth_rate": 0.05}},
    "solver": {"direction": "z", "resolution": f"{res} um", "radiation": {"enabled": False}},
}, source="benchmark")
t0 = time.perf_counter()
geo = build_geometry(cfg)
t1 = time.perf_counter()
sol = conductivity(geo.pores, cfg.solver, seed=1)
t2 = time.perf_counter()
print("RESULT" + json.dumps({
    "n_pores": geo.pores.n, "porosity": geo.metrics["porosity"], "geometry_s": t1 - t0,
    "solve_s": t2 - t1, "peak_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    "k_eff": sol.values["k_eff_W_mK"], "k_err": sol.values["k_eff_error_W_mK"]}))
"""

CASES = [
    ("1", "1", "random", "0", "none"),
    ("1", "3", "90", "0", "none"),
    ("1", "6", "90", "0", "none"),
    ("2", "6", "90", "0", "none"),
    ("2", "3.5", "90", "0", "none"),
    ("2", "4", "90", "0", "10"),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--box", default="1.5", help="box edge in mm")
    ap.add_argument("--resolution", default="25", help="particle spacing in um")
    args = ap.parse_args()
    print(f"# {platform.processor() or platform.machine()}, python {platform.python_version()}")
    print(
        f"{'elong':>5} {'flat':>5} {'polar':>6} {'roll':>4} {'kappa':>5} {'pores':>6} "
        f"{'phi':>6} {'geom s':>7} {'solve s':>7} {'peak MiB':>8} {'k mW/m/K':>9} "
        f"{'+-':>5} {'time/sphere':>11}"
    )
    base = None
    for E, F, polar, roll, kappa in CASES:
        done = subprocess.run(
            [sys.executable, "-c", CASE, E, F, polar, roll, kappa, args.box, args.resolution],
            capture_output=True,
            text=True,
        )
        if done.returncode:  # a design the geometry cannot make: its reason
            why = done.stderr.strip().splitlines()[-1][:110]
            print(f"{E:>5} {F:>5} {polar:>6} {roll:>4} {kappa:>5}  {why}", flush=True)
            continue
        line = next(x for x in done.stdout.splitlines() if x.startswith("RESULT"))
        r = json.loads(line[len("RESULT") :])
        total = r["geometry_s"] + r["solve_s"]
        base = base or total
        print(
            f"{E:>5} {F:>5} {polar:>6} {roll:>4} {kappa:>5} {r['n_pores']:>6} "
            f"{r['porosity']:>6.3f} {r['geometry_s']:>7.1f} {r['solve_s']:>7.1f} "
            f"{r['peak_MiB']:>8.0f} {1e3 * r['k_eff']:>9.1f} {1e3 * r['k_err']:>5.1f} "
            f"{total / base:>11.2f}",
            flush=True,
        )


if __name__ == "__main__":
    main()

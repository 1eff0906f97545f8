"""Benchmark of the packing engine (issue: event-driven LS packing).

Cases: N = 10,000 and 100,000; monodisperse and exponential (by number, d_max/d_min = 10:
20-200 um, mean 50 um); targets phi = 0.50 and 0.60; lattice start, 50 equilibration
collisions per sphere. Each case runs in its own process so that its peak memory (max RSS) is
its own. Prints one row per case and the ratios the issue asks for: exponential vs
monodisperse cost per collision, and the N = 10^4 -> 10^5 cost ratio (N log N would be 12.5).

    python benchmarks/packing.py [--sizes 10000 100000] [--growth-rate 0.05] [--phi 0.5 0.6]
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time

CASE = r"""
import json, sys, time, resource
import numpy as np
from optiporous.packing import pack, ExponentialPSD, MonodispersePSD
kind, n, phi, g = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
psd = MonodispersePSD(50e-6) if kind == "mono" else ExponentialPSD(50e-6, 20e-6, 200e-6)
L = (n * psd.mean_volume_number() / phi) ** (1 / 3)
p = pack([L, L, L], psd, phi, seed=1, n_spheres=n, growth_rate=g)
s = p.stats
s["max_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
s["phi"] = p.packing_fraction
print("RESULT" + json.dumps(s))
"""


def run_case(kind: str, n: int, phi: float, g: float) -> dict:
    # warm the numba cache first so compile time is not measured
    out = subprocess.run(
        [sys.executable, "-c", CASE, kind, str(n), str(phi), str(g)],
        capture_output=True,
        text=True,
        check=True,
    )
    line = [x for x in out.stdout.splitlines() if x.startswith("RESULT")][0]
    return json.loads(line[6:])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000])
    ap.add_argument("--phi", type=float, nargs="+", default=[0.5, 0.6])
    ap.add_argument("--kinds", nargs="+", default=["mono", "exp"])
    ap.add_argument("--growth-rate", type=float, default=0.05)
    args = ap.parse_args()
    print(
        f"# {time.strftime('%Y-%m-%d')} {platform.processor() or platform.machine()} "
        f"python {platform.python_version()} growth_rate={args.growth_rate}"
    )
    run_case("mono", 500, 0.3, args.growth_rate)  # compile / load the numba cache
    hdr = (
        f"{'psd':<5} {'N':>7} {'phi':>5} {'wall_s':>7} {'coll':>11} {'events':>11} "
        f"{'ev/s':>9} {'coll/s':>9} {'us/coll':>8} {'rebuild':>10} {'Z':>6} {'RSS_MB':>7}"
    )
    print(hdr)
    res = {}
    for phi in args.phi:
        for kind in args.kinds:
            for n in args.sizes:
                s = run_case(kind, n, phi, args.growth_rate)
                res[(kind, n, phi)] = s
                print(
                    f"{kind:<5} {n:>7} {phi:>5.2f} {s['wall_s']:>7.1f} {s['collisions']:>11,} "
                    f"{s['events']:>11,} {s['events_per_s']:>9,.0f} "
                    f"{s['collisions'] / s['wall_s']:>9,.0f} "
                    f"{1e6 * s['wall_s'] / s['collisions']:>8.2f} {s['neighbour_rebuilds']:>10,} "
                    f"{s['reduced_pressure']:>6.1f} {s['max_rss_mb']:>7.0f}",
                    flush=True,
                )
    print("# ratios")
    for phi in args.phi:
        for n in args.sizes:
            if ("mono", n, phi) in res and ("exp", n, phi) in res:
                m, e = res[("mono", n, phi)], res[("exp", n, phi)]
                r = (e["wall_s"] / e["collisions"]) / (m["wall_s"] / m["collisions"])
                print(f"exp/mono cost per collision  N={n:>7} phi={phi:.2f}: {r:.2f}")
        for kind in args.kinds:
            a, b = res.get((kind, min(args.sizes), phi)), res.get((kind, max(args.sizes), phi))
            if a and b and a is not b:
                print(
                    f"{kind:<5} wall ratio N={min(args.sizes)}->{max(args.sizes)} phi={phi:.2f}: "
                    f"{b['wall_s'] / a['wall_s']:.1f}  (per collision "
                    f"{(b['wall_s'] / b['collisions']) / (a['wall_s'] / a['collisions']):.2f})"
                )


if __name__ == "__main__":
    main()

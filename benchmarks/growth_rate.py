"""Benchmark of the compression rate (issue 18: choose `packing.growth_rate` from measurements).

For each growth rate: N spheres (monodisperse 50 um, or exponential by number 20-200 um,
mean 50 um) from the lattice start, 50 equilibration collisions per sphere, LS compression to
phi. Prints the work (collisions per sphere, wall time) and the packing's structure:

* ``Z``: the reduced pressure at the end of the compression (a compression far from
  equilibrium builds up pressure; the Carnahan-Starling equilibrium value of a monodisperse
  fluid is (1 + phi + phi^2 - phi^3) / (1 - phi)^3, 27.3 at phi = 0.6);
* ``contacts``: mean number of neighbours whose surface gap is below 2 % of the pair's mean
  diameter (near-contacts; grows as the packing approaches jamming);
* ``g_peak``: the pair correlation g(r) of the monodisperse packing in the first bin
  [d, 1.02 d] (the contact peak);
* ``max_overlap``: the largest relative overlap (must be 0 up to rounding).

Each case runs in its own process.

    python benchmarks/growth_rate.py [--n 10000] [--phi 0.6] [--rates 0.003 0.01 0.03 0.05 0.1]
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time

CASE = r"""
import json, sys
import numpy as np
from scipy.spatial import cKDTree
from optiporous.packing import pack, ExponentialPSD, MonodispersePSD
kind, n, phi, g = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
psd = MonodispersePSD(50e-6) if kind == "mono" else ExponentialPSD(50e-6, 20e-6, 200e-6)
L = (n * psd.mean_volume_number() / phi) ** (1 / 3)
p = pack([L, L, L], psd, phi, seed=1, n_spheres=n, growth_rate=g)
x, r = np.mod(p.centres, L), p.radii
tree = cKDTree(x, boxsize=L)
pairs = tree.query_pairs(2.2 * r.max(), output_type="ndarray")
d = x[pairs[:, 0]] - x[pairs[:, 1]]
d -= L * np.round(d / L)
dist = np.sqrt((d * d).sum(1))
s = r[pairs[:, 0]] + r[pairs[:, 1]]
near = dist - s < 0.02 * s
out = dict(p.stats)
out["contacts"] = 2.0 * near.sum() / n
out["max_overlap"] = float(max(0.0, ((s - dist) / s).max()))
if kind == "mono":
    shell = 4.0 / 3.0 * np.pi * (1.02**3 - 1.0) * s[0] ** 3
    out["g_peak"] = 2.0 * near.sum() / n / (shell * n / L**3)
print("RESULT" + json.dumps(out))
"""


def run_case(kind: str, n: int, phi: float, g: float) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", CASE, kind, str(n), str(phi), str(g)],
        capture_output=True,
        text=True,
        check=True,
    )
    line = [x for x in done.stdout.splitlines() if x.startswith("RESULT")][0]
    return json.loads(line[6:])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--phi", type=float, default=0.6)
    ap.add_argument("--kinds", nargs="+", default=["mono", "exp"])
    ap.add_argument("--rates", type=float, nargs="+", default=[0.003, 0.01, 0.03, 0.05, 0.1])
    args = ap.parse_args()
    print(
        f"# {time.strftime('%Y-%m-%d')} {platform.machine()} python {platform.python_version()}"
        f" N={args.n} phi={args.phi}"
    )
    run_case("mono", 500, 0.3, 0.05)  # compile / load the numba cache
    print(
        f"{'psd':<5} {'rate':>6} {'wall_s':>7} {'coll/N':>7} {'Z':>6} {'contacts':>8} "
        f"{'g_peak':>7} {'max_overlap':>11}"
    )
    for kind in args.kinds:
        for g in args.rates:
            s = run_case(kind, args.n, args.phi, g)
            print(
                f"{kind:<5} {g:>6.3f} {s['wall_s']:>7.1f} {s['collisions'] / args.n:>7.1f} "
                f"{s['reduced_pressure']:>6.1f} {s['contacts']:>8.2f} "
                f"{s.get('g_peak', float('nan')):>7.2f} {s['max_overlap']:>11.1e}",
                flush=True,
            )


if __name__ == "__main__":
    main()

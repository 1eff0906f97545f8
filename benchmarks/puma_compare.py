"""optiporous's conduction solve against NASA PuMA's finite-volume conductivity solver.

Issue target: whole ``optiporous solve`` on a 10^6-particle foam not slower than PuMA's
finite-volume solver (bicgstab, tol 1e-5) on a 100^3 voxelisation of the same pores, and
within 3 % of its k.

Foam: 1 mm periodic box, monodisperse 100 um pores expanded by 1.3, ``--porosity`` (0.75),
seed 1, k_solid = 0.3952, k_gas = 0.0262 W/m/K, heat flow along z, radiation off (PuMA's
solver is conduction only).  ``--n`` particles / voxels per edge (resolution 1 mm / n).

1. optiporous: ``conductivity`` timed around the call, once with the default Richardson
   extrapolation and once with ``extrapolation: none`` (geometry generation not timed);
2. the same pores voxelised at 1 mm / n (``voxelize``: True = pore, axes x, y, z), saved as
   .npy (pore = 0, solid = 1) under ``--workdir``;
3. PuMA: a helper script (written to ``--workdir`` at run time) run with ``--puma-python``
   (a separate venv holding pumapy) builds ``pumapy.Workspace.from_array`` with
   ``IsotropicConductivityMap`` 0 -> k_gas, 1 -> k_solid, voxel length 1 mm / n, and calls
   ``compute_thermal_conductivity(ws, cond_map, 'z', side_bc='s', tolerance=1e-5,
   solver_type='bicgstab')`` (matrix-free, Jacobi-preconditioned); it prints JSON with k,
   the wall time of that call and of the whole script, and its own peak RSS.

If pumapy is not importable there, the script says so and prints optiporous's numbers only.
NB: the PyPI package named ``pumapy`` (every version, 1.1.0 - 6.0.0) is the Netherlands
Forensic Institute's mobile-app automation tool ("Programmable Utility for Mobile
Automation"), not NASA PuMA; NASA's pumapy comes from github.com/nasa/puma (python/) or
conda-forge.  Its matrix-free FV path needs numpy < 2 (``np.Inf``).

Conventions that differ (both use adiabatic side faces; PuMA's 's' = symmetric):
* PuMA holds the *centres* of the first and last voxel layers at T = 0 and 1 and reports
  k = (mean interior flux) x (N - 1) dx / dT: the sample is (N - 1) dx long and the two end
  layers are isothermal across their whole section;
* optiporous puts the plates at the sample faces (antisymmetric mirror ghosts), length N dx.

    python benchmarks/puma_compare.py [--n 100] [--porosity 0.75]
        [--puma-python /tmp/pumavenv/bin/python] [--workdir /tmp/puma_compare]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

K_SOLID = 0.3952
K_GAS = 0.0262

HELPER = r"""
import time
_t_start = time.perf_counter()
import contextlib, io, json, re, resource, sys
npy, dx, tol, maxiter, k_gas, k_solid = (sys.argv[1], float(sys.argv[2]), float(sys.argv[3]),
                                         int(sys.argv[4]), float(sys.argv[5]), float(sys.argv[6]))
out = {"python": sys.executable}
try:
    import numpy as np
    import scipy
    import pumapy as puma
    out.update(pumapy_file=getattr(puma, "__file__", None),
               pumapy_version=getattr(puma, "__version__", None),
               numpy=np.__version__, scipy=scipy.__version__)
    missing = [a for a in ("Workspace", "IsotropicConductivityMap",
                           "compute_thermal_conductivity") if not hasattr(puma, a)]
    if missing:
        raise ImportError("this 'pumapy' has no " + ", ".join(missing) +
                          " (not NASA PuMA?)")
except Exception as e:  # report, do not crash: the caller prints its own numbers anyway
    out["error"] = f"{type(e).__name__}: {e}"
    print(json.dumps(out))
    sys.exit(0)
t_import = time.perf_counter()
img = np.load(npy)
ws = puma.Workspace.from_array(img)
ws.set_voxel_length(dx)
cond_map = puma.IsotropicConductivityMap()
cond_map.add_material((0, 0), k_gas)
cond_map.add_material((1, 1), k_solid)
log = io.StringIO()
t0 = time.perf_counter()
with contextlib.redirect_stdout(log):
    k, T, q = puma.compute_thermal_conductivity(
        ws, cond_map, "z", side_bc="s", prescribed_bc=None, tolerance=tol, maxiter=maxiter,
        solver_type="bicgstab", display_iter=True)
t1 = time.perf_counter()
text = log.getvalue()
its = re.findall(r"Iteration: (\d+)", text)
def _num(pat):
    m = re.search(pat, text)
    return float(m.group(1)) if m else None
out.update(shape=list(img.shape), solid_fraction=float((img == 1).mean()),
           k=[float(v) for v in k], k_zz=float(k[2]), solve_call_s=t1 - t0,
           assemble_s=_num(r"Time to assemble matrices:\s+([0-9.eE+-]+)"),
           bicgstab_s=_num(r"Time to solve:\s+([0-9.eE+-]+)"),
           iterations=int(its[-1]) if its else None,
           import_s=t_import - _t_start, script_s=time.perf_counter() - _t_start,
           T_end_layers=[float(T[:, :, 0].mean()), float(T[:, :, -1].mean())],
           ru_maxrss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
# ru_maxrss survives fork + exec on Linux (at least the parent's peak at the fork): VmHWM is
# the high-water mark of this process's own address space
with open("/proc/self/status") as f:
    out["max_rss_mb"] = next(int(ln.split()[1]) / 1024 for ln in f if ln.startswith("VmHWM"))
print(json.dumps(out))
"""


def _cfg(n: int, porosity: float, extrapolation: str):
    from optiporous.config.job import job_config_from_dict

    return job_config_from_dict(
        {
            "geometry": {
                "box": [1e-3] * 3,
                "seed": 1,
                "packing": {"growth_rate": 0.05},
                "pores": {
                    "size_distribution": {"kind": "monodisperse", "diameter": 1e-4},
                    "porosity": porosity,
                    "expansion": 1.3,
                },
            },
            "solver": {
                "resolution": 1e-3 / n,
                "direction": "z",
                "extrapolation": extrapolation,
                "k_solid": K_SOLID,
                "k_gas": K_GAS,
                "radiation": {"enabled": False},
            },
        }
    )


def _timed_solve(cfg, pores) -> dict:
    from optiporous.job import conductivity

    t0 = time.perf_counter()
    res = dict(conductivity(pores, cfg.solver, seed=int(cfg.geometry.seed)).values)
    wall = time.perf_counter() - t0
    d = res.pop("directions")["z"]
    res["k_conduction_coarse_W_mK"] = d.get("k_conduction_coarse_W_mK")
    res["setup_s"] = d["setup_s"]  # AMG setup of the fine solve (the coarse one is in solve_s)
    res["wall_s"] = wall
    return res


def run_puma(img_solid_u8, dx: float, args, tol: float) -> dict:
    """Run the helper with the PuMA interpreter; {'error': ...} when that is not possible."""
    import numpy as np

    work = Path(args.workdir)
    work.mkdir(parents=True, exist_ok=True)
    py = Path(args.puma_python)
    if not py.exists():
        return {"error": f"PuMA interpreter {py} not found (make a venv holding NASA's pumapy)"}
    npy = work / f"foam_{img_solid_u8.shape[0]}.npy"
    np.save(npy, img_solid_u8)
    helper = work / "puma_helper.py"
    helper.write_text(HELPER)
    t0 = time.perf_counter()
    try:
        p = subprocess.run(
            [
                str(py),
                str(helper),
                str(npy),
                repr(dx),
                repr(tol),
                str(args.maxiter),
                repr(K_GAS),
                repr(K_SOLID),
            ],
            cwd=work,
            capture_output=True,
            text=True,
            timeout=args.puma_timeout,
        )
    except subprocess.TimeoutExpired:
        return {"error": f"PuMA run exceeded {args.puma_timeout} s"}
    wall = time.perf_counter() - t0
    (work / "puma_helper.stderr").write_text(p.stderr)
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    if p.returncode != 0 or not lines:
        tail = (p.stderr or p.stdout).strip().splitlines()[-5:]
        return {"error": f"PuMA helper failed (rc {p.returncode}): " + " | ".join(tail)}
    out = json.loads(lines[-1])
    out["process_wall_s"] = wall
    out["tol"] = tol
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=100, help="particles / voxels per edge")
    ap.add_argument("--porosity", type=float, default=0.75)
    ap.add_argument("--puma-python", default="/tmp/pumavenv/bin/python")
    ap.add_argument("--workdir", default="/tmp/puma_compare")
    ap.add_argument("--tol", type=float, default=1e-5, help="PuMA bicgstab tolerance")
    ap.add_argument("--maxiter", type=int, default=10000, help="PuMA bicgstab max iterations")
    ap.add_argument("--puma-timeout", type=float, default=3600.0)
    ap.add_argument(
        "--puma-check-tol",
        type=float,
        default=None,
        help="also run PuMA at this (tighter) tolerance: is its k converged at --tol?",
    )
    ap.add_argument("--json", help="also write all numbers to this JSON file")
    args = ap.parse_args(argv)

    import numpy as np

    from optiporous.geometry.implicit import PoreIndex, voxelize
    from optiporous.job import build_geometry

    n = args.n
    dx = 1e-3 / n
    cfg = _cfg(n, args.porosity, "richardson")
    t0 = time.perf_counter()
    geo = build_geometry(cfg)
    pores, metrics = geo.pores, geo.metrics
    geom_s = time.perf_counter() - t0

    rich = _timed_solve(cfg, pores)
    none = _timed_solve(_cfg(n, args.porosity, "none"), pores)
    rss_opt = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    t0 = time.perf_counter()
    pore_img = voxelize(pores, dx)
    vox_s = time.perf_counter() - t0
    lattice_pore = PoreIndex(pores).voxels(np.asarray(pore_img.shape), dx)
    mismatch = int(np.count_nonzero(lattice_pore != pore_img))
    solid_u8 = (~pore_img).astype(np.uint8)  # pore = 0 (gas), solid = 1
    del lattice_pore
    puma = run_puma(solid_u8, dx, args, args.tol)
    check = (
        run_puma(solid_u8, dx, args, args.puma_check_tol)
        if args.puma_check_tol and "error" not in puma
        else None
    )

    print(
        f"# optiporous vs NASA PuMA FV conductivity  ({platform.processor() or platform.machine()},"
        f" {os.cpu_count()} cores, Python {platform.python_version()})"
    )
    print(
        f"foam: 1 mm box, {metrics['n_pores']}"
        f" pores, porosity {metrics['porosity']:.4f} (target {args.porosity}), geometry {geom_s:.1f} s"
        f" (not timed below); lattice {n}^3 = {n**3:,}, dx = {dx * 1e6:g} um, heat along z"
    )
    print(
        f"voxelisation {vox_s:.2f} s: {n}^3 voxels, solid fraction {solid_u8.mean():.4f}; voxels that"
        f" differ from optiporous' lattice phases: {mismatch}"
    )
    k_p = puma.get("k_zz")
    t_p = puma.get("solve_call_s")

    def ratio(t):
        return f"{t / t_p:.2f}" if t_p else "-"

    def dk(k):
        return f"{(k - k_p) / k_p * 100:+.2f} %" if k_p else "-"

    print()
    print(
        "| solver | n | wall s | assembly + setup + solve s | k W/m/K | k raw W/m/K | iterations |"
        " time / PuMA | k vs PuMA (raw) | peak RSS MB |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, r in (
        ("optiporous conductivity, richardson", rich),
        ("optiporous conductivity, none", none),
    ):
        print(
            f"| {name} | {n} | {r['wall_s']:.2f} | {r['assembly_s']:.2f} + {r['setup_s']:.2f} +"
            f" {r['solve_s']:.2f} |"
            f" {r['k_conduction_W_mK']:.5f} | {r['k_conduction_raw_W_mK']:.5f} |"
            f" {r['iterations']} | {ratio(r['wall_s'])} | {dk(r['k_conduction_W_mK'])}"
            f" ({dk(r['k_conduction_raw_W_mK'])}) | {rss_opt:.0f} (process) |"
        )
    if "error" in puma:
        print(f"| PuMA FV bicgstab tol {args.tol:g} | {n} | - | - | - | - | - | - | - | - |")
        print()
        print(f"PuMA NOT RUN: {puma['error']}")
        print(
            "  (the PyPI 'pumapy' is NFI's mobile-automation tool, not NASA PuMA; install NASA's"
            " pumapy from github.com/nasa/puma or conda-forge into --puma-python's venv)"
        )
    else:
        for r in (puma, check):
            if r is None:
                continue
            if "error" in r:
                print(f"| PuMA tol {r.get('tol', '?')} | {n} | failed: {r['error']} |")
                continue
            print(
                f"| PuMA FV bicgstab tol {r['tol']:g}, side 's' | {n} | {r['solve_call_s']:.2f} |"
                f" {r['assemble_s'] or 0:.2f} + - + {r['bicgstab_s'] or 0:.2f} | {r['k_zz']:.5f} | - |"
                f" {r['iterations']} | {ratio(r['solve_call_s'])} | {dk(r['k_zz'])} |"
                f" {r['max_rss_mb']:.0f} (process) |"
            )
        print()
        print(
            f"PuMA: pumapy {puma.get('pumapy_version')} at {puma.get('pumapy_file')}, numpy"
            f" {puma.get('numpy')}, scipy {puma.get('scipy')}; wall = compute_thermal_conductivity"
            f" call; whole helper script {puma['script_s']:.2f} s (imports {puma['import_s']:.2f} s),"
            f" process incl. interpreter start {puma['process_wall_s']:.2f} s; peak RSS = VmHWM of"
            f" the PuMA process (its ru_maxrss, {puma['ru_maxrss_mb']:.0f} MB, includes this"
            f" process's peak, inherited across fork); k vector {[f'{v:.5f}' for v in puma['k']]}"
        )
    print(
        f"optiporous: solver_s (inside conductivity) {rich['solver_s']:.2f} / {none['solver_s']:.2f} s;"
        f" phases {rich['phase_s']:.2f} / {none['phase_s']:.2f} s; extrapolation"
        f" {rich['extrapolation']!r}, coarse (2 dx) k {rich['k_conduction_coarse_W_mK'] or float('nan'):.5f};"
        f" amg tolerance {cfg.solver.tolerance:g}; peak RSS = ru_maxrss of this process"
        f" (geometry generation included)"
    )
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                {
                    "n": n,
                    "porosity": metrics["porosity"],
                    "geometry_s": geom_s,
                    "optiporous_richardson": rich,
                    "optiporous_none": none,
                    "optiporous_max_rss_mb": rss_opt,
                    "voxel_mismatch": mismatch,
                    "puma": puma,
                    "puma_check": check,
                },
                indent=1,
                default=float,
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

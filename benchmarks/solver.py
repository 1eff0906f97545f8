"""Benchmark of the heat solver (issue: SPH conduction + ray-traced radiation).

Foam: 1 mm periodic box, monodisperse 100 um pores expanded by 1.3, 75 % porosity, k_solid =
395.2 mW/m/K, k_gas = 26.2 mW/m/K, heat flow along z; the lattice has n particles per edge
(resolution 1 mm / n).  Each case runs in a fresh process (peak RSS = max RSS of that
process, geometry generation included; the geometry is not timed).

Cases:
* ``conduction``: phases, assembly and AMG-CG solve (tol 1e-9), no extrapolation
  (target at 10^6: assembly + solve <= 30 s, <= 6 GB);
* ``explicit``: the same operator stepped in time to the same relative residual as AMG-CG
  (1e-6 here: explicit stepping to 1e-9 takes hours), and the ratio of times (target >= 100);
* ``radiation``: rays on the exact pore surfaces (no mesh), 64 rays per element; the walls of
  the whole ``conductivity`` with and without radiation in the same run and their ratio
  (target at 10^6: <= 1.6), the traced rays, their wall time (overlapping the conduction
  solve) and the wait for them, the radiative CG; k_radiation for two ray seeds on the exact
  surfaces and on the boolean mesh at edge 2 dx (its build time too).  Both jobs are warmed
  up first (imports, numba caches);
* ``paper_job`` (size ignored): a paper-study job (1.5 mm, paper PSD, 75 %, 25 um) end to end
  with files, with and without radiation, three times alternating, on one pinned core with
  ``OMP_NUM_THREADS=1`` as a study worker runs it (target: ratio <= 1.3);
* ``paper_job_textured``: the same foam with textured pores (amplitude 0.1, correlation 0.5),
  the rays on the textured surfaces (no mesh); one pair (each job takes about a minute).

    python benchmarks/solver.py [--sizes 46 100 200] [--cases conduction explicit radiation]
    python benchmarks/solver.py --sizes 0 --cases paper_job paper_job_textured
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


def _geometry():
    from optiporous.config.job import job_config_from_dict
    from optiporous.job import build_geometry

    cfg = job_config_from_dict(
        {
            "geometry": {
                "box": [1e-3] * 3,
                "seed": 1,
                "packing": {"growth_rate": 0.05},
                "pores": {
                    "size_distribution": {"kind": "monodisperse", "diameter": 1e-4},
                    "porosity": 0.75,
                    "expansion": 1.3,
                },
            }
        }
    )
    geo = build_geometry(cfg)
    pores, m = geo.pores, geo.metrics
    return pores, m["porosity"]


def _solver(n: int, **kw):
    from optiporous.config.schema import RadiationConfig, SolverConfig

    rad = kw.pop("radiation", False)
    return SolverConfig(
        resolution=1e-3 / n,
        extrapolation="none",
        radiation=RadiationConfig(enabled=rad, rays_per_element=64),
        **kw,
    )


def _lattice(pores, n):
    import numpy as np

    from optiporous.geometry.implicit import PoreIndex

    t0 = time.perf_counter()
    solid = ~PoreIndex(pores).voxels(np.array([n, n, n]), 1e-3 / n)
    k = np.where(solid, 0.3952, 0.0262)
    return solid, np.ascontiguousarray(np.moveaxis(k, 2, 0)), time.perf_counter() - t0


def worker(case: str, n: int) -> dict:
    from optiporous.solver.conduction import assemble, solve

    pores, porosity = _geometry()
    row = {"case": case, "n": n, "n_particles": n**3, "porosity": porosity}
    solid, k, phase_s = _lattice(pores, n)
    dx = 1e-3 / n
    if case == "conduction":
        t0 = time.perf_counter()
        s = assemble(k, dx)
        r = solve(s, tol=1e-9)
        row.update(
            phase_s=phase_s,
            assembly_s=s.assembly_s,
            setup_s=r.setup_s,
            solve_s=r.solve_s,
            assembly_plus_solve_s=time.perf_counter() - t0,
            iterations=r.iterations,
            k_W_mK=r.k_eff,
            nnz=int(s.A.nnz if s.stencil is None else s.operator.nnz),
            heat_balance_error=r.heat_balance_error,
        )
    elif case == "explicit":
        s = assemble(k, dx)
        a = solve(s, tol=1e-6)
        b = solve(s, tol=1e-6, method="explicit", maxiter=10**8)
        t_amg = a.setup_s + a.solve_s
        row.update(
            amg_s=t_amg,
            amg_iterations=a.iterations,
            explicit_s=b.solve_s,
            explicit_steps=b.iterations,
            k_amg=a.k_eff,
            k_explicit=b.k_eff,
            k_rel_diff=abs(a.k_eff / b.k_eff - 1),
            speedup=b.solve_s / t_amg,
        )
    elif case == "radiation":
        row.update(_radiation_case(pores, n))
    row["max_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return row


def _radiation_case(pores, n: int) -> dict:
    """The conduction job against the radiation job on the exact surfaces (same run), and
    k_radiation on the boolean mesh at edge 2 dx for comparison (two ray seeds each)."""
    from optiporous.geometry.mesh import build_mesh
    from optiporous.geometry.sample import LatticeSample, RadiationSurface
    from optiporous.job import conductivity
    from optiporous.solver.job import solve_pores

    dx = 1e-3 / n
    # warm-up at 20^3 (imports, numba caches) for both jobs, so that neither pays the
    # process start-up that a study pays once
    conductivity(pores, _solver(20, radiation=True))
    t0 = time.perf_counter()
    res = conductivity(pores, _solver(n, radiation=True))
    wall_rad = time.perf_counter() - t0
    t0 = time.perf_counter()
    cond = conductivity(pores, _solver(n))["directions"]["z"]
    wall_cond = time.perf_counter() - t0
    d = res["directions"]["z"]
    k_rad = [res["k_radiation_W_mK"], conductivity(pores, _solver(n, radiation=True), seed=1)[
        "k_radiation_W_mK"
    ]]  # fmt: skip
    t0 = time.perf_counter()
    mesh = build_mesh(pores, edge_length=2 * dx, engine="boolean")
    mesh_s = time.perf_counter() - t0
    surface = RadiationSurface.from_mesh(mesh, pores.box)
    k_mesh = [
        solve_pores(LatticeSample(pores), _solver(n, radiation=True), surface=surface, seed=s)[
            "k_radiation_W_mK"
        ]
        for s in (0, 1)
    ]
    t_cond = cond["setup_s"] + cond["solve_s"]
    return dict(
        job_wall_conduction_s=wall_cond,
        job_wall_radiation_s=wall_rad,
        ratio_job=wall_rad / wall_cond,
        rays=d["radiation"]["n_rays"],
        elements=d["radiation"]["n_elements"],
        rays_per_s=d["radiation"]["rays_per_s"],
        rays_s=d["rays_s"],
        rays_wait_s=d["radiation"]["rays_wait_s"],
        radiative_solve_s=d["radiation"]["solve_s"],
        radiative_iterations=d["radiation"]["iterations"],
        conduction_solve_s=t_cond,
        k_conduction=res["k_conduction_W_mK"],
        k_radiation_exact_seeds=k_rad,
        k_radiation_mesh_seeds=k_mesh,
        boolean_mesh_s=mesh_s,
        heat_balance_error=res["heat_balance_error"],
    )


def paper_job(repeats: int = 3, texture: dict | None = None) -> None:
    """A paper-study job (``studies/paper_porosity.yaml`` at 75 %) end to end (geometry,
    phases, rays, both solves, files) with and without radiation, alternating, on one core
    as a study worker runs it (``OMP_NUM_THREADS=1``, pinned): the ratio of the walls
    (``texture``: the pores textured)."""
    import os
    import tempfile
    from pathlib import Path

    from convergence import FOAMS  # the paper-study foam (this folder)

    from optiporous.config.job import job_config_from_dict
    from optiporous.job import run_job

    def cfg(rad: bool, seed: int = 11):
        return job_config_from_dict(
            {
                "geometry": {
                    "box": ["1.5 mm"] * 3,
                    "seed": seed,
                    "pores": {**FOAMS["paper"], **({"texture": texture} if texture else {})},
                    "packing": {"equilibration_collisions": 50, "growth_rate": 0.05},
                },
                "solver": {
                    "direction": "z",
                    "resolution": "25 um",
                    "radiation": {"enabled": rad, "model": "paper", "rays_per_element": 64},
                },
            }
        )

    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    run_job(cfg(True, seed=3))  # warm-up: imports, numba caches
    walls: dict[bool, list[float]] = {False: [], True: []}
    for _ in range(repeats):
        for rad in (False, True):
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                r = run_job(cfg(rad), out=Path(tmp))
                walls[rad].append(time.perf_counter() - t0)
    ratios = [b / a for a, b in zip(walls[False], walls[True])]
    print(
        json.dumps(
            {
                "case": "paper_job_textured" if texture else "paper_job",
                "n_particles": r.values["n_particles"],
                "n_pores": r.values["n_pores"],
                "wall_conduction_s": walls[False],
                "wall_radiation_s": walls[True],
                "ratios": ratios,
                "median_ratio": sorted(ratios)[len(ratios) // 2],
                "rays_s": r.values["rays_s"],
                "k_radiation_W_mK": r.values["k_radiation_W_mK"],
                "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            }
        )
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[46, 100])
    ap.add_argument("--cases", nargs="+", default=["conduction", "explicit", "radiation"])
    ap.add_argument("--worker", nargs=2, metavar=("CASE", "N"), help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker and a.worker[0] == "paper_job":
        paper_job()
        return
    if a.worker and a.worker[0] == "paper_job_textured":
        paper_job(1, texture={"amplitude": 0.1, "correlation": 0.5})
        return
    if a.worker:
        print(json.dumps(worker(a.worker[0], int(a.worker[1]))))
        return
    print(f"# {time.strftime('%Y-%m-%d')} {platform.machine()} python {platform.python_version()}")
    subprocess.run(
        [sys.executable, __file__, "--worker", "conduction", "12"], check=True, capture_output=True
    )  # numba caches
    for case in a.cases:
        for n in a.sizes:
            if case == "explicit" and n > 60:
                continue  # explicit: 1e5 only
            env = {**os.environ, "OMP_NUM_THREADS": "1"} if case.startswith("paper_job") else None
            out = subprocess.run(
                [sys.executable, __file__, "--worker", case, str(n)],
                capture_output=True,
                text=True,
                env=env,
            )
            if out.returncode != 0:
                print(json.dumps({"case": case, "n": n, "error": out.stderr[-2000:]}))
                continue
            print(out.stdout.strip().splitlines()[-1], flush=True)


if __name__ == "__main__":
    main()

"""Benchmark of the geometry stage (issue: pore geometry).

Runs ``optiporous generate`` in a fresh process per case and reports the calibration
(packing + porosity) time, the mesh time, triangles, peak memory (max RSS) and the time of one
union-porosity evaluation to +-0.001.

Cases:
* ``mono``: N pores of 100 um, expansion 1.3, 75 % porosity, edge length 25 um (the issue's
  10,000-pore target: whole generate with mesh export <= 30 s and <= 3 GB);
* ``paper``: N pores of the paper's exponential PSD (by number, 20-400 um, mean 75 um),
  expansion 1.2, 60 % porosity, edge length = solver resolution 10 um (the 100,000-pore
  target: watertight mesh <= 5 min and <= 12 GB; porosity to +-0.001 in <= 10 s).

    python benchmarks/geometry.py [--sizes 1000 10000] [--cases mono paper] [--no-mesh]
                                  [--engine contour|boolean]
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CASES = {
    "mono": dict(
        psd={"kind": "monodisperse", "diameter": "100 um"},
        porosity=0.75,
        expansion=1.3,
        edge="25 um",
        phi_guess=0.415,
    ),
    "paper": dict(
        psd={
            "kind": "exponential",
            "mean_diameter": "75 um",
            "min_diameter": "20 um",
            "max_diameter": "400 um",
        },
        porosity=0.60,
        expansion=1.2,
        edge="10 um",
        phi_guess=0.40,
    ),
}


def box_for(case: dict, n: int) -> float:
    from optiporous.config import job_config_from_dict
    from optiporous.packing import psd_from_config

    cfg = job_config_from_dict(
        {
            "geometry": {
                "box": [1, 1, 1],
                "pores": {"size_distribution": case["psd"], "porosity": 0.5},
            }
        }
    )
    ev = psd_from_config(cfg.geometry.pores.size_distribution).mean_volume_number()
    return (n * ev / case["expansion"] ** 3 / case["phi_guess"]) ** (1 / 3)


def run(case_name: str, n: int, mesh: bool, engine: str = "contour") -> dict:
    import yaml

    c = CASES[case_name]
    # whole 10 um: the default solver lattice must fit the box (generate checks the job)
    L = round(box_for(c, n) / 1e-5) * 1e-5
    job = {
        "geometry": {
            "box": [L, L, L],
            "seed": 1,
            "pores": {
                "size_distribution": c["psd"],
                "porosity": c["porosity"],
                "expansion": c["expansion"],
            },
            "packing": {"equilibration_collisions": 50, "growth_rate": 0.05},
        },
        "mesh": {
            "export": "pores.stl" if mesh else None,
            "edge_length": c["edge"],
            "engine": engine,
        },
    }
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "job.yaml"
        cfg.write_text(yaml.safe_dump(job))
        t0 = time.perf_counter()
        code = (
            "import resource, sys; from optiporous.cli import main; rc = main(sys.argv[1:]);"
            "print('MAXRSS', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss);"
            "sys.exit(rc)"
        )
        out = subprocess.run(
            [
                sys.executable,
                "-c",
                code,
                "generate",
                str(cfg),
                "--out",
                str(Path(tmp) / "out"),
                "--quiet",
            ],
            capture_output=True,
            text=True,
        )
        wall = time.perf_counter() - t0
        if out.returncode != 0:
            raise SystemExit(out.stderr)
        rss = int([x for x in out.stdout.split("\n") if x.startswith("MAXRSS")][0].split()[1])
        m = json.loads((Path(tmp) / "out" / "metrics.json").read_text())
        # one porosity evaluation on the generated pores
        from optiporous.geometry.implicit import union_porosity
        from optiporous.geometry.pores_io import read_pores_file

        ps = read_pores_file(Path(tmp) / "out" / "pores.csv", [L, L, L])
        union_porosity(ps, target_error=1e-3, rng=0)  # compile
        t1 = time.perf_counter()
        p, err, npts = union_porosity(ps, target_error=1e-3, rng=1)
        t_por = time.perf_counter() - t1
    row = {
        "case": case_name,
        "n_pores": m["n_pores"],
        "porosity": m["porosity"],
        "wall_s": wall,
        "generate_s": m["generate_s"],
        "porosity_eval_s": t_por,
        "max_rss_mb": rss / 1024,
    }
    if "mesh" in m:
        row.update(
            engine=engine,
            mesh_s=m["mesh"]["mesh_s"],
            triangles=m["mesh"]["n_triangles"],
            mesh_porosity=m["mesh"]["porosity"],
        )
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000])
    ap.add_argument("--cases", nargs="+", default=["mono", "paper"])
    ap.add_argument("--no-mesh", action="store_true")
    ap.add_argument("--engine", choices=["contour", "boolean"], default="contour")
    a = ap.parse_args()
    print(f"# {time.strftime('%Y-%m-%d')} {platform.machine()} python {platform.python_version()}")
    run("mono", 100, True)  # compile / load the numba caches first
    for case in a.cases:
        for n in a.sizes:
            print(json.dumps(run(case, n, not a.no_mesh, a.engine)), flush=True)


if __name__ == "__main__":
    main()

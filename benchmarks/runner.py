"""Benchmark of the study runner (issue 5).

Cases (each in a fresh process; peak RSS = max RSS of that process and its children):

* ``overhead``: 100 jobs of a no-op job (``optiporous.study.worker.evaluate`` replaced), serial
  and on a 2-worker process pool (fork start method, so that the workers inherit the no-op):
  runner overhead per job = (wall - sum of the jobs' own times) / n, target <= 0.5 s; and the
  time per job of the rerun that finds every job stored.
* ``parallel``: an 8-job study of real small jobs (1 mm box, ~1,200 monodisperse 100 um pores,
  2 porosities x 2 expansions x 2 replicates, 10^6 particles at 10 um (``--resolution``), no
  radiation; ~7 s each; at 12.5 um, 512,000 particles, ~4 s) run by ``optiporous run`` (interpreter start included) serially, on a 2-worker process
  pool and on a 2-worker Dask LocalCluster; speedup = serial wall / parallel wall, target >= 1.7;
  the tables must hold the same k values. The CPU time of the run's process tree and of all
  other processes during the run (sampled from /proc) shows whether the machine was idle.
* ``plan``: ``optiporous plan`` (interpreter start included, output to a pipe) on 10,000-job
  design spaces: 2,500 points x 4 replicates (product of a geometry and a solver key), 10,000
  points of two geometry keys, 10,000 Latin-hypercube samples; target <= 2 s.

    python benchmarks/runner.py [--cases overhead parallel plan]
"""

from __future__ import annotations

import argparse
import io
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHEAP = """\
study: overhead
output: {out}
base:
  geometry:
    box: [0.3 mm, 0.3 mm, 0.3 mm]
    pores: {{size_distribution: {{kind: monodisperse, diameter: 100 um}}, porosity: 0.3}}
  solver: {{resolution: 30 um, radiation: {{enabled: false}}}}
design:
  product:
    geometry.pores.porosity: {{linspace: [0.3, 0.7, 5]}}
    geometry.pores.expansion: {{linspace: [1.0, 1.4, 5]}}
replicates: 4
seed: 1
"""

REAL = """\
study: parallel
output: {out}
base:
  geometry:
    box: [1 mm, 1 mm, 1 mm]
    pores:
      size_distribution: {{kind: monodisperse, diameter: 100 um}}
      porosity: 0.6
    packing: {{equilibration_collisions: 20, growth_rate: 0.05}}
  solver: {{resolution: {resolution}, radiation: {{enabled: false}}}}
design:
  product:
    geometry.pores.porosity: {{values: [0.55, 0.6]}}
    geometry.pores.expansion: {{values: [1.1, 1.2]}}
replicates: 2
seed: 11
"""

PLAN = {
    "2,500 points x 4 replicates (porosity x k_gas)": """\
    geometry.pores.porosity: {linspace: [0.3, 0.8, 100]}
    solver.k_gas: {linspace: [10 mW/m/K, 30 mW/m/K, 25]}
replicates: 4
""",
    "10,000 points x 1 (porosity x expansion)": """\
    geometry.pores.porosity: {linspace: [0.3, 0.8, 100]}
    geometry.pores.expansion: {linspace: [1.0, 1.5, 100]}
replicates: 1
""",
    "10,000 LHS samples x 1 (porosity, mean diameter)": None,
}
PLAN_BASE = """\
study: plan
output: {out}
base:
  geometry:
    box: [1 mm, 1 mm, 1 mm]
    pores:
      size_distribution: {{kind: exponential, mean_diameter: 75 um, min_diameter: 20 um,
                          max_diameter: 400 um}}
      porosity: 0.55
      expansion: 1.3
  solver: {{resolution: 25 um}}
seed: 7
design:
"""
LHS = """\
  sampler:
    kind: lhs
    n: 10000
    bounds:
      geometry.pores.porosity: [0.3, 0.8]
      geometry.pores.size_distribution.mean_diameter: [50 um, 100 um]
replicates: 1
"""


class _CpuByTree:
    """Samples /proc every 0.2 s: CPU seconds used by the process tree of ``root`` and by
    every other process (the machine is shared; other work distorts the ratios)."""

    def __init__(self):
        import threading

        self._tick = os.sysconf("SC_CLK_TCK")
        self._base = self._snapshot()
        self._last: dict[int, tuple[int, float]] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _snapshot(self) -> dict[int, tuple[int, float]]:
        out = {}
        for d in os.listdir("/proc"):
            if not d.isdigit():
                continue
            try:
                with open(f"/proc/{d}/stat") as f:
                    parts = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            out[int(d)] = (int(parts[1]), (int(parts[11]) + int(parts[12])) / self._tick)
        return out

    def _loop(self) -> None:
        while not self._stop.wait(0.2):
            self._merge(self._snapshot())

    def _merge(self, snap: dict[int, tuple[int, float]]) -> None:
        # keep the first parent seen: an orphan is re-parented to init when its parent exits
        for pid, (pp, cpu) in snap.items():
            self._last[pid] = (self._last.get(pid, (pp, 0.0))[0], cpu)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        self._merge(self._snapshot())

    def split(self, root: int) -> tuple[float, float]:
        """(CPU s of root and its descendants, CPU s of all other processes but this one)."""
        parent = {pid: pp for pid, (pp, _) in self._last.items()}
        mine = {os.getpid()}

        def in_tree(pid: int) -> bool:
            seen = set()
            while pid and pid not in seen:
                if pid == root:
                    return True
                seen.add(pid)
                pid = parent.get(pid, 0)
            return False

        tree = other = 0.0
        for pid, (_, cpu) in self._last.items():
            used = cpu - self._base.get(pid, (0, 0.0))[1]
            if pid in mine:
                continue
            if in_tree(pid):
                tree += used
            else:
                other += used
        return tree, other


def _rss_mb() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return max(own, kids) / 1024


# ---------------------------------------------------------------- workers
def _worker_overhead(kind: str) -> dict:
    from optiporous.study import runner, worker

    def noop(cfg, progress=None):
        return {"k_eff_W_mK": 0.03, "k_conduction_W_mK": 0.03, "porosity": 0.5, "job_s": 0.0}

    worker.evaluate = noop
    if kind == "process":
        os.environ["OPTIPOROUS_START_METHOD"] = "fork"
    tmp = Path(tempfile.mkdtemp())
    study = tmp / "s.yaml"
    study.write_text(CHEAP.format(out=tmp / "out"))
    t0 = time.perf_counter()
    rep = runner.run_study(study, executor=kind, workers=2, stream=io.StringIO())
    wall = time.perf_counter() - t0
    t1 = time.perf_counter()
    again = runner.run_study(study, executor=kind, workers=2, stream=io.StringIO())
    rerun = time.perf_counter() - t1
    shutil.rmtree(tmp)
    assert rep.done == 100 and again.cached == 100
    return {
        "n": rep.n_jobs,
        "wall_s": wall,
        "job_s": rep.job_s,
        "overhead_per_job_s": (wall - rep.job_s) / rep.n_jobs,
        "cached_per_job_s": rerun / again.n_jobs,
        "rss_mb": _rss_mb(),
    }


def _worker_parallel(kind: str, out: str, resolution: str = "10 um") -> dict:
    tmp = Path(out)
    study = tmp / f"{kind}.yaml"
    study.write_text(REAL.format(out=tmp / kind, resolution=resolution))
    t0 = time.perf_counter()
    with _CpuByTree() as cpu:
        p = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "optiporous",
                "run",
                str(study),
                "--executor",
                kind,
                "--workers",
                "2",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        _, err = p.communicate()
    wall = time.perf_counter() - t0
    own, foreign = cpu.split(p.pid)
    if p.returncode != 0:
        raise SystemExit(err[-3000:])
    import pandas as pd

    df = pd.read_csv(tmp / kind / "results.csv")
    return {
        "n": len(df),
        "wall_s": wall,
        "job_s": float(df["job_s"].sum()),
        "job_s_mean": float(df["job_s"].mean()),
        "rss_mb": _rss_mb(),
        "cpu_s": own,
        "foreign_cpu_s": foreign,
        "k": df["k_eff_W_mK"].tolist(),
        "ids": df["job_id"].tolist(),
    }


def _run_worker(case: str, *args: str) -> dict:
    p = subprocess.run(
        [sys.executable, __file__, "--worker", case, *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    if p.returncode != 0:
        raise SystemExit(f"{case} failed:\n{p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


# ---------------------------------------------------------------- cases
def case_overhead() -> None:
    print("\n## Runner overhead (100 no-op jobs, 2 workers where parallel)")
    print(
        "| executor | jobs | wall s | sum of jobs s | overhead per job s | rerun (all "
        "stored) per job s | max RSS MB |"
    )
    print("|---|---|---|---|---|---|---|")
    for kind in ("serial", "process"):
        r = _run_worker("overhead", kind)
        print(
            f"| {kind} | {r['n']} | {r['wall_s']:.2f} | {r['job_s']:.3f} | "
            f"{r['overhead_per_job_s']:.4f} | {r['cached_per_job_s']:.4f} | "
            f"{r['rss_mb']:.0f} |",
            flush=True,
        )
    print("target: overhead per job <= 0.5 s")


def _steal_s() -> float:
    """CPU seconds the hypervisor took from this virtual machine so far (/proc/stat)."""
    try:
        with open("/proc/stat") as f:
            parts = f.readline().split()
        return int(parts[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


def case_parallel() -> None:
    print(
        "\n## 8-job study of real small jobs, 2 workers vs serial (`optiporous run`, "
        "interpreter start included)"
    )
    print(
        "| executor | jobs | wall s | sum of jobs s | mean job s | speedup vs serial | "
        "max RSS MB | same k as serial | CPU s of the run | CPU s of other processes | "
        "steal s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    tmp = tempfile.mkdtemp()
    try:
        base = None
        for kind in ("serial", "process", "dask"):
            steal0 = _steal_s()
            r = _run_worker("parallel", kind, tmp, RESOLUTION[0])
            steal = _steal_s() - steal0
            if base is None:
                base = r
            same = r["ids"] == base["ids"] and all(
                abs(a - b) <= 1e-9 * abs(b) for a, b in zip(r["k"], base["k"])
            )
            print(
                f"| {kind} | {r['n']} | {r['wall_s']:.1f} | {r['job_s']:.1f} | "
                f"{r['job_s_mean']:.2f} | {base['wall_s'] / r['wall_s']:.2f} | "
                f"{r['rss_mb']:.0f} | {'yes' if same else 'NO'} | {r['cpu_s']:.1f} | "
                f"{r['foreign_cpu_s']:.1f} | {steal:.1f} |",
                flush=True,
            )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(
        "target: speedup >= 1.7 on 2 workers (process and dask); 'CPU s of other "
        "processes' > a few s means the machine was not idle, 'steal s' > a few s that the "
        "host took the CPUs (a virtual machine): then the ratio is unreliable"
    )


def case_plan() -> None:
    print("\n## `optiporous plan` on 10,000-job design spaces (interpreter start included)")
    print("| design | jobs | wall s | max RSS MB | CPU s of other processes |")
    print("|---|---|---|---|---|")
    tmp = Path(tempfile.mkdtemp())
    try:
        for name, design in PLAN.items():
            text = PLAN_BASE.format(out=tmp / "out") + (
                "  product:\n" + design if design is not None else LHS
            )
            study = tmp / "plan.yaml"
            study.write_text(text)
            best = None
            for _ in range(3):
                t0 = time.perf_counter()
                with _CpuByTree() as cpu:
                    p = subprocess.Popen(
                        [
                            "/usr/bin/time",
                            "-f",
                            "%M",
                            sys.executable,
                            "-m",
                            "optiporous",
                            "plan",
                            str(study),
                        ],
                        stdout=subprocess.PIPE,
                        stderr=subprocess.PIPE,
                        text=True,
                    )
                    out, err = p.communicate()
                wall = time.perf_counter() - t0
                if p.returncode != 0:
                    raise SystemExit(err[-3000:])
                rss = int(err.strip().splitlines()[-1]) / 1024
                n = int(out.strip().splitlines()[-1].split()[1])
                other = cpu.split(p.pid)[1]
                best = min(best or (wall, rss, n, other), (wall, rss, n, other))
            print(
                f"| {name} | {best[2]:,} | {best[0]:.2f} | {best[1]:.0f} | {best[3]:.1f} |",
                flush=True,
            )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print("target: <= 2 s (best of 3 runs)")


RESOLUTION = ["10 um"]  # of the parallel case (set from the command line)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--cases",
        nargs="+",
        default=["overhead", "parallel", "plan"],
        choices=("overhead", "parallel", "plan"),
    )
    ap.add_argument("--worker", nargs="+", help=argparse.SUPPRESS)
    ap.add_argument(
        "--resolution",
        default="10 um",
        help="lattice spacing of the parallel case's jobs (1 mm box): 10 um = 10^6 "
        "particles, ~7 s per job; 12.5 um = 512,000, ~4 s",
    )
    args = ap.parse_args()
    RESOLUTION[0] = args.resolution
    if args.worker:
        case, *rest = args.worker
        res = _worker_overhead(*rest) if case == "overhead" else _worker_parallel(*rest)
        print(json.dumps(res))
        return
    import numba
    import numpy

    print(
        f"# benchmarks/runner.py — {platform.node()}, {os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}, numpy {numpy.__version__}, numba {numba.__version__}, "
        f"{time.strftime('%Y-%m-%d %H:%M')}"
    )
    for case in args.cases:
        {"overhead": case_overhead, "parallel": case_parallel, "plan": case_plan}[case]()


if __name__ == "__main__":
    main()

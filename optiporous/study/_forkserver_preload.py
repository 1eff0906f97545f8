"""Imported once by the forkserver of a study's process pool (and by nothing else).

Runs *in the server process*, before any worker is forked from it: limits the numeric
libraries to one thread per worker (the pool is the parallelism), imports the pipeline and
runs one tiny job so that every numba kernel it uses is loaded (from numba's on-disk cache, or
compiled once here instead of once per worker). The tiny job uses no radiation, so no TBB or
OpenMP thread pool exists in the server when it forks. Failures are ignored: the workers then
load the kernels themselves. ``OPTIPOROUS_NO_WARMUP=1`` skips the warm-up.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

if not os.environ.get("OPTIPOROUS_NO_WARMUP"):
    try:
        from optiporous.study.worker import warm_up

        warm_up()
    except Exception:  # noqa: BLE001 - a failed warm-up only costs time later
        pass

"""What a run shows while it goes: one progress line per job, and the live results.csv."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, TextIO

from optiporous.study.display import format_value
from optiporous.study.jobs import Job, JobSet
from optiporous.study.tables import write_results

__all__ = ["LiveTable", "Progress"]


class Progress:
    """The per-job progress lines and counters."""

    def __init__(self, n: int, stream: TextIO):
        self.n, self.stream = n, stream
        self.i = self.done = self.cached = self.failed = 0
        self.t_compute: float | None = None
        self.computed = 0

    def start_compute(self) -> None:
        self.t_compute = time.perf_counter()

    def line(self, job: Job, jobs: JobSet, what: str, rec: dict[str, Any]) -> None:
        self.i += 1
        if what == "cached":
            self.cached += 1
            self.failed += rec.get("status") == "failed"
        else:
            self.computed += 1
            self.done += what == "ok"
            self.failed += what == "failed"
        rem = self.n - self.i
        if self.computed and self.t_compute is not None:
            rate = (time.perf_counter() - self.t_compute) / self.computed
            eta = f"ETA {rate * rem:.0f} s"
        else:
            eta = "ETA ?" if rem else "ETA 0 s"
        design = " ".join(f"{k}={format_value(k, v)}" for k, v in jobs.design(job).items())
        design = f"{design} replicate={job.replicate}".strip()
        if rec.get("status") == "failed":
            err = rec.get("error") or ""
            value = "error=" + (err if len(err) <= 160 else err[:157] + "...")
        else:
            k = rec.get("k_eff_W_mK")
            value = f"k_eff={1e3 * k:.2f} mW/m/K" if isinstance(k, (int, float)) else "k_eff=nan"
        print(
            f"[run] {self.i}/{self.n} {job.id} {what} {design} {value} "
            f"(done {self.done}, cached {self.cached}, failed {self.failed}, "
            f"remaining {rem}, {eta})",
            file=self.stream,
            flush=True,
        )


class LiveTable:
    """results.csv, rewritten after finished jobs (spaced when writing would dominate)."""

    def __init__(self, path: Path, keys: list[str], n: int):
        self.path, self.keys = path, keys
        self.rows: list[dict[str, Any] | None] = [None] * n
        self.t_last = -1e18
        self.cost = 0.0

    def set(self, index: int, row: dict[str, Any]) -> None:
        self.rows[index] = row

    def ordered(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r is not None]

    def write(self, *, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self.t_last < 4.0 * self.cost:
            return
        write_results(self.path, self.keys, self.ordered())
        self.t_last = time.perf_counter()
        self.cost = self.t_last - now

"""The ray tracing of each heat-flow direction, started ahead on background threads."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from optiporous.solver.rays.pool import BackgroundMap

__all__ = ["Traces"]

AXES = "xyz"


class Traces:
    """The ray tracing of each direction, started ahead on background threads.

    The rays need only the pore surfaces, so a direction's are traced while the phases are set
    and its conduction solve runs (a serial CG that keeps one core busy), and the next
    direction's while this one's radiative solve runs; the rays per surface element and the
    tracer's set-up are computed by a starter thread too.  With one usable core (the study
    runner's workers) everything runs in the calling thread when the rays are needed.
    """

    def __init__(self, surface, dx: float, box: np.ndarray, solver, seed: int):
        from optiporous.solver import radiation as rad
        from optiporous.solver.rays import pool

        self.rad, self.dx, self.box, self.solver, self.seed = rad, dx, box, solver, seed
        self.on = bool(solver.radiation.enabled and surface is not None and not surface.empty)
        self.helpers = 1 if pool.usable_threads() > 1 else 0
        self.starters: dict = {}
        self.rays: Any = None  # rays per triangle, set by the first trace
        self.area: Any = None
        self.surface = surface
        self.implicit = self.on and surface.kind == "implicit"
        if self.on and not self.implicit:
            from optiporous.solver.rays import shared_scene

            self.v, self.f = surface.vertices, surface.faces
            self.scene = shared_scene(self.v, self.f, box)  # built once, for every direction

    def describe(self) -> str:
        """What the rays are traced on, for the progress line."""
        if self.implicit:
            return f"{self.surface.n_ellipsoids:,} exact pore surfaces"
        return f"{len(self.f):,} triangles"

    def _begin(self, i: int):
        """Element rays (first call) and the started trace of direction ``i``."""
        if self.implicit:
            return self.rad.start_implicit_trace(
                self.surface,
                self.box,
                AXES.index(self.solver.direction[i]),
                self.dx,
                self.solver.radiation,
                self.seed,
            )
        if self.rays is None:
            self.rays, self.area = self.rad.element_rays(
                self.v, self.f, self.dx, self.solver.radiation.rays_per_element, self.seed
            )
        return self.rad.start_trace(
            self.v,
            self.f,
            self.box,
            AXES.index(self.solver.direction[i]),
            self.solver.radiation,
            self.seed,
            rays=self.rays,
            scene=self.scene,
        )

    def start(self, i: int) -> None:
        if self.on and i < len(self.solver.direction) and i not in self.starters:
            self.starters[i] = BackgroundMap(self._begin, [(i,)], self.helpers)

    def result(self, i: int):
        """The Exchange of direction ``i`` and the seconds the caller waited for it."""
        t0 = time.perf_counter()
        ex = self.starters.pop(i).result()[0].result()
        return ex, time.perf_counter() - t0

    def cancel(self) -> None:
        for starter in self.starters.values():
            starter.cancel()
            try:
                pending = starter.result()[0]
            except BaseException:  # dropped before it began, or failed
                continue
            pending.cancel()  # the trace it had already started

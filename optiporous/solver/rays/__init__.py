"""Monte-Carlo radiative exchange factors of a pore surface by ray tracing.

* :mod:`.implicit`: the mesh-free tracer on the exact surface of a union of ellipsoids
  (:func:`~.implicit.start_implicit_exchange`, :class:`~.implicit.CellExchange`), and
  :mod:`._implicit` its numba kernels;
* :mod:`.tracer`: the public, validated tracer of a triangle mesh (:func:`exchange_factors`,
  :func:`start_exchange_factors`, :class:`Exchange`); its Notes describe the method;
* :mod:`.checks`: the checks of its arguments;
* :mod:`.scene`: the Embree scene and the tracing of one range of rays in waves;
* :mod:`.pool`: the thread pool, the usable threads and the fixed ray ranges;
* :mod:`._kernels`: the numba kernels (no validation).
"""

from __future__ import annotations

from optiporous.solver.rays.pool import usable_threads
from optiporous.solver.rays.tracer import (
    NUDGE,
    Exchange,
    PendingExchange,
    exchange_factors,
    shared_scene,
    start_exchange_factors,
)

__all__ = [
    "NUDGE",
    "Exchange",
    "PendingExchange",
    "exchange_factors",
    "shared_scene",
    "start_exchange_factors",
    "usable_threads",
]

"""The particle lattice's rule, stated once: a cubic lattice of whole spacings filling the box.

The SPH operator is isotropic only on a cubic lattice, so every box edge must be a whole
number of ``solver.resolution`` steps (to :data:`COMMENSURATE_RTOL`) and the resolution must
be smaller than every edge.  The job spec (:mod:`optiporous.config.job`), the image spec and
the solver's :func:`optiporous.solver.lattice.lattice_shape` all apply :func:`lattice_rule`.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["COMMENSURATE_RTOL", "lattice_rule", "whole_steps"]

#: Relative tolerance for a length being a whole number of steps.
COMMENSURATE_RTOL = 1e-6


def whole_steps(length: float, step: float) -> int | None:
    """``round(length / step)`` where that is at least 1 and ``length`` is that many steps to
    :data:`COMMENSURATE_RTOL`, else None."""
    n = round(length / step)
    return int(n) if n >= 1 and abs(n * step - length) <= COMMENSURATE_RTOL * length else None


def lattice_rule(box: Sequence[float], resolution: float) -> str | None:
    """None where a cubic lattice of spacing ``resolution`` (m) fills ``box`` (m) with whole
    spacings; otherwise the rule that is broken, with the value and the next step."""
    if not resolution < min(box):
        return f"must be < min(geometry.box) = {min(box):g} m (choose at most min(box)/10)"
    for axis, edge in zip("xyz", box):
        if whole_steps(edge, resolution) is None:
            n = max(round(edge / resolution), 1)
            return (
                f"must divide every box edge into whole spacings (a cubic lattice), but "
                f"box {axis} = {edge:g} m is {edge / resolution:.4g} spacings; use e.g. "
                f"{edge / n:g} m"
            )
    return None

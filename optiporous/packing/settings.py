"""The settings of a packing run, and the checked inputs it starts from (box, diameters)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from optiporous.config.job import check_packing
from optiporous.config.schema import PackingConfig
from optiporous.errors import OptiporousError
from optiporous.machine import check_fits

__all__ = [
    "DEFAULT_KAPPA",
    "DEFAULT_SKIN",
    "BYTES_PER_SPHERE",
    "PHI_EQUILIBRATION",
    "PackingSettings",
    "check_box",
    "initial_diameters",
    "number_of_spheres",
]

#: Default thin shell of the bounding spheres (fraction of the radius) in dense packings.
DEFAULT_SKIN = 0.15
#: Low-density shell factor (fraction of the mean gap).
DEFAULT_KAPPA = 1.0
#: Packing fraction of the equilibration stage (at most half the target).
PHI_EQUILIBRATION = 0.3
#: Memory of a packing per sphere (bytes): 100,000 spheres of the exponential PSD hold 522 MB
#: at their peak, ~170 MB of it the interpreter and the compiled kernels (benchmarks/README.md).
BYTES_PER_SPHERE = 4000


def number_of_spheres(box: np.ndarray, mean_volume: float, packing_fraction: float) -> int:
    """Number of spheres whose expected total volume fills ``packing_fraction`` of the box.

    ``N = round(phi * V_box / E[v])`` with ``E[v]`` the number-mean sphere volume.
    """
    return max(2, int(round(packing_fraction * float(np.prod(box)) / mean_volume)))


@dataclass(frozen=True)
class PackingSettings(PackingConfig):
    """Settings of a packing run: :class:`~optiporous.config.schema.PackingConfig`'s (defaults
    there, rules in :data:`optiporous.config.job.PACKING`, checked on construction) and the
    engine's tuning.

    Attributes
    ----------
    equilibration_collisions : int
        Elastic collisions per sphere before compression (paper: 50).
    growth_rate : float
        Dimensionless LS growth rate (see the module docstring); smaller is slower and leaves
        a packing nearer equilibrium (lower pressure, fewer near-contacts). Default 0.05: the
        reference EDMD code's workload (141 collisions per sphere for equal spheres to 0.60),
        3x fewer collisions than 0.01, and the paper foam's k is the same from 0.003 to 0.1
        within the replicate spread (``benchmarks/README.md``, "Compression rate").
    n_spheres : int or None
        Number of spheres; ``None``: ``round(phi V / E[v])`` from the PSD's mean volume. When
        given, the drawn diameters are rescaled to fill ``phi`` (their shape is kept).
    z_max, max_collisions_per_sphere : float, int
        Jamming criteria: reduced pressure and collision budget of the compression.
    skin, kappa : float
        Bounding-sphere shell (tuning; results do not depend on them beyond round-off).
    phi_equilibration : float or None
        Packing fraction of the equilibration stage; ``None``: ``min(PHI_EQUILIBRATION,
        target / 2)``.
    """

    z_max: float = 1.0e4
    max_collisions_per_sphere: int = 20000
    skin: float = DEFAULT_SKIN
    kappa: float = DEFAULT_KAPPA
    phi_equilibration: float | None = None

    def __post_init__(self) -> None:
        check_packing({f.name: getattr(self, f.name) for f in dataclasses.fields(PackingConfig)})

    @classmethod
    def from_config(cls, config: PackingConfig, **tuning: Any) -> PackingSettings:
        """The settings of a job's ``geometry.packing``, with ``tuning`` (fields of this class)
        replacing any of them."""
        values = {f.name: getattr(config, f.name) for f in dataclasses.fields(PackingConfig)}
        return cls(**{**values, **tuning})


def check_box(box: Any) -> np.ndarray:
    box = np.asarray(box, dtype=float)
    if box.shape != (3,) or not np.all(np.isfinite(box)) or np.any(box <= 0):
        raise OptiporousError(f"box must be three positive lengths, but got {box.tolist()}")
    return box


def initial_diameters(
    psd: Any,
    diameters: np.ndarray | None,
    box: np.ndarray,
    phi: float,
    n_spheres: int | None,
    rng: np.random.Generator,
) -> np.ndarray:
    """The relative sphere diameters, shape (N,): ``diameters``, or N drawn from ``psd``."""
    if diameters is None:
        if psd is None:
            raise OptiporousError("pack() needs a size distribution (psd) or diameters")
        n = (
            n_spheres
            if n_spheres is not None
            else number_of_spheres(box, float(psd.mean_volume_number()), phi)
        )
        check_fits(
            "geometry.box with this size distribution",
            int(n),
            "spheres",
            BYTES_PER_SPHERE,
            "choose a smaller geometry.box or larger pores",
        )
        d = np.asarray(psd.sample(int(n), rng), dtype=float)
    else:
        d = np.asarray(diameters, dtype=float).ravel()
    n = d.shape[0]
    if n < 2:
        raise OptiporousError(f"a packing needs at least 2 spheres, but got {n}")
    if not np.all(np.isfinite(d)) or np.any(d <= 0):
        raise OptiporousError("sphere diameters must be positive and finite")
    return d

"""PoreSet: the pores of a model geometry (centres, semi-axes, rotations, texture)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from optiporous.errors import OptiporousError


@dataclass(frozen=True)
class PoreSet:
    """Ellipsoidal (optionally textured) pores in a periodic cell, seen through a sample box.

    Attributes
    ----------
    cell : ndarray, shape (3,)
        Edge lengths of the periodic cell in m (the packing box times ``scale``).
    box : ndarray, shape (3,)
        The sample ``[0, box)`` in m, ``box <= cell`` (cropped from the scaled cell).
    centres : ndarray, shape (N, 3)
        Pore centres in m, in ``[0, cell)``.
    semi_axes : ndarray, shape (N, 3)
        Semi-axes in m along the pore's local x, y, z axes (local x is the long axis).
    rotations : ndarray, shape (N, 3, 3)
        Local-to-global rotation matrices: column k is local axis k in the global frame, so a
        global offset ``d`` has local coordinates ``R.T @ d``.
    texture_amplitude : float
        A of ``r(u) = r_0(u) (1 + A n(u))`` (0 = smooth); see :mod:`optiporous.texture`.
    texture_correlation : float
        Correlation length of n on the unit sphere.
    texture_seed : int
        Seed of the texture's wave vectors.
    texture_shift : ndarray, shape (N, 3)
        Per-pore shift of the texture field.
    phase : str
        ``"void"`` (pores are gas: foam) or ``"solid"`` (pores are solid: packed bed).
    """

    cell: np.ndarray
    box: np.ndarray
    centres: np.ndarray
    semi_axes: np.ndarray
    rotations: np.ndarray
    texture_amplitude: float = 0.0
    texture_correlation: float = 0.3
    texture_seed: int = 0
    texture_shift: np.ndarray | None = None
    phase: str = "void"
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        n = self.centres.shape[0]
        if self.centres.shape != (n, 3) or self.semi_axes.shape != (n, 3):
            raise OptiporousError("PoreSet: centres and semi_axes must have shape (N, 3)")
        if self.rotations.shape != (n, 3, 3):
            raise OptiporousError("PoreSet: rotations must have shape (N, 3, 3)")
        if np.any(self.semi_axes <= 0) or not np.all(np.isfinite(self.semi_axes)):
            raise OptiporousError("PoreSet: semi-axes must be positive and finite")
        if np.any(self.box > self.cell * (1 + 1e-12)):
            raise OptiporousError("PoreSet: the sample box must fit in the periodic cell")
        if not 0.0 <= self.texture_amplitude < 1.0 / 3.0:
            raise OptiporousError(
                "texture.amplitude must satisfy 0 <= amplitude < 1/3 (the field n is clipped "
                f"to +-3, so the radius stays positive), but got {self.texture_amplitude}"
            )
        if self.phase not in ("void", "solid"):
            raise OptiporousError(f"PoreSet: phase must be 'void' or 'solid', got {self.phase!r}")
        if self.texture_shift is None:
            object.__setattr__(self, "texture_shift", np.zeros((n, 3)))

    @property
    def n(self) -> int:
        return int(self.centres.shape[0])

    @property
    def volumes(self) -> np.ndarray:
        """Volumes of the smooth ellipsoids, 4/3 pi a b c (m^3)."""
        return 4.0 / 3.0 * np.pi * np.prod(self.semi_axes, axis=1)

    @property
    def bounding_radii(self) -> np.ndarray:
        """Radius of a sphere around each centre that contains the (textured) pore."""
        return self.semi_axes.max(axis=1) * (1.0 + 3.0 * self.texture_amplitude)

    def equivalent_diameters(self) -> np.ndarray:
        """Diameter of the sphere of equal (smooth) volume, 2 (a b c)^(1/3)."""
        return 2.0 * np.cbrt(np.prod(self.semi_axes, axis=1))

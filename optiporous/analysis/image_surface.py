"""The pore surface of a binary image, for the radiation's rays.

Which surface, and why
----------------------
The rays of :mod:`optiporous.solver.radiation` leave a surface element diffusely (cosine law
about its normal) and land on the first surface they hit, so they need the surface's area
*and* its orientations. The faces of the voxels give neither: their area overestimates a
sphere's by 1/2 on average (the mean |n_x| + |n_y| + |n_z| of a random direction is 3/2), and
they only face six directions, so an area correction would fix the total but still send the
rays out of a staircase. The surface used here is the **contour of the smoothed image**: the
solid indicator (1 solid, 0 pore, at the voxel centres) is smoothed by a Gaussian of
``SIGMA = 1/2`` voxel and contoured at 1/2 by Lewiner et al.'s marching cubes (scikit-image;
Lewiner, Lopes, Vieira & Tavares, J. Graphics Tools 8, 2003). A planar interface stays where
the voxels put it (the smoothed step is 1/2 there), the staircase is gone at sub-voxel
accuracy but for ~4 % of extra area (the contour of a spherical pore of 6 to 25 voxels
radius has 2.6-4.4 % more area than the sphere of the voxels' volume). A wider Gaussian
removes that too but rounds the thin ridges where pores meet and so widens the windows
between them: on a scan of overlapping 150 um spheres at 5 um voxels (15 per radius) k_rad
came out 11 % above the same pores' exact surface with 1 voxel, 5 % with 1/2, and at 2.5 um
voxels 5 % and 3 %: the error is of first order in the voxel size and comes from the
ridges, so an image needs its pores well resolved (``tests/analysis/test_image_surface.py``:
within 5 % at 20 voxels per pore radius).

The field is padded by one voxel of edge values on every side, so the contour reaches the
faces of the image; vertices beyond a face are put on it. The faces of the box are not
surfaces (they are cut by the sample's boundary: the rays meet the mirrored side faces and
the plates there), so no triangle closes the surface on them. The faces are wound with their
normals into the pores, as :class:`~optiporous.geometry.sample.RadiationSurface` requires.

The Gaussian's weights are computed with :func:`optiporous.fixedmath.exp`, not numpy's exp
(whose SIMD loop depends on the CPU), so the surface has the same bits on every machine.
"""

from __future__ import annotations

import numpy as np

from optiporous import fixedmath as fm
from optiporous.geometry.sample import RadiationSurface

__all__ = ["SIGMA", "image_pore_surface"]

#: Standard deviation of the smoothing, in voxels.
SIGMA = 0.5


def _gaussian_weights(sigma: float) -> np.ndarray:
    """Normalised 1-D Gaussian weights on ``[-4 sigma, 4 sigma]`` (as scipy.ndimage's
    default truncation), computed with the fixed exponential."""
    r = int(4.0 * sigma + 0.5)
    x = np.arange(-r, r + 1, dtype=np.float64)
    w = fm.exp(-0.5 * x * x / (sigma * sigma))
    return w / w.sum()


def smoothed_solid(pore: np.ndarray, sigma: float = SIGMA) -> np.ndarray:
    """The solid indicator of ``pore`` (bool, axes x, y, z) smoothed by a separable Gaussian
    of ``sigma`` voxels (the image continued by reflection at its faces)."""
    from scipy import ndimage

    s = (~np.asarray(pore, dtype=bool)).astype(np.float64)
    w = _gaussian_weights(float(sigma))
    for axis in range(3):
        s = ndimage.correlate1d(s, w, axis=axis, mode="reflect")
    return s


def image_pore_surface(
    pore: np.ndarray, voxel_size: float, sigma: float = SIGMA
) -> RadiationSurface:
    """The pore surface of a binary image (see the module docstring).

    Parameters
    ----------
    pore : ndarray (nx, ny, nz) of bool
        True where the voxel is pore (gas), on the axes x, y, z; voxel ``i`` spans
        ``[i, i + 1) voxel_size``.
    voxel_size : float
        Edge of a voxel (m).
    sigma : float
        Smoothing in voxels.

    Returns
    -------
    RadiationSurface
        Triangles in m in the box ``[0, n voxel_size]``, normals into the pores; empty where
        the image has one phase only.
    """
    from skimage.measure import marching_cubes

    pore = np.asarray(pore, dtype=bool)
    n = np.asarray(pore.shape, dtype=np.float64)
    if pore.all() or not pore.any():
        return RadiationSurface(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
    s = np.pad(smoothed_solid(pore, sigma), 1, mode="edge")
    # 'ascent' winds the faces with their normals towards lower values: out of the solid
    v, f, _, _ = marching_cubes(s, level=0.5, gradient_direction="ascent", allow_degenerate=False)
    # node (i + 1) of the padded field is the centre of voxel i, at (i + 1/2) voxel_size
    x = (v.astype(np.float64) - 0.5) * float(voxel_size)
    np.clip(x, 0.0, n * float(voxel_size), out=x)
    a = x[f[:, 1]] - x[f[:, 0]]
    b = x[f[:, 2]] - x[f[:, 0]]
    keep = np.linalg.norm(np.cross(a, b), axis=1) > 0.0  # triangles squashed onto a face
    return RadiationSurface(x, np.ascontiguousarray(f[keep], dtype=np.int64))

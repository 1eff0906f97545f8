"""Turn a packing into pores: expansion, asphericity, orientation, texture, scale, phase.

Definitions (Buchele et al., §2)
-----------------------------------------------
* The size distribution describes the **final** pores (equivalent-sphere diameters after
  expansion; asphericity preserves volume). The packing therefore holds spheres of diameter
  ``d / e``, which the expansion ``e >= 1`` grows back to ``d``: overlapping, open cells.
* Asphericity ``s >= 1``: semi-axes ``(r s, r / s, r)`` along the local x (long), y, z axes;
  the volume ``4/3 pi r^3`` is preserved.
* Orientation ``{polar: theta, azimuth: phi}``: every long axis points along
  ``cos(theta) h + sin(theta) (cos(phi) e1 + sin(phi) e2)``, with ``h`` the heat-flow axis
  (``solver.direction``; its first axis for a tensor run) and ``(e1, e2, h)`` right-handed and
  cyclic (h = z: e1 = x, e2 = y; h = x: e1 = y, e2 = z; h = y: e1 = z, e2 = x). The roll of the
  two short axes about the long one is uniform random per pore (no preferred direction
  besides the long axis). ``random``: uniformly random rotations (Haar measure).
* Texture: ``r(u) = r_0(u) (1 + A n(u))`` (:mod:`optiporous.geometry._texture`), a random
  shift of the field per pore.
* Scale ``f``: the periodic cell and every pore are scaled by f about the origin and the sample
  ``[0, box)`` is cropped from it: pores f times larger at unchanged porosity (in expectation).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from optiporous import fixedmath as fm
from optiporous.geometry.pores import PoreSet

_FRAMES = {"x": (1, 2, 0), "y": (2, 0, 1), "z": (0, 1, 2)}  # (e1, e2, h) axis indices


def _axis_rotations(n, polar, azimuth, heat_axis, rng):
    e1, e2, h = (np.eye(3)[k] for k in _FRAMES[heat_axis])
    cp, sp, ca, sa = (
        fm.cos_scalar(polar),
        fm.sin_scalar(polar),
        fm.cos_scalar(azimuth),
        fm.sin_scalar(azimuth),
    )
    d = cp * h + sp * (ca * e1 + sa * e2)
    d /= np.linalg.norm(d)
    p = np.cross(d, e1 if abs(np.dot(d, e1)) < 0.9 else e2)
    p /= np.linalg.norm(p)
    q = np.cross(d, p)
    psi = rng.uniform(0.0, 2.0 * np.pi, n)
    y = fm.cos(psi)[:, None] * p + fm.sin(psi)[:, None] * q
    z = np.cross(d[None, :], y)
    R = np.empty((n, 3, 3))
    R[:, :, 0] = d
    R[:, :, 1] = y
    R[:, :, 2] = z
    return R


def make_poreset(
    centres,
    radii,
    box,
    *,
    expansion=1.0,
    asphericity=1.0,
    orientation="random",
    heat_axis="z",
    texture=None,
    scale=1.0,
    phase="void",
    seed=0,
) -> PoreSet:
    """Pores from sphere centres and radii (a packing) and the modifications above.

    Parameters
    ----------
    centres : ndarray (N, 3), radii : ndarray (N,), box : ndarray (3,)
        The packing (m), periodic in ``box``.
    expansion, asphericity : float
        ``e >= 1`` multiplies the radii; ``s >= 1`` gives semi-axes ``(r s, r / s, r)``.
    orientation : "random" or object with ``polar`` and ``azimuth`` (rad)
    heat_axis : {"x", "y", "z"}
    texture : object with ``amplitude`` and ``correlation``, or None
    scale : float
        Scale factor of the periodic geometry; the sample box stays ``box``.
    phase : {"void", "solid"}
    seed : int
        Seed of the rotations and texture shifts.
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x90E5]))
    centres = np.asarray(centres, float)
    r = np.asarray(radii, float) * float(expansion)
    n = r.shape[0]
    s = float(asphericity)
    semi = np.column_stack([r * s, r / s, r])
    if isinstance(orientation, str):
        # Haar: a normalised 4-D normal quaternion (as Rotation.random, with fixedmath draws)
        R = (
            Rotation.from_quat(fm.standard_normal(rng, (n, 4))).as_matrix()
            if n
            else np.zeros((0, 3, 3))
        )
        if n == 1:
            R = R.reshape(1, 3, 3)
    else:
        R = _axis_rotations(n, float(orientation.polar), float(orientation.azimuth), heat_axis, rng)
    f = float(scale)
    amp = 0.0 if texture is None else float(texture.amplitude)
    corr = 0.3 if texture is None else float(texture.correlation)
    shift = rng.uniform(-10.0, 10.0, (n, 3))
    box = np.asarray(box, float)
    return PoreSet(
        cell=box * f,
        box=box.copy(),
        centres=np.mod(centres * f, box * f),
        semi_axes=semi * f,
        rotations=R,
        texture_amplitude=amp,
        texture_correlation=corr,
        texture_seed=int(seed),
        texture_shift=shift,
        phase=phase,
        meta={"expansion": float(expansion), "asphericity": s, "scale": f},
    )

"""Turn a packing into pores: expansion, shape, orientation, texture, scale, phase.

Definitions (Buchele et al., §2)
-----------------------------------------------
* The size distribution describes the **final** pores (equivalent-sphere diameters after
  expansion; asphericity preserves volume). The packing therefore holds spheres of diameter
  ``d / e``, which the expansion ``e >= 1`` grows back to ``d``: overlapping, open cells.
* Shape ``{elongation: E, flattening: F}``: semi-axes ``a >= b >= c`` with ``a / b = E``,
  ``b / c = F`` and ``a b c = r^3`` (the volume kept), along the local x (long, a), y (short,
  c) and z (middle, b) axes: prolate (F = 1), oblate (E = 1) or triaxial. Asphericity
  ``s >= 1`` is the shape ``E = F = s``: semi-axes ``(r s, r / s, r)``.
* Orientation ``{polar: theta, azimuth: phi, roll: psi}``: every long axis points along
  ``d = cos(theta) h + sin(theta) (cos(phi) e1 + sin(phi) e2)``, with ``h`` the heat-flow
  axis (``solver.direction``; its first axis for a tensor run) and ``(e1, e2, h)``
  right-handed and cyclic (h = z: e1 = x, e2 = y; h = x: e1 = y, e2 = z; h = y: e1 = z,
  e2 = x). The short axis is ``cos(psi) e_theta + sin(psi) e_phi`` with ``e_theta = dd/dtheta
  = -sin(theta) h + cos(theta) (cos(phi) e1 + sin(phi) e2)`` and ``e_phi = -sin(phi) e1 +
  cos(phi) e2``: roll 0 puts it in the plane of ``d`` and ``h`` (polar 90 deg, roll 0: the
  short axis along the heat flow, the pores flat across it); at polar 0 (``d = h``) that plane
  is the one at the azimuth, so roll and azimuth add there. Without ``roll`` it is uniformly
  random per pore about the long one. ``concentration`` kappa spreads the long axes about
  ``d`` by a von Mises-Fisher distribution (density ∝ exp(kappa d.x), kappa = 0: uniformly
  random long axes), ``short_concentration`` the short axes about their mean, each then
  projected normal to its pore's long axis (Fisher, Lewis & Embleton, *Statistical analysis
  of spherical data*, 1987, §4.4; axial symmetry of an ellipsoid makes ±d equal). With
  ``roll`` and no ``short_concentration`` each short axis is the mean one projected normal to
  its long axis, so ``concentration: 0`` alone still prefers the roll's direction; an
  isotropic structure needs ``short_concentration: 0`` too (or ``random``). ``random``: uniformly random rotations
  (Haar measure).
* Texture: ``r(u) = r_0(u) (1 + A n(u))`` (:mod:`optiporous.texture`), a random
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


def semi_axes(r: np.ndarray, elongation: float, flattening: float) -> np.ndarray:
    """Semi-axes along the local x (long, a), y (short, c) and z (middle, b) axes of pores of
    equivalent radius ``r``: ``b = r (F / E)^(1/3)``, ``a = E b``, ``c = b / F``, so
    ``a b c = r^3`` (asphericity s: E = F = s gives ``(r s, r / s, r)``)."""
    b = r * fm.cbrt_scalar(float(flattening) / float(elongation))
    return np.column_stack([b * float(elongation), b / float(flattening), b])


def von_mises_fisher(mu: np.ndarray, kappa: float, n: int, rng) -> np.ndarray:
    """``n`` unit vectors from the von Mises-Fisher distribution on the sphere about ``mu``,
    density ``kappa / (4 pi sinh kappa) exp(kappa mu.x)``, by the inverse CDF of
    ``w = mu.x`` (Wood 1994): ``w = 1 + log(u + (1 - u) exp(-2 kappa)) / kappa``, so that
    ``E[w] = coth(kappa) - 1 / kappa``; kappa = 0 is uniform. Monotone in ``u`` for every
    kappa, so the same draws at every kappa give common random numbers."""
    u = 1.0 - rng.uniform(0.0, 1.0, n)  # (0, 1]
    v = rng.uniform(0.0, 2.0 * np.pi, n)
    if kappa < 1e-8:
        w = 2.0 * u - 1.0
    else:
        # log(u + (1 - u) e^(-2 kappa)) as log1p((1 - u) expm1(-2 kappa)): no cancellation
        # at small kappa
        w = 1.0 + fm.log1p((1.0 - u) * fm.expm1_scalar(-2.0 * kappa)) / kappa
    w = np.clip(w, -1.0, 1.0)
    t1 = _perpendicular(mu[None, :])[0]
    t2 = np.cross(mu, t1)
    s = np.sqrt(1.0 - w * w)
    return (
        w[:, None] * mu[None, :]
        + (s * fm.cos(v))[:, None] * t1[None, :]
        + (s * fm.sin(v))[:, None] * t2[None, :]
    )


def _perpendicular(d: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to each unit row of ``d`` (n, 3)."""
    ref = np.where(np.abs(d[:, :1]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0, 1.0, 0]]))
    p = np.cross(d, ref)
    return p / np.sqrt((p * p).sum(axis=1))[:, None]


def _normal_part(c: np.ndarray, d: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Unit vectors of ``c - (c.d) d`` for rows ``c``, ``d`` (n, 3); where ``c`` lies along
    ``d`` (measure zero), of ``fallback`` instead, else any normal."""
    y = c - (c * d).sum(axis=1)[:, None] * d
    norm = np.sqrt((y * y).sum(axis=1))
    bad = norm < 1e-9
    if bad.any():
        f = np.broadcast_to(fallback, d.shape)[bad]
        yb = f - (f * d[bad]).sum(axis=1)[:, None] * d[bad]
        nb = np.sqrt((yb * yb).sum(axis=1))
        yb[nb < 1e-9] = _perpendicular(d[bad][nb < 1e-9])
        nb[nb < 1e-9] = 1.0
        y[bad], norm[bad] = yb / nb[:, None], 1.0
    return y / norm[:, None]


def _frame_axes(orientation, heat_axis: str):
    """The mean long axis ``d`` and the directions ``e_theta``, ``e_phi`` of growing polar and
    azimuth at it (a right-handed frame ``(d, e_theta, e_phi)``)."""
    e1, e2, h = (np.eye(3)[k] for k in _FRAMES[heat_axis])
    cp, sp = fm.cos_scalar(orientation.polar), fm.sin_scalar(orientation.polar)
    ca, sa = fm.cos_scalar(orientation.azimuth), fm.sin_scalar(orientation.azimuth)
    d = cp * h + sp * (ca * e1 + sa * e2)
    e_theta = -sp * h + cp * (ca * e1 + sa * e2)
    e_phi = -sa * e1 + ca * e2
    return d, e_theta, e_phi, e1, e2


def _axis_rotations(n, orientation, heat_axis, rng, spread_rng):
    """Rotations of pores in the frame of ``orientation`` (polar, azimuth, roll and the
    concentrations); the roll angles are drawn from ``rng`` in every case (the texture shifts
    drawn after them do not depend on the frame), the spread from ``spread_rng``."""
    d, e_theta, e_phi, e1, e2 = _frame_axes(orientation, heat_axis)
    roll = getattr(orientation, "roll", None)
    kappa = getattr(orientation, "concentration", None)
    kappa_s = getattr(orientation, "short_concentration", None)
    psi = rng.uniform(0.0, 2.0 * np.pi, n)
    if roll is None and kappa is None:  # one long axis, random roll (as before roll existed)
        d = d / np.linalg.norm(d)
        p = np.cross(d, e1 if abs(np.dot(d, e1)) < 0.9 else e2)
        p /= np.linalg.norm(p)
        q = np.cross(d, p)
        y = fm.cos(psi)[:, None] * p + fm.sin(psi)[:, None] * q
        D = np.broadcast_to(d, (n, 3))
    else:
        D = np.tile(d, (n, 1)) if kappa is None else von_mises_fisher(d, kappa, n, spread_rng)
        if roll is None:
            # the reference of the random roll from the frame (e_theta normal to each long
            # axis), so the same draws at any kappa move every pore continuously
            p = _normal_part(np.broadcast_to(e_theta, (n, 3)), D, e_phi)
            y = fm.cos(psi)[:, None] * p + fm.sin(psi)[:, None] * np.cross(D, p)
        else:
            cm = fm.cos_scalar(roll) * e_theta + fm.sin_scalar(roll) * e_phi
            C = (
                np.tile(cm, (n, 1))
                if kappa_s is None
                else von_mises_fisher(cm, kappa_s, n, spread_rng)
            )
            y = _normal_part(C, D, e_phi)  # the short axis: C projected normal to D
    R = np.empty((n, 3, 3))
    R[:, :, 0] = D
    R[:, :, 1] = y
    R[:, :, 2] = np.cross(D, y)
    return R


def make_poreset(
    centres,
    radii,
    box,
    *,
    expansion=1.0,
    asphericity=1.0,
    shape=None,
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
    shape : (elongation, flattening), optional
        Aspect ratios ``a / b`` and ``b / c`` (:func:`semi_axes`); instead of ``asphericity``.
    orientation : "random" or object with ``polar``, ``azimuth`` (rad) and optionally
        ``roll`` (rad), ``concentration`` and ``short_concentration`` (None: not given)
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
    elongation, flattening = (s, s) if shape is None else map(float, shape)
    semi = semi_axes(r, elongation, flattening)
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
        spread_rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5B2E]))
        R = _axis_rotations(n, orientation, heat_axis, rng, spread_rng)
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
        meta={
            "expansion": float(expansion),
            "elongation": elongation,
            "flattening": flattening,
            "scale": f,
        },
    )

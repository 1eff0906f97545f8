"""One image end to end: read and binarise → fit spheres → statistics → (conductivity).

Used by ``optiporous analyze`` and ``optiporous replicate``.  Results are JSON-ready dicts with
SI units in the key names.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from optiporous.analysis.config import ImageConfig
from optiporous.analysis.image import PoreImage, coarsen_solid, read_image
from optiporous.analysis.spheres import SphereFit, fit_spheres
from optiporous.analysis.stats import sphere_statistics

__all__ = ["ImageAnalysis", "analyse", "analyse_pores", "image_conductivity"]


@dataclass
class ImageAnalysis:
    """Everything measured on one image.

    Attributes
    ----------
    cfg : ImageConfig
    image : PoreImage
    fit : SphereFit
    stats : dict
        :func:`optiporous.analysis.stats.sphere_statistics` of the fitted spheres at the
        image's voxel porosity.
    conductivity : dict or None
        :func:`image_conductivity` (without the temperature fields), with a solver block.
    timings : dict
    """

    cfg: ImageConfig
    image: PoreImage
    fit: SphereFit
    stats: dict
    conductivity: dict | None = None
    timings: dict = field(default_factory=dict)

    def metrics(self) -> dict[str, Any]:
        """metrics.json content."""
        img, src = self.image, self.cfg.image
        out: dict[str, Any] = {
            "image": {
                "path": str(src.path),
                "format": src.kind,
                "file_shape_zyx": list(img.file_shape),
                "shape_xyz": list(img.shape),
                "voxel_size_m": img.voxel_size,
                "box_m": img.box.tolist(),
                "dtype": img.dtype,
                "grey_min": img.grey_min,
                "grey_max": img.grey_max,
                "binary": img.binary,
                "threshold": img.threshold,
                "pore_rule": img.rule,
                "axes": img.axes(),
            },
            "porosity": img.porosity,
            "n_spheres": self.fit.n,
            "coverage": self.fit.coverage,
            "sphere_fit": self.fit.summary(),
            **{k: v for k, v in self.stats.items() if k not in ("porosity", "n_spheres")},
            "timings": self.timings,
        }
        if self.conductivity is not None:
            c = self.conductivity
            out["conductivity"] = c
            for key in ("k_eff_W_mK", "k_conduction_W_mK"):
                out[key] = c[key]
            for name in c.get("directions", {}):
                out[f"k_eff_{name}{name}_W_mK"] = c["directions"][name]["k_eff_W_mK"]
        return out


def analyse_pores(
    pore: np.ndarray,
    voxel_size: float,
    cfg: ImageConfig,
    *,
    edges: np.ndarray | None = None,
    fits: bool = True,
    progress: Callable[[str], None] | None = None,
):
    """Sphere fit and statistics of a boolean pore grid (axes x, y, z) with ``cfg``'s settings.

    Returns
    -------
    (SphereFit, dict)
    """
    sp = cfg.spheres
    fit = fit_spheres(
        pore,
        voxel_size,
        coverage=sp.coverage,
        min_gain=sp.min_gain,
        min_radius=cfg.min_radius,
        max_spheres=sp.max_spheres,
        progress=progress,
    )
    porosity = float(np.count_nonzero(pore)) / pore.size
    st = sphere_statistics(
        fit.centres,
        fit.radii,
        porosity,
        bins=cfg.statistics.bins,
        edges=edges,
        window=fit.box,
        border=cfg.statistics.border,
        fits=fits,
    )
    st["coverage"] = fit.coverage
    return fit, st


def image_conductivity(
    cfg: ImageConfig, image: PoreImage, progress: Callable[[str], None] | None = None
) -> dict:
    """Effective conductivity of the image itself (one particle per voxel, or per block).

    The solid is every voxel that is not pore, on the axes x, y, z of
    :attr:`PoreImage.pore`.  With ``solver.resolution = n * voxel_size`` the image is first
    coarsened to ``n x n x n`` blocks by :func:`~optiporous.analysis.image.coarsen_solid`
    (volume-matched; trailing voxels cropped); with composite particles
    (``solver.particles`` auto, arithmetic or laminate: an image has no normals, so laminate
    is solved as arithmetic) each block is instead a particle with the solid fraction of its
    voxels (:func:`~optiporous.solver.lattice.block_fraction`), as the solver's particles of
    analytic pores are.  The image's pores are taken to be its gas, less conducting than its
    solid (Richardson order 2, as for foams); for an image of a packed bed or of conducting
    inclusions, set ``solver.particles: centre``.  The solve is
    :func:`optiporous.solver.job.solve_phases` — what
    :func:`~optiporous.solver.job.solve_image` runs — except that the coarse lattice of the
    Richardson extrapolation (spacing ``2 dx``) is volume-matched the same way instead of a
    plain 2 x 2 x 2 majority, like the solver's lattice of analytic pores; on voxelised
    geometries this agrees with :func:`~optiporous.job.conductivity` on the same pores to
    < 1 %.  With ``solver.radiation.enabled`` the rays are traced on the contour of the
    smoothed image (:func:`~optiporous.analysis.image_surface.image_pore_surface`, at the
    image's own voxels), as for analytic pores on their mesh.

    Returns
    -------
    dict
        The solver's results without the temperature fields, plus ``coarsening``,
        ``solved_shape_xyz``, ``solved_porosity``, ``radiation``.
    """
    from optiporous.solver.composite import composite_conductivity
    from optiporous.solver.job import particle_rule, solve_phases
    from optiporous.solver.lattice import block_fraction

    assert cfg.solver is not None
    n = cfg.coarsening
    solid = coarsen_solid(~image.pore, n)
    if solid.ndim != 3 or min(solid.shape) < 2:
        raise cfg.problem(
            ("solver", "resolution"),
            "leaves fewer than 2 particles along an "
            f"axis of the image (solved shape {solid.shape}); choose a finer "
            "resolution",
            cfg.solver.resolution,
        )

    # the image's pores are its gas: coarsened blocks are composite particles whose sub-grid
    # is the voxels (arithmetic; an image gives no normals for the laminate)
    ks, kg = cfg.solver.k_solid, cfg.solver.k_gas
    rule, order = particle_rule(cfg.solver.particles, "void", ks, kg)
    rule = "centre" if n == 1 or rule == "centre" else "arithmetic"
    order = 1.0 if rule == "centre" else order
    fine = ~image.pore

    def solid_of(shape, h):
        f = solid.shape[0] // shape[0]  # 1, 2, 4: the level
        if rule == "centre":
            return solid if f == 1 else coarsen_solid(solid, f)
        phi = block_fraction(fine, n * f)
        return phi >= 0.5, composite_conductivity(phi, None, ks, kg, rule)

    t0 = time.perf_counter()
    surface = None
    if cfg.solver.radiation.enabled:
        from optiporous.analysis.image_surface import SIGMA, image_pore_surface

        surface = image_pore_surface(image.pore, image.voxel_size)
        note = (
            f"traced on the contour of the image smoothed by {SIGMA:g} voxel "
            f"({surface.n_triangles:,} triangles)"
        )
    else:
        note = "not enabled"
    res = solve_phases(
        solid_of,
        solid.shape,
        float(cfg.solver.resolution),
        cfg.solver,
        surface=surface,
        progress=progress,
        rule=rule,
        order=order,
    )
    res = dict(res.values)
    res.update(
        {
            "coarsening": n,
            "solved_shape_xyz": list(solid.shape),
            "solved_porosity": float(
                1.0 - (solid.mean() if rule == "centre" else block_fraction(fine, n).mean())
            ),
            "radiation": note,
            "solve_wall_s": time.perf_counter() - t0,
        }
    )
    return res


def analyse(
    cfg: ImageConfig, *, conductivity: bool = True, progress: Callable[[str], None] | None = None
) -> ImageAnalysis:
    """Read, binarise, fit spheres, measure; and solve the image when ``cfg.solver`` is set.

    Raises
    ------
    ConfigError, OptiporousError
        Bad inputs (see :func:`optiporous.analysis.image.read_image`), pores too small for
        ``spheres.min_radius``.
    """
    from optiporous.analysis.spheres import NoSphereError

    t0 = time.perf_counter()
    img = read_image(cfg, progress=progress)
    t1 = time.perf_counter()
    try:
        fit, st = analyse_pores(img.pore, img.voxel_size, cfg, progress=progress)
    except NoSphereError as exc:
        given = cfg.spheres.min_radius is not None
        raise cfg.problem(
            ("spheres", "min_radius") if given else ("image", "voxel_size"),
            str(exc),
            cfg.spheres.min_radius if given else cfg.image.voxel_size,
        ) from None
    t2 = time.perf_counter()
    cond = None
    if conductivity and cfg.solver is not None:
        cond = image_conductivity(cfg, img, progress=progress)
    t3 = time.perf_counter()
    return ImageAnalysis(
        cfg,
        img,
        fit,
        st,
        cond,
        {"read_s": t1 - t0, "fit_and_statistics_s": t2 - t1, "conductivity_s": t3 - t2},
    )

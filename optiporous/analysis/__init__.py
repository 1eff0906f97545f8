r"""Images of real porous materials: analysis and replication.

``optiporous analyze IMAGE.yaml --out DIR`` reads a 3-D image (µ-CT scan), binarises it,
fits spheres to the pore space and writes its statistics (porosity, pore size distribution
with exponential and lognormal fits, overlap between neighbouring pores versus diameter,
open-cell fraction) and, with a ``solver:`` block, the effective conductivity of the image
itself.  ``optiporous replicate IMAGE.yaml --out DIR`` does the same and then generates an
artificial geometry with the measured statistics, and compares the two in a table — the
paper's demonstration A (Buchele et al., "Model geometries of porous materials").

Modules
-------
:mod:`~optiporous.analysis.config`
    the image configuration below (strict loader, ``file:line: key: rule`` problems);
:mod:`~optiporous.analysis.image_source`, :mod:`~optiporous.analysis.replicate_config`
    its ``image:`` and ``replicate:`` blocks (dataclasses, parsers, sections);
:mod:`~optiporous.analysis.image`
    reading (TIFF stacks, folders of TIFF slices, ``.npy``, ``.raw``), the axis convention;
:mod:`~optiporous.analysis.threshold`
    the pore phase: grey range and histogram, Otsu or a given threshold, binarisation;
:mod:`~optiporous.analysis.spheres`
    sphere fit: exact distance transform, maxima, greedy coverage (after Angelidakis et al.
    2021), kernels in :mod:`~optiporous.analysis._spheres`;
:mod:`~optiporous.analysis.stats`
    PSD, moments, MLE fits with goodness of fit, overlap, open cells, border correction;
:mod:`~optiporous.analysis.pipeline`
    one image end to end, its conductivity;
:mod:`~optiporous.analysis.replicate`
    the replica: size distribution, generation, comparison table;
:mod:`~optiporous.analysis.expansion`
    the replica's expansion search (generations measured like the image, secant search);
:mod:`~optiporous.analysis.pictures`
    slices with fitted spheres, PSD / overlap plots;
:mod:`~optiporous.analysis.commands`
    ``analyze`` and ``replicate`` as functions and argparse subcommands.

Axes
----
Image files hold arrays ``[z, y, x]`` (TIFF pages = z, rows = y, columns = x); the analysis,
the fitted spheres (``pores.csv``) and the solver use ``(x, y, z)``: **x = file axis 2, y =
file axis 1, z = file axis 0**; voxel ``[k, j, i]`` of the file is centred at
``((i + 1/2) s, (j + 1/2) s, (k + 1/2) s)`` with ``s = voxel_size``.  ``solver.direction: z``
is heat flow along the stacking direction of the slices.  metrics.json repeats this under
``image.axes``.

Image config
------------
Quantities are numbers in SI units or strings with a unit (``"2 um"``, ``"26.2 mW/m/K"``).
Unknown or duplicate keys, wrong types and values out of range are errors that name
``file:line``, the dotted key, the rule and the value, all at once; problems only the image
reveals are reported the same way (exit code 2).

.. code-block:: yaml

    image:
      path: scan.tif          # relative to this file: .tif/.tiff stack, a folder of .tif
                              # slices (sorted by name = z order), .npy, or .raw
      voxel_size: 2 um        # edge of the cubic voxels (required)
      pore: dark              # dark | bright | {value: 0}: which phase is pore
      threshold: otsu         # otsu | a grey value; dark: pore where value <= threshold,
                              # bright: pore where value > threshold. Required for grey-level
                              # images, ignored for binary ones (two values: dark = the lower
                              # one is pore), not allowed with pore: {value: v}
      # .raw only:
      # shape: [z, y, x]      # voxel counts (required for .raw)
      # dtype: uint16         # uint8 uint16 uint32 int8 int16 int32 float32 float64
      # header_bytes: 0       # bytes to skip at the start of the file
      # byte_order: little    # little | big
    spheres:                  # optional: the sphere fit
      coverage: 0.95          # stop once the spheres cover this fraction of the pore voxels
      min_gain: 0.1           # accept a sphere only if this fraction of it is new
      min_radius: null        # smallest radius (a length); null = 2 voxels
      max_spheres: null       # null = no limit
    statistics:               # optional
      bins: 20                # logarithmic diameter bins (PSD, overlap vs diameter)
      border: weighted        # weighted (interior spheres, Miles-Lantuejoul weights) | include
    solver:                   # optional: conductivity of the image itself (the job config's
      direction: [x, y, z]    #   solver section; one particle per voxel unless resolution is
      k_solid: 395.2 mW/m/K   #   a whole multiple n of voxel_size: then majority of n^3
      k_gas: 26.2 mW/m/K      #   blocks). Radiation is not computed for images.
    replicate:                # optional (for `optiporous replicate`; defaults otherwise)
      box: null               # [x, y, z] lengths; null = the image's extent
      size_distribution: fit  # fit (lower AIC) | exponential | lognormal | table
      seed: 1
      expansion: auto         # auto: searched in [1, 3] to match the mean overlap; or a number
      max_generations: 6      # geometries generated by the search at most
      overlap_tolerance: 0.02 # relative overlap difference that ends the search
      measure: analysis       # analysis: the replica voxelised and analysed like the image;
                              # pores: the replica's own pores
      packing: {equilibration_collisions: 20, growth_rate: 0.05}

Outputs: see :mod:`optiporous.analysis.commands`.
"""

from __future__ import annotations

__all__ = ["analyze", "replicate"]


def analyze(config_path, out_dir, quiet: bool = False) -> int:
    """See :func:`optiporous.analysis.commands.analyze`."""
    from optiporous.analysis.commands import analyze as run

    return run(config_path, out_dir, quiet)


def replicate(config_path, out_dir, quiet: bool = False) -> int:
    """See :func:`optiporous.analysis.commands.replicate`."""
    from optiporous.analysis.commands import replicate as run

    return run(config_path, out_dir, quiet)

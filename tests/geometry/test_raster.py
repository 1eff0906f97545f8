"""The z-buffer rasteriser of the rendered mesh view."""

from __future__ import annotations

import numpy as np

from optiporous.geometry._raster import rasterize


def test_triangle_covers_half_the_square_and_nearest_wins():
    # lower-left half of a 20x20 image; a second, nearer triangle over the full square's
    # upper-right half; pixel centres on the diagonal count for at least one of them
    uv = np.array([[0, 0], [20, 0], [0, 20], [20, 20.0]])
    depth = np.array([1.0, 1.0, 1.0, 0.5])
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    img = rasterize(uv, depth, faces, np.array([0.25, 0.75]), 20, 20)
    jj, ii = np.mgrid[0:20, 0:20] + 0.5
    lower = ii + jj < 20
    assert np.all(img[lower & (ii + jj < 19.5)] == 0.25)
    assert np.all(img[ii + jj > 20.5] == 0.75)
    assert not np.isnan(img).any()
    # the nearer triangle hides the farther one where both cover a pixel
    uv2 = np.array([[0, 0], [20, 0], [0, 20], [0, 0], [20, 0], [0, 20.0]])
    img2 = rasterize(
        uv2,
        np.array([2.0, 2, 2, 1, 1, 1]),
        np.array([[0, 1, 2], [3, 4, 5]]),
        np.array([0.1, 0.9]),
        20,
        20,
    )
    assert np.nanmax(img2) == 0.9 and np.nanmin(img2) == 0.9

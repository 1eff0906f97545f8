"""Z-buffer rasteriser for the rendered view of a mesh (numba kernel, no validation)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def rasterize(uv, depth, faces, shade, nu, nv):
    """Nearest-triangle shading per pixel.

    uv : (V, 2) vertex positions in pixel units; depth : (V,) distance from the eye (smaller is
    nearer); faces : (F, 3); shade : (F,) value per face. Returns an (nv, nu) image, NaN where
    no triangle covers the pixel centre.
    """
    zbuf = np.full((nv, nu), np.inf)
    img = np.full((nv, nu), np.nan)
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        x0, y0 = uv[a, 0], uv[a, 1]
        x1, y1 = uv[b, 0], uv[b, 1]
        x2, y2 = uv[c, 0], uv[c, 1]
        den = (y1 - y2) * (x0 - x2) + (x2 - x1) * (y0 - y2)
        if den == 0.0:
            continue
        i0 = max(int(np.floor(min(x0, x1, x2))), 0)
        i1 = min(int(np.ceil(max(x0, x1, x2))), nu - 1)
        j0 = max(int(np.floor(min(y0, y1, y2))), 0)
        j1 = min(int(np.ceil(max(y0, y1, y2))), nv - 1)
        for j in range(j0, j1 + 1):
            py = j + 0.5
            for i in range(i0, i1 + 1):
                px = i + 0.5
                w0 = ((y1 - y2) * (px - x2) + (x2 - x1) * (py - y2)) / den
                w1 = ((y2 - y0) * (px - x2) + (x0 - x2) * (py - y2)) / den
                w2 = 1.0 - w0 - w1
                if w0 < 0.0 or w1 < 0.0 or w2 < 0.0:
                    continue
                z = w0 * depth[a] + w1 * depth[b] + w2 * depth[c]
                if z < zbuf[j, i]:
                    zbuf[j, i] = z
                    img[j, i] = shade[f]
    return img

"""Bad or extreme images never give a traceback: synthetic scans (empty, full, one voxel,
noise, layers, spheres of any size, grey noise for Otsu) through ``analyze`` end in the
analysis or in a message (OptiporousError, exit code 2).  Seeded: the same images on every
run."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from optiporous.errors import OptiporousError

KINDS = ("empty", "full", "voxel", "noise", "layers", "spheres", "grey")


@st.composite
def _images(draw):
    shape = tuple(draw(st.integers(4, 20)) for _ in range(3))
    kind = draw(st.sampled_from(KINDS))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    img = np.zeros(shape, np.uint8)
    if kind == "full":
        img[...] = 1
    elif kind == "voxel":
        img[tuple(rng.integers(0, n) for n in shape)] = 1
    elif kind == "noise":
        img = (rng.random(shape) < draw(st.floats(0.0, 1.0))).astype(np.uint8)
    elif kind == "layers":
        img[:: draw(st.integers(1, 4))] = 1
    elif kind == "spheres":
        zz, yy, xx = np.indices(shape)
        for _ in range(draw(st.integers(1, 6))):
            c = [rng.uniform(0, n) for n in shape]
            r = draw(st.floats(0.3, 40.0))
            img[(zz - c[0]) ** 2 + (yy - c[1]) ** 2 + (xx - c[2]) ** 2 < r * r] = 1
    elif kind == "grey":
        img = rng.integers(0, 256, shape).astype(np.uint8)
    return kind, img


@pytest.mark.slow  # ~1 min: 200 analyses
@settings(
    max_examples=200,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(case=_images())
def test_any_image_is_analysed_or_refused_with_a_message(tmp_path, case):
    from optiporous.analysis.commands import analyze

    kind, img = case
    np.save(tmp_path / "scan.npy", img)
    pore = "threshold: otsu" if kind == "grey" else "pore: {value: 1}"
    (tmp_path / "image.yaml").write_text(
        f"image:\n  path: scan.npy\n  voxel_size: 5 um\n  {pore}\nspheres: {{min_radius: 2 um}}\n"
    )
    try:
        assert analyze(tmp_path / "image.yaml", tmp_path / "out", quiet=True) == 0
    except OptiporousError as e:
        assert str(e) and "Traceback" not in str(e)

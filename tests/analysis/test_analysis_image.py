"""Reading and binarising images; the image config; bad input -> exit code 2 with file:line."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import tifffile
from analysis_scans import grey_scan, paint, run_cli, write_config

from optiporous.analysis import commands
from optiporous.analysis.config import load_image_config
from optiporous.analysis.image import coarsen_solid, otsu_threshold, read_image
from optiporous.errors import ConfigError


def _volume():
    """A grey [z, y, x] = (8, 10, 12) volume with a dark blob and a dark marker voxel."""
    pore = paint((12, 10, 8), [(5.0, 5.0, 4.0)], [3.0])  # (x, y, z) voxel units
    pore[11, 0, 7] = True  # x = 11, y = 0, z = 7
    zyx = grey_scan(pore, blur=0.0, noise=4.0)
    return pore, zyx


def _cfg(tmp_path, path_line, extra=""):
    return write_config(
        tmp_path,
        f"image:\n  path: {path_line}\n  voxel_size: 5 um\n"
        f"  pore: dark\n  threshold: otsu\n{extra}",
    )


def test_formats_and_axis_convention(tmp_path):
    pore, zyx = _volume()
    assert zyx.shape == (8, 10, 12)
    np.save(tmp_path / "a.npy", zyx)
    tifffile.imwrite(tmp_path / "a.tif", zyx)
    tifffile.imwrite(tmp_path / "c.tiff", zyx, compression="zlib")  # not memory-mappable
    (tmp_path / "slices").mkdir()
    for k in range(zyx.shape[0]):
        tifffile.imwrite(tmp_path / "slices" / f"s{k:03d}.tif", zyx[k])
    header = b"HEADER--"
    (tmp_path / "a.raw").write_bytes(header + zyx.astype(">u2").tobytes())
    results = []
    for name, extra in (
        ("a.npy", ""),
        ("a.tif", ""),
        ("c.tiff", ""),
        ("slices", ""),
        ("a.raw", "  shape: [8, 10, 12]\n  dtype: uint16\n  byte_order: big\n  header_bytes: 8\n"),
    ):
        img = read_image(load_image_config(_cfg(tmp_path, name, extra)))
        assert img.shape == (12, 10, 8) and img.pore.flags.c_contiguous
        assert img.file_shape == (8, 10, 12)
        results.append(img.pore)
    for p in results[1:]:
        np.testing.assert_array_equal(p, results[0])
    np.testing.assert_array_equal(results[0], pore)  # pore[x, y, z] = file[z, y, x]
    assert results[0][11, 0, 7] and not results[0][0, 0, 7]
    assert img.axes()["z"].startswith("file array axis 0")


def test_otsu_threshold_between_the_modes():
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.normal(60, 8, 30000), rng.normal(180, 8, 70000)])
    counts, edges = np.histogram(x, 1024)
    t = otsu_threshold(counts, 0.5 * (edges[1:] + edges[:-1]), edges[1:])
    assert 100 < t < 140
    # an empty gap between two values: the middle of the flat maximum
    assert otsu_threshold([5, 0, 0, 0, 5], [0, 1, 2, 3, 4]) == 2.0


def test_binary_images_need_no_threshold_and_value_rule(tmp_path):
    pore = paint((16, 16, 16), [(8, 8, 8)], [5.0])
    np.save(tmp_path / "bin.npy", np.where(pore, 0, 255).astype(np.uint8).transpose(2, 1, 0))
    np.save(tmp_path / "bool.npy", pore.transpose(2, 1, 0))
    labels = np.where(pore, 3, 1).astype(np.int16)
    labels[0] = 7
    np.save(tmp_path / "lab.npy", labels.transpose(2, 1, 0))
    for name, rule, want in (
        ("bin.npy", "dark", pore),
        ("bin.npy", "bright", ~pore),
        ("bool.npy", "bright", pore),
        ("lab.npy", "{value: 3}", pore),
    ):
        cfg = write_config(
            tmp_path, f"image:\n  path: {name}\n  voxel_size: 1 um\n  pore: {rule}\n"
        )
        img = read_image(load_image_config(cfg))
        np.testing.assert_array_equal(img.pore, want)
        assert img.threshold is None


def test_grey_threshold_rules(tmp_path):
    pore, zyx = _volume()
    np.save(tmp_path / "a.npy", zyx)
    dark = read_image(
        load_image_config(
            write_config(
                tmp_path,
                "image:\n  path: a.npy\n  voxel_size: 1 um\n  pore: dark\n  threshold: 120\n",
            )
        )
    )
    bright = read_image(
        load_image_config(
            write_config(
                tmp_path,
                "image:\n  path: a.npy\n  voxel_size: 1 um\n  pore: bright\n  threshold: 120\n",
            )
        )
    )
    np.testing.assert_array_equal(dark.pore, ~bright.pore)
    np.testing.assert_array_equal(dark.pore, pore)
    assert dark.rule == "value <= 120 (given)"


def test_coarsen_solid_majority():
    s = np.zeros((4, 4, 5), bool)
    s[:2, :2, :2] = True  # a whole block
    s[2, 2, 2] = s[3, 3, 3] = s[2, 3, 2] = s[3, 2, 3] = True  # 4 of 8: a tie counts as solid
    c = coarsen_solid(s, 2)
    assert c.shape == (2, 2, 2)
    assert c[0, 0, 0] and c[1, 1, 1] and c.sum() == 2


def _message(exc_info) -> str:
    return str(exc_info.value)


@pytest.mark.parametrize(
    "yaml_text, files, pattern",
    [
        # missing file
        (
            "image:\n  path: nothere.npy\n  voxel_size: 1 um\n  pore: dark\n",
            {},
            r"scan\.yaml:2: image\.path: file not found",
        ),
        # non-binary image without threshold
        (
            "image:\n  path: g.npy\n  voxel_size: 1 um\n  pore: dark\n",
            {"g.npy": "grey"},
            r"scan\.yaml:\d+: image\.threshold: required for a grey-level image",
        ),
        # empty pore phase (threshold below every grey value)
        (
            "image:\n  path: g.npy\n  voxel_size: 1 um\n  pore: dark\n  threshold: 1\n",
            {"g.npy": "grey"},
            r"scan\.yaml:5: image\.threshold: the pore phase is empty",
        ),
        # empty pore phase (no voxel has the value)
        (
            "image:\n  path: g.npy\n  voxel_size: 1 um\n  pore: {value: 250}\n",
            {"g.npy": "grey"},
            r"scan\.yaml:4: image\.pore\.value: the pore phase is empty",
        ),
        # raw with the wrong shape
        (
            "image:\n  path: v.raw\n  voxel_size: 1 um\n  pore: dark\n  threshold: otsu\n"
            "  shape: [10, 10, 10]\n  dtype: uint8\n",
            {"v.raw": "raw"},
            r"scan\.yaml:6: image\.shape: with dtype uint8 and header_bytes 0 this shape .* needs "
            r"1,000 bytes, but the file has 512 bytes",
        ),
        # raw without shape, dtype
        (
            "image:\n  path: v.raw\n  voxel_size: 1 um\n",
            {"v.raw": "raw"},
            r"scan\.yaml:\d+: image\.shape: required for a \.raw volume",
        ),
        # shape for a .npy
        (
            "image:\n  path: g.npy\n  voxel_size: 1 um\n  shape: [1, 2, 3]\n",
            {"g.npy": "grey"},
            r"scan\.yaml:4: image\.shape: only for \.raw volumes",
        ),
        # a 2-D array
        (
            "image:\n  path: flat.npy\n  voxel_size: 1 um\n  threshold: otsu\n",
            {"flat.npy": "2d"},
            r"scan\.yaml:2: image\.path: must be a 3-D image \[z, y, x\].*shape \(16, 16\)",
        ),
        # unknown key, bad value, bad unit: all at once
        (
            "image:\n  path: g.npy\n  voxel_size: 1 kg\n  pore: grey\n  thresold: otsu\n"
            "spheres: {coverage: 1.5}\n",
            {"g.npy": "grey"},
            r"(?s)scan\.yaml:3: image\.voxel_size: unknown unit 'kg'.*scan\.yaml:4: image\.pore: "
            r"expected dark, bright.*scan\.yaml:5: image\.thresold: unknown key, did you mean "
            r"'threshold'.*scan\.yaml:6: spheres\.coverage: must satisfy",
        ),
        # solver resolution not a multiple of the voxel size
        (
            "image:\n  path: g.npy\n  voxel_size: 2 um\n  threshold: otsu\nsolver:\n"
            "  resolution: 3 um\n",
            {"g.npy": "grey"},
            r"scan\.yaml:6: solver\.resolution: must be a whole multiple of image\.voxel_size",
        ),
    ],
)
def test_bad_inputs_raise_with_file_line_and_exit_2(tmp_path, capsys, yaml_text, files, pattern):
    pore = paint((16, 16, 16), [(8, 8, 8)], [5.0])
    for name, kind in files.items():
        if kind == "grey":
            np.save(tmp_path / name, grey_scan(pore))
        elif kind == "2d":
            np.save(tmp_path / name, grey_scan(pore)[0])
        else:
            (tmp_path / name).write_bytes(bytes(512))
    cfg = write_config(tmp_path, yaml_text)
    with pytest.raises(ConfigError) as e:
        commands.analyze(cfg, tmp_path / "out", quiet=True)
    assert re.search(pattern, _message(e)), _message(e)
    assert run_cli(["analyze", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "optiporous analyze: error:" in err and re.search(pattern, err)
    assert not (tmp_path / "out" / "metrics.json").exists()


def test_pores_too_small_for_min_radius_is_a_config_error(tmp_path):
    pore = paint((16, 16, 16), [(8, 8, 8)], [1.2])
    np.save(tmp_path / "g.npy", pore.transpose(2, 1, 0))
    cfg = write_config(
        tmp_path,
        "image:\n  path: g.npy\n  voxel_size: 1 um\n  pore: bright\nspheres:\n  min_radius: 3 um\n",
    )
    assert run_cli(["replicate", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    with pytest.raises(
        ConfigError,
        match=r"scan\.yaml:6: spheres\.min_radius: no pore is large "
        r"enough",
    ):
        commands.analyze(cfg, tmp_path / "o", quiet=True)


def test_analyze_writes_its_files(tmp_path, capsys):
    pore = paint((40, 40, 40), [(12, 12, 12), (27, 26, 25), (12, 28, 26)], [7.0, 8.0, 6.0])
    np.save(tmp_path / "g.npy", grey_scan(pore))
    cfg = write_config(
        tmp_path,
        "image:\n  path: g.npy\n  voxel_size: 2 um\n  pore: dark\n"
        "  threshold: otsu\nspheres: {coverage: 1.0}\n",
    )
    assert run_cli(["analyze", str(cfg), "--out", str(tmp_path / "out")]) == 0
    out = tmp_path / "out"
    for f in ("metrics.json", "pores.csv", "slices.png", "psd.png"):
        assert (out / f).stat().st_size > 0, f
    m = json.loads((out / "metrics.json").read_text())
    assert m["n_spheres"] == 3 and m["image"]["shape_xyz"] == [40, 40, 40]
    assert m["porosity"] == pytest.approx(pore.mean(), rel=0.05)
    assert m["image"]["axes"]["x"].startswith("file array axis 2")
    for key in (
        "psd",
        "number_psd",
        "fits",
        "mean_overlap",
        "open_cell_fraction",
        "overlap_vs_diameter",
        "coverage",
        "sphere_fit",
    ):
        assert key in m
    assert "k_eff_W_mK" not in m
    lines = (out / "pores.csv").read_text().splitlines()
    assert lines[0].startswith("x_m,y_m,z_m,a_m,b_m,c_m") and len(lines) == 4
    assert "porosity" in capsys.readouterr().out

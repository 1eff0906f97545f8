"""Mesh of a PoreSet: watertightness, volumes, periodic images, orientation, export, errors."""

from __future__ import annotations

import io
import math
import os
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from optiporous.errors import OptiporousError
from optiporous.geometry.mesh import build_mesh, export_mesh, frequency_for, mesh_metrics, pore_mesh
from optiporous.geometry.pores import PoreSet
from optiporous.texture import texture_modes, texture_values

UM = 1e-6
ENGINES = ["contour", "boolean"]
#: Volume tolerance (relative) of a small sample: the boolean engine is exact by construction;
#: the contour engine calibrates to the node count of the implicit field (up to 4 % for one
#: pore at 2.5-3 nodes per semi-axis; samples of many pores average it out, see
#: optiporous.geometry.mesh.contour)
VOL_REL = {"boolean": 1e-6, "contour": 0.05}


def single(centre, semi_axes, cell, box=None, rotation=None, phase="solid", **tex):
    r = np.eye(3) if rotation is None else np.asarray(rotation, float)
    cell = np.asarray(cell, float)
    return PoreSet(
        cell=cell,
        box=cell.copy() if box is None else np.asarray(box, float),
        centres=np.array([centre], float),
        semi_axes=np.array([semi_axes], float),
        rotations=r[None],
        phase=phase,
        **tex,
    )


def lattice(nside=3, radius=65 * UM, spacing=111 * UM, jitter=0.1, seed=0, phase="void"):
    """Jittered cubic lattice of overlapping spheres (open cells), periodic cell = sample box."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(*[np.arange(nside)] * 3, indexing="ij"), -1).reshape(-1, 3) + 0.5
    g = g + rng.uniform(-jitter, jitter, g.shape)
    cell = np.full(3, nside * spacing)
    n = len(g)
    return PoreSet(
        cell=cell,
        box=cell.copy(),
        centres=(g * spacing) % cell,
        semi_axes=np.full((n, 3), radius),
        rotations=np.tile(np.eye(3), (n, 1, 1)),
        phase=phase,
    )


def mc_union_fraction(p: PoreSet, n=400_000, seed=3):
    """Independent Monte Carlo estimate of the pore fraction of spherical pores (periodic)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 1, (n, 3)) * p.box
    d, _ = cKDTree(p.centres % p.cell, boxsize=p.cell).query(x)
    f = float(np.mean(d < p.semi_axes[0, 0]))
    return f, math.sqrt(f * (1 - f) / n)


def assert_closed(m: trimesh.Trimesh):
    assert m.is_watertight
    assert m.is_winding_consistent
    assert m.volume > 0


# ------------------------------------------------------------------------------------------
# pore_mesh
# ------------------------------------------------------------------------------------------
def test_pore_mesh_volume_edge_and_placement():
    rot = Rotation.from_euler("xyz", [0.3, -0.7, 1.1]).as_matrix()
    p = single([2e-4, 3e-4, 4e-4], [80 * UM, 40 * UM, 50 * UM], [1e-3] * 3, rotation=rot)
    v, f = pore_mesh(p, 0, 10 * UM)
    assert v.dtype == np.float64 and v.shape[1] == 3 and f.shape[1] == 3
    m = trimesh.Trimesh(v, f, process=False)
    assert_closed(m)
    # the polyhedron is scaled to the exact ellipsoid volume
    assert m.volume == pytest.approx(4 / 3 * math.pi * 80 * 40 * 50 * UM**3, rel=1e-9)
    np.testing.assert_allclose(v.mean(axis=0), p.centres[0], atol=1e-7)
    # edges about the target on the long axis, never much longer
    e = np.linalg.norm(v[m.edges_unique[:, 0]] - v[m.edges_unique[:, 1]], axis=1)
    assert e.max() < 1.3 * 10 * UM and e.mean() > 0.3 * 10 * UM
    # local coordinates: the vertices lie on the (volume-corrected) ellipsoid
    loc = (v - p.centres[0]) @ rot
    rho = np.sqrt(((loc / p.semi_axes[0]) ** 2).sum(axis=1))
    np.testing.assert_allclose(rho, rho[0], rtol=0.05)
    assert 1.0 < rho.min() < 1.01


def test_tessellation_adapts_to_size():
    assert frequency_for(65 * UM, 25 * UM) == 3
    assert frequency_for(1 * UM, 25 * UM) == 2  # min: 80 triangles
    assert frequency_for(1.0, 1 * UM) == 64  # cap: 81,920 triangles
    small = len(pore_mesh(single([5e-4] * 3, [20 * UM] * 3, [1e-3] * 3), 0, 10 * UM)[1])
    big = len(pore_mesh(single([5e-4] * 3, [80 * UM] * 3, [1e-3] * 3), 0, 10 * UM)[1])
    assert big > 8 * small


# ------------------------------------------------------------------------------------------
# watertight sample meshes and their volume
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("phase", ["void", "solid"])
def test_sample_mesh_watertight_and_matches_union_porosity(phase, engine):
    p = lattice(phase=phase)
    m = build_mesh(p, 25 * UM, engine=engine)
    assert m.metadata["optiporous"]["engine"] == engine
    assert_closed(m)
    assert m.vertices.dtype == np.float64
    lo, hi = m.bounds
    assert np.all(lo >= -1e-12) and np.all(hi <= p.box + 1e-12)
    mm = mesh_metrics(m, p)
    f, sd = mc_union_fraction(p)
    assert abs(mm["pore_fraction"] - f) < max(0.01 * f, 4 * sd)
    assert mm["porosity"] == pytest.approx(1 - m.volume / np.prod(p.box))


@pytest.mark.parametrize("engine", ENGINES)
def test_void_and_solid_are_complementary(engine):
    pv, ps = lattice(phase="void"), lattice(phase="solid")
    mv, ms = build_mesh(pv, 25 * UM, engine=engine), build_mesh(ps, 25 * UM, engine=engine)
    exact = engine == "boolean"  # contour: each phase calibrated to within 5e-4 of the box
    assert mv.volume + ms.volume == pytest.approx(np.prod(pv.box), rel=1e-9 if exact else 1e-3)
    # the same pore surface: equal interface areas
    av, as_ = mesh_metrics(mv, pv)["surface_area_m2"], mesh_metrics(ms, ps)["surface_area_m2"]
    assert av == pytest.approx(as_, rel=1e-6 if exact else 1e-2)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("semi", [(50, 50, 50), (90, 30, 55)])
def test_single_pore_volume(semi, engine):
    rot = Rotation.from_euler("zyx", [0.4, 0.2, -0.9]).as_matrix()
    p = single([5e-4] * 3, np.array(semi) * UM, [1e-3] * 3, rotation=rot)
    m = build_mesh(p, 15 * UM, engine=engine)
    assert_closed(m)
    rel = VOL_REL[engine]
    assert m.volume == pytest.approx(4 / 3 * math.pi * np.prod(semi) * UM**3, rel=rel)
    pv = single([5e-4] * 3, np.array(semi) * UM, [1e-3] * 3, rotation=rot, phase="void")
    mv = build_mesh(pv, 15 * UM, engine=engine)
    assert mesh_metrics(mv, pv)["pore_fraction"] == pytest.approx(
        4 / 3 * math.pi * np.prod(semi) * UM**3 / 1e-9, rel=rel
    )


@pytest.mark.parametrize("engine", ENGINES)
def test_asphericity_preserves_volume(engine):
    a = 50 * UM
    vols = []
    for s in (1.0, 1.5, 2.5):
        p = single([5e-4] * 3, [a * s, a / s, a], [1e-3] * 3)
        m = build_mesh(p, 20 * UM if engine == "boolean" else 8 * UM, engine=engine)
        assert_closed(m)
        vols.append(m.volume)
    np.testing.assert_allclose(vols, 4 / 3 * math.pi * a**3, rtol=VOL_REL[engine])


def _inside_textured(x, p: PoreSet, i=0):
    """The implicit inside test of a textured pore, written out here independently."""
    k, ph = texture_modes(p.texture_correlation, p.texture_seed)
    q = (x - p.centres[i]) @ p.rotations[i]
    r = np.linalg.norm(q, axis=1)
    u = q / r[:, None]
    rho = np.sqrt(((q / p.semi_axes[i]) ** 2).sum(axis=1))
    n = texture_values(np.ascontiguousarray(u), np.ascontiguousarray(p.texture_shift[i]), k, ph)
    return rho < 1.0 + p.texture_amplitude * n


@pytest.mark.parametrize("engine", ENGINES)
def test_textured_pore_volume_vs_implicit_monte_carlo(engine):
    rot = Rotation.from_euler("xyz", [0.1, 0.8, -0.3]).as_matrix()
    semi = np.array([60, 45, 50]) * UM
    p = single(
        [5e-4] * 3,
        semi,
        [1e-3] * 3,
        rotation=rot,
        texture_amplitude=0.15,
        texture_correlation=0.5,
        texture_seed=7,
        texture_shift=np.array([[0.3, -0.2, 0.5]]),
    )
    m = build_mesh(p, 4 * UM, engine=engine)
    assert_closed(m)
    # the texture changes the volume, so this is not the smooth ellipsoid
    smooth = 4 / 3 * math.pi * np.prod(semi)
    # Monte Carlo of the implicit inside test in the bounding cube
    rng = np.random.default_rng(11)
    rb = float(p.bounding_radii[0])
    n = 600_000
    x = p.centres[0] + rng.uniform(-rb, rb, (n, 3))
    frac = _inside_textured(x, p).mean()
    v_mc = frac * (2 * rb) ** 3
    sd = math.sqrt(frac * (1 - frac) / n) * (2 * rb) ** 3
    assert abs(m.volume - v_mc) < max(0.01 * v_mc, 4 * sd)
    assert abs(v_mc - smooth) > 5 * sd
    # vertices of the (solid) mesh lie on the textured surface: rho = 1 + A n up to the
    # volume correction
    k, ph = texture_modes(p.texture_correlation, p.texture_seed)
    q = (m.vertices - p.centres[0]) @ rot
    u = q / np.linalg.norm(q, axis=1)[:, None]
    rho = np.sqrt(((q / semi) ** 2).sum(axis=1))
    nn = texture_values(np.ascontiguousarray(u), np.ascontiguousarray(p.texture_shift[0]), k, ph)
    np.testing.assert_allclose(rho / (1 + 0.15 * nn), 1.0, atol=0.01)


# ------------------------------------------------------------------------------------------
# periodic images
# ------------------------------------------------------------------------------------------
def _face_area(m, axis, value, tol=1e-12):
    t = m.triangles
    on = np.all(np.abs(t[:, :, axis] - value) < tol, axis=1)
    return float(m.area_faces[on].sum())


@pytest.mark.parametrize("engine", ENGINES)
def test_pore_crossing_a_face_appears_on_the_opposite_face(engine):
    L, r = 1e-3, 150 * UM
    p = single([0.05 * L, 0.5 * L, 0.5 * L], [r] * 3, [L] * 3)
    m = build_mesh(p, 20 * UM, engine=engine)
    assert_closed(m)
    # the two pieces (x near 0 and x near L) make up the whole pore
    assert m.volume == pytest.approx(4 / 3 * math.pi * r**3, rel=VOL_REL[engine])
    assert m.vertices[:, 0].max() == pytest.approx(L)
    a0, a1 = _face_area(m, 0, 0.0), _face_area(m, 0, L)
    disc = math.pi * (r**2 - (0.05 * L) ** 2)
    assert a0 == pytest.approx(a1, rel=1e-9)
    assert a0 == pytest.approx(disc, rel=0.02)
    assert len(m.split(only_watertight=True)) == 2


@pytest.mark.parametrize("engine", ENGINES)
def test_pore_at_a_corner_and_a_sample_smaller_than_the_cell(engine):
    L, r = 1e-3, 120 * UM
    # a corner pore: 8 pieces, one per corner of the box = cell
    p = single([0.02 * L, 0.98 * L, 0.03 * L], [r] * 3, [L] * 3)
    m = build_mesh(p, 20 * UM, engine=engine)
    assert_closed(m)
    assert m.volume == pytest.approx(4 / 3 * math.pi * r**3, rel=VOL_REL[engine])
    assert len(m.split(only_watertight=True)) == 8
    # sample box smaller than the cell: the pore at the far end of the cell wraps into x < r
    p = single([0.97 * L, 0.3 * L, 0.3 * L], [r] * 3, [L] * 3, box=[0.6 * L] * 3)
    m = build_mesh(p, 20 * UM, engine=engine)
    assert_closed(m)
    assert 0 < m.volume < 0.5 * 4 / 3 * math.pi * r**3
    # (contour: the calibrated level moves the surface by < 1 % of r)
    assert m.vertices[:, 0].max() <= 0.09 * L + (1e-12 if engine == "boolean" else 0.01 * r)


# ------------------------------------------------------------------------------------------
# orientation
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ENGINES)
def test_orientation_recovered_from_inertia_axes(engine):
    rot = Rotation.from_rotvec([0.5, -0.9, 0.4]).as_matrix()
    p = single([5e-4] * 3, [100 * UM, 40 * UM, 63 * UM], [1e-3] * 3, rotation=rot)
    m = build_mesh(p, 10 * UM, engine=engine)
    comp = m.principal_inertia_components
    vec = m.principal_inertia_vectors[np.argsort(comp)]  # ascending moment
    # smallest moment <-> longest axis (local x), largest moment <-> shortest axis (local y)
    assert abs(vec[0] @ rot[:, 0]) > 0.999
    assert abs(vec[1] @ rot[:, 2]) > 0.999
    assert abs(vec[2] @ rot[:, 1]) > 0.999


# ------------------------------------------------------------------------------------------
# metrics
# ------------------------------------------------------------------------------------------
def test_metrics_of_a_pore_crossing_a_face():
    L, r = 1e-3, 150 * UM
    p = single([0.05 * L, 0.5 * L, 0.5 * L], [r] * 3, [L] * 3, phase="void")
    m = build_mesh(p, 20 * UM, engine="boolean")
    mm = mesh_metrics(m, p)
    v, f = pore_mesh(p, 0, 20 * UM)
    pore_area = trimesh.Trimesh(v, f, process=False).area
    assert mm["surface_area_m2"] == pytest.approx(pore_area, rel=1e-6)
    assert mm["specific_surface_area_1_per_m"] == pytest.approx(pore_area / L**3, rel=1e-6)
    # the box faces less the pore's two cross-sections (x = 0 and x = L)
    assert mm["box_face_area_m2"] == pytest.approx(
        6 * L**2 - 2 * math.pi * (r**2 - (0.05 * L) ** 2), rel=0.01
    )
    assert mm["porosity"] == pytest.approx(4 / 3 * math.pi * r**3 / L**3, rel=1e-6)
    assert mm["n_triangles"] == len(m.faces)


# ------------------------------------------------------------------------------------------
# export
# ------------------------------------------------------------------------------------------
def _load(path):
    if path.endswith(".3mf"):
        try:
            import lxml  # noqa: F401
            import networkx  # noqa: F401
        except ImportError:  # trimesh's 3MF reader needs both: parse here
            with zipfile.ZipFile(path) as z:
                assert "[Content_Types].xml" in z.namelist()
                assert "_rels/.rels" in z.namelist()
                root = ET.fromstring(z.read("3D/3dmodel.model"))
            ns = {"m": "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"}
            assert root.get("unit") == "millimeter"
            v = [[float(e.get(c)) for c in "xyz"] for e in root.iterfind(".//m:vertex", ns)]
            f = [
                [int(e.get(c)) for c in ("v1", "v2", "v3")]
                for e in root.iterfind(".//m:triangle", ns)
            ]
            return trimesh.Trimesh(np.array(v), np.array(f))  # process=True merges as trimesh
    return trimesh.load(path, force="mesh")


@pytest.fixture(scope="module", params=ENGINES)
def sample_mesh(request):
    p = lattice(phase="void")
    return build_mesh(p, 25 * UM, engine=request.param)


@pytest.mark.parametrize("ext", [".stl", ".ply", ".obj", ".3mf"])
def test_export_round_trip(tmp_path, sample_mesh, ext):
    path = tmp_path / "sub" / f"sample{ext}"
    export_mesh(sample_mesh, path)
    assert path.is_file()
    assert [q.name for q in path.parent.iterdir()] == [path.name]  # no temporary left
    r = _load(str(path))
    assert r.is_watertight and r.is_winding_consistent
    assert r.volume == pytest.approx(sample_mesh.volume * 1e9, rel=1e-6)  # files are in mm
    if ext == ".stl":
        with open(path, "rb") as fh:  # binary STL
            head = fh.read(84)
        assert int.from_bytes(head[80:84], "little") == len(r.faces)
        assert os.path.getsize(path) == 84 + 50 * len(r.faces)
        rec = np.frombuffer(
            path.read_bytes()[84:], dtype=[("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")]
        )
        np.testing.assert_allclose(rec["n"], r.face_normals, atol=1e-5)  # outward unit normals


def test_plain_float32_export_would_break():
    """Why export_mesh fuses vertices: a plain trimesh STL export of a boolean mesh reloads with
    fused vertices (trimesh merges vertices closer than 1e-8 on load).  (The contour engine
    keeps its vertices >= 5e-4 spacings apart; export_mesh treats both alike.)"""
    m = build_mesh(lattice(phase="void"), 25 * UM, engine="boolean")
    e = np.linalg.norm(np.diff(m.vertices[m.edges_unique], axis=1)[:, 0], axis=1)
    assert e.min() < 2e-8
    r = trimesh.load(io.BytesIO(m.export(file_type="stl")), file_type="stl")
    assert len(r.vertices) < len(m.vertices)


def test_export_overwrites_atomically(tmp_path, sample_mesh):
    path = tmp_path / "m.stl"
    path.write_bytes(b"old")
    export_mesh(sample_mesh, path)
    assert path.stat().st_size > 1000
    assert sorted(q.name for q in tmp_path.iterdir()) == ["m.stl"]


# ------------------------------------------------------------------------------------------
# bad inputs
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("edge", [0.0, -1e-5, float("nan"), float("inf"), "abc"])
def test_bad_edge_length(edge):
    p = single([5e-4] * 3, [50 * UM] * 3, [1e-3] * 3)
    with pytest.raises(OptiporousError, match="edge_length"):
        build_mesh(p, edge)
    with pytest.raises(OptiporousError, match="edge_length"):
        pore_mesh(p, 0, edge)


def test_bad_pore_index():
    p = single([5e-4] * 3, [50 * UM] * 3, [1e-3] * 3)
    with pytest.raises(OptiporousError, match="pore index"):
        pore_mesh(p, 1, 1e-5)


@pytest.mark.parametrize("name", ["mesh.xyz", "mesh", "mesh.stl.gz"])
def test_unknown_export_format(tmp_path, sample_mesh, name):
    with pytest.raises(OptiporousError, match=r"unknown mesh format.*\.stl, \.ply, \.obj, \.3mf"):
        export_mesh(sample_mesh, tmp_path / name)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("engine", ENGINES)
def test_empty_solid_phase(engine):
    p = single([5e-4] * 3, [50 * UM] * 3, [1e-3] * 3, box=[2e-4] * 3)
    with pytest.raises(OptiporousError, match="empty"):
        build_mesh(p, 20 * UM, engine=engine)
    pv = single([5e-4] * 3, [50 * UM] * 3, [1e-3] * 3, box=[2e-4] * 3, phase="void")
    m = build_mesh(pv, 20 * UM, engine=engine)  # no pore in the sample: the plain box
    assert m.volume == pytest.approx(8e-12)


@pytest.mark.parametrize("engine", ENGINES)
def test_default_edge_length_progress_and_info(engine):
    p = lattice(nside=2, phase="void")
    lines = []
    m = build_mesh(p, progress=lines.append, engine=engine)
    info = m.metadata["optiporous"]
    assert info["edge_length_m"] == pytest.approx(2 * 65 * UM / 5)
    assert info["engine"] == engine and info["n_pores"] == 8
    if engine == "boolean":
        assert info["n_images"] >= 8
    else:  # nodes edge_length apart (at most)
        assert max(info["grid_spacing_m"]) <= info["edge_length_m"]
    assert info["n_triangles"] == len(m.faces)
    assert info["volume_m3"] == pytest.approx(m.volume, rel=1e-12)
    assert lines and all(isinstance(s, str) for s in lines)
    assert_closed(m)


def test_unknown_engine():
    with pytest.raises(OptiporousError, match=r"mesh.engine must be one of contour, boolean"):
        build_mesh(lattice(nside=2), 25 * UM, engine="voxel")


@pytest.mark.parametrize(
    "engine, fix", [("contour", "pip install scikit-image"), ("boolean", "pip install manifold3d")]
)
def test_an_engine_without_its_package_fails_when_used_with_the_fix(monkeypatch, engine, fix):
    import dataclasses

    from optiporous.geometry import mesh

    missing = dataclasses.replace(mesh.ENGINES[engine], needs=("optiporous_missing_backend",))
    monkeypatch.setitem(mesh.ENGINES, engine, missing)
    with pytest.raises(
        OptiporousError,
        match=rf"mesh.engine: {engine} needs "
        rf"optiporous_missing_backend .*{fix}",
    ):
        build_mesh(lattice(nside=2), 25 * UM, engine=engine)


def test_contour_box_faces_exact_and_level_calibrated():
    """The contour mesh: box faces exactly planar (every vertex on a face plane is exactly on
    it; the face triangles tile the face less the pore sections), and the calibrated level
    brings the volume to the node-count target where the plain level 0 misses it."""
    from optiporous.geometry.mesh import contour

    p = lattice(phase="void")
    m = build_mesh(p, 25 * UM, engine="contour")
    info = m.metadata["optiporous"]
    v = m.vertices
    assert v.min() == 0.0 and np.all(v.max(axis=0) == p.box)
    on = mesh_metrics(m, p)
    # six faces: sections of the pores by the periodic faces are equal on opposite faces
    for axis in range(3):
        a0, a1 = _face_area(m, axis, 0.0), _face_area(m, axis, p.box[axis])
        assert a0 == pytest.approx(a1, rel=1e-9)
    assert on["box_face_area_m2"] < 6 * p.box[0] ** 2
    # level 0 (no calibration) is off by more than the tolerance; the calibrated one is not
    n, sp = contour.grid_for(np.asarray(p.box), 25 * UM)
    s, target = contour.material_field(p, n, sp)
    assert target == pytest.approx(info["target_volume_m3"], rel=1e-12)
    v0, f0 = contour._march(s, 0.0, sp, np.asarray(p.box))
    vbox = float(np.prod(p.box))
    level0 = trimesh.Trimesh(v0, f0, process=False).volume
    assert abs(level0 - target) > contour.VOLUME_TOL * vbox
    assert abs(m.volume - target) <= contour.VOLUME_TOL * vbox
    assert info["level"] != 0.0 and info["passes"] >= 2


def test_contour_converges_with_the_spacing():
    """Volume of one sphere against the exact value: within 5 % at 3 nodes per radius and 1.5 %
    at 12 (node-count target), and the surface area converges to 4 pi r^2."""
    r = 60 * UM
    p = single([5e-4] * 3, [r] * 3, [1e-3] * 3)
    errs = []
    for e in (20 * UM, 5 * UM):
        m = build_mesh(p, e, engine="contour")
        assert_closed(m)
        errs.append((m.volume / (4 / 3 * math.pi * r**3) - 1, m.area / (4 * math.pi * r**2) - 1))
    assert abs(errs[0][0]) < 0.05 and abs(errs[1][0]) < 0.015
    assert abs(errs[1][1]) < 0.02 and abs(errs[1][1]) < abs(errs[0][1]) + 0.005


@pytest.mark.parametrize("phase", ["void", "solid"])
def test_contour_material_only_between_nodes(phase):
    """Review case: a 3 x 3 x 3-node grid whose every node lies in a pore (void) / grain (solid);
    the walls between are thinner than a spacing.  No crash, a closed mesh whose volume moves
    towards the target (flagged if the calibration stops short)."""
    r = 300 * UM
    c = np.array([[50, 50, (24 - 300) % 1000], [50, 50, 27 + 300]]) * UM
    p = PoreSet(
        cell=np.full(3, 1e-3),
        box=np.full(3, 1e-4),
        centres=c,
        semi_axes=np.full((2, 3), r),
        rotations=np.tile(np.eye(3), (2, 1, 1)),
        phase=phase,
    )
    m = build_mesh(p, 50 * UM, engine="contour")
    assert_closed(m)
    info = m.metadata["optiporous"]
    whole, target = 1e-12, info["target_volume_m3"]
    assert 0 < target < whole
    assert abs(m.volume - target) < 0.05 * whole  # not the whole box, not empty
    assert isinstance(info["calibrated"], bool)


def test_contour_faces_exact_in_a_non_cubic_box():
    """Review case: box (1, 0.7, 0.45) mm, spacing 23.3 um: the vertices in the far face planes
    lie exactly on them (index * spacing missed them by an ulp), no sliver triangles."""
    box = np.array([1e-3, 0.7e-3, 0.45e-3])
    p = single([1e-3, 0.35e-3, 0.45e-3], [150 * UM] * 3, [1e-3] * 3, box=box, phase="void")
    m = build_mesh(p, 23.3 * UM, engine="contour")
    assert_closed(m)
    for k in range(3):
        near = np.abs(m.vertices[:, k] - box[k]) < 1e-9
        assert near.any() and np.all(m.vertices[near, k] == box[k])
    assert m.area_faces.min() > 1e-6 * (23.3 * UM) ** 2


def test_the_config_knows_every_registered_engine():
    from optiporous.config.schema import MESH_ENGINES
    from optiporous.geometry.mesh import ENGINE_NAMES

    assert set(ENGINE_NAMES) == set(MESH_ENGINES)

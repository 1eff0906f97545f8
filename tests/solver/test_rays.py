"""Monte-Carlo exchange factors (optiporous.solver.rays) against analytic references."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from optiporous.solver.rays import Exchange, exchange_factors

BOX = np.ones(3)


def plate(axis, c, facing, n=2, box=BOX):
    """The full cross-section of the box at ``axis`` coordinate ``c``, as an n x n grid of
    squares split into triangles, normals towards ``facing`` (+1 / -1) along ``axis``."""
    a, b = [k for k in range(3) if k != axis]
    s = np.linspace(0.0, 1.0, n + 1)
    uu, vv = np.meshgrid(s * box[a], s * box[b], indexing="ij")
    v = np.zeros(((n + 1) ** 2, 3))
    v[:, a], v[:, b], v[:, axis] = uu.ravel(), vv.ravel(), c
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    q = np.stack(
        [idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()],
        axis=1,
    )
    f = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    nz = np.cross(v[f[0, 1]] - v[f[0, 0]], v[f[0, 2]] - v[f[0, 0]])[axis]
    if np.sign(nz) != facing:
        f = f[:, ::-1]
    return v, f


def combine(*parts):
    vs, fs, off = [], [], 0
    for v, f in parts:
        vs.append(v)
        fs.append(f + off)
        off += len(v)
    return np.concatenate(vs), np.concatenate(fs)


def per_source(ex, n):
    """sum_j F_ij + F_i,hot + F_i,cold + lost_i for every source i."""
    return np.bincount(ex.src, ex.fraction, n) + ex.to_hot + ex.to_cold + ex.lost


def group_matrix(ex, groups, ng):
    """A_g F_gh = sum over i in g, j in h of A_i F_ij (area-weighted exchange of groups)."""
    m = np.zeros((ng, ng))
    np.add.at(m, (groups[ex.src], groups[ex.dst]), ex.areas[ex.src] * ex.fraction)
    return m


def inward_sphere(subdivisions=3, radius=0.3, center=(0.5, 0.5, 0.5)):
    s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return s.vertices + np.asarray(center), np.ascontiguousarray(s.faces[:, ::-1])


def spheres(centers, radii, subdivisions=2):
    """Outward-facing icospheres (the void is outside them)."""
    parts = []
    for c, r in zip(centers, radii):
        s = trimesh.creation.icosphere(subdivisions=subdivisions, radius=r)
        parts.append((s.vertices + np.asarray(c), s.faces))
    return combine(*parts)


# 1. parallel plates ---------------------------------------------------------------------
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_parallel_plates_paper_reach_each_other_exactly(axis):
    v, f = combine(plate(axis, 0.3, +1), plate(axis, 0.7, -1))
    n1 = len(f) // 2
    ex = exchange_factors(v, f, BOX, axis, model="paper", rays_per_element=500)
    group = (np.arange(len(f)) >= n1).astype(int)
    to_other = np.bincount(ex.src, ex.fraction * (group[ex.dst] != group[ex.src]), len(f))
    np.testing.assert_allclose(to_other, 1.0, rtol=0, atol=1e-12)
    assert np.all(ex.to_hot == 0) and np.all(ex.to_cold == 0) and np.all(ex.lost == 0)
    assert ex.n_backface == 0 and ex.n_lost == 0
    assert ex.n_rays >= len(f) * 500  # plus the segments after mirrors


def test_parallel_gray_plates_follow_the_two_plate_series():
    eps = 0.5
    v, f = combine(plate(2, 0.3, +1), plate(2, 0.7, -1))
    n1 = len(f) // 2
    ex = exchange_factors(v, f, BOX, 2, model="gray", emissivity=eps, rays_per_element=2500)
    group = (np.arange(len(f)) >= n1).astype(int)
    m = group_matrix(ex, group, 2) / (ex.areas[:n1].sum())  # per unit emission of plate 1
    den = 1.0 - (1.0 - eps) ** 2
    assert m[0, 1] == pytest.approx(eps / den, rel=0.03)  # 2/3
    assert m[0, 0] == pytest.approx((1.0 - eps) * eps / den, rel=0.03)  # 1/3
    assert m[1, 0] == pytest.approx(eps / den, rel=0.03)
    np.testing.assert_allclose(per_source(ex, len(f)), 1.0, atol=1e-12)
    assert np.all(ex.to_hot == 0) and np.all(ex.to_cold == 0)


def test_gray_without_bounces_is_the_paper_model():
    v, f = combine(plate(2, 0.3, +1), plate(2, 0.7, -1))
    ex = exchange_factors(
        v, f, BOX, 2, model="gray", emissivity=0.3, max_bounces=0, rays_per_element=200
    )
    n1 = len(f) // 2
    assert np.all((ex.src < n1) != (ex.dst < n1))  # never reflected back to itself
    np.testing.assert_allclose(per_source(ex, len(f)), 1.0, atol=1e-12)


def test_gray_plates_stop_reflecting_after_max_bounces():
    # one reflection allowed: 1 -> 2 absorbed with eps, else reflected and absorbed at 1
    eps, r = 0.2, 2500
    v, f = combine(plate(2, 0.3, +1), plate(2, 0.7, -1))
    n1 = len(f) // 2
    ex = exchange_factors(
        v, f, BOX, 2, model="gray", emissivity=eps, max_bounces=1, rays_per_element=r
    )
    to_2 = np.bincount(ex.src, ex.fraction * (ex.dst >= n1), len(f))[:n1].mean()
    to_1 = np.bincount(ex.src, ex.fraction * (ex.dst < n1), len(f))[:n1].mean()
    assert to_2 == pytest.approx(eps, abs=5 * np.sqrt(eps * (1 - eps) / (n1 * r)))
    assert to_1 == pytest.approx(1.0 - to_2, abs=1e-12)


def test_origins_are_uniform_on_the_triangle():
    # a cover just above the quarter of a big triangle at its corner v0 intercepts the rays
    # emitted there: 1/4 of them for origins uniform on the big triangle
    r = 40000
    big = (np.array([[0.0, 0, 0.2], [1, 0, 0.2], [0, 1, 0.2]]), np.array([[0, 1, 2]]))
    cover = (
        np.array([[0.0, 0, 0.201], [0.5, 0, 0.201], [0, 0.5, 0.201]]),
        np.array([[0, 2, 1]]),
    )  # faces -z, towards the big one
    v, f = combine(big, cover)
    ex = exchange_factors(v, f, BOX, 2, rays_per_element=r)
    np.testing.assert_allclose(ex.normals, [[0, 0, 1.0], [0, 0, -1.0]], atol=1e-12)
    to_cover = ex.fraction[(ex.src == 0) & (ex.dst == 1)].sum()
    assert to_cover == pytest.approx(0.25, abs=0.01)  # sigma 0.002, rim leak ~0.001
    assert ex.fraction[(ex.src == 1) & (ex.dst == 0)].sum() > 0.99


def test_back_side_hits_are_counted_and_absorbed():
    # the upper plate faces +z too: plate 1 sees its back side (a leak into the solid)
    v, f = combine(plate(2, 0.3, +1), plate(2, 0.7, +1))
    n1 = len(f) // 2
    r = 100
    ex = exchange_factors(v, f, BOX, 2, rays_per_element=r)
    assert ex.n_backface == n1 * r
    np.testing.assert_allclose(np.bincount(ex.src, ex.fraction, len(f))[:n1], 1.0)
    assert np.all(ex.dst[ex.src < n1] >= n1)
    np.testing.assert_allclose(ex.to_cold[n1:], 1.0)  # the upper plate emits upwards


# 2. closed sphere ------------------------------------------------------------------------
@pytest.mark.parametrize("model", ["paper", "gray"])
def test_inside_a_sphere_absorption_is_proportional_to_area(model):
    v, f = inward_sphere(subdivisions=3)
    ex = exchange_factors(v, f, BOX, 2, model=model, emissivity=0.6, rays_per_element=400)
    assert np.all(ex.to_hot == 0) and np.all(ex.to_cold == 0) and ex.n_backface == 0
    c = v[f].mean(axis=1) - 0.5
    octant = (c[:, 0] > 0) * 1 + (c[:, 1] > 0) * 2 + (c[:, 2] > 0) * 4
    n_g = np.bincount(octant, minlength=8)
    area_g = np.bincount(octant, ex.areas, 8)
    # mean fraction of the rays of a triangle in octant g absorbed in octant h: A_h / A
    frac = np.zeros((8, 8))
    np.add.at(frac, (octant[ex.src], octant[ex.dst]), ex.fraction)
    frac /= n_g[:, None]
    np.testing.assert_allclose(frac, np.broadcast_to(area_g / area_g.sum(), (8, 8)), rtol=0.06)
    # single sources too, in the aggregate: upper vs lower hemisphere
    upper = c[:, 2] > 0
    to_upper = np.bincount(ex.src, ex.fraction * upper[ex.dst], len(f))
    assert to_upper.mean() == pytest.approx(ex.areas[upper].sum() / ex.areas.sum(), rel=0.01)


# 3. conservation and reciprocity ----------------------------------------------------------
@pytest.mark.parametrize("model", ["paper", "gray"])
def test_conservation_and_reciprocity_in_a_random_geometry(model):
    rng = np.random.default_rng(7)
    centers, radii = [], []
    while len(centers) < 5:  # non-overlapping spheres, some cut by the box faces
        c, r = rng.uniform(0.1, 0.9, 3), rng.uniform(0.12, 0.2)
        if all(np.linalg.norm(c - c2) > r + r2 + 0.02 for c2, r2 in zip(centers, radii)):
            centers.append(c)
            radii.append(r)
    v, f = spheres(centers, radii, subdivisions=2)
    v = np.clip(v, 0.0, 1.0)
    tri = v[f]
    on_box = np.zeros(len(f), bool)
    for k in range(3):
        on_box |= np.all(tri[:, :, k] == 0.0, axis=1) | np.all(tri[:, :, k] == 1.0, axis=1)
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    keep = ~on_box & (area2 > 1e-12)
    group = np.repeat(np.arange(5), 320)[keep]
    f = f[keep]
    ex = exchange_factors(v, f, BOX, 1, model=model, emissivity=0.5, rays_per_element=300, seed=3)
    total = per_source(ex, len(f))
    np.testing.assert_allclose(total, 1.0, rtol=0, atol=1e-12)
    assert ex.n_lost == 0 and ex.n_backface == 0
    assert np.all(np.diff(ex.src * len(f) + ex.dst) > 0)  # unique, sorted pairs
    m = group_matrix(ex, group, 5)  # A_g F_gh (epsilon cancels)
    emitted = np.bincount(group, ex.areas, 5)
    big = m / emitted[:, None] > 0.03  # F_gh > 0.03 both ways: noise < 3 %
    big &= big.T
    np.fill_diagonal(big, False)
    assert big.sum() >= 6
    np.testing.assert_allclose(m[big], m.T[big], rtol=0.1)
    assert 0.0 < ex.to_hot.mean() < 1.0 and 0.0 < ex.to_cold.mean() < 1.0


# 4. plates --------------------------------------------------------------------------------
def small_triangle(normal, size=0.01, center=(0.5, 0.5, 0.5)):
    normal = np.asarray(normal, float)
    a = np.cross(normal, [1.0, 0, 0] if abs(normal[0]) < 0.9 else [0, 1.0, 0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)  # (a, b, normal) right-handed
    v = np.asarray(center) + size * np.array([-a - b, a - b, b])
    return v, np.array([[0, 1, 2]])


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_triangle_facing_the_plates_sends_everything_there(axis):
    e = np.eye(3)[axis]
    box = np.array([1.0, 1.5, 0.7])
    for sign, want in [(+1, "cold"), (-1, "hot")]:
        v, f = small_triangle(sign * e, center=box / 2)
        ex = exchange_factors(v, f, box, axis, rays_per_element=2000)
        np.testing.assert_allclose(ex.normals[0], sign * e, atol=1e-12)
        assert ex.areas[0] == pytest.approx(2 * 0.01**2)
        got = ex.to_cold if want == "cold" else ex.to_hot
        other = ex.to_hot if want == "cold" else ex.to_cold
        assert got[0] == 1.0 and other[0] == 0.0 and len(ex.src) == 0


def test_triangle_facing_a_side_face_mirrors_half_to_each_plate():
    r = 20000
    v, f = small_triangle([1.0, 0, 0])
    ex = exchange_factors(v, f, BOX, 2, rays_per_element=r)
    sigma = np.sqrt(0.25 / r)
    assert ex.to_hot[0] == pytest.approx(0.5, abs=5 * sigma)
    assert ex.to_cold[0] == pytest.approx(0.5, abs=5 * sigma)
    assert ex.to_hot[0] + ex.to_cold[0] > 0.99  # few come back to it or get lost
    assert ex.n_rays > 1.5 * r  # mirror segments are traced
    assert ex.lost[0] < 0.005 and ex.n_lost == round(ex.lost[0] * r)
    assert per_source(ex, 1)[0] == pytest.approx(1.0, abs=1e-12)
    # without mirrors every ray that reaches a side face is lost
    ex0 = exchange_factors(v, f, BOX, 2, rays_per_element=2000, max_mirrors=0)
    assert ex0.lost[0] > 0.5 and ex0.n_lost == round(ex0.lost[0] * 2000)
    assert per_source(ex0, 1)[0] == pytest.approx(1.0, abs=1e-12)


# 5. reproducibility -----------------------------------------------------------------------
def test_same_seed_same_result_other_seed_differs():
    v, f = inward_sphere(subdivisions=1)
    v2, f2 = small_triangle([0, 0, 1.0], center=(0.5, 0.5, 0.9))
    v, f = combine((v * 0.5 + 0.1, f), (v2, f2))
    kw = dict(model="gray", emissivity=0.7, rays_per_element=50)
    a = exchange_factors(v, f, BOX, 2, seed=11, **kw)
    b = exchange_factors(v, f, BOX, 2, seed=11, **kw)
    c = exchange_factors(v, f, BOX, 2, seed=12, **kw)
    for name in ("src", "dst", "fraction", "to_hot", "to_cold", "lost"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.n_rays == b.n_rays
    assert not (len(a.fraction) == len(c.fraction) and np.array_equal(a.fraction, c.fraction))
    # batching changes the random stream but not the statistics or the bookkeeping
    d = exchange_factors(v, f, BOX, 2, seed=11, batch=37, **kw)
    np.testing.assert_allclose(per_source(d, len(f)), 1.0, atol=1e-12)
    assert abs(d.to_cold.mean() - a.to_cold.mean()) < 0.05


def test_tracing_started_ahead_equals_the_synchronous_call():
    # the conduction solve runs while helper threads trace; the result must not change
    from optiporous.solver.rays import start_exchange_factors

    v, f = inward_sphere(subdivisions=2)
    kw = dict(model="gray", emissivity=0.6, rays_per_element=40, seed=5, batch=500)
    pending = start_exchange_factors(v, f, BOX, 1, helpers=1, **kw)
    busy = sum(
        np.linalg.norm(np.random.default_rng(i).random((400, 400)) @ np.ones(400))
        for i in range(20)
    )  # the caller works while a helper traces
    ahead = pending.result()
    sync = exchange_factors(v, f, BOX, 1, **kw)
    assert busy > 0 and ahead.n_rays == sync.n_rays
    for name in ("src", "dst", "fraction", "to_hot", "to_cold", "lost"):
        np.testing.assert_array_equal(getattr(ahead, name), getattr(sync, name))


def test_the_number_of_threads_does_not_change_the_result(monkeypatch):
    # the rays are traced in fixed ranges with their own random streams; one thread and a
    # pool of threads must give the same numbers
    from optiporous.solver.rays import pool

    v, f = inward_sphere(subdivisions=2)
    kw = dict(model="gray", emissivity=0.6, rays_per_element=40, seed=5, batch=500)
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    pooled = exchange_factors(v, f, BOX, 1, **kw)
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert pool.usable_threads() == 1
    serial = exchange_factors(v, f, BOX, 1, **kw)
    assert pooled.n_rays == serial.n_rays > 40 * len(f)  # reflections traced as well
    for name in ("src", "dst", "fraction", "to_hot", "to_cold", "lost"):
        np.testing.assert_array_equal(getattr(pooled, name), getattr(serial, name))


def test_result_is_frozen_and_read_only():
    v, f = small_triangle([0, 0, 1.0])
    ex = exchange_factors(v, f, BOX, 2, rays_per_element=4)
    assert isinstance(ex, Exchange)
    with pytest.raises(AttributeError):
        ex.n_rays = 0
    with pytest.raises(ValueError):
        ex.to_cold[0] = 0.0
    assert ex.src.dtype == np.int64 and ex.fraction.dtype == np.float64
    assert ex.trace_s > 0 and ex.rays_per_s > 0


def test_empty_faces_give_an_empty_result():
    ex = exchange_factors(np.zeros((0, 3)), np.zeros((0, 3), int), BOX, 0)
    assert len(ex.src) == len(ex.to_hot) == len(ex.areas) == 0
    assert ex.normals.shape == (0, 3) and ex.n_rays == 0


# 6. bad inputs ----------------------------------------------------------------------------
V, F = small_triangle([0, 0, 1.0])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(vertices=np.zeros((3, 2))), r"vertices must be a real \(V, 3\) array.*\(3, 2\)"),
        (dict(vertices=V.astype(complex)), r"vertices must be a real .*complex"),
        (dict(vertices=np.where(V == V[0, 0], np.nan, V)), r"vertices must be finite"),
        (dict(faces=F.astype(float)), r"faces must be an integer \(F, 3\) array.*float64"),
        (dict(faces=np.array([[0, 1]])), r"faces must be an integer \(F, 3\).*\(1, 2\)"),
        (dict(faces=np.array([[0, 1, 3]])), r"faces must index vertices 0\.\.2.*3"),
        (dict(faces=np.array([[0, 1, 1]])), r"triangles must have a nonzero area.*1 are degen"),
        (dict(box=np.ones(2)), r"box must be 3 edge lengths"),
        (dict(box=np.array([1.0, -1.0, 1.0])), r"box edges must be positive.*-1\.0"),
        (dict(vertices=V + 1.0), r"triangles must lie in the box"),
        (dict(axis=3), r"axis must be 0, 1 or 2.*3"),
        (dict(axis=1.0), r"axis must be 0, 1 or 2.*1\.0"),
        (dict(emissivity=0.0), r"emissivity must be a number in \(0, 1\].*0\.0"),
        (dict(emissivity=1.5), r"emissivity must be a number in \(0, 1\].*1\.5"),
        (dict(model="black"), r"model must be 'paper' or 'gray'.*'black'"),
        (dict(rays_per_element=0), r"rays_per_element must be an integer >= 1.*0"),
        (dict(rays_per_element=2.5), r"rays_per_element must be an integer >= 1.*2\.5"),
        (dict(max_bounces=-1), r"max_bounces must be an integer >= 0.*-1"),
        (dict(max_mirrors=-2), r"max_mirrors must be an integer >= 0.*-2"),
        (dict(batch=0), r"batch must be an integer >= 1.*0"),
    ],
)
def test_bad_inputs_raise_value_error(kwargs, match):
    args = dict(vertices=V, faces=F, box=BOX, axis=2)
    args.update(kwargs)
    kw = {k: args.pop(k) for k in list(args) if k not in ("vertices", "faces", "box", "axis")}
    with pytest.raises(ValueError, match=match):
        exchange_factors(args["vertices"], args["faces"], args["box"], args["axis"], **kw)


def test_rays_per_triangle_array_with_zeros():
    """A number of rays per triangle: zero-ray triangles get zero fractions, the others
    still conserve their rays."""
    import numpy as np

    from optiporous.solver.rays import exchange_factors

    L = 1.0
    v = np.array(
        [
            [0.3, 0, 0],
            [0.3, L, 0],
            [0.3, L, L],
            [0.3, 0, L],
            [0.7, 0, 0],
            [0.7, L, 0],
            [0.7, L, L],
            [0.7, 0, L],
        ],
        dtype=float,
    )
    f = np.array([[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6]])
    ex = exchange_factors(v, f, np.full(3, L), 0, rays_per_element=np.array([50, 0, 7, 3]))
    total = np.bincount(ex.src, weights=ex.fraction, minlength=4) + ex.to_hot + ex.to_cold
    assert np.allclose(total, [1, 0, 1, 1])
    assert set(ex.src.tolist()) == {0, 2, 3}
    assert ex.n_rays >= 60

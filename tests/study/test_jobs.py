"""Job resolution: seeds, ids (stable under formatting, sensitive to content), fast path."""

from __future__ import annotations

import copy

import pytest
from study_helpers import BASE, write_study

from optiporous.config.job import job_config_from_dict, job_config_to_dict
from optiporous.study.jobs import job_id, replicate_seeds
from optiporous.study.schema import load_study
from optiporous.study.space import set_dotted

LINE = "geometry.pores.expansion: {values: [1.0, 1.2]}"


def _ids(tmp_path, text, name="s.yaml"):
    return [j.id for j in load_study(write_study(tmp_path, text, name=name)).jobs]


def _naive_ids(study):
    """Ids the slow way: deep-copy the base, set the values and the seed, parse, hash."""
    out = []
    for p in range(len(study.space)):
        for r, seed in enumerate(replicate_seeds(study.seed, study.replicates)):
            d = copy.deepcopy(study.base)
            for k, v in zip(study.space.keys, study.space.values(p)):
                set_dotted(d, k, v)
            set_dotted(d, "geometry.seed", seed)
            out.append(job_id(job_config_from_dict(d, base_dir=study.source.parent)))
    return out


def test_seeds_are_common_random_numbers(tmp_path):
    st = load_study(write_study(tmp_path, BASE))
    seeds = [(j.point, j.replicate, j.seed) for j in st.jobs]
    assert [s for _, r, s in seeds if r == 0] == [seeds[0][2]] * 2
    assert seeds[0][2] != seeds[1][2]
    assert [s for *_, s in seeds[:2]] == replicate_seeds(3, 2)
    cfg = st.jobs.job_config(st.jobs[3])
    assert cfg.geometry.seed == st.jobs[3].seed and cfg.geometry.pores.expansion == 1.2


def test_ids_ignore_formatting_order_units_and_metadata(tmp_path):
    ids = _ids(tmp_path, BASE)
    assert len(set(ids)) == 4
    variants = [
        BASE.replace("seed: 3", "seed: 3\n# a comment"),
        BASE.replace("porosity: 0.5", "porosity: 5e-1"),
        BASE.replace("diameter: 100 um", "diameter: 0.1 mm"),
        BASE.replace("{values: [1.0, 1.2]}", "{values: [1, 1.2]}"),
        BASE.replace(
            "    packing: {equilibration_collisions: 5, growth_rate: 0.05}",
            "    packing: {growth_rate: 0.05, equilibration_collisions: 5}",
        ),
        BASE.replace("study: t", "study: another_name").replace(
            "executor: {kind: serial}", "executor: {kind: process, workers: 2}\non_error: stop"
        ),
        # the same key order change at the top level
        BASE.replace("replicates: 2\nseed: 3\n", "seed: 3\nreplicates: 2\n"),
        # an explicit default is the same job
        BASE.replace("porosity: 0.5", "porosity: 0.5\n      asphericity: 1.0"),
    ]
    for i, text in enumerate(variants):
        assert _ids(tmp_path, text, name=f"v{i}.yaml") == ids, text


@pytest.mark.parametrize(
    "old, new",
    [
        ("porosity: 0.5", "porosity: 0.51"),
        ("diameter: 100 um", "diameter: 101 um"),
        ("growth_rate: 0.05", "growth_rate: 0.04"),
        ("resolution: 40 um", "resolution: 20 um"),
        ("radiation: {enabled: false}", "radiation: {enabled: true}"),
        ("seed: 3", "seed: 4"),
    ],
)
def test_ids_change_with_any_job_change(tmp_path, old, new):
    ids = _ids(tmp_path, BASE)
    other = _ids(tmp_path, BASE.replace(old, new), name="o.yaml")
    assert not set(ids) & set(other)


def test_ids_depend_on_the_result_schema(tmp_path, monkeypatch):
    from optiporous.study import jobs

    ids = _ids(tmp_path, BASE)
    monkeypatch.setattr(jobs, "RESULT_SCHEMA", "job-999")
    assert not set(ids) & set(_ids(tmp_path, BASE))


def test_more_replicates_keep_the_existing_ids(tmp_path):
    ids = _ids(tmp_path, BASE)
    more = _ids(tmp_path, BASE.replace("replicates: 2", "replicates: 3"), name="m.yaml")
    assert set(ids) < set(more) and len(more) == 6


@pytest.mark.parametrize(
    "design",
    [
        LINE,
        "geometry.pores.expansion: {linspace: [1.0, 1.3, 4]}\n    solver.k_gas: {values: "
        "[20 mW/m/K, 0.03]}",
        "geometry.pores.size_distribution: {values: [{kind: monodisperse, diameter: 100 um}, "
        "{kind: lognormal, median_diameter: 80 um, sigma: 0.3}]}",
        "geometry.pores.size_distribution.kind: {values: [monodisperse]}\n"
        "    geometry.pores.orientation: {values: [random, {polar: 90 deg}]}",
        # a key below a value the base gives as a name: resolved point by point
        "geometry.pores.orientation.polar: {values: [0 deg, 90 deg]}\n"
        "    geometry.pores.asphericity: {values: [1.5, 2]}",
    ],
)
def test_fast_resolution_equals_the_naive_one(tmp_path, design):
    st = load_study(write_study(tmp_path, BASE.replace(LINE, design)))
    assert [j.id for j in st.jobs] == _naive_ids(st)
    for j in st.jobs:  # the config a job runs is the one its id hashes
        assert job_id(st.jobs.job_config(j)) == j.id
        assert job_config_to_dict(st.jobs.job_config(j)) == st.jobs.config(j)


def test_sampled_and_zipped_designs_resolve_like_the_naive_way(tmp_path):
    design = (
        "  sampler:\n    kind: sobol\n    n: 8\n    seed: 2\n    bounds: "
        "{geometry.pores.porosity: [0.3, 0.6], geometry.pores.size_distribution.diameter:"
        " [80 um, 120 um]}\n  zip:\n    geometry.pores.expansion: {values: [1.0, 1.1]}\n"
        "    solver.k_gas: {values: [0.02, 0.03]}\n"
    )
    text = BASE.replace("  product:\n    " + LINE + "\n", design)
    st = load_study(write_study(tmp_path, text))
    assert len(st.jobs) == 8 * 2 * 2
    assert [j.id for j in st.jobs] == _naive_ids(st)
    d = st.jobs.design(st.jobs[0])
    assert 80e-6 <= d["geometry.pores.size_distribution.diameter"] < 120e-6  # SI values


def test_design_values_are_shown_in_si(tmp_path):
    st = load_study(
        write_study(
            tmp_path,
            BASE.replace(
                LINE,
                "geometry.pores.size_distribution.diameter: {values: [50 um, 0.1 mm]}\n"
                "    solver.direction: {values: [x, z]}",
            ),
        )
    )
    assert [tuple(st.jobs.design(j).values()) for j in st.jobs][::2] == [
        (5e-05, "x"),
        (5e-05, "z"),
        (1e-04, "x"),
        (1e-04, "z"),
    ]


def test_a_range_of_plain_numbers_gives_the_ids_of_the_same_values(tmp_path):
    # a generated int enters the job as its field's float: range, linspace and values of the
    # same numbers are the same jobs
    ids = {}
    for name, spec in (
        ("range", "{range: [300, 400, 50]}"),
        ("values", "{values: [300, 350, 400]}"),
        ("floats", "{values: [300.0, 350.0, 400.0]}"),
        ("linspace", "{linspace: [300, 400, 3]}"),
        ("units", "{values: [300 K, 350 K, 400 K]}"),
    ):
        st = load_study(
            write_study(tmp_path, BASE.replace(LINE, "solver.T_hot: " + spec), name=f"{name}.yaml")
        )
        ids[name] = [j.id for j in st.jobs]
        assert ids[name] == _naive_ids(st)
        assert all(isinstance(st.jobs.config(j)["solver"]["T_hot"], float) for j in st.jobs)
    assert len({tuple(v) for v in ids.values()}) == 1


def test_zipped_coupled_keys_are_checked_together(tmp_path):
    """A zip of T_hot with T_cold is valid where each pair is, although 1005 K alone is no
    valid T_cold against the base's T_hot of 15 degC (it was refused: each value was checked
    against the base alone); an invalid pair is still refused, naming its line."""
    from optiporous.errors import ConfigError

    zipped = (
        "  zip:\n    solver.T_hot: {values: [15 degC, 1005 K]}\n"
        "    solver.T_cold: {values: [5 degC, %s]}\n"
    )
    text = BASE.replace("  product:\n    " + LINE + "\n", zipped % "995 K")
    st = load_study(write_study(tmp_path, text))
    assert [
        (c["solver"]["T_hot"], c["solver"]["T_cold"]) for c in (st.jobs.config(j) for j in st.jobs)
    ][::2] == [(288.15, 278.15), (1005.0, 995.0)]
    assert [j.id for j in st.jobs] == _naive_ids(st)
    bad = BASE.replace("  product:\n    " + LINE + "\n", zipped % "1010 K")
    with pytest.raises(
        ConfigError,
        match=r"bad\.yaml:15: design\.zip\.solver\.T_hot\.values\[1\]"
        r".*must satisfy T_hot > T_cold \(T_cold = 1010 K\)",
    ):
        load_study(write_study(tmp_path, bad, name="bad.yaml"))


def _zip(*lines):
    return "  zip:\n" + "".join(f"    {x}\n" for x in lines)


def _sampler(kind, n, bounds):
    return f"  sampler:\n    kind: {kind}\n    n: {n}\n    seed: 5\n    bounds: {{{bounds}}}\n"


_PRODUCT = "  product:\n    " + LINE + "\n"


@pytest.mark.parametrize(
    "design",
    [
        _PRODUCT,
        # product of a nested key with units and a key with a unit string in degrees
        "  product:\n    geometry.pores.size_distribution.diameter: {values: [80 um, 0.1 mm]}\n"
        "    geometry.pores.orientation: {values: [random, {polar: 30 deg}]}\n"
        "    geometry.pores.asphericity: {linspace: [1, 2, 3]}\n",
        # a key below a value the base gives as a name (not local: point by point), a value
        # repeated (the third point was resolved with the second value, 0 deg, and shown as 30 deg)
        "  product:\n    geometry.pores.orientation.polar: {values: [0 deg, 0 deg, 30 deg]}\n"
        "    solver.k_gas: {values: [20 mW/m/K, 0.03]}\n",
        # zip with partners (coupled temperatures), times a product
        _zip(
            "solver.T_hot: {values: [15 degC, 1005 K, 400 K]}",
            "solver.T_cold: {values: [5 degC, 995 K, 300 K]}",
            "geometry.pores.expansion: {linspace: [1.0, 1.2, 3]}",
        )
        + "  product:\n    solver.direction: {values: [x, z]}\n",
        # samples with units, integers and log bounds
        _sampler(
            "lhs",
            6,
            "geometry.pores.porosity: [0.3, 0.6], "
            "geometry.pores.size_distribution.diameter: [80 um, 120 um], "
            "geometry.pores.asphericity: [1, 3, log]",
        ),
        _sampler("sobol", 4, "solver.T_hot: [300 K, 400 K], geometry.pores.expansion: [1.0, 1.3]")
        + "  product:\n    solver.direction: {values: [x, z]}\n",
        # whole mappings as values, a range of integers, repeated values
        "  product:\n    geometry.pores.size_distribution: {values: [{kind: monodisperse, "
        "diameter: 100 um}, {kind: lognormal, median_diameter: 80 um, sigma: 0.3}]}\n"
        "    solver.T_hot: {range: [300, 400, 50]}\n"
        "    geometry.pores.porosity: {values: [0.4, 0.5, 0.4]}\n",
    ],
)
@pytest.mark.parametrize("replicates", [1, 3])
def test_the_fast_path_gives_the_plain_implementations_jobs(tmp_path, design, replicates):
    text = BASE.replace(_PRODUCT, design).replace("replicates: 2", f"replicates: {replicates}")
    _fast_equals_plain(tmp_path, text)


def test_the_fast_path_with_a_conductivity_curve_in_temperature(tmp_path):
    """k_gas: air in the base: a temperature sweep changes k_gas too (the first value is the
    base's, so it looks local; every other value must still move k_gas)."""
    text = BASE.replace(
        "    radiation: {enabled: false}\n", "    radiation: {enabled: false}\n    k_gas: air\n"
    ).replace(_PRODUCT, "  product:\n    solver.T_hot: {values: [288.15 K, 400 K, 600 K]}\n")
    st = _fast_equals_plain(tmp_path, text)
    k = [st.jobs.config(j)["solver"]["k_gas"] for j in st.jobs]
    assert len(set(k)) == 3


def _fast_equals_plain(tmp_path, text):
    from optiporous.config.load import Context
    from optiporous.study.jobs import resolve_jobs

    st = load_study(write_study(tmp_path, text))
    plain = resolve_jobs(
        Context("<plain>", base_dir=st.source.parent),
        st.base,
        st.base_config,
        st.space,
        st.replicates,
        st.seed,
        fast=False,
    )
    fast = st.jobs
    assert len(fast) == len(plain) == len(st.space) * st.replicates
    assert [j.id for j in fast] == [j.id for j in plain]
    assert [(j.index, j.point, j.replicate, j.seed) for j in fast] == [
        (j.index, j.point, j.replicate, j.seed) for j in plain
    ]
    for a, b in zip(fast, plain):
        assert fast.config(a) == plain.config(b)
        assert fast.design(a) == plain.design(b)
    return st

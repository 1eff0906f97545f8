"""The config reference (docs/config.md): generated from the specs, committed current, every
key with its documented type, unit, default and range, and printed by the CLI."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from optiporous.analysis.config import IMAGE_REFERENCE, SPHERES, STATISTICS
from optiporous.analysis.image_source import IMAGE
from optiporous.analysis.replicate_config import REPLICATE
from optiporous.cli import main
from optiporous.config.job import GEOMETRY, MESH, PACKING, PORES, RADIATION, SOLVER, TEXTURE
from optiporous.config.load import Section, accepted
from optiporous.config.psd import SIZE_DISTRIBUTIONS
from optiporous.config.reference import JOB_REFERENCE, reference_markdown
from optiporous.optimize.spec import OPTIMIZE_REFERENCE
from optiporous.study.schema import EXECUTOR, STUDY_REFERENCE

DOC = Path(__file__).resolve().parents[2] / "docs" / "config.md"
KINDS = (JOB_REFERENCE, STUDY_REFERENCE, OPTIMIZE_REFERENCE, IMAGE_REFERENCE)
COLUMNS = ("Key", "Type", "Unit", "Default", "Allowed", "Meaning")


@pytest.fixture(scope="module")
def text() -> str:
    return reference_markdown(KINDS)


@pytest.fixture(scope="module")
def rows(text) -> dict[str, list[dict[str, str]]]:
    """Every table row by its dotted key (a key of several size distributions has several)."""
    out: dict[str, list[dict[str, str]]] = {}
    for line in text.splitlines():
        if line.startswith("| `"):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
            row = dict(zip(COLUMNS, cells, strict=True))
            out.setdefault(row["Key"].strip("`"), []).append(row)
    return out


def test_the_committed_reference_is_current(text):
    committed = DOC.read_text(encoding="utf-8") if DOC.is_file() else "<missing>"
    assert committed == text, (
        "docs/config.md is stale: run `optiporous config --reference > docs/config.md`"
    )


def test_the_cli_prints_the_reference(text, capsys):
    assert main(["config", "--reference"]) == 0
    assert capsys.readouterr().out == text
    with pytest.raises(SystemExit) as exc:  # the flag is what the command does
        main(["config"])
    assert exc.value.code == 2


def test_the_header_says_how_units_and_paths_read(text):
    head = text.split("\n## ", 1)[0]
    assert "optiporous config --reference > docs/config.md" in head
    for example in ("`75 um`", "`45 deg`", "`15 degC` (= 288.15 K)"):
        assert example in head
    assert "length in m (m, mm, um, nm)" in head
    assert "`output` is relative to the working directory" in head
    assert "`image.path` is relative to the folder of the image config" in head
    assert "`geometry.pores_file` is relative to the folder of the file it is written in" in head


def test_known_keys_with_their_default_unit_and_range(rows):
    (growth,) = rows["geometry.packing.growth_rate"]
    assert (growth["Default"], growth["Allowed"]) == ("`0.05`", "0 < growth_rate <= 1")
    (replica,) = rows["replicate.packing.equilibration_collisions"]  # its own default
    assert replica["Default"] == "`20`"
    assert rows["geometry.packing.equilibration_collisions"][0]["Default"] == "`50`"
    (res,) = rows["solver.resolution"]
    assert res["Type"] == "length" and res["Unit"].startswith("m (m, mm, um, nm")
    assert (res["Default"], res["Allowed"]) == ("`1e-05 m`", "resolution > 0 m")
    (polar,) = rows["geometry.pores.orientation.polar"]
    assert (polar["Default"], polar["Allowed"]) == ("*required*", "0 deg <= polar <= 180 deg")
    assert polar["Unit"].startswith("rad (deg, rad")
    (t_hot,) = rows["solver.T_hot"]
    assert t_hot["Default"] == "`288.15 K`" and "degC" in t_hot["Unit"]
    (particles,) = rows["solver.particles"]
    assert particles["Allowed"] == "`auto`, `arithmetic`, `laminate`, `centre`"
    (n_spheres,) = rows["geometry.packing.n_spheres"]
    assert n_spheres["Type"] == "integer or `null`" and n_spheres["Default"] == "`null`"
    (seed,) = rows["optimize.seed"]  # no default of its own: the study's seed
    assert seed["Default"] == "—" and "study's `seed`" in seed["Meaning"]


def test_every_key_of_the_specs_has_a_row(rows):
    sections: dict[str, Section] = {
        "geometry": GEOMETRY,
        "geometry.pores": PORES,
        "geometry.pores.texture": TEXTURE,
        "geometry.packing": PACKING,
        "solver": SOLVER,
        "solver.radiation": RADIATION,
        "mesh": MESH,
        "executor": EXECUTOR,
        "image": IMAGE,
        "spheres": SPHERES,
        "statistics": STATISTICS,
        "replicate": REPLICATE,
        "replicate.packing": PACKING,
    }
    missing = [
        f"{prefix}.{f.name}"
        for prefix, spec in sections.items()
        for f in spec.fields
        if f"{prefix}.{f.name}" not in rows
    ]
    assert not missing


def test_each_size_distribution_has_its_table(text, rows):
    for kind, spec in SIZE_DISTRIBUTIONS.items():
        head = f"### `geometry.pores.size_distribution` (`kind: {kind}`)"
        assert head in text
        table = text.split(head, 1)[1].split("\n### ", 1)[0]
        for f in spec.fields:
            assert f"| `geometry.pores.size_distribution.{f.name}` |" in table, (kind, f.name)
    kinds = rows["geometry.pores.size_distribution.kind"]
    assert sorted(r["Allowed"].strip("`") for r in kinds) == sorted(SIZE_DISTRIBUTIONS)


def _walk(path: str, spec: Section, seen: set[int]):
    """Every field below ``spec`` with its dotted key (each section once)."""
    if id(spec) in seen:
        return
    seen.add(id(spec))
    for f in spec.fields:
        key = f"{path}.{f.name}".lstrip(".")
        yield key, spec, f
        value = accepted(f.parse)
        if value is not None and value.section is not None:
            yield from _walk(key, value.section, seen)
        for v in (value.variants or {}).values() if value is not None else ():
            yield from _walk(key, v, seen)


def test_every_key_says_what_it_means_and_accepts():
    """A key added without a ``doc`` or with a parser that declares nothing fails here."""
    seen: set[int] = set()
    undocumented, undeclared, rules = [], [], []
    for kind in KINDS:
        for key, spec, f in _walk(".".join(kind.prefix), kind.section, seen):
            if not f.doc:
                undocumented.append(key)
            if accepted(f.parse) is None and f.store:  # a tag (kind) is no value
                undeclared.append(key)
            rules += [f"{key}: {c.keys}" for c in spec.checks if not c.doc]
    assert not undocumented, "keys without a doc: " + ", ".join(undocumented)
    assert not undeclared, "parsers without accepts(Value(...)): " + ", ".join(undeclared)
    assert not rules, "checks without a doc: " + ", ".join(sorted(set(rules)))
    for kind in KINDS:
        assert kind.section.doc, kind.title

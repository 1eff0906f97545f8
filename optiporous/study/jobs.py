"""Jobs of a study: fully resolved job configs, their seeds and their ids.

A job is the study's ``base`` with the values of one design point set at their dotted keys and
the seed of one replicate at ``geometry.seed``. Replicate ``r`` gets the seed
``SeedSequence(root).generate_state(replicates)[r] % 2**31`` at every design point (common
random numbers: differences between design points are not blurred by different packings).

The job id is the SHA-256 (first 16 hex digits) of the canonical JSON of the resolved config
(:func:`optiporous.config.job.job_config_to_dict`: SI numbers, sorted keys, no whitespace)
together with :data:`RESULT_SCHEMA`. Key order, units and float spelling (``0.5`` or ``5e-1``,
``500 um`` or ``0.5 mm``) do not change it; any change of the job does; the study's name,
output folder, executor and comments do not enter it.

Resolution is cheap enough for ``optiporous plan`` on 10,000 jobs: the base is validated once;
each *distinct* value of each design key is validated once (problems name its file:line); a
design point is then the canonical base with the canonical values substituted, and
(optionally) validated as a whole for rules across keys, such as the lattice spacing versus
the box. A key whose value changes the config elsewhere than at the key (a size distribution's
``kind``, say) falls back to resolving its design points one by one.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from optiporous.config.job import job_config_from_dict, job_config_to_dict, parse_job
from optiporous.config.load import FAILED, Context, KeyPath, format_path
from optiporous.config.units import text_to_si
from optiporous.study.space import DesignSpace, get_dotted, with_dotted

__all__ = ["RESULT_SCHEMA", "Job", "JobSet", "config_id", "job_id", "replicate_seeds",
           "resolve_jobs"]

#: Version of the result a job produces; part of every job id (bump it when a job's
#: results change meaning, so that stored results are recomputed).
RESULT_SCHEMA = "job-3"

_ABSENT = object()
_MAX_REPORTED = 8      # problems shown per design axis / for the combinations


def config_id(config: dict[str, Any]) -> str:
    """Job id of a canonical job config dict (see the module docstring)."""
    text = json.dumps({"schema": RESULT_SCHEMA, "job": config},
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def job_id(cfg) -> str:
    """Job id of a :class:`~optiporous.config.schema.JobConfig`."""
    return config_id(job_config_to_dict(cfg))


def replicate_seeds(root_seed: int, replicates: int) -> list[int]:
    """Seed of each replicate, derived from the root seed with ``numpy.random.SeedSequence``."""
    return [int(s) % (2**31) for s in
            np.random.SeedSequence(root_seed).generate_state(replicates).tolist()]


@dataclass(frozen=True, slots=True)
class Job:
    """One job of a study.

    Attributes
    ----------
    index
        Position in the study (design point major, replicate minor).
    id
        Hash of the resolved config (the folder name under ``output/jobs``).
    point
        Index of the design point.
    replicate
        Replicate number (0-based).
    seed
        ``geometry.seed`` of the job.
    """

    index: int
    id: str
    point: int
    replicate: int
    seed: int


class JobSet:
    """The jobs of a study with their design values and (lazily built) configs.

    Parameters
    ----------
    keys
        Dotted design keys.
    design
        Display value of every key at every design point (SI number, bool or name; JSON text
        for a mapping).
    configs
        Canonical job config dict of every design point (seed not yet set).
    jobs
        The jobs, in study order.
    """

    def __init__(self, keys: list[str], design: list[tuple], configs: list[dict],
                 jobs: list[Job]):
        self.keys = keys
        self._design = design
        self._configs = configs
        self.jobs = jobs

    def __len__(self) -> int:
        return len(self.jobs)

    def __iter__(self):
        return iter(self.jobs)

    def __getitem__(self, i: int) -> Job:
        return self.jobs[i]

    @property
    def n_points(self) -> int:
        """Number of design points."""
        return len(self._configs)

    def design(self, job: Job) -> dict[str, Any]:
        """``{dotted key: value}`` of the job's design point."""
        return dict(zip(self.keys, self._design[job.point]))

    def config(self, job: Job) -> dict[str, Any]:
        """Canonical config dict of the job (shares unchanged parts with other jobs: read it,
        do not modify it)."""
        return with_dotted(self._configs[job.point], "geometry.seed", job.seed)

    def job_config(self, job: Job):
        """The job's :class:`~optiporous.config.schema.JobConfig`."""
        return job_config_from_dict(self.config(job), source=f"job {job.id}")


class _Capture(Context):
    """A context that keeps each problem as ``(path, rule, value)`` for re-wording, and
    memoises the parse of every nested mapping *object*.

    Parsing a mapping is a pure function of its key path, its content and its spec (relative
    paths are resolved against one ``base_dir``). Design points are built with
    :func:`~optiporous.study.space.with_dotted`, which shares every mapping that a point does
    not change, so those are parsed once for all points; only the mappings along the swept
    keys and the job itself are parsed again (lists, such as the box, likewise). The memo
    holds the values and parsers, so their ids stay valid; nobody may modify the values.
    Call :meth:`reset` between jobs.
    """

    def __init__(self, base_dir: Path | None):
        super().__init__("<job>", base_dir=base_dir)
        self.found: list[tuple[KeyPath, str, Any]] = []
        self._memo: dict[tuple, tuple] = {}
        self._last: dict[tuple, tuple] = {}

    def reset(self) -> None:
        self.found = []

    def problem(self, path: KeyPath, rule: str, value: Any, *, key: bool = False) -> None:
        self.found.append((tuple(path), rule, value))

    def _memoised(self, path: KeyPath, what: Any, value: Any, parse) -> Any:
        k = (tuple(path), id(what), id(value))
        hit = self._memo.get(k)
        if hit is not None:
            self.found.extend(hit[2])
            return hit[1]
        n = len(self.found)
        out = parse()
        self._memo[k] = (value, out, self.found[n:], what)
        return out

    def section(self, path: KeyPath, value: Any, spec) -> Any:
        if not path:
            return self._changed(path, value, spec)
        return self._memoised(path, spec, value, lambda: self._changed(path, value, spec))

    def _changed(self, path: KeyPath, value: Any, spec) -> Any:
        """Parse a mapping that is not the same object as one parsed before. Where the last
        mapping parsed at this path had the same keys and no problem, only the keys whose value
        is another object are parsed again (a design point changes a few keys); the rules
        across keys and the construction run as usual."""
        if not isinstance(value, dict):
            return super().section(path, value, spec)
        slot = (tuple(path), id(spec))
        last = self._last.get(slot)
        if last is not None and last[0].keys() == value.keys():
            before, parsed = last
            values, failed = dict(parsed), False
            fields = spec.by_name
            for key, raw in value.items():
                if raw is before[key]:
                    continue
                f = fields[key]
                new = None if raw is None and f.nullable else self.run(f.parse, (*path, key), raw)
                failed |= new is FAILED
                if f.store:
                    values[key] = new
        else:
            n = len(self.found)
            values, failed = self._fields(path, value, spec)
            if not failed and len(self.found) == n:
                self._last[slot] = (value, values)   # held: the ids of its values stay valid
        return self._complete(path, value, spec, values, failed)


def _display(canonical: Any, raw: Any) -> Any:
    scalar = (int, float, str, bool, type(None))
    if isinstance(canonical, scalar):
        return canonical
    if isinstance(raw, scalar):
        return raw
    return json.dumps(raw, sort_keys=True, separators=(",", ":"), default=str)


def _value_key(v: Any) -> str:
    return json.dumps(v, sort_keys=True, default=repr) + type(v).__name__


def _is_prefix(short: KeyPath, key: str) -> bool:
    parts = tuple(key.split("."))
    return len(short) <= len(parts) and parts[:len(short)] == short


def _attr(cfg: Any, key: str) -> Any:
    """The parsed value at a dotted key of a JobConfig (``_ABSENT`` if there is none)."""
    for part in key.split("."):
        cfg = getattr(cfg, part, _ABSENT)
        if cfg is _ABSENT:
            return _ABSENT
    return cfg


def resolve_jobs(ctx: Context, base: dict, base_cfg, space: DesignSpace, replicates: int,
                 root_seed: int, *, check_points: bool = True) -> JobSet | None:
    """Resolve and validate every job of a study; problems go to ``ctx``.

    Parameters
    ----------
    ctx
        The study's context (file:line of the design values).
    base
        The study's ``base`` as read (raw values with units).
    base_cfg
        ``base`` parsed (a valid JobConfig).
    space
        The design grammar's points.
    replicates, root_seed
        Replicates per design point and the study's root seed.
    check_points
        Validate every design point as a whole (rules across keys, such as the lattice
        spacing against the box); each distinct value of a key is validated on its own
        anyway (the bounds only, for a sampled key).

    Returns
    -------
    JobSet or None
        None where a problem was found.
    """
    canon_base = job_config_to_dict(base_cfg)
    cap = _Capture(ctx.base_dir)
    ok = True
    # per listed axis: value slot of each value; canonical and display value of each slot.
    # A generated axis (linspace, ..., sampler) is checked at its two ends; its values are
    # converted to SI by the parse of each design point.
    slot_of: list[list[int]] = []
    canon_vals: list[list[Any]] = []
    shown: list[list[Any]] = []
    local: list[bool] = []
    for a in space.axes:
        base_sub = get_dotted(canon_base, a.key, _ABSENT)
        slots: dict[str, int] = {}
        idx: list[int] = []
        cv: list[Any] = []
        dv: list[Any] = []
        is_local, numeric_checked, reported, unknown_done = True, False, 0, False
        checks = list(enumerate(a.ends)) if a.ends is not None else list(enumerate(a.values))
        for i, v in checks:
            # a zipped value is checked with its partners' values of the same index
            coupled = [(b.key, b.values[i]) for b in a.partners] if a.ends is None else []
            if a.ends is None:
                k = "|".join(_value_key(x) for x in (v, *(w for _, w in coupled)))
                if k in slots:
                    idx.append(slots[k])
                    continue
                slots[k] = len(cv)
                idx.append(slots[k])
            doc = with_dotted(base, a.key, v)
            for key, w in coupled:
                doc = with_dotted(doc, key, w)
            cap.reset()
            cfg = parse_job(cap, (), doc)
            if cap.found:
                ok = False
                for path, rule, value in cap.found:
                    if rule.startswith("unknown key") and _is_prefix(path, a.key):
                        if not unknown_done:
                            unknown_done = True
                            ctx.problem(a.at, f"not a key of the job config: "
                                        f"{format_path(path)}: {rule}", path[-1], key=True)
                        continue
                    if unknown_done:
                        continue
                    reported += 1
                    if reported <= _MAX_REPORTED:
                        which = "value" if a.ends is None else (
                            "bound" if a.paths[0][1] == "sampler" else "end value")
                        ctx.problem(a.paths[i], f"the {which} {a.key} = {v!r} gives an "
                                    f"invalid job: {format_path(path)}: {rule}", value)
                cv.append(None)
                dv.append(v)
                continue
            leaf = _attr(cfg, a.key)
            if numeric_checked and isinstance(leaf, (int, float)):
                sub = leaf   # a number is its own canonical form; its kind was checked below
            else:
                canon = job_config_to_dict(cfg)
                sub = get_dotted(canon, a.key, _ABSENT)
                back = with_dotted(canon, a.key, base_sub)
                for key, _ in coupled:          # the partners' keys back to the base too
                    back = with_dotted(back, key, get_dotted(canon_base, key, _ABSENT))
                if sub is _ABSENT or base_sub is _ABSENT or back != canon_base:
                    is_local = False
                numeric_checked |= isinstance(leaf, (int, float))
            cv.append(sub)
            dv.append(_display(None if sub is _ABSENT else sub, v))
        if reported > _MAX_REPORTED:
            ctx.problem(a.at, f"{reported - _MAX_REPORTED} more values of this design key "
                        "give invalid jobs", a.key, key=True)
        slot_of.append(idx if a.ends is None else list(range(len(a.values))))
        canon_vals.append(cv)
        shown.append(dv)
        local.append(is_local)
    if not ok:
        return None

    all_local = all(local)
    generated = [j for j, a in enumerate(space.axes) if a.ends is not None]
    parse_points = (check_points and len(space.keys) > 1) or bool(generated) or not all_local
    # a generated value "<number> <unit>" of a local key enters as its SI number (parsed once
    # per value here, not once per point); plain numbers take the parse (an int may become
    # the float of its field, which the id must see)
    si_of: dict[int, list] = {}
    if all_local:
        for j in generated:
            vals = space.axes[j].values
            si = [text_to_si(v) for v in vals]
            if all(v is not None for v in si):
                si_of[j] = si
    configs: list[dict] = []
    design: list[tuple] = []
    bad, reported = 0, 0
    for p, point in enumerate(space.points):
        slots = [slot_of[j][i] for j, i in enumerate(point)]
        found: list = []
        d = canon_base if all_local else base
        for j, s in enumerate(slots):
            a = space.axes[j]
            d = with_dotted(d, a.key, si_of[j][s] if j in si_of else (
                canon_vals[j][s] if all_local and a.ends is None else a.values[s]))
        if parse_points:
            cap.reset()
            cfg = parse_job(cap, (), d)
            found = cap.found
            if found and si_of:           # say it with the values as written
                raw = canon_base
                for j, s in enumerate(slots):
                    a = space.axes[j]
                    raw = with_dotted(raw, a.key, canon_vals[j][s] if a.ends is None
                                      else a.values[s])
                cap.reset()
                parse_job(cap, (), raw)
                found = cap.found or found
            if found:
                d = canon_base
            elif not all_local:
                d = job_config_to_dict(cfg)
            else:
                for j in generated:   # the SI value of a generated value
                    if j in si_of:
                        continue
                    v = _attr(cfg, space.keys[j])
                    if not isinstance(v, (int, float)):
                        d = job_config_to_dict(cfg)   # not a plain number: the general way
                        break
                    d = with_dotted(d, space.keys[j], v)
        design.append(tuple(shown[j][s] if space.axes[j].ends is None
                            else _display(get_dotted(d, space.keys[j], None),
                                          space.axes[j].values[s])
                            for j, s in enumerate(slots)))
        if found:
            bad += 1
            if reported < _MAX_REPORTED:
                at = ", ".join(f"{k} = {v!r}" for k, v in zip(space.keys, space.values(p)))
                for path, rule, value in found:
                    reported += 1
                    ctx.problem(("design",), f"the design point {at} gives an invalid job: "
                                f"{format_path(path)}: {rule}", value, key=True)
        configs.append(d)
    if bad:
        if bad > reported:
            ctx.problem(("design",), f"{bad} of {len(space.points)} design points give "
                        "invalid jobs (the first ones are listed); change the design so that "
                        "every combination is a valid job, or use zip for coupled keys", bad,
                        key=True)
        return None

    seeds = replicate_seeds(root_seed, replicates)
    # where a point differs from the base only in its design values, its canonical text is
    # the base's with those values (and the seed) filled in: the same text as json.dumps,
    # without encoding the whole config again for every job
    template = _IdTemplate(canon_base, list(space.keys)) if all_local else None
    jobs: list[Job] = []
    for p, d in enumerate(configs):
        geo = d["geometry"]
        leaves = ([get_dotted(d, k, _ABSENT) for k in space.keys]
                  if template is not None and d is not canon_base else None)
        for r, seed in enumerate(seeds):
            text = template.text(leaves + [seed]) if leaves is not None else None
            if text is None:
                jd = {**d, "geometry": {**geo, "seed": seed}}
                jobs.append(Job(len(jobs), config_id(jd), p, r, seed))
            else:
                jobs.append(Job(len(jobs), hashlib.sha256(text.encode()).hexdigest()[:16],
                                p, r, seed))
    return JobSet(list(space.keys), design, configs, jobs)


def _scalar_json(v: Any) -> str | None:
    """``json.dumps(v)`` of a plain scalar; None for anything else."""
    if v is None or isinstance(v, bool):
        return "null" if v is None else ("true" if v else "false")
    if isinstance(v, int):
        return int.__repr__(v)
    if isinstance(v, float):
        return float.__repr__(v) if math.isfinite(v) else None
    if isinstance(v, str):
        return json.dumps(v)
    return None


class _IdTemplate:
    """The canonical id text of ``base`` with its values at ``keys`` and ``geometry.seed``
    left open (see :func:`config_id`)."""

    def __init__(self, base: dict, keys: list[str]):
        marks = [f"\x00{i}\x00" for i in range(len(keys) + 1)]
        self.ok, self.order, self.pieces = False, [], []
        d = base
        try:
            for key, mark in zip([*keys, "geometry.seed"], marks):
                d = with_dotted(d, key, mark)
        except (TypeError, KeyError, AttributeError):   # e.g. a key below another one
            return
        text = json.dumps({"schema": RESULT_SCHEMA, "job": d}, sort_keys=True,
                          separators=(",", ":"))
        tokens = [json.dumps(m) for m in marks]
        found = [(text.find(t), i) for i, t in enumerate(tokens)]
        self.ok = all(pos >= 0 and text.count(tokens[i]) == 1 for pos, i in found)
        if not self.ok:
            return
        self.order = [i for _, i in sorted(found)]
        rest = text
        for i in self.order:
            head, rest = rest.split(tokens[i], 1)
            self.pieces.append(head)
        self.pieces.append(rest)

    def text(self, values: list[Any]) -> str | None:
        """The id text with ``values`` (design values, then the seed) filled in; None where a
        value is not a plain scalar (the caller encodes the whole config)."""
        if not self.ok:
            return None
        out = [self.pieces[0]]
        for n, i in enumerate(self.order):
            enc = _scalar_json(values[i])
            if enc is None:
                return None
            out.append(enc)
            out.append(self.pieces[n + 1])
        return "".join(out)

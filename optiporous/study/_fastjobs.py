"""The fast path of :func:`optiporous.study.jobs.resolve_jobs`: the same configs and ids as
resolving every job on its own, without parsing and encoding every job in full.

Three shortcuts, each exact where it applies and falling back to the general way elsewhere:

* :class:`MemoContext` parses every nested mapping *object* once: design points are built with
  :func:`~optiporous.study.space.with_dotted`, which shares every mapping a point does not
  change, so a point parses again only the mappings along its design keys.
* :func:`check_axis` validates each *distinct* value of a design key once, against the base
  (with its zip partners); where a key is *local* (its value changes the canonical config
  at the key alone), a design point is the canonical base with the canonical values
  substituted (:class:`PointBuilder`), parsed whole only where rules across keys must be
  checked or a generated value must be converted to SI.
* :class:`IdTemplate` is the canonical id text of the base with the design values and the
  seed left open: a job's id text is the template with its scalars filled in, the text that
  ``json.dumps`` of the whole job gives, without encoding the whole job again.

``resolve_jobs(..., fast=False)`` is the plain implementation these must agree with
(``tests/study/test_jobs.py`` checks both on several studies).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from optiporous.config.job import job_config_to_dict, parse_job
from optiporous.config.load import FAILED, Context, KeyPath, format_path
from optiporous.config.units import text_to_si
from optiporous.study.space import Axis, DesignSpace, get_dotted, with_dotted

#: Marks a key that a config does not have.
ABSENT = object()
#: Problems shown per design axis / for the combinations.
MAX_REPORTED = 8


def display(canonical: Any, raw: Any) -> Any:
    """The value shown for a design key: the canonical scalar, else the raw scalar, else the
    JSON text of the raw value."""
    scalar = (int, float, str, bool, type(None))
    if isinstance(canonical, scalar):
        return canonical
    if isinstance(raw, scalar):
        return raw
    return json.dumps(raw, sort_keys=True, separators=(",", ":"), default=str)


def leaf_attr(cfg: Any, key: str) -> Any:
    """The parsed value at a dotted key of a JobConfig (:data:`ABSENT` if there is none)."""
    for part in key.split("."):
        cfg = getattr(cfg, part, ABSENT)
        if cfg is ABSENT:
            return ABSENT
    return cfg


def _value_key(v: Any) -> str:
    return json.dumps(v, sort_keys=True, default=repr) + type(v).__name__


def _is_prefix(short: KeyPath, key: str) -> bool:
    parts = tuple(key.split("."))
    return len(short) <= len(parts) and parts[: len(short)] == short


def _with_values(doc: dict, pairs) -> dict:
    """``doc`` with each ``(dotted key, value)`` of ``pairs`` set, in order."""
    for key, v in pairs:
        doc = with_dotted(doc, key, v)
    return doc


class MemoContext(Context):
    """A context that keeps each problem as ``(path, rule, value)`` for re-wording, and
    memoises the parse of every nested mapping *object*.

    Parsing a mapping is a pure function of its key path, its content and its spec (relative
    paths are resolved against one ``base_dir``). Design points are built with
    :func:`~optiporous.study.space.with_dotted`, which shares every mapping that a point does
    not change, so those are parsed once for all points; only the mappings along the swept
    keys and the job itself are parsed again (lists, such as the box, likewise). The memo
    is keyed by the ``id()`` of the mapping and its spec and holds both, so their ids stay
    valid; nobody may modify the values. Call :meth:`reset` between jobs.
    """

    def __init__(self, base_dir: Path | None):
        super().__init__("<job>", base_dir=base_dir)
        self.found: list[tuple[KeyPath, str, Any]] = []
        self._memo: dict[tuple, tuple] = {}
        self._last: dict[tuple, tuple] = {}

    def reset(self) -> None:
        """Forget the problems found so far (not the memo)."""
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
            values, failed = self.parse_fields(path, value, spec)
            if not failed and len(self.found) == n:
                self._last[slot] = (value, values)  # held: the ids of its values stay valid
        return self.complete_section(path, value, spec, values, failed)


@dataclass
class AxisValues:
    """The checked values of one design axis.

    Attributes
    ----------
    slot_of
        Value slot of each of the axis' values (a listed axis: equal values, with equal
        partner values, share a slot; a generated axis: one slot per value).
    canon
        Canonical value at the key of each slot of a listed axis (its two ends for a
        generated one); :data:`ABSENT` where the config has no value at the key.
    shown
        Display value of each slot (see :func:`display`).
    local
        Whether every value changes the canonical config at the key (and its partners' keys)
        alone.
    """

    slot_of: list[int]
    canon: list[Any]
    shown: list[Any]
    local: bool


class _AxisProblems:
    """Reports the problems of one axis' values: an unknown key below the design key once,
    the first :data:`MAX_REPORTED` others, then how many more there were."""

    def __init__(self, ctx: Context, axis: Axis):
        self.ctx, self.axis = ctx, axis
        self.any, self.reported, self.unknown_done = False, 0, False

    def add(self, i: int, v: Any, found: list[tuple[KeyPath, str, Any]]) -> None:
        """The problems ``found`` of the axis' value (or end) ``i``, ``v``."""
        a = self.axis
        self.any = True
        for path, rule, value in found:
            if rule.startswith("unknown key") and _is_prefix(path, a.key):
                if not self.unknown_done:
                    self.unknown_done = True
                    self.ctx.problem(
                        a.at,
                        f"not a key of the job config: {format_path(path)}: {rule}",
                        path[-1],
                        key=True,
                    )
                continue
            if self.unknown_done:
                continue
            self.reported += 1
            if self.reported <= MAX_REPORTED:
                which = (
                    "value"
                    if a.ends is None
                    else ("bound" if a.paths[0][1] == "sampler" else "end value")
                )
                self.ctx.problem(
                    a.paths[i],
                    f"the {which} {a.key} = {v!r} gives an "
                    f"invalid job: {format_path(path)}: {rule}",
                    value,
                )

    def finish(self) -> None:
        """Say how many problems were not shown."""
        if self.reported > MAX_REPORTED:
            self.ctx.problem(
                self.axis.at,
                f"{self.reported - MAX_REPORTED} more values of this design key give invalid jobs",
                self.axis.key,
                key=True,
            )


def _canonical_leaf(
    cfg, key: str, coupled: list, canon_base: dict, base_sub: Any
) -> tuple[Any, bool]:
    """The canonical value at ``key`` of a parsed job, and whether the job's canonical config
    is the base's but for the values at ``key`` and the ``coupled`` partner keys."""
    canon = job_config_to_dict(cfg)
    sub = get_dotted(canon, key, ABSENT)
    back = with_dotted(canon, key, base_sub)
    for k, _ in coupled:  # the partners' keys back to the base too
        back = with_dotted(back, k, get_dotted(canon_base, k, ABSENT))
    return sub, not (sub is ABSENT or base_sub is ABSENT or back != canon_base)


#: Keys whose value can change other keys of the canonical config (the plate temperatures
#: evaluate a conductivity curve): each of their values is checked for locality.
MOVES_OTHERS = frozenset({"solver.T_hot", "solver.T_cold"})


def check_axis(
    ctx: Context, cap: MemoContext, base: dict, canon_base: dict, a: Axis
) -> AxisValues | None:
    """Validate each distinct value of a listed axis (with its zip partners' values of the
    same index), or the two ends of a generated one, as the base with that value; problems go
    to ``ctx`` (file:line of the value). None where a value gives an invalid job.

    A generated axis' values are converted to SI by the parse of each design point.
    """
    base_sub = get_dotted(canon_base, a.key, ABSENT)
    slots: dict[str, int] = {}
    idx: list[int] = []
    canon: list[Any] = []
    shown: list[Any] = []
    local, numeric_checked = True, False
    problems = _AxisProblems(ctx, a)
    for i, v in enumerate(a.ends if a.ends is not None else a.values):
        coupled = [(b.key, b.values[i]) for b in a.partners] if a.ends is None else []
        if a.ends is None:
            k = "|".join(_value_key(x) for x in (v, *(w for _, w in coupled)))
            if k in slots:
                idx.append(slots[k])
                continue
            slots[k] = len(canon)
            idx.append(slots[k])
        cap.reset()
        cfg = parse_job(cap, (), _with_values(base, [(a.key, v), *coupled]))
        if cap.found:
            problems.add(i, v, cap.found)
            canon.append(None)
            shown.append(v)
            continue
        leaf = leaf_attr(cfg, a.key)
        if numeric_checked and isinstance(leaf, (int, float)) and a.key not in MOVES_OTHERS:
            sub = leaf  # a number is its own canonical form; its kind was checked below
        else:
            sub, same = _canonical_leaf(cfg, a.key, coupled, canon_base, base_sub)
            local = local and same
            numeric_checked |= isinstance(leaf, (int, float))
        canon.append(sub)
        shown.append(display(None if sub is ABSENT else sub, v))
    problems.finish()
    if problems.any:
        return None
    return AxisValues(idx if a.ends is None else list(range(len(a.values))), canon, shown, local)


class PointBuilder:
    """Builds the canonical config of each design point from the checked axes.

    Where every axis is local, a point starts from the canonical base with the canonical
    values (a generated value "<number> <unit>" as its SI number, converted once per value
    here, not once per point; plain numbers take the parse: an int may become the float of
    its field, which the id must see); else from the raw base with the raw values. It is
    parsed whole where ``check_points`` asks for the rules across keys (two keys or more), a
    generated value needs its SI value, or an axis is not local.
    """

    def __init__(
        self,
        cap: MemoContext,
        base: dict,
        canon_base: dict,
        space: DesignSpace,
        axes: list[AxisValues],
        check_points: bool,
    ):
        self.cap, self.base, self.canon_base, self.space, self.axes = (
            cap,
            base,
            canon_base,
            space,
            axes,
        )
        self.all_local = all(x.local for x in axes)
        self.generated = [j for j, a in enumerate(space.axes) if a.ends is not None]
        self.parse_points = (
            (check_points and len(space.keys) > 1) or bool(self.generated) or not self.all_local
        )
        self.si_of: dict[int, list] = {}
        if self.all_local:
            for j in self.generated:
                si = [text_to_si(v) for v in space.axes[j].values]
                if all(v is not None for v in si):
                    self.si_of[j] = si

    def slots(self, point: tuple[int, ...]) -> list[int]:
        """The value slot of each axis at a design point."""
        return [self.axes[j].slot_of[i] for j, i in enumerate(point)]

    def config(self, point: tuple[int, ...], slots: list[int]) -> tuple[dict, list]:
        """The config of the design point (value indices ``point``, value slots ``slots``; the
        canonical base where it is invalid) and its problems."""
        d = self.canon_base if self.all_local else self.base
        for j, (i, s) in enumerate(zip(point, slots)):
            a = self.space.axes[j]
            d = with_dotted(
                d,
                a.key,
                self.si_of[j][s]
                if j in self.si_of
                else (self.axes[j].canon[s] if self.all_local and a.ends is None else a.values[i]),
            )
        if not self.parse_points:
            return d, []
        cap = self.cap
        cap.reset()
        cfg = parse_job(cap, (), d)
        found = cap.found
        if found and self.si_of:  # say it with the values as written
            raw = self.canon_base
            for j, s in enumerate(slots):
                a = self.space.axes[j]
                raw = with_dotted(
                    raw, a.key, self.axes[j].canon[s] if a.ends is None else a.values[s]
                )
            cap.reset()
            parse_job(cap, (), raw)
            found = cap.found or found
        if found:
            return self.canon_base, found
        if not self.all_local:
            return job_config_to_dict(cfg), found
        for j in self.generated:  # the SI value of a generated value
            if j in self.si_of:
                continue
            v = leaf_attr(cfg, self.space.keys[j])
            if not isinstance(v, (int, float)):
                return job_config_to_dict(cfg), found  # not a plain number: the general way
            d = with_dotted(d, self.space.keys[j], v)
        return d, found

    def shown(self, d: dict, slots: list[int]) -> tuple:
        """The display value of each design key at the point of config ``d``."""
        space = self.space
        return tuple(
            self.axes[j].shown[s]
            if space.axes[j].ends is None
            else display(get_dotted(d, space.keys[j], None), space.axes[j].values[s])
            for j, s in enumerate(slots)
        )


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


class IdTemplate:
    """The canonical id text of ``base`` with its values at ``keys`` and ``geometry.seed``
    left open (see :func:`optiporous.study.jobs.config_id`; ``schema`` is its
    ``RESULT_SCHEMA``).

    Each open value is a unique marker string in the encoded base; the text is cut at the
    markers, so filling in ``json.dumps`` of scalars gives the text ``json.dumps`` gives of
    the whole job. Where a marker cannot be placed (a key below another one) or is not
    unique, :attr:`ok` is False and :meth:`text` always None.
    """

    def __init__(self, base: dict, keys: list[str], schema: str):
        marks = [f"\x00{i}\x00" for i in range(len(keys) + 1)]
        self.ok, self.order, self.pieces = False, [], []
        d = base
        try:
            for key, mark in zip([*keys, "geometry.seed"], marks):
                d = with_dotted(d, key, mark)
        except (TypeError, KeyError, AttributeError):  # e.g. a key below another one
            return
        text = json.dumps({"schema": schema, "job": d}, sort_keys=True, separators=(",", ":"))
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

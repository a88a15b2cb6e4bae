"""The model inputs of a study: ``[inputs]`` and ``[zip.<group>]``, their shape rules and domain.

Every input combination is resolved (shape rules, :mod:`pipeline.core.shapes`) and checked against
the model's domain, column-wise (:func:`pipeline.core.domain.in_domain`); the combinations that may
hold a problem are worded one by one (:func:`pipeline.core.domain.domain_violations`) and the
problems summarized to one line per key.  ``time_unit`` (seconds per model time unit, 1 unless
given) is an input like the others: the rules and the domain see ``t_v / time_unit``,
``t_s / time_unit`` (docs/model.md, "15. Time scale").
"""

from __future__ import annotations

import math

import numpy as np

from ..core import shapes
from ..core.domain import (
    INPUTS,
    SHAPES,
    VIA_INPUTS,
    DomainError,
    domain_violations,
    in_domain,
    pole_bound,
    pole_margin,
)
from .axes import _broadcast, _first_repeat, _held, _length, _lengths, _repeated
from .messages import _SAFE, _join, _q, _show, _table, _tname
from .schema import INPUT_KEYS, INVALID, REQUIRED, RULE_ORDER, TIME_UNIT
from .values import _label, _scalar, _values

# rule -> (resolved keys, duration key, shape function, inputs named in messages)
_RULES = {
    rule: (shapes.RULE_SHAPES[rule][0], t_key, shapes.RULE_SHAPES[rule][1], named)
    for rule, (t_key, named) in {"c1": ("t_v", ("t_v", "n_v")), "c2": ("t_v", ("t_v",)),
                                 "rest": ("t_s", ("t_s", "n")), "rest2": ("t_s", ("t_s",))}.items()
}


def _input_parser(key, probs):
    """Parser of one value of input ``key``: a number, a rule name, "none" (via inputs); a via
    point's column (``a_v_1``, :mod:`.vias`) takes its via input's rules."""
    if key == "label":
        return lambda x, p: _label(x, p, probs)
    if key == TIME_UNIT:  # a number (> 0: checked with the domain, ranges too)
        return lambda x, p: _scalar(x, p, probs)
    if key not in INPUTS:
        return lambda x, p: _scalar(x, p, probs, shapes.RULES.get(key.rsplit("_", 1)[0], ()))
    strings = (("none",) if key in VIA_INPUTS else ()) + shapes.RULES.get(key, ())
    return lambda x, p: _scalar(x, p, probs, strings)


def _zip_groups(top, entries, origin, probs, extra=()) -> list:
    """``(zip.<group>, {key: parsed})`` per valid zip group; fills ``entries`` and ``origin``.
    ``extra``: the via points' columns a group may set (their ``"zip"`` entries, :mod:`.vias`)."""
    zips, groups = top.get("zip", {}), []
    if not isinstance(zips, dict):
        probs.append(("zip", f"expected a table of zip groups, got {_tname(zips)}"))
        return groups
    for g, t in zips.items():
        gpath = _join("zip", g)
        if not _SAFE.fullmatch(str(g)):
            probs.append((gpath, f"group name {_q(g)} may only use letters, digits, _ and -"))
        t = _table(t, gpath, (*INPUT_KEYS, *extra), probs)
        if t is None:
            continue
        if not t:
            probs.append((gpath, "empty zip group: give it equal-length lists"))
        cols = {}
        for k, x in t.items():
            kpath = f"{gpath}.{k}"
            if k in origin:
                probs.append((kpath, f"{k} is also set in {origin[k]} "
                                     "(a key may sit in [inputs] or in one zip group, not both)"))
                continue
            origin[k] = kpath
            parsed = _values(x, kpath, _input_parser(k, probs), probs, ranges=False, scalar=False)
            if parsed:
                entries[k] = cols[k] = parsed
        if len({_length(p) for p in cols.values()}) > 1:
            shown = ", ".join(f"{k} has {_length(p)}" for k, p in cols.items())
            probs.append((gpath, f"lists of unequal length: {shown}"))
        elif cols:
            groups.append((gpath, cols))
    return groups


def _check_required(origin: dict, entries: dict, probs, design=False, robot=False) -> None:
    """Report missing inputs: the end term always, the via term when via is given (in a design
    study the shapes are designed, a robot study's waypoints are in ``[joints]``)."""
    if design:
        shapes_given = [k for k in RULE_ORDER if k in origin]
        if shapes_given and len(shapes_given) < len(SHAPES) and not robot:
            missing = [k for k in SHAPES if k not in origin]
            probs.append((f"inputs.{missing[0]}", "missing: a design study's shapes are the "
                                                  "reference design: give all of n, a, n_v, "
                                                  "a_v or none"))
        if robot:
            for k in ("t_v", "t_s"):
                if k not in origin:
                    probs.append((f"inputs.{k}", "missing: required (shared by all joints)"))
            return
        if "via" not in origin:
            probs.append(("inputs.via", "missing: a design study needs a via point"))
    for k in REQUIRED:
        if design and k in SHAPES:
            continue
        if k not in origin:
            probs.append((f"inputs.{k}", "missing: required (a number, a list or a range table)"))
    term = [k for k in ("t_v", "n_v", "a_v") if k in origin and _given(entries.get(k))]
    if "via" not in origin:
        if "t_v" in origin:
            probs.append(("inputs.via", "missing: t_v is given without via "
                                        "(give via, or omit t_v for point-to-point)"))
        elif term:
            probs.append(("inputs.via", f"missing: {', '.join(term)} "
                                        f"{'is' if len(term) == 1 else 'are'} given without via "
                                        "(give via, or omit them for point-to-point)"))
        return
    if "via" not in entries:  # given but refused (its problem names the value as written)
        return
    if not _given(entries["via"]):
        if term:
            probs.append((origin["via"], f'via = "none" (point to point) but {", ".join(term)} '
                                         f"{'is' if len(term) == 1 else 'are'} given: remove "
                                         "them, or give a via point"))
        return
    for k in ("t_v",) if design else ("t_v", "n_v", "a_v"):
        if k not in origin:
            why = "via is given without t_v" if k == "t_v" else "required when via is given"
            probs.append((f"inputs.{k}", f'missing: {why} (or set via = "none")'))


def _given(parsed) -> bool:
    """Whether parsed values hold anything but "none" (None): a range, a number, a rule."""
    if parsed is None:
        return False
    kind, v = parsed
    return kind == "range" or any(x is not None for x in (v if kind == "axis" else [v]))


def _placeholders(spec) -> dict:
    """Values standing in, for the domain checks, for inputs a design study leaves open: the
    shapes (designed) and, in a robot study, the waypoints (per joint in ``[joints]``)."""
    out = {}
    if spec["design"] is not None:
        out.update(n=2.0, a=0.0, n_v=2.0, a_v=0.0)
    if spec["robot"] is not None:
        out.update(q0=0.0, via=0.0, final=0.0)
    return out


def _resolve(raw: dict, placeholders=None) -> tuple[dict, dict, list]:
    """Resolve the rules of one input combination and check it against the domain.

    Returns the resolved values (None where unset or unresolved), the rule names and the
    problems as ``(key, message)``, at most one per key.  ``placeholders`` stand in for unset
    keys during the checks and are returned as None.
    """
    stand_in = {k: v for k, v in (placeholders or {}).items() if k not in raw}
    vals = {k: raw.get(k, stand_in.get(k)) for k in INPUTS}
    unit = raw.get(TIME_UNIT, 1.0)
    scale = unit if isinstance(unit, float) and math.isfinite(unit) and unit > 0 else math.nan
    rules = dict.fromkeys(SHAPES, "")
    issues, failed, rule_errors, resolved = [], set(), [], []
    terms = [("n", "a")]
    if vals["via"] is None:  # point-to-point: the via keys do not apply
        vals.update(dict.fromkeys(VIA_INPUTS))
    else:
        terms.append(("n_v", "a_v"))
        for k in ("t_v", "n_v", "a_v"):
            if vals[k] is None:
                issues.append((k, f'{k} is "none" but via = {vals["via"]:g} is given'))
                failed.add(k)
    for m_key, b_key in terms:
        rule = next((v for v in (vals[m_key], vals[b_key]) if isinstance(v, str)), None)
        if rule is None:
            continue
        keys, t_key, func, named = _RULES[rule]
        wrong = [k for k in keys if vals[k] != rule]  # "c2"/"rest2" name both keys
        if wrong:
            owner = b_key if wrong[0] == m_key else m_key
            issues.append((owner, f'rule "{rule}" needs {wrong[0]} = "{rule}" too '
                                  f"(got {wrong[0]} = {_show(vals[wrong[0]])})"))
        elif all(vals[k] is not None for k in named) and not math.isnan(scale):
            try:
                for k, v in zip(keys, func(_model(vals, t_key, scale)), strict=True):
                    vals[k], rules[k] = v, rule
                resolved.append((rule, b_key, t_key, named))
            except DomainError as err:
                rule_errors.append((rule, keys, b_key, t_key, named, err))
            except OverflowError:  # shapes.zero_curvature_shape: math.exp for T near 1
                err = DomainError(keys[0], math.inf, f"{keys[0]} = exp(2/({t_key} - 1)) "
                                  f"overflows for {t_key} = {vals[t_key]:g}")
                rule_errors.append((rule, keys, b_key, t_key, named, err))
        for k in (m_key, b_key):  # unresolved rules
            if isinstance(vals[k], str):
                vals[k] = None
                failed.add(k)
    errs = domain_violations(
        vals["q0"], vals["final"], vals["t_s"], vals["n"], vals["a"],
        via=vals["via"], t_v=vals["t_v"], n_v=vals["n_v"], a_v=vals["a_v"], time_unit=unit,
    )
    margin = _in_margin(vals, resolved, scale)
    errs = [e for e in errs if e.parameter not in failed and e.parameter not in margin]
    reported = {e.parameter for e in errs}
    for rule, keys, b_key, t_key, named, err in rule_errors:
        if err.parameter not in keys and err.parameter in reported:
            continue  # an input of the rule is itself outside the domain
        if err.parameter == b_key:
            given = _given_times(vals, named, t_key, scale)
            msg = (f'rule "{rule}" gives {b_key} = {err.value:.6g} at or above the pole bound '
                   f"{float(pole_bound(vals[t_key] / scale)):.6g} for {given}")
        else:
            msg = f'rule "{rule}" cannot be met: {err}'
        issues.append((keys[-1], msg))
    issues += [(e.parameter, str(e)) for e in errs] + list(margin.items())
    seen = set()
    vals.update(dict.fromkeys(stand_in))
    return vals, rules, [(k, m) for k, m in issues if not (k in seen or seen.add(k))]


def _model(vals: dict, t_key: str, scale: float) -> dict:
    """The values a rule sees: its duration in the model's unit, ``t / time_unit``."""
    return vals if scale == 1.0 else {**vals, t_key: vals[t_key] / scale}


def _given_times(vals: dict, named, t_key: str, scale: float) -> str:
    """``t_v = 0.6, n_v = 1.9`` (with a time unit: ``t_v / time_unit = 1.5``) for a message."""
    return ", ".join(f"{k} / {TIME_UNIT} = {vals[k] / scale:g}" if k == t_key and scale != 1.0
                     else f"{k} = {vals[k]:g}" for k in named)


def _in_margin(vals: dict, resolved: list, scale: float = 1.0) -> dict:
    """``{shape: message}`` of the rules whose shape is below the pole bound but within its
    rounding margin (:data:`pipeline.core.domain.POLE_MARGIN`): the rule is met, the domain is not."""
    out = {}
    for rule, b_key, t_key, named in resolved:
        b, T = vals[b_key], vals[t_key] / scale
        bound, margin = float(pole_bound(T)), float(pole_margin(T))
        if bound - margin < b < bound:
            given = _given_times(vals, named, t_key, scale)
            out[b_key] = (f'rule "{rule}" gives {b_key} = {b:.10g}, within the rounding margin '
                          f"{margin:.3g} of the pole bound {bound:.10g} for {given}")
    return out


def _input_table(const, axes, origin, n_ot, size, probs, placeholders=None, via_table=None,
                 invalid="refuse") -> dict:
    """Resolve and check every combination of the input axes, vectorized: the columns.

    ``via_table(num, held, const, shape, skip)`` gives the columns of ``k`` via points
    (:func:`pipeline.study.vias._via_table`), their rule names and, skipping, each
    combination's via point problems.  ``invalid = "skip"``
    (``[grid] invalid``): a combination outside the domain is not a problem of the study but a
    case of its own, its message in the column :data:`~.schema.INVALID` (unless every
    combination is outside: then the study is refused as with ``"refuse"``).

    Input combination ``i`` is cases ``i * n_ot + 1 ... (i + 1) * n_ot`` (1-based).  The rules
    and the domain (:func:`pipeline.core.domain.in_domain`) are applied to whole columns; only the
    combinations that may hold a problem go through :func:`_resolve`, which words it.
    """
    n_in = size // n_ot
    shape = tuple(n for _, n in _lengths(axes))
    held = _held(axes)
    num, code = {}, {}
    for k in INPUTS:
        num[k], code[k] = input_column(k, held, const, shape, n_in)
    if TIME_UNIT in held or TIME_UNIT in const:  # else 1: the columns as before
        num[TIME_UNIT] = input_column(TIME_UNIT, held, const, shape, n_in)[0]
    stand_in = [k for k in (placeholders or {}) if k not in const and k not in held]
    for k in stand_in:
        num[k][:], code[k][:] = placeholders[k], _NUM
    rules, attention = _resolve_columns(num, code)
    attention |= ~_in_domain(num)
    skip = invalid == "skip"
    skipped = (_skipped(attention, const, held, shape, origin, placeholders) if skip
               else np.zeros(0, object))
    if attention.any() and not skip:
        _report(attention, const, held, shape, origin, n_ot, size, probs, placeholders)
    for k in stand_in:
        num[k][:] = np.nan
    vias, via_rules, via_skipped = ({}, {}, None) if via_table is None else \
        via_table(num, held, const, shape, skip)
    if via_skipped is not None:  # skipping: the via points' problems of each combination too
        skipped = _joined(skipped, via_skipped)
    if skip and skipped.size and (skipped != "").all():  # nothing left to run: refused whole
        if attention.any():
            _report(attention, const, held, shape, origin, n_ot, size, probs, placeholders)
        if via_table is not None:
            via_table(num, held, const, shape, False)
        return {}
    # only the columns that vary can tell two cases apart
    count, pair = _first_repeat([num[k] for k in (*INPUTS, TIME_UNIT)
                                 if k in held or (k in rules and rules[k].any())]
                                + [v for c, v in vias.items() if c in held or len(np.unique(v)) > 1])
    if count:
        _repeated(count, pair, _lengths(axes), lambda i: i * n_ot + 1, n_ot, size, probs)
    if probs:
        return {}
    out = dict(num)
    out.setdefault(TIME_UNIT, np.ones(n_in))
    if skip and (skipped != "").any():
        texts, codes = np.unique(skipped, return_inverse=True)
        out[INVALID] = (codes.reshape(-1).astype(np.int32), texts.astype(object))
    out.update({f"{k}_rule": (rules[k], _RULE_COLUMN) for k in RULE_ORDER})
    out.update(vias)
    for k, per in via_rules.items():  # k via points: the rule of every term, joined by ","
        names = np.stack([_RULE_COLUMN[r] for r in per], axis=1)
        joined = np.array([",".join(row) if any(row) else "" for row in names.tolist()], object)
        codes, values = np.unique(joined, return_inverse=True)
        out[f"{k}_rule"] = (values.reshape(-1).astype(np.int32), codes.astype(object))
    if "label" in held:
        j, labels = held["label"]
        out["label"] = (_broadcast(np.arange(len(labels), dtype=np.int32), j, shape),
                        np.array(labels, dtype=object))
    else:
        out["label"] = (np.zeros(n_in, np.int8), np.array([const.get("label", "")], dtype=object))
    return out


# how a given input value is held in the columns: a number, unset/"none", or a rule name
_NUM, _NONE = 0, 1
_RULE_NAMES = ("c1", "c2", "rest", "rest2")
_CODES = {name: c for c, name in enumerate(_RULE_NAMES, start=2)}
#: the values of a ``*_rule`` column by code
_RULE_COLUMN = np.array(["", "", *_RULE_NAMES], dtype=object)
_TERMS = (("n", "a"), ("n_v", "a_v"))
_BLOCK = 1_000_000  # cases per call of in_domain (bounds its temporaries)
_WORDED = 100_000  # input combinations worded one by one, at most (see _report)


def input_column(key, held: dict, const: dict, shape, n_in: int) -> tuple[np.ndarray, np.ndarray]:
    """One input's values and rule codes over every input combination: an axis (``held``:
    its position and values) broadcast over the grid, or a constant repeated."""
    if key in held:
        j, values = held[key]
        v, c = _encode(values)
        return _broadcast(v, j, shape), _broadcast(c, j, shape)
    v, c = _encode([const.get(key)])
    return np.full(n_in, v[0]), np.full(n_in, c[0], np.int8)


def _encode(values) -> tuple[np.ndarray, np.ndarray]:
    """Given values as floats (NaN unless a number) and codes (:data:`_NUM`, :data:`_NONE`, a
    rule's code)."""
    if isinstance(values, np.ndarray):  # a range: numbers only
        return values.astype(float), np.zeros(len(values), np.int8)
    num = np.array([v if isinstance(v, float | int) else math.nan for v in values], float)
    code = np.array([_NONE if v is None else _CODES.get(v, _NUM) if isinstance(v, str)
                     else _NUM for v in values], np.int8)
    return num, code


def _resolve_columns(num: dict, code: dict) -> tuple[dict, np.ndarray]:
    """:func:`_resolve` on columns: the rules applied in place and, per shape, the rule codes;
    ``attention`` marks the combinations that have, or may have, a problem (all that
    :func:`_resolve` would report, with the domain checked apart)."""
    via = code["via"] != _NONE
    attention = via & np.isnan(num["via"])  # via = nan: in_domain would take it for none
    for k in ("t_v", "n_v", "a_v"):
        attention |= via & (code[k] == _NONE)
        num[k][~via], code[k][~via] = np.nan, _NONE  # point to point: the via keys do not apply
    rules = {k: np.zeros(len(via), np.int8) for k in SHAPES}
    for m_key, b_key in _TERMS:
        cm, cb = code[m_key], code[b_key]
        rule = np.where(cm >= 2, cm, np.where(cb >= 2, cb, -1))
        for r in np.unique(rule[rule >= 0]).tolist():
            keys, t_key, _, named = _RULES[_RULE_NAMES[r - 2]]
            sel = rule == r
            go = sel & np.logical_and.reduce([code[k] == r for k in keys]
                                             + [code[k] == _NUM for k in named])
            for k, v in zip(keys, _rule_values(_RULE_NAMES[r - 2], num, go, t_key, m_key),
                            strict=True):
                num[k][go], code[k][go], rules[k][go] = v, _NUM, r
            attention |= sel & ~go
        for k in (m_key, b_key):  # unresolved rules
            left = code[k] >= 2
            num[k][left] = np.nan
    return rules, attention


def _rule_values(rule: str, num: dict, go: np.ndarray, t_key: str, m_key: str) -> list:
    """The values a rule gives where ``go``, equal to those of :mod:`pipeline.core.shapes` to the last
    bit (they enter the case ids): logarithms and exponentials per distinct value (NaN where
    the rule cannot be met; the domain check catches values at or above the pole bound).  The
    rule's duration is in the model's unit: ``t / time_unit`` (exact for a unit of 1)."""
    with np.errstate(divide="ignore", invalid="ignore"):  # a bad unit: worded by the domain
        T = num[t_key][go] if TIME_UNIT not in num else num[t_key][go] / num[TIME_UNIT][go]
    T, t_inv = np.unique(T, return_inverse=True)
    if rule in ("c2", "rest2"):
        pairs = [_curvature(t) for t in T.tolist()]
        return [np.array([p[0] for p in pairs])[t_inv], np.array([p[1] for p in pairs])[t_inv]]
    m, m_inv = np.unique(num[m_key][go], return_inverse=True)
    log_t = np.array([math.log(t) if t > 0 else math.nan for t in T.tolist()])
    log_m = np.array([math.log(x) if x > 0 else math.nan for x in m.tolist()])
    with np.errstate(divide="ignore", invalid="ignore"):
        return [T[t_inv] - log_t[t_inv] / log_m[m_inv]]


def _curvature(T: float) -> tuple[float, float]:
    try:
        return shapes.zero_curvature_shape(T)
    except (DomainError, OverflowError):
        return math.nan, math.nan


def _in_domain(num: dict) -> np.ndarray:
    """:func:`pipeline.core.domain.in_domain` of the columns, a block at a time."""
    n = len(num["q0"])
    return np.concatenate([in_domain({k: v[i:i + _BLOCK] for k, v in num.items()})
                           for i in range(0, n, _BLOCK)]) if n else np.zeros(0, bool)


def _report(attention, const, held, shape, origin, n_ot, size, probs, placeholders) -> None:
    """Word the problems of the marked combinations (:func:`_resolve`), one line per key.

    Wording is per combination (tens of microseconds each): beyond :data:`_WORDED` marked
    combinations the lines word the first ones and a last line gives the total."""
    marked = np.flatnonzero(attention)
    worded = marked[:_WORDED]
    index = np.unravel_index(worded, shape) if shape else ()
    columns = {k: (index[j].tolist(), values) for k, (j, values) in held.items()}
    found: dict[str, list] = {}  # key path -> [first combination, count, message]
    for n, i in enumerate(worded.tolist()):
        raw = dict(const)
        for k, (rows, values) in columns.items():
            v = values[rows[n]]
            raw[k] = v.item() if isinstance(v, np.generic) else v
        _, _, issues = _resolve(raw, placeholders)
        for k, msg in issues:
            found.setdefault(origin.get(k, f"inputs.{k}"), [i, 0, msg])[1] += 1
    for p, (i, count, msg) in found.items():
        if len(marked) > len(worded):
            where = f"first: case {i * n_ot + 1}"
        else:
            where = (f"case {i * n_ot + 1} of {size}" if count * n_ot == 1 else
                     f"{count * n_ot} of {size} cases; first: case {i * n_ot + 1}")
        bounds = swept_bounds(_raw_at(i, const, held, shape), held, origin, placeholders)
        probs.append((p, f"{msg} ({where}){bounds}"))
    if len(marked) > len(worded):
        probs.append(("inputs", f"{len(marked) * n_ot} of {size} cases are outside the domain or "
                                f"break a rule; the lines above word the first "
                                f"{len(worded) * n_ot} of them"))


def _raw_at(i: int, const: dict, held: dict, shape) -> dict:
    """The given values (rules unresolved) of input combination ``i``."""
    raw = dict(const)
    index = np.unravel_index(i, shape) if shape else ()
    for k, (j, values) in held.items():
        v = values[index[j]]
        raw[k] = v.item() if isinstance(v, np.generic) else v
    return raw


def _skipped(attention, const, held, shape, origin, placeholders) -> np.ndarray:
    """Every combination's problems (``[grid] invalid = "skip"``), "" inside the domain:
    ``<key path>: <problem>`` per problem (:func:`_resolve`), ``; ``-joined.  Beyond
    :data:`_WORDED` marked combinations the rest are not worded one by one (those the
    vectorized check only suspected are taken as outside too, and the message says so)."""
    marked = np.flatnonzero(attention)
    out = np.full(len(attention), "", dtype=object)
    for i in marked[:_WORDED].tolist():
        _, _, issues = _resolve(_raw_at(i, const, held, shape), placeholders)
        out[i] = "; ".join(f"{origin.get(k, f'inputs.{k}')}: {m}" for k, m in issues)
    out[marked[_WORDED:]] = UNWORDED
    return out


#: The message of a skipped case beyond the :data:`_WORDED` worded one by one.
UNWORDED = (f"outside the domain or breaking a rule (not worded: more than {_WORDED} cases are; "
            "run a narrower grid to see why)")


def _joined(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Two per-combination messages ("" for none) joined by ``; ``."""
    both = (first != "") & (second != "")
    out = np.where(first != "", first, second)
    out[both] = [f"{a}; {b}" for a, b in zip(first[both], second[both], strict=True)]
    return out


#: Values of a swept input tried, nearest first, for one that makes a case valid.
_NEAREST = 200
#: Bisection steps along a swept input (enough to halve any float64 interval to one ulp).
_BISECTIONS = 80


def swept_bounds(raw: dict, held: dict, origin: dict, placeholders=None) -> str:
    """Where the swept inputs must lie at a case outside the domain, the other inputs held:
    ``; at this case n must be <= 15.0766 (bisected along inputs.n)``, or "".

    For each input swept by an axis of its own (a list or range of numbers), the nearest value
    of that axis (of the :data:`_NEAREST` nearest) that makes the case valid (:func:`_resolve`
    finds no problem) and the case's own value bracket the boundary; a bisection finds it (a
    rule's value as a function of the input has no closed-form inverse in general).  The bound
    is printed by :func:`_shown`.  None when no value tried makes the case valid."""
    per_axis: dict[int, list] = {}
    for k, (j, _) in held.items():
        per_axis.setdefault(j, []).append(k)
    found = []
    for key, (j, values) in held.items():
        x = raw.get(key)
        if (key not in INPUTS and key != TIME_UNIT) or len(per_axis[j]) > 1 \
                or not _number(x) or not math.isfinite(x):
            continue

        def valid(v, key=key):
            return not _resolve({**raw, key: v}, placeholders)[2]

        axis = np.array([float(v) for v in np.asarray(values, dtype=object).tolist()
                         if _number(v) and math.isfinite(v) and v != x])
        near = axis[np.argsort(np.abs(axis - x), kind="stable")[:_NEAREST]].tolist()
        inside = next((v for v in near if valid(v)), None)
        if inside is None:
            continue
        outside = float(x)
        for _ in range(_BISECTIONS):
            mid = 0.5 * (inside + outside)
            if mid in (inside, outside):
                break
            inside, outside = (mid, outside) if valid(mid) else (inside, mid)
        found.append((key, *_shown(inside, outside, valid)))
    if not found:
        return ""
    along = ", ".join(origin.get(k, f"inputs.{k}") for k, _, _ in found)
    held_ = ", the other inputs held," if len(found) > 1 else ""
    (key, op, shown), *more = found
    return (f"; at this case{held_} {key} must be {op} {shown}"
            + "".join(f" or {k} {o} {v}" for k, o, v in more) + f" (bisected along {along})")


def _shown(inside: float, outside: float, valid) -> tuple[str, str]:
    """The bound between ``inside`` (valid) and ``outside`` (not), next to each other after the
    bisection: ``(">", "1")`` where the boundary is a number of 6 digits that is itself outside
    and the case valid 1e-8 (relative) beyond it (an open bound such as n_v > 1, or t_v > 1
    for C1, less the pole's rounding margin), else ``(">=", x)`` with ``x`` the fewest
    significant digits, 6 or more, rounded away from the boundary, that still make the case
    valid."""
    up = outside > inside
    edge = float(f"{outside:.6g}")
    if not valid(edge) and valid(edge + math.copysign(1e-8 * max(1.0, abs(edge)), inside - edge)):
        return ("<" if up else ">"), f"{edge:g}"
    for digits in (6, 8, 10, 12):
        v = float(f"{inside:.{digits}g}")
        if (v - inside) * (outside - inside) > 0 or not valid(v):  # rounded towards the boundary
            step = 10.0 ** (math.floor(math.log10(abs(v))) - digits + 1) if v else 0.0
            v = float(f"{v - math.copysign(step, outside - inside):.{digits}g}")
        if valid(v) and (v - outside) * (inside - outside) > 0:
            return ("<=" if up else ">="), f"{v:.{digits}g}"
    return ("<=" if up else ">="), repr(inside)


def _number(v) -> bool:
    return isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)

"""The model inputs of a study: ``[inputs]`` and ``[zip.<group>]``, their shape rules and domain.

Every input combination is resolved (shape rules, :mod:`pipeline.shapes`) and checked against
the model's domain (:func:`pipeline.domain.domain_violations`); the problems are summarized to
one line per key.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from .. import shapes
from ..domain import INPUTS, SHAPES, VIA_INPUTS, DomainError, domain_violations, pole_bound
from .axes import _length, _lengths, _repeated, _rows
from .ids import _canon, _f
from .messages import _SAFE, _join, _q, _show, _table, _tname
from .schema import INPUT_KEYS, REQUIRED, RULE_ORDER
from .values import _label, _scalar, _values

# rule -> (resolved keys, duration key, shape function, inputs named in messages)
_RULES = {
    rule: (shapes.RULE_SHAPES[rule][0], t_key, shapes.RULE_SHAPES[rule][1], named)
    for rule, (t_key, named) in {"c1": ("t_v", ("t_v", "n_v")), "c2": ("t_v", ("t_v",)),
                                 "rest": ("t_s", ("t_s", "n")), "rest2": ("t_s", ("t_s",))}.items()
}


def _input_parser(key, probs):
    """Parser of one value of input ``key``: a number, a rule name, "none" (via inputs)."""
    if key == "label":
        return lambda x, p: _label(x, p, probs)
    strings = (("none",) if key in VIA_INPUTS else ()) + shapes.RULES.get(key, ())
    return lambda x, p: _scalar(x, p, probs, strings)


def _zip_groups(top, entries, origin, probs) -> list:
    """``(zip.<group>, {key: parsed})`` per valid zip group; fills ``entries`` and ``origin``."""
    zips, groups = top.get("zip", {}), []
    if not isinstance(zips, dict):
        probs.append(("zip", f"expected a table of zip groups, got {_tname(zips)}"))
        return groups
    for g, t in zips.items():
        gpath = _join("zip", g)
        if not _SAFE.fullmatch(str(g)):
            probs.append((gpath, f"group name {_q(g)} may only use letters, digits, _ and -"))
        t = _table(t, gpath, INPUT_KEYS, probs)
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
    if "via" not in origin:
        if "t_v" in origin:
            probs.append(("inputs.via", "missing: t_v is given without via "
                                        "(give via, or omit t_v for point-to-point)"))
        return
    kind, v = entries.get("via", ("const", None))
    if kind == "range" or any(x is not None for x in (v if kind == "axis" else [v])):
        for k in ("t_v",) if design else ("t_v", "n_v", "a_v"):
            if k not in origin:
                why = "via is given without t_v" if k == "t_v" else "required when via is given"
                probs.append((f"inputs.{k}", f'missing: {why} (or set via = "none")'))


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
    rules = dict.fromkeys(SHAPES, "")
    issues, failed, rule_errors = [], set(), []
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
        elif all(vals[k] is not None for k in named):
            try:
                for k, v in zip(keys, func(vals), strict=True):
                    vals[k], rules[k] = v, rule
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
        via=vals["via"], t_v=vals["t_v"], n_v=vals["n_v"], a_v=vals["a_v"],
    )
    errs = [e for e in errs if e.parameter not in failed]
    reported = {e.parameter for e in errs}
    for rule, keys, b_key, t_key, named, err in rule_errors:
        if err.parameter not in keys and err.parameter in reported:
            continue  # an input of the rule is itself outside the domain
        if err.parameter == b_key:
            given = ", ".join(f"{k} = {vals[k]:g}" for k in named)
            msg = (f'rule "{rule}" gives {b_key} = {err.value:.6g} at or above the pole bound '
                   f"{float(pole_bound(vals[t_key])):.6g} for {given}")
        else:
            msg = f'rule "{rule}" cannot be met: {err}'
        issues.append((keys[-1], msg))
    issues += [(e.parameter, str(e)) for e in errs]
    seen = set()
    vals.update(dict.fromkeys(stand_in))
    return vals, rules, [(k, m) for k, m in issues if not (k in seen or seen.add(k))]


def _input_table(const, axes, origin, n_ot, size, probs, placeholders=None) -> dict:
    """Resolve and check every combination of the input axes: columns and JSON for the ids.

    Input combination ``i`` is cases ``i * n_ot + 1 ... (i + 1) * n_ot`` (1-based).
    """
    n_in = size // n_ot
    values = np.full((n_in, len(INPUTS)), np.nan)
    out = {f"{k}_rule": np.empty(n_in, dtype=object) for k in RULE_ORDER}
    out["label"] = np.empty(n_in, dtype=object)
    found: dict[str, list] = {}  # key path -> [first combination, count, message]
    first: dict[tuple, int] = {}
    repeats = []
    for i, combo in enumerate(itertools.product(*_rows(axes))):
        raw = dict(const)
        for d in combo:
            raw.update(d)
        vals, rules, issues = _resolve(raw, placeholders)
        out["label"][i] = raw.get("label", "")
        for k in SHAPES:
            out[f"{k}_rule"][i] = rules[k]
        values[i] = [math.nan if v is None else v for v in vals.values()]
        for k, msg in issues:
            found.setdefault(origin.get(k, f"inputs.{k}"), [i, 0, msg])[1] += 1
        key = tuple(None if v is None else _f(v) for v in vals.values())
        if key in first:
            repeats.append((first[key], i))
        else:
            first[key] = i
    for p, (i, count, msg) in found.items():
        where = (f"case {i * n_ot + 1} of {size}" if count * n_ot == 1 else
                 f"{count * n_ot} of {size} cases; first: case {i * n_ot + 1}")
        probs.append((p, f"{msg} ({where})"))
    if repeats:
        _repeated(repeats, _lengths(axes), lambda i: i * n_ot + 1, n_ot, size, probs)
    if probs:
        return {}
    out.update({k: values[:, c].copy() for c, k in enumerate(INPUTS)})
    out["ids"] = [_canon({k: _f(v) for k, v in zip(INPUTS, r, strict=True)})
                  for r in values.tolist()]
    return out

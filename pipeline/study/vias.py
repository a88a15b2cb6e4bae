"""Several via points in a study: the ``[via_points]`` table, its columns and its checks.

``[via_points]`` gives ``k`` via points per case as lists of ``k`` entries, one per via point
(docs/model.md, "13. Several via points")::

    [via_points]
    via = [40.0, 100.0, 80.0]          # k = 3 positions
    t_v = [0.8, 1.6, 2.4]              # their times, increasing, before t_s
    n_v = 3.0                          # one value for all, or a list of k
    a_v = [0.0, [-0.3, 0.0, 0.3], 0.0] # entry 1 is an axis: the second via point's a_v

An entry is a number, a rule name (``n_v``/``a_v``: ``"c1"``, ``"c2"``, per term), a list or a
``{start, stop, num, log}`` range (an axis over that via point's value), or ``"zip"``: set by a
``[zip.<group>]`` key named by the column, ``t_v_1 = [...]`` (entry 1 of ``t_v``).  Every entry
is one column of the case table (``via_0, .., a_v_<k-1>``, resolved values); the one-via
columns ``via, t_v, n_v, a_v`` are then NaN and the case ids hash the lists.
"""

from __future__ import annotations

import math
import re

import numpy as np

from ..core import shapes
from ..core.domain import INPUTS, VIA_INPUTS, DomainError, domain_violations, in_domain
from ..design.vias import column as component  # ``t_v_1``: entry 1 of ``t_v``
from ..design.vias import columns as components
from .inputs import _NUM, _WORDED, UNWORDED, _resolve_columns, input_column
from .messages import _table, _tname
from .values import _scalar, _values

__all__ = ["component", "components", "via_count", "via_arrays"]

_ZIP = "zip"
_COMPONENT = re.compile(r"^(via|t_v|n_v|a_v)_(\d+)$")


def via_count(columns) -> int:
    """``k`` of a table with via columns (``via_0`` ...), 0 for one via point or none."""
    return sum(1 for c in columns if re.fullmatch(r"via_\d+", str(c)))


def via_arrays(columns, k: int) -> dict:
    """The via inputs ``(N, k)`` from a table's columns ``via_0 .. a_v_<k-1>``."""
    return {key: np.stack([np.asarray(columns[component(key, j)], float) for j in range(k)], axis=1)
            for key in VIA_INPUTS}


def _entry_parser(key, probs):
    strings = (_ZIP,) + shapes.RULES.get(key, ())
    return lambda x, p: _scalar(x, p, probs, strings)


def _via_points(top, entries, origin, probs) -> dict | None:
    """``{"k": k, "zip": {column: path}}`` of a valid ``[via_points]`` table (None without one);
    fills ``entries`` and ``origin`` with one parsed entry per column."""
    if "via_points" not in top:
        return None
    t = _table(top["via_points"], "via_points", VIA_INPUTS, probs)
    if t is None:
        return None
    robot = "robot" in top  # a robot study: only the via times (the poses are in [joints])
    for key in ("t_v",) if robot else ("via", "t_v"):
        if key not in t:
            probs.append((f"via_points.{key}", "missing: a list of one entry per via point"))
    for key in VIA_INPUTS:
        if key in origin:
            probs.append((origin[key], f"{key} is also set in [via_points] (give the via inputs "
                                       "in [via_points] only)"))
    lists = {key: x for key, x in t.items() if isinstance(x, list)}
    for key in ("via", "t_v"):
        if key in t and key not in lists:
            probs.append((f"via_points.{key}", f"expected a list of one entry per via point, "
                                               f"got {_tname(t[key])}"))
    first = "t_v" if robot and "via" not in t else "via"
    if first not in lists or not lists[first]:
        if first in lists:
            probs.append((f"via_points.{first}", "empty list: give at least one via point"))
        return None
    k = len(lists[first])
    for key, x in lists.items():
        if len(x) != k:
            probs.append((f"via_points.{key}", f"{len(x)} entries but {first} has {k}: give one "
                                               "entry per via point"))
    zipped = {}
    for key in VIA_INPUTS:
        if key not in t:
            continue
        per = lists.get(key, [t[key]] * k)
        for j, x in enumerate(per[:k]):
            col = component(key, j)
            path = f"via_points.{key}[{j}]" if key in lists else f"via_points.{key}"
            if isinstance(x, str) and x == _ZIP:
                zipped[col] = path
                continue
            parsed = _values(x, path, _entry_parser(key, probs), probs)
            if parsed is not None and parsed[1] == _ZIP:  # "zip" inside a list
                probs.append((path, '"zip" stands for a whole entry, not a value of a list'))
                continue
            origin[col] = path
            if parsed:
                entries[col] = parsed
    for key in () if "design" in top else ("n_v", "a_v"):  # a design study designs them
        if key not in t:
            probs.append((f"via_points.{key}", "missing: one value for all via points or a list "
                                               "of one entry per via point"))
    return {"k": k, "zip": zipped}


def _check_zipped(vias, origin, probs) -> None:
    """Every ``"zip"`` entry must be set by a zip group."""
    for col, path in vias["zip"].items():
        if col not in origin:
            probs.append((path, f'"zip" but no [zip.<group>] sets {col}'))


def _via_table(num: dict, held: dict, const: dict, shape, k: int, origin: dict, n_ot: int,
               size: int, probs, placeholders=None, skip: bool = False) -> tuple:
    """The via columns of every input combination, rules applied per term, their rule names
    and the combinations outside the domain: worded into ``probs``, one line per key; with
    ``skip`` (``[grid] invalid = "skip"``) each combination's problems of its via points
    instead, the third item ("" for none; None without ``skip``).

    ``placeholders`` stand in, for the checks, for what a design or robot study leaves open
    (:func:`pipeline.study.inputs._placeholders`: shapes, waypoints); their columns stay NaN."""
    n_in = len(num["q0"])
    placeholders = placeholders or {}
    num = {key: np.where(np.isnan(v), placeholders.get(key, np.nan), v) if key in placeholders
           else v for key, v in num.items()}
    cols, rules, open_ = {}, {}, []
    for col in components(k):
        cols[col], rules[col] = input_column(col, held, const, shape, n_in)
        key = col.rsplit("_", 1)[0]
        if col not in held and col not in const and key in placeholders:
            cols[col][:], rules[col][:] = placeholders[key], _NUM
            open_.append(col)
    attention = np.zeros(n_in, bool)
    rule_names = {key: [] for key in ("n_v", "a_v")}
    for j in range(k):
        term = {key: cols[component(key, j)].copy() for key in VIA_INPUTS}
        code = {key: rules[component(key, j)].copy() for key in VIA_INPUTS}
        for key in ("q0", "final", "t_s", "n", "a"):
            term[key], code[key] = num[key].copy(), np.full(n_in, _NUM, np.int8)
        if "time_unit" in num:  # the rules at t / time_unit
            term["time_unit"] = num["time_unit"]
        found, marked = _resolve_columns(term, code)
        attention |= marked
        for key in ("n_v", "a_v"):
            cols[component(key, j)] = term[key]
            rule_names[key].append(found[key])
    p = {key: num[key] for key in INPUTS if key not in VIA_INPUTS}
    p.update({key: np.stack([cols[component(key, j)] for j in range(k)], axis=1)
              for key in VIA_INPUTS})
    if "time_unit" in num:
        p["time_unit"] = num["time_unit"]
    attention |= ~in_domain(p)
    stand_in = {col: placeholders[col.rsplit("_", 1)[0]] for col in open_}
    messages = np.full(n_in, "", dtype=object) if skip else None
    if attention.any() and skip:
        marked = np.flatnonzero(attention)
        index = np.unravel_index(marked[:_WORDED], shape) if shape else ()
        for n, i in enumerate(marked[:_WORDED].tolist()):
            messages[i] = "; ".join(f"{path}: {msg}" for path, msg in _via_problems(
                n, i, index, held, {**stand_in, **const}, k, num, origin, ()))
        messages[marked[_WORDED:]] = UNWORDED
    elif attention.any():
        _word(np.flatnonzero(attention), held, {**stand_in, **const}, shape, k, num, origin, n_ot,
              size, probs)
    for col in open_:
        cols[col] = np.full(n_in, np.nan)
    return cols, rule_names, messages


def _via_problems(n, i, index, held, const, k, num, origin, taken) -> list[tuple[str, str]]:
    """``(key path, message)`` of the via points' problems of combination ``i`` (the ``n``-th of
    ``index``), the end term's left out (checked and worded with the other inputs)."""
    raw = {}
    for col in components(k):
        if col in held:
            j, values = held[col]
            v = values[index[j][n]]
            raw[col] = v.item() if isinstance(v, np.generic) else v
        else:
            raw[col] = const.get(col)
    seq = {key: [raw[component(key, j)] for j in range(k)] for key in VIA_INPUTS}
    u = float(num["time_unit"][i]) if "time_unit" in num else 1.0
    try:
        n_v, a_v = shapes.via_shapes([t / u for t in seq["t_v"]], seq["n_v"], seq["a_v"])
        errs = domain_violations(
            float(num["q0"][i]), float(num["final"][i]), float(num["t_s"][i]),
            float(num["n"][i]), float(num["a"][i]), via=seq["via"], t_v=seq["t_v"],
            n_v=n_v, a_v=a_v, time_unit=u)
    except DomainError as err:
        errs = [err]
    except OverflowError:
        errs = [DomainError("a_v", math.inf, "the rule overflows for these times")]
    out = []
    for e in errs:
        m = re.fullmatch(r"(via|t_v|n_v|a_v)\[(\d+)\]", e.parameter)
        key = component(m[1], int(m[2])) if m else e.parameter
        path = origin.get(key, f"inputs.{e.parameter}")
        if path in taken or e.parameter in ("q0", "t_s", "n", "a"):
            continue  # the end term: checked (and worded) with the other inputs
        out.append((path, str(e)))
    return out


def _word(marked, held, const, shape, k, num, origin, n_ot, size, probs) -> None:
    """One line per key for the marked combinations (:func:`pipeline.core.domain.domain_violations`
    names ``t_v[1]``: reported at the entry it comes from)."""
    index = np.unravel_index(marked[:1000], shape) if shape else ()
    found: dict[str, list] = {}
    taken = {p for p, _ in probs}
    for n, i in enumerate(marked[:1000].tolist()):
        for path, msg in _via_problems(n, i, index, held, const, k, num, origin, taken):
            found.setdefault(path, [i, 0, msg])[1] += 1
    for path, (i, count, msg) in found.items():
        where = (f"case {i * n_ot + 1} of {size}" if count * n_ot == 1 else
                 f"{count * n_ot} of {size} cases; first: case {i * n_ot + 1}")
        probs.append((path, f"{msg} ({where})"))
    if not found:
        probs.append(("via_points", f"{len(marked) * n_ot} of {size} cases are outside the "
                                    f"domain (first: case {marked[0] * n_ot + 1})"))

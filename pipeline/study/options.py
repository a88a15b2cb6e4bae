"""``[solver]``, ``[sampling]``, ``[baselines]`` and ``[limits]``, and the table of every
combination of the non-input axes (solver, limits and design keys).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from ..solvers import METHODS
from .axes import _lengths, _repeated, _rows
from .goals import _design_table, _goal_problems
from .ids import _others_json
from .messages import _table, _tname
from .schema import (
    BASELINES,
    DESIGN_COLUMNS,
    DESIGN_DEFAULTS,
    LIMIT_KEYS,
    SAMPLES_DEFAULT,
    SOLVER_DEFAULTS,
    SOLVER_KEYS,
)
from .values import _integer, _positive, _s_v0, _scalar, _values

_SOLVER_PARSERS = {
    "method": lambda x, p, probs: _scalar(x, p, probs, METHODS, number=False),
    "tol": _positive,
    "max_iter": lambda x, p, probs: _integer(x, p, probs, 1),
    "s_v0": _s_v0,
}


def _options(top, probs) -> dict:
    """``[solver]``, ``[sampling]``, ``[baselines]``, ``[limits]`` and ``[design]``.

    ``others`` holds the parsed non-input values by column, ``section`` their table's name."""
    solver, others, section = dict(SOLVER_DEFAULTS), {}, {}
    for k, x in (_table(top.get("solver", {}), "solver", SOLVER_KEYS, probs) or {}).items():
        parse = _SOLVER_PARSERS[k]
        parsed = _values(x, f"solver.{k}", lambda v, p, f=parse: f(v, p, probs), probs,
                         ranges=False)
        if parsed:
            solver[k], others[k], section[k] = x, parsed, "solver"
    sampling = _table(top.get("sampling", {}), "sampling", ("samples",), probs) or {}
    samples = _integer(sampling.get("samples", SAMPLES_DEFAULT), "sampling.samples", probs, 3)
    baselines = dict.fromkeys(BASELINES, False)
    for k, x in (_table(top.get("baselines", {}), "baselines", BASELINES, probs) or {}).items():
        if isinstance(x, bool):
            baselines[k] = x
        else:
            probs.append((f"baselines.{k}", f"expected true or false, got {_tname(x)}"))
    limits = {}
    ltable = _table(top.get("limits", {}), "limits", LIMIT_KEYS, probs)
    for k in LIMIT_KEYS[:2] if "limits" in top and ltable is not None else ():
        if k not in ltable:
            probs.append((f"limits.{k}", "missing: required in limits-first mode"))
    for k, x in (ltable or {}).items():
        parsed = _values(x, f"limits.{k}", lambda v, p: _positive(v, p, probs), probs)
        if parsed:
            limits[k], others[k], section[k] = x, parsed, "limits"
    design = _design_table(top, others, section, probs)
    if "design" in top and "limits" in top:
        probs.append(("limits", "a design study takes its limits in [design] (v_max, a_max, "
                                "j_max); [limits] is the limits-first mode for given shapes"))
    return {"solver": solver, "others": others, "section": section, "samples": samples,
            "baselines": baselines, "limits_first": "limits" in top, "limits": limits,
            "design": design}


def _other_table(const, axes, samples, n_in, size, probs, design=False, robot=None) -> dict:
    """Columns and JSON (for the ids) of every combination of the solver, limits and design
    axes; every combination's goals are checked (:func:`pipeline.design.goal_problems`)."""
    base = {**SOLVER_DEFAULTS, "s_v0": math.nan, "samples": samples,
            **dict.fromkeys(LIMIT_KEYS, math.nan)}
    if design:
        base.update({f"design_{k}": v for k, v in DESIGN_DEFAULTS.items()})
    base.update(const)
    if robot is not None:
        base.update(robot)
    cols = {c: [] for c in base}
    ids, first, repeats, goal_msgs = [], {}, [], {}
    for j, combo in enumerate(itertools.product(*_rows(axes))):
        row = dict(base)
        for d in combo:
            row.update(d)
        for c in cols:
            cols[c].append(row[c])
        if design:
            for key, msg in _goal_problems(row, robot):
                goal_msgs.setdefault((f"design.{key}", msg), j)
        ids.append(_others_json(row))
        if ids[-1] in first:
            repeats.append((first[ids[-1]], j))
        else:
            first[ids[-1]] = j
    for (key, msg), j in goal_msgs.items():
        probs.append((key, f"{msg} (case {j + 1} of {size})" if len(cols["method"]) > 1
                      else msg))
    if repeats:
        _repeated(repeats, _lengths(axes), lambda j: j + 1, n_in, size, probs)
    out = {}
    for c, v in cols.items():
        kind = type(base[c]) if c in DESIGN_COLUMNS else None
        if c in ("max_iter", "samples") or kind is int:
            out[c] = np.array(v, dtype=np.int64)
        elif c in ("method", "robot", "joints") or kind is str:
            out[c] = np.array(v, dtype=object)
        elif kind is bool:
            out[c] = np.array(v, dtype=bool)
        else:
            out[c] = np.array(v, dtype=float)
    out["ids"] = ids
    return out

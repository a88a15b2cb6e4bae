"""``[solver]``, ``[sampling]``, ``[baselines]`` and ``[limits]``, and the table of every
combination of the non-input axes (solver, limits and design keys).
"""

from __future__ import annotations

import math

import numpy as np

from ..core.solvers import METHODS
from ..design.scale import SCALE
from .axes import _broadcast, _first_repeat, _held, _lengths, _repeated
from .goals import _design_table, _goal_problems
from .messages import _table, _tname
from .schema import (
    BASELINES,
    DESIGN_COLUMNS,
    DESIGN_DEFAULTS,
    LIMIT_KEYS,
    MAX_ITER,
    MAX_SAMPLES,
    SAMPLES_DEFAULT,
    SOLVER_DEFAULTS,
    SOLVER_KEYS,
    TIME_UNIT,
)
from .values import _integer, _positive, _s_v0, _scalar, _values

_SOLVER_PARSERS = {
    "method": lambda x, p, probs: _scalar(x, p, probs, METHODS, number=False),
    "tol": _positive,
    "max_iter": lambda x, p, probs: _integer(x, p, probs, 1, MAX_ITER),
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
    samples = _integer(sampling.get("samples", SAMPLES_DEFAULT), "sampling.samples", probs, 3,
                       MAX_SAMPLES)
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
    _time_unit_scope(top, probs)
    return {"solver": solver, "others": others, "section": section, "samples": samples,
            "baselines": baselines, "limits_first": "limits" in top, "limits": limits,
            "design": design}


def _time_unit_scope(top, probs) -> None:
    """``time_unit`` is not yet taken by limits-first searches, which solve in seconds, nor with
    ``[design] time_unit = "scale"``, which sets the unit itself: one line where a study
    combines them."""
    design = top.get("design") if isinstance(top.get("design"), dict) else {}
    scaled = SCALE in np.ravel(np.asarray(design.get(TIME_UNIT, "none"), dtype=object)).tolist()
    if "limits" not in top and not scaled:
        return
    zips = top.get("zip") if isinstance(top.get("zip"), dict) else {}
    places = [("inputs", top.get("inputs")), *((f"zip.{g}", t) for g, t in zips.items())]
    for place, table in places:
        if isinstance(table, dict) and TIME_UNIT in table:
            probs.append((f"{place}.{TIME_UNIT}", "not supported with [limits] yet (its search "
                                                  "solves in seconds): remove it" if "limits" in top
                          else f'not with [design] time_unit = "{SCALE}", which sets the unit '
                               "itself (t_v and t_s are then the model's times): remove it"))


def _other_table(const, axes, samples, n_in, size, probs, design=False, robot=None) -> dict:
    """Columns of every combination of the solver, limits and design axes, vectorized; the
    goals of every combination of the design axes are checked
    (:func:`pipeline.design.goal_problems`)."""
    base = {**SOLVER_DEFAULTS, "s_v0": math.nan, "samples": samples,
            **dict.fromkeys(LIMIT_KEYS, math.nan)}
    if design:
        base.update({f"design_{k}": v for k, v in DESIGN_DEFAULTS.items()})
    base.update(const)
    if robot is not None:
        base.update(robot)
    lengths = _lengths(axes)
    shape = tuple(n for _, n in lengths)
    m = math.prod(shape)
    held = _held(axes)
    out = {}
    for c in base:
        kind = type(DESIGN_DEFAULTS[c.removeprefix("design_")]) if c in DESIGN_COLUMNS else None
        dtype = (np.int64 if c in ("max_iter", "samples") or kind is int else
                 object if c in ("method", "robot", "joints") or kind is str else
                 bool if kind is bool else float)
        if c in held:
            j, values = held[c]
            out[c] = _broadcast(np.array(list(values), dtype=dtype), j, shape)
        else:
            out[c] = np.full(m, base[c], dtype=dtype)
    if design:
        goal_msgs = {}
        goal_axes = [n if any(c.startswith("design_") for c in cols) else 1
                     for n, (_, cols) in zip(shape, axes, strict=True)]
        for j in np.ravel_multi_index(np.indices(goal_axes).reshape(len(shape), -1), shape) \
                if shape else [0]:
            row = {c: v[j] for c, v in out.items()}
            for key, msg in _goal_problems(row, robot):
                goal_msgs.setdefault((f"design.{key}", msg), int(j))
        for (key, msg), j in goal_msgs.items():
            probs.append((key, f"{msg} (case {j + 1} of {size})" if m > 1 else msg))
    count, pair = _first_repeat([out[c] for c in held])
    if count:
        _repeated(count, pair, lengths, lambda j: j + 1, n_in, size, probs)
    return out

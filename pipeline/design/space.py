"""The search space of a design: pole-free coordinates of the shapes the goals leave free.

A free base is ``m = exp(exp(x))`` and a free shape ``b = pole_bound(T) - exp(y)``, so every
candidate is inside the validity domain; under a zero-slope rule (C1, rest ``"v"``) the base is
confined to ``(1, m_max(T))``, where the rule's shape stays below the pole bound
(:func:`pipeline.core.shapes.max_slope_log_base`); a zero-curvature rule (C2, rest ``"va"``) fixes
both.  With ``minimize = "t_s"`` a time scale is searched too (``t_v / t_s`` fixed).

A problem may carry ``time_unit`` (seconds per model time unit, docs/model.md "15. Time
scale"): a number ``u``, the rules and the pole-free coordinates then at ``t_v / u``, ``t_s / u``;
or ``"scale"`` (with ``minimize = "t_s"``): its times are the model's, the unit scales with the
duration and the shortest duration is closed form (:mod:`~pipeline.design.scale`, "15.1").

With ``k`` via points (:mod:`~pipeline.design.vias`) every via term ``j`` has its own level and
coordinates ``n_v_j, a_v_j`` (the rules hold per term, docs/model.md section 13); one via point
keeps the names ``n_v, a_v`` and the article's code path.
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import numpy as np

from ..core import shapes
from ..core.domain import WAYPOINTS, check_time_unit, domain_violations, pole_bound, pole_margin
from ..errors import DesignError, DomainError
from .goals import CONTINUITY, REST, Goals, level
from .scale import SCALE, fixed_unit
from .vias import column, via_count

__all__ = ["LNLN_BASE", "LN_GAP", "LN_SCALE", "search_space", "term", "decode", "attainable",
           "check_problem", "check_unit", "prepare"]

#: ln ln m of a free base: m from 1.001 to 1e4.
LNLN_BASE = (math.log(math.log(1.001)), math.log(math.log(1e4)))
#: ln(pole_bound - b) of a free shape: from 1e-4 to 1e3 below the pole bound.
LN_GAP = (math.log(1e-4), math.log(1e3))
#: ln of the time scale searched with minimize = "t_s".
LN_SCALE = (math.log(1 / 20), math.log(20))


def search_space(goals: Goals, via_level, end_level: int, scaled: bool = False):
    """Names and ``(lo, hi)`` bounds of the free coordinates; ``via_level`` is one level (one
    via point) or a tuple of one level per via point (coordinates ``n_v_j, a_v_j``); ``scaled``
    (``time_unit = "scale"``): no time coordinate, the scale is closed form."""
    names, bounds = [], []
    vias = ([(via_level, "n_v", "a_v")] if not isinstance(via_level, tuple) else
            [(lvl, column("n_v", j), column("a_v", j)) for j, lvl in enumerate(via_level)])
    for lvl, m, b in (*vias, (end_level, "n", "a")):
        if lvl == 0:
            names += [m, b]
            bounds += [LNLN_BASE, LN_GAP]
        elif lvl == 1:
            names.append(m)
            bounds.append((0.0, 1.0))
    if goals.free_times and not scaled:
        names.append("scale")
        bounds.append(LN_SCALE)
    return names, bounds


def term(lvl, xm, xb, T):
    """Base and shape of one term from its coordinates (NaN where the rule cannot hold)."""
    T = np.asarray(T, float)
    if lvl == 0:
        return np.exp(np.exp(xm)), pole_bound(T) - np.exp(xb)
    if lvl == 1:
        lo, hi = _slope_range(float(T)) if T.ndim == 0 else _slope_range_of(T)
        m = np.exp(np.exp(lo + xm * (hi - lo)))
        return m, shapes.slope_shape(T, m)
    return shapes.curvature_shape(T)


def _slope_range_of(T):
    """``(lo, hi)`` of the zero-slope rule's coordinate ``ln ln m`` at times ``T``: up to where
    the rule's shape stays the domain's rounding margin below the pole bound."""
    with np.errstate(invalid="ignore", divide="ignore"):
        hi = np.log(np.minimum(shapes.max_slope_log_base(T, 2.0 * pole_margin(T)), 700.0)) - 1e-6
    return np.minimum(LNLN_BASE[0], hi - 1.0), hi


@functools.lru_cache(maxsize=64)
def _slope_range(T: float):
    """:func:`_slope_range_of` at one time (the same bits), made once: a search decodes
    thousands of batches at the problem's times."""
    return _slope_range_of(np.float64(T))


def decode(X, problem, names, via_level, end_level):
    """Model inputs of the candidates ``X`` (K, d): arrays (K,), the via inputs (K, k) for ``k``
    via points (``via_level`` a tuple); with a numeric ``time_unit`` ``u`` also ``time_unit``
    (K,), the shapes from the rules at ``t / u`` (``"scale"``: the problem's model times)."""
    K = X.shape[0]
    u = fixed_unit(problem)
    col = dict(zip(names, X.T, strict=True))
    scaled = "scale" in col
    scale = np.exp(col["scale"]) if scaled else np.ones(K)
    p = {k: np.full(K, float(problem[k])) if np.ndim(problem[k]) == 0
         else np.tile(np.asarray(problem[k], float), (K, 1)) for k in WAYPOINTS}
    p["t_s"] = p["t_s"] * scale

    def model_time(t, fixed):  # one number while no scale is searched (the same bits)
        return t / u if scaled else fixed / u

    if not isinstance(via_level, tuple):
        p["t_v"] = p["t_v"] * scale
        p["n_v"], p["a_v"] = term(via_level, col.get("n_v"), col.get("a_v"),
                                  model_time(p["t_v"], float(problem["t_v"])))
    else:
        p["t_v"] = p["t_v"] * scale[:, None]
        terms = [term(lvl, col.get(column("n_v", j)), col.get(column("a_v", j)),
                      model_time(p["t_v"][:, j], float(problem["t_v"][j])))
                 for j, lvl in enumerate(via_level)]
        p["n_v"], p["a_v"] = (np.stack([np.broadcast_to(t[i], (K,)) for t in terms], axis=1)
                              for i in (0, 1))
    p["n"], p["a"] = term(end_level, col.get("n"), col.get("a"),
                          model_time(p["t_s"], float(problem["t_s"])))
    if isinstance(problem.get("time_unit"), float):
        p["time_unit"] = np.full(K, u)
    return {k: _own(v, np.shape(v) if np.ndim(v) == 2 else (K,)) for k, v in p.items()}


def _own(v, shape) -> np.ndarray:
    """``v`` as a writable C-contiguous float64 array of ``shape``: itself when it is one (every
    array :func:`decode` computes is new), else a broadcast copy (a rule's one shape for all)."""
    if (isinstance(v, np.ndarray) and v.shape == shape and v.dtype == np.float64
            and v.flags.c_contiguous and v.flags.writeable):
        return v
    return np.broadcast_to(np.asarray(v, float), shape).copy()


def attainable(goals: Goals, problem) -> tuple:
    """Continuity and rest levels attainable at the problem's times, and why any was relaxed;
    with ``k`` via points the continuity levels are a tuple, one per via point, each relaxed on
    its own (the rules hold per term).

    The rules are applied at the model's times (``t / time_unit``; ``time_unit = "scale"``: the
    problem's own).  With free times and a fixed unit they are applied at the scaled times,
    where the search avoids the unattainable region itself."""
    k = via_count(problem)
    classes = goals.continuity if isinstance(goals.continuity, tuple) else (goals.continuity,)
    if len(classes) != max(k, 1) and len(classes) > 1:
        raise DesignError(f"continuity = {goals.continuity!r}: one class for every via point or "
                          f"one per via point ({max(k, 1)})")
    via_level = (tuple(level(c) for c in classes * (k if len(classes) == 1 else 1)) if k
                 else level(classes[0]))
    end_level, notes = level(goals.rest), []
    if goals.free_times and problem.get("time_unit") != SCALE:
        return via_level, end_level, notes
    u = fixed_unit(problem)
    per = " / time_unit" if u != 1.0 else ""  # the model's times ("scale": the problem's own)
    vias = ([(via_level, problem["t_v"] / u, "t_v" + per)] if not k else
            [(lvl, problem["t_v"][j] / u, f"t_v[{j}]{per}") for j, lvl in enumerate(via_level)])
    found = []
    for what, lvl, T, tname in ([("continuity", *v) for v in vias]
                                + [("rest", end_level, problem["t_s"] / u, "t_s" + per)]):
        ok = lvl
        while ok > 0 and not _rule_holds(ok, T):
            ok -= 1
        if ok < lvl:
            names = (CONTINUITY if what == "continuity" else REST)
            need = "> 1" if lvl == 1 else "> 1.003"
            at = f" at {tname}" if k and what == "continuity" else ""
            notes.append(f"{what} {names[lvl]}{at} needs {tname} {need} (got {T:g}; the "
                         f"closed-form rule puts the shape at or above the pole bound): "
                         f"searched with {what} {names[ok]}")
        found.append(ok)
    via_level = tuple(found[:-1]) if k else found[0]
    return via_level, found[-1], notes


def _rule_holds(lvl, T) -> bool:
    if lvl == 1:
        return bool(np.isfinite(np.log(shapes.max_slope_log_base(T))))
    with np.errstate(all="ignore"):
        m, b = shapes.curvature_shape(T)
    return bool(T > 1.003 and np.isfinite(m) and b < pole_bound(T))


#: Smallest value of each search option (a study's ``[design]`` table has the same minima).
SEARCH_MINIMA = {"seed": 0, "population": 5, "generations": 1, "front_size": 4, "size": 4}


def check_search(**options) -> None:
    """DesignError for a search option that is not an integer at or above its minimum."""
    for k, v in options.items():
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < SEARCH_MINIMA[k]:
            raise DesignError(f"{k} = {v!r}: an integer >= {SEARCH_MINIMA[k]} is required")


def check_problem(problem) -> dict:
    """The problem's :data:`pipeline.core.domain.WAYPOINTS` as floats (``via``, ``t_v``: lists of ``k``
    for ``k >= 2`` via points, a sequence of one is one via point), and its ``time_unit`` if
    given (a float, or ``"scale"``); DesignError if one is missing, not finite, the sequences
    differ in length, the via times are not increasing inside ``(0, t_s)``, or the unit is
    neither."""
    out = {}
    if "time_unit" in problem:
        out["time_unit"] = check_unit(problem["time_unit"])
    for k in WAYPOINTS:
        v = problem.get(k)
        seq = k in ("via", "t_v") and isinstance(v, list | tuple | np.ndarray)
        vals = list(v) if seq else [v]
        for j, x in enumerate(vals):
            if x is None or isinstance(x, bool) or not np.isfinite(float(x)):
                name = f"{k}[{j}]" if seq else k
                raise DesignError(f"{name} = {x!r}: a finite number is required (the design needs "
                                  "q0, via, final, t_v and t_s)")
        if seq and not vals:
            raise DesignError(f"{k} = []: give at least one via point")
        out[k] = [float(x) for x in vals] if seq else float(v)
    if isinstance(out["via"], list) != isinstance(out["t_v"], list) or (
            isinstance(out["via"], list) and len(out["via"]) != len(out["t_v"])):
        n = [len(out[k]) if isinstance(out[k], list) else "a number" for k in ("via", "t_v")]
        raise DesignError(f"t_v = {problem['t_v']!r}: one time per via point (via has {n[0]}, "
                          f"t_v {n[1]})")
    if isinstance(out["via"], list) and len(out["via"]) == 1:  # one via point: the article's path
        out["via"], out["t_v"] = out["via"][0], out["t_v"][0]
    times = [0.0, *np.atleast_1d(out["t_v"]).tolist(), out["t_s"]]
    bad = next((i for i in range(len(times) - 1) if not times[i] < times[i + 1]), None)
    if bad is not None:
        if np.ndim(out["t_v"]) == 0:
            raise DesignError(f"t_v = {out['t_v']:g}: needs 0 < t_v < t_s = {out['t_s']:g}")
        j = min(bad, len(times) - 3)  # the later time of the pair, or the last at or past t_s
        raise DesignError(f"t_v[{j}] = {times[j + 1]:g}: the via times need 0 < t_v[0] < "
                          f"t_v[1] < .. < t_s = {out['t_s']:g}")
    # the numerical domain of the waypoints and times (stand-in shapes far from their poles)
    for err in domain_violations(**{k: out[k] for k in ("q0", "final", "t_s", "via", "t_v")},
                                 n=2.0, a=-1.0, n_v=2.0, a_v=-1.0, time_unit=fixed_unit(out)):
        raise DesignError(str(err))
    return out


def check_unit(value):
    """A problem's ``time_unit``: ``"scale"``, or a finite number > 0 as a float."""
    if value == SCALE:
        return SCALE
    try:
        return check_time_unit(value)
    except DomainError:
        raise DesignError(f"time_unit = {value!r}: a finite number > 0 (seconds per model time "
                          f"unit) or {SCALE!r} (the unit scales with the duration, with "
                          'minimize = "t_s")') from None


def prepare(problem, goals):
    """What both searches start from: the decoder of candidates of the checked problem, why
    any rule was relaxed, the goals searched (at the attainable rule levels), and the free
    coordinates with their bounds."""
    problem = check_problem(problem)
    scaled = problem.get("time_unit") == SCALE
    if scaled and goals.objectives != ("t_s",):
        where = f"pareto = {list(goals.pareto)}" if goals.pareto else f"minimize = {goals.minimize!r}"
        raise DesignError(f"time_unit = {SCALE!r} with {where}: the unit scales with the duration "
                          'only for minimize = "t_s" (give a number for other objectives)')
    via_level, end_level, notes = attainable(goals, problem)
    classes = (CONTINUITY[via_level] if not isinstance(via_level, tuple) else
               tuple(CONTINUITY[lvl] for lvl in via_level))
    if isinstance(classes, tuple) and not isinstance(goals.continuity, tuple) and \
            len(set(classes)) == 1:
        classes = classes[0]  # one class at every via point, as the goals state it
    searched = replace(goals, continuity=classes, rest=REST[end_level])
    names, bounds = search_space(goals, via_level, end_level, scaled)

    def decode_candidates(X):
        return decode(X, problem, names, via_level, end_level)

    return decode_candidates, notes, searched, names, bounds

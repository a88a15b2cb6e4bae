"""The search space of a design: pole-free coordinates of the shapes the goals leave free.

A free base is ``m = exp(exp(x))`` and a free shape ``b = pole_bound(T) - exp(y)``, so every
candidate is inside the validity domain; under a zero-slope rule (C1, rest ``"v"``) the base is
confined to ``(1, m_max(T))``, where the rule's shape stays below the pole bound
(:func:`pipeline.shapes.max_slope_log_base`); a zero-curvature rule (C2, rest ``"va"``) fixes
both.  With ``minimize = "t_s"`` a time scale is searched too (``t_v / t_s`` fixed).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .. import shapes
from ..domain import WAYPOINTS, domain_violations, pole_bound, pole_margin
from ..errors import DesignError
from .goals import CONTINUITY, REST, Goals, level

__all__ = ["LNLN_BASE", "LN_GAP", "LN_SCALE", "search_space", "term", "decode", "attainable",
           "check_problem", "prepare"]

#: ln ln m of a free base: m from 1.001 to 1e4.
LNLN_BASE = (math.log(math.log(1.001)), math.log(math.log(1e4)))
#: ln(pole_bound - b) of a free shape: from 1e-4 to 1e3 below the pole bound.
LN_GAP = (math.log(1e-4), math.log(1e3))
#: ln of the time scale searched with minimize = "t_s".
LN_SCALE = (math.log(1 / 20), math.log(20))


def search_space(goals: Goals, via_level: int, end_level: int):
    """Names and ``(lo, hi)`` bounds of the free coordinates."""
    names, bounds = [], []
    for lvl, m, b in ((via_level, "n_v", "a_v"), (end_level, "n", "a")):
        if lvl == 0:
            names += [m, b]
            bounds += [LNLN_BASE, LN_GAP]
        elif lvl == 1:
            names.append(m)
            bounds.append((0.0, 1.0))
    if goals.free_times:
        names.append("scale")
        bounds.append(LN_SCALE)
    return names, bounds


def term(lvl, xm, xb, T):
    """Base and shape of one term from its coordinates (NaN where the rule cannot hold)."""
    T = np.asarray(T, float)
    if lvl == 0:
        return np.exp(np.exp(xm)), pole_bound(T) - np.exp(xb)
    if lvl == 1:
        with np.errstate(invalid="ignore", divide="ignore"):
            # the rule's shape stays the domain's rounding margin below the pole bound
            hi = np.log(np.minimum(shapes.max_slope_log_base(T, 2.0 * pole_margin(T)), 700.0)) - 1e-6
        lo = np.minimum(LNLN_BASE[0], hi - 1.0)
        m = np.exp(np.exp(lo + xm * (hi - lo)))
        return m, shapes.slope_shape(T, m)
    return shapes.curvature_shape(T)


def decode(X, problem, names, via_level, end_level):
    """Model inputs (arrays of shape (K,)) of the candidates ``X`` (K, d)."""
    K = X.shape[0]
    col = dict(zip(names, X.T, strict=True))
    scale = np.exp(col["scale"]) if "scale" in col else np.ones(K)
    p = {k: np.full(K, float(problem[k])) for k in WAYPOINTS}
    p["t_v"], p["t_s"] = p["t_v"] * scale, p["t_s"] * scale
    p["n_v"], p["a_v"] = term(via_level, col.get("n_v"), col.get("a_v"), p["t_v"])
    p["n"], p["a"] = term(end_level, col.get("n"), col.get("a"), p["t_s"])
    return {k: np.broadcast_to(np.asarray(v, float), (K,)).copy() for k, v in p.items()}


def attainable(goals: Goals, problem) -> tuple[int, int, list[str]]:
    """Continuity and rest levels attainable at the problem's times, and why any was relaxed.

    With free times the rules are applied at the scaled times, where the search avoids the
    unattainable region itself."""
    via_level, end_level, notes = level(goals.continuity), level(goals.rest), []
    if goals.free_times:
        return via_level, end_level, notes
    for what, lvl, T, tname in (("continuity", via_level, problem["t_v"], "t_v"),
                                ("rest", end_level, problem["t_s"], "t_s")):
        ok = lvl
        while ok > 0 and not _rule_holds(ok, T):
            ok -= 1
        if ok < lvl:
            names = (CONTINUITY if what == "continuity" else REST)
            need = "> 1" if lvl == 1 else "> 1.003"
            notes.append(f"{what} {names[lvl]} needs {tname} {need} (got {T:g}; the "
                         f"closed-form rule puts the shape at or above the pole bound): "
                         f"searched with {what} {names[ok]}")
        if what == "continuity":
            via_level = ok
        else:
            end_level = ok
    return via_level, end_level, notes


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
    """The problem's :data:`pipeline.domain.WAYPOINTS` as floats; DesignError if one is missing,
    not finite, or ``t_v`` is outside ``(0, t_s)``."""
    out = {}
    for k in WAYPOINTS:
        v = problem.get(k)
        if v is None or isinstance(v, bool) or not np.isfinite(float(v)):
            raise DesignError(f"{k} = {v!r}: a finite number is required (the design needs "
                              "q0, via, final, t_v and t_s)")
        out[k] = float(v)
    if not 0 < out["t_v"] < out["t_s"]:
        raise DesignError(f"t_v = {out['t_v']:g}: needs 0 < t_v < t_s = {out['t_s']:g}")
    # the numerical domain of the waypoints and times (stand-in shapes far from their poles)
    for err in domain_violations(**{k: out[k] for k in ("q0", "final", "t_s", "via", "t_v")},
                                 n=2.0, a=-1.0, n_v=2.0, a_v=-1.0):
        raise DesignError(str(err))
    return out


def prepare(problem, goals):
    """What both searches start from: the decoder of candidates of the checked problem, why
    any rule was relaxed, the goals searched (at the attainable rule levels), and the free
    coordinates with their bounds."""
    problem = check_problem(problem)
    via_level, end_level, notes = attainable(goals, problem)
    searched = replace(goals, continuity=CONTINUITY[via_level], rest=REST[end_level])
    names, bounds = search_space(goals, via_level, end_level)

    def decode_candidates(X):
        return decode(X, problem, names, via_level, end_level)

    return decode_candidates, notes, searched, names, bounds

"""``[design]``: the goals and search options of a design study, and each case's goal check.

Values of :data:`~pipeline.study.schema.DESIGN_AXES` may be lists (axes); every combination's
goals are checked with :func:`pipeline.design.goal_problems`.  ``time_unit = "scale"`` ties the
model's time unit to the duration (docs/model.md "15.1 Designs at any time scale"): with
``minimize = "t_s"`` only.
"""

from __future__ import annotations

import functools
import math

from ..design import CONTINUITY, OBJECTIVES, REST, goal_problems
from ..design.goals import MOTION_OBJECTIVES, TAU_MAX, motion_goal_problems
from ..design.scale import SCALE
from ..design.space import SEARCH_MINIMA
from ..robot.robots import load_robot
from .messages import _did_you_mean, _q, _table, _tname
from .schema import DESIGN_AXES, DESIGN_DEFAULTS, LIMIT_KEYS
from .values import _BAD, _integer, _positive, _scalar, _values

_MINIMUM = {k: SEARCH_MINIMA[k] for k in ("front_size", "population", "generations", "seed")}
_MAXIMUM = {"front_size": 100_000, "population": 100_000, "generations": 1_000_000,
            "seed": 2**63 - 1}
#: Values of ``[design] time_unit``: "none" (the cases' own ``time_unit``, 1 unless given) or
#: "scale" (the unit scales with the duration, minimize = "t_s").
TIME_UNITS = ("none", SCALE)


def _design_table(top, others, section, probs) -> dict | None:
    """``[design]``: goals and search options; list values of :data:`DESIGN_AXES` are axes."""
    if "design" not in top:
        return None
    t = _table(top["design"], "design", tuple(DESIGN_DEFAULTS), probs)
    if t is None:
        return None
    strings = {"continuity": CONTINUITY, "rest": REST, "minimize": (*OBJECTIVES, *MOTION_OBJECTIVES),
               "tau_max": TAU_MAX, "time_unit": TIME_UNITS}
    given = {}
    for k, x in t.items():
        path = f"design.{k}"
        if k in strings or k == "no_overshoot" or k in LIMIT_KEYS:
            parse = _design_parser(k, strings.get(k), probs)
        elif k == "pareto":
            given[k] = _pareto(x, path, OBJECTIVES, probs)
            continue
        else:
            given[k] = _integer(x, path, probs, _MINIMUM[k], _MAXIMUM[k])
            continue
        parsed = _values(x, path, parse, probs, ranges=k in LIMIT_KEYS)
        if parsed and k in DESIGN_AXES:
            given[k] = x
            others[f"design_{k}"], section[f"design_{k}"] = parsed, "design"
    if any(v is _BAD for v in given.values()):
        return None
    if "pareto" in given and "minimize" in given:
        probs.append(("design.minimize", "give minimize (one objective) or pareto (a front), "
                                         "not both"))
    if "pareto" in given and "robot" in top:
        probs.append(("design.pareto", "a robot study designs one trajectory per joint: use "
                                       "minimize"))
    for k in given:
        if k not in DESIGN_AXES:
            others[f"design_{k}"], section[f"design_{k}"] = ("const", given[k]), "design"
    return given


def _design_parser(key, options, probs):
    """Parser of one value of an axis-capable ``[design]`` key."""
    def parse(v, p):
        if options is not None:  # "none" is a value here (rest = "none"), not a missing one
            return "none" if v == "none" else _scalar(v, p, probs, options, number=False)
        if key in LIMIT_KEYS:
            return _positive(v, p, probs)
        if isinstance(v, bool):
            return v
        probs.append((p, f"expected true or false, got {_tname(v)}"))
        return _BAD
    return parse


def _pareto(x, path, objectives, probs):
    """``pareto``: two or three different objectives, as ``"a,b[,c]"``."""
    if not isinstance(x, list) or not all(isinstance(v, str) for v in x):
        probs.append((path, f"expected a list of two or three objective names, got {_tname(x)}"))
        return _BAD
    bad = [v for v in x if v not in objectives]
    if bad:
        probs.append((path, f"unknown objective {_q(bad[0])}{_did_you_mean(bad[0], objectives)}: "
                            "allowed " + ", ".join(objectives)))
        return _BAD
    if not 2 <= len(x) <= 3 or len(set(x)) != len(x):
        probs.append((path, f"give two or three different objectives (got {len(x)})"))
        return _BAD
    return ",".join(x)


@functools.lru_cache(maxsize=8)
def _robot(ref):
    return load_robot(ref)


def _goal_problems(row, robot) -> list[tuple[str, str]]:
    """Problems of one combination's design goals (limits from the robot count as given); the
    motion goals (a dynamic objective, ``tau_max``) need a robot with a dynamic model
    (:func:`pipeline.design.goals.motion_goal_problems`)."""
    lim = {k: (1.0 if robot is not None else row[f"design_{k}"]) for k in LIMIT_KEYS}
    minimize = row["design_minimize"]
    motion = motion_goal_problems(minimize, row.get("design_tau_max", "none"),
                                  _robot(robot["robot"]) if robot is not None else None)
    if row.get("design_time_unit", "none") == SCALE and (minimize != "t_s" or row["design_pareto"]):
        what = f"pareto = {row['design_pareto']!r}" if row["design_pareto"] else f"minimize = {minimize!r}"
        motion.append(("time_unit", f"{SCALE!r} with {what}: the unit scales with the duration only "
                                    'for minimize = "t_s" (the shortest motion)'))
    return motion + goal_problems(
        continuity=row["design_continuity"], rest=row["design_rest"],
        no_overshoot=bool(row["design_no_overshoot"]),
        minimize="j_peak" if minimize in MOTION_OBJECTIVES else minimize,
        pareto=tuple(p for p in row["design_pareto"].split(",") if p),
        **{k: math.inf if math.isnan(v) else v for k, v in lim.items()})
